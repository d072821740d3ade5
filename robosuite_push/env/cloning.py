"""Snapshot and restore the *whole* state of a robosuite env.

robosuite's ``sim.get_state()`` (``[time, qpos, qvel]``) is not enough to continue a run
exactly: it misses MuJoCo's warm-start accelerations, actuator controls and mocap poses, the
controllers' goals and nullspace target, the robots' action/torque histories, the env's step
counter and the observables' sampling state (DESIGN.md measured centimetres of divergence). A
:class:`Snapshot` holds all of them; restoring one and stepping the same actions reproduces the
same states bit for bit. A snapshot is plain data (arrays, numbers, dicts, tuples), so a
checkpoint can store it without pickle (:func:`snapshot_tree`, :func:`snapshot_from_tree`).
"""

from __future__ import annotations

import copy
import dataclasses
from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np
from robosuite.utils.buffers import Buffer
from robosuite.wrappers import Wrapper

from robosuite_push.env.factory import unwrap

#: What MuJoCo calls the complete integration state: time, qpos, qvel, act, warm-start, ctrl,
#: applied forces, mocap poses, equality flags and userdata.
PHYSICS_STATE = mujoco.mjtState.mjSTATE_INTEGRATION

#: Observable attributes that change as the env steps.
_OBSERVABLE_STATE = ("_time_since_last_sample", "_current_delay", "_current_observed_value", "_sampled")
#: Robot attributes that change as the env steps (history buffers used by observables).
_ROBOT_STATE = ("recent_qpos", "recent_actions", "recent_torques", "recent_ee_forcetorques", "recent_ee_pose",
                "recent_ee_vel", "recent_ee_vel_buffer", "recent_ee_acc")


@dataclass(frozen=True)
class Snapshot:
    """Everything needed to continue an env exactly where it was.

    Attributes:
        physics: (mj_stateSize(mjSTATE_INTEGRATION),) MuJoCo's integration state.
        controllers: one dict of state attributes per part controller, in robot order.
        robots: one dict per robot: each history buffer's attributes (robosuite's ``DeltaBuffer``
            and ``RingBuffer``; a dict of them per arm where the robot keeps one per arm).
        env: the env's step counter, time, done flag and observation cache.
        observables: each observable's sampling state, by name.
    """

    physics: np.ndarray
    controllers: tuple[dict[str, Any], ...]
    robots: tuple[dict[str, Any], ...]
    env: dict[str, Any]
    observables: dict[str, tuple[Any, ...]]


def _is_state_value(value: Any) -> bool:
    return value is None or isinstance(value, (np.ndarray, np.generic, bool, int, float))


def _buffer_state(value: Any) -> Any:
    """A robot history buffer (or a dict of them, per arm) as plain data: its attributes."""
    if isinstance(value, Buffer):
        return {k: copy.deepcopy(v) for k, v in vars(value).items()}
    if isinstance(value, dict):
        return {k: _buffer_state(v) for k, v in value.items()}
    return copy.deepcopy(value)


def _restore_buffer(owner: Any, name: str, state: Any) -> None:
    """Put :func:`_buffer_state`'s ``state`` back into ``owner``'s live ``name`` (attribute or key)."""
    live = owner[name] if isinstance(owner, dict) else getattr(owner, name)
    if isinstance(live, Buffer):
        for k, v in state.items():
            setattr(live, k, copy.deepcopy(v))
    elif isinstance(live, dict):
        for k, v in state.items():
            _restore_buffer(live, k, v)
    elif isinstance(owner, dict):
        owner[name] = copy.deepcopy(state)
    else:
        setattr(owner, name, copy.deepcopy(state))


def _part_controllers(env) -> list[Any]:
    return [c for robot in env.robots for c in robot.composite_controller.part_controllers.values()]


def take_snapshot(env) -> Snapshot:
    """A :class:`Snapshot` of a robosuite env (unwrapped)."""
    model, data = env.sim.model._model, env.sim.data._data
    physics = np.empty(mujoco.mj_stateSize(model, PHYSICS_STATE))
    mujoco.mj_getState(model, data, physics, PHYSICS_STATE)
    # A controller's state is its numeric attributes: goals, nullspace target, gains, cached
    # kinematics and the new_update flag. References (sim, names, index lists) are constant.
    controllers = tuple(
        {k: (v.copy() if isinstance(v, np.ndarray) else v) for k, v in vars(c).items() if _is_state_value(v)}
        for c in _part_controllers(env)
    )
    robots = tuple({k: _buffer_state(getattr(r, k)) for k in _ROBOT_STATE if hasattr(r, k)} for r in env.robots)
    env_state = {
        "timestep": env.timestep,
        "cur_time": env.cur_time,
        "done": env.done,
        "_obs_cache": copy.deepcopy(env._obs_cache),
    }
    observables = {
        name: tuple(copy.copy(getattr(obs, a)) for a in _OBSERVABLE_STATE) for name, obs in env._observables.items()
    }
    return Snapshot(physics, controllers, robots, env_state, observables)


def restore_snapshot(env, snapshot: Snapshot) -> None:
    """Put a robosuite env (unwrapped) back into the state of ``snapshot``.

    The snapshot must come from an env built with the same kwargs (same model layout).
    """
    model, data = env.sim.model._model, env.sim.data._data
    mujoco.mj_setState(model, data, snapshot.physics, PHYSICS_STATE)
    mujoco.mj_forward(model, data)
    for controller, state in zip(_part_controllers(env), snapshot.controllers):
        for k, v in state.items():
            setattr(controller, k, v.copy() if isinstance(v, np.ndarray) else v)
    for robot, state in zip(env.robots, snapshot.robots):
        for k, v in state.items():
            _restore_buffer(robot, k, v)
    env.timestep = snapshot.env["timestep"]
    env.cur_time = snapshot.env["cur_time"]
    env.done = snapshot.env["done"]
    env._obs_cache = copy.deepcopy(snapshot.env["_obs_cache"])
    for name, values in snapshot.observables.items():
        obs = env._observables[name]
        for a, v in zip(_OBSERVABLE_STATE, values):
            setattr(obs, a, copy.copy(v))


def snapshot_tree(snapshot: Snapshot) -> dict[str, Any]:
    """``snapshot`` as a dict of its fields (plain data, for checkpoint files)."""
    return {f.name: getattr(snapshot, f.name) for f in dataclasses.fields(Snapshot)}


def snapshot_from_tree(tree: dict[str, Any]) -> Snapshot:
    """The :class:`Snapshot` of :func:`snapshot_tree`'s dict (raises ValueError if it is not one)."""
    names = [f.name for f in dataclasses.fields(Snapshot)]
    if not isinstance(tree, dict) or sorted(tree) != sorted(names):
        raise ValueError("not a snapshot")
    physics = tree["physics"]
    if not isinstance(physics, np.ndarray) or physics.dtype != np.float64 or physics.ndim != 1:
        raise ValueError("not a snapshot")
    return Snapshot(**tree)


class StateCloningWrapper(Wrapper):
    """Adds :meth:`snapshot` and :meth:`restore` to any robosuite env; thin otherwise.

    >>> env = StateCloningWrapper(robosuite.make("PushBox", robots="Panda", ...))
    >>> snap = env.snapshot()
    >>> env.step(a); env.restore(snap); env.step(a)   # the same state both times
    """

    def snapshot(self) -> Snapshot:
        """The complete state of the wrapped env now."""
        return take_snapshot(unwrap(self.env))

    def restore(self, snapshot: Snapshot) -> None:
        """Return the wrapped env to ``snapshot`` (taken from an env built the same way)."""
        restore_snapshot(unwrap(self.env), snapshot)
