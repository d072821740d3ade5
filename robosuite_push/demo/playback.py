"""Playing a demo back: set its states (the box along the target) or step its actions.

An imitation result replays exactly: a fresh env built from the file's ``env_info``, with the
execution dynamics the file records, set to ``states[0]`` and stepped through ``actions``,
reproduces ``states``.
"""

from __future__ import annotations

from typing import Callable

import numpy as np

from robosuite_push.demo.io import Demo
from robosuite_push.env.execution import apply_dynamics
from robosuite_push.env.factory import make_env


def playback_env(demo: Demo, **runtime):
    """A fresh env for ``demo``: built from its ``env_info``, with its recorded execution
    dynamics if it is an imitation result. ``runtime``: e.g. ``has_offscreen_renderer=True``."""
    env = make_env(demo.env_info, **runtime)
    dynamics = demo.attrs.get("execution_dynamics")
    if isinstance(dynamics, dict):
        apply_dynamics(env, dynamics["drawn"])
    return env


def push_action_index(demo: Demo) -> np.ndarray:
    """(T−1,) index in ``demo.actions`` of each push: the result's ``push/action_index``, or
    (demos without re-contacts, and target demos) the pushes right after the approach."""
    if "push/action_index" in demo.datasets:
        return np.asarray(demo.datasets["push/action_index"], dtype=np.int64)
    return int(demo.attrs.get("approach_steps", 0)) + np.arange(len(demo.target_poses) - 1)


def target_at_action(demo: Demo, k: int) -> np.ndarray:
    """(7,) the ghost's target pose while action ``k`` runs: the one its push aims at (the start
    during the approach, the target it waits at during a re-contact)."""
    i = int(np.searchsorted(push_action_index(demo), k, side="right"))
    return demo.target_poses[min(i, len(demo.target_poses) - 1)]


def replay_actions(demo: Demo, env=None, on_step: Callable[[int], None] | None = None) -> np.ndarray:
    """Step ``demo.actions`` from ``demo.states[0]`` and compare with ``demo.states``.

    Returns:
        (K − 1,) max absolute difference between ``states[k + 1]`` and the replayed state.
    """
    env = env or playback_env(demo)
    env.sim.set_state_from_flattened(demo.states[0])
    env.sim.forward()
    errors = np.empty(max(len(demo.actions) - 1, 0))
    for k, action in enumerate(demo.actions):
        env.set_target(target_at_action(demo, k))
        env.step(action)
        if on_step is not None:
            on_step(k)
        if k + 1 < len(demo.states):
            errors[k] = np.abs(env.sim.get_state().flatten() - demo.states[k + 1]).max()
    return errors


def replay_states(demo: Demo, env=None, on_frame: Callable[[int], None] | None = None) -> None:
    """Set each of ``demo.states`` in turn (no physics), calling ``on_frame(k)`` after each."""
    env = env or playback_env(demo)
    for k, state in enumerate(demo.states):
        env.set_target(target_at_action(demo, k))
        env.sim.set_state_from_flattened(state)
        env.sim.forward()
        if on_frame is not None:
            on_frame(k)
