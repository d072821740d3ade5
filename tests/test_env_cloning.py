"""Snapshot / restore is exact: the same actions from a restored state give the same states."""

from __future__ import annotations

import numpy as np

from robosuite_push.control.ik import hold_action
from robosuite_push.env.cloning import StateCloningWrapper
from robosuite_push.env.factory import env_info, make_env, unwrap
from tests.conftest import box_at


def actions(n: int, seed: int = 0) -> list[np.ndarray]:
    rng = np.random.default_rng(seed)
    return [hold_action(np.array([-0.15, -0.25, 0.86]) + rng.uniform(-0.05, 0.05, 3)) for _ in range(n)]


def rollout(env, acts) -> np.ndarray:
    out = []
    for a in acts:
        env.step(a)
        out.append(np.concatenate([env.sim.get_state().flatten(), env.sim.data.qacc_warmstart]))
    return np.array(out)


def test_restore_then_step_is_bit_exact(scene):
    env = StateCloningWrapper(make_env(env_info(scene, box_at(scene))))
    for a in actions(8, seed=1):
        env.step(a)
    snapshot = env.snapshot()
    acts = actions(20)
    first = rollout(env, acts)
    env.restore(snapshot)
    second = rollout(env, acts)
    np.testing.assert_array_equal(first, second)
    assert unwrap(env).timestep == snapshot.env["timestep"] + 20


def test_restore_into_another_env_built_the_same_way(scene):
    info = env_info(scene, box_at(scene))
    source = StateCloningWrapper(make_env(info))
    other = StateCloningWrapper(make_env(info))
    for a in actions(5, seed=2):
        source.step(a)
    snapshot = source.snapshot()
    acts = actions(20)
    first = rollout(source, acts)
    other.restore(snapshot)
    np.testing.assert_array_equal(first, rollout(other, acts))


def test_flattened_state_alone_is_not_enough(scene):
    """Why the wrapper exists: robosuite's [time, qpos, qvel] misses the controller's goal etc."""
    info = env_info(scene, box_at(scene))
    source, other = make_env(info), make_env(info)
    for a in actions(5, seed=3):
        source.step(a)
    flat = source.sim.get_state().flatten()
    acts = actions(10)
    first = rollout(source, acts)
    other.sim.set_state_from_flattened(flat)
    other.sim.forward()
    assert np.abs(first - rollout(other, acts)).max() > 1e-6
