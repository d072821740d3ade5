"""The execution env really differs from the search env, reproducibly per seed."""

from __future__ import annotations

import numpy as np
import pytest
from robosuite.wrappers import DomainRandomizationWrapper

from robosuite_push.config import GapConfig
from robosuite_push.control.ik import Push, face_frame, push_action
from robosuite_push.env.execution import apply_dynamics, make_execution_env, perturbed_parameters, read_dynamics
from robosuite_push.env.factory import env_info, make_env, unwrap
from tests.conftest import box_at
from tests.test_control_ik import approach


@pytest.fixture(scope="module")
def info(scene):
    return env_info(scene, box_at(scene))


def test_draw_is_seeded_within_range_and_differs_from_nominal(info):
    env, dyn = make_execution_env(info, GapConfig(0.3, 0.3), seed=4)
    assert isinstance(env.env, DomainRandomizationWrapper)
    again = make_execution_env(info, GapConfig(0.3, 0.3), seed=4)[1]
    other = make_execution_env(info, GapConfig(0.3, 0.3), seed=5)[1]
    assert dyn["drawn"] == again["drawn"] and dyn["drawn"] != other["drawn"]
    assert dyn["drawn"] == read_dynamics(env)
    assert list(dyn["factors"]) == list(perturbed_parameters(tipped=False))  # each one drawn, no other
    for key, factor in dyn["factors"].items():
        assert 0.7 <= factor <= 1.3 and factor != 1.0, key
    # The global numpy random state is left alone.
    np.random.seed(123)
    expected = np.random.rand()
    np.random.seed(123)
    make_execution_env(info, GapConfig(), seed=9)
    assert np.random.rand() == expected


def test_dynamics_are_held_while_stepping(info):
    env, dyn = make_execution_env(info, GapConfig(), seed=1)
    for _ in range(5):
        env.step(np.r_[env.sim.data.site_xpos[unwrap(env).robots[0].eef_site_id["right"]], 0, 0, 0])
    assert read_dynamics(env) == dyn["drawn"]


def test_same_push_moves_the_box_differently(info, scene):
    search = make_env(info)
    execution, dyn = make_execution_env(info, GapConfig(0.3, 0.3), seed=2)
    moved = []
    for env in (search, unwrap(execution)):
        geometry, centre, normal = approach(env, scene, push_axis=2)
        for _ in range(20):
            centre, normal, _ = face_frame(env.box_pose, 2, scene.box_size)
            env.step(push_action(env, Push(8.0, centre, normal), geometry))
        moved.append(env.box_pose[:3] - box_at(scene)[:3])
    assert np.linalg.norm(moved[0]) > 0.01  # the push does move the box
    assert np.linalg.norm(moved[0] - moved[1]) > 1e-3


def test_apply_dynamics_reproduces_a_draw(info):
    _, dyn = make_execution_env(info, GapConfig(), seed=3)
    fresh = make_env(info)
    apply_dynamics(fresh, dyn["drawn"])
    assert read_dynamics(fresh) == dyn["drawn"]


def test_a_rod_tip_is_perturbed_too_and_leaves_the_other_draws_alone(info):
    """A tip's friction against an unknown box is drawn like the box's; the box's and the
    table's draws are those of the same seed without a tip."""
    _, bare = make_execution_env(info, GapConfig(), seed=6)
    env, tipped = make_execution_env({**info, "pusher_friction": 0.2}, GapConfig(), seed=6)
    assert "rod_friction" not in bare["drawn"]
    assert list(tipped["factors"]) == list(perturbed_parameters(tipped=True))
    assert tipped["nominal"]["rod_friction"][0] == 0.2
    assert 0.7 <= tipped["factors"]["rod_friction"] <= 1.3 and tipped["factors"]["rod_friction"] != 1.0
    assert {k: v for k, v in tipped["drawn"].items() if k != "rod_friction"} == bare["drawn"]
    fresh = make_env({**info, "pusher_friction": 0.2})
    apply_dynamics(fresh, tipped["drawn"])
    assert read_dynamics(fresh) == tipped["drawn"] == read_dynamics(env)


def test_no_gap_keeps_nominal(info):
    _, dyn = make_execution_env(info, None, seed=0)
    assert dyn["drawn"] == dyn["nominal"]
