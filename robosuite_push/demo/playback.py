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


def target_at_action(demo: Demo, k: int) -> np.ndarray:
    """(7,) the ghost's target pose while action ``k`` runs (the start during the approach)."""
    approach = int(demo.attrs.get("approach_steps", 0))
    i = min(max(0, k - approach + 1), len(demo.target_poses) - 1)
    return demo.target_poses[i]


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
