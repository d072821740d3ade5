"""Candidate evaluation: restore the search env to the execution env's snapshot, simulate a
candidate push for H control steps, score it by eq. 3 against the next H targets.

The search env steps through :class:`~robosuite_push.search.fast_step.FastStepper` — robosuite's
own OSC control step, compiled — or, with ``fast=False``, through robosuite's ``env.step``;
the two agree to 1e-11 (``tests/test_search_fast_step.py``).
"""

from __future__ import annotations

import numpy as np

from robosuite_push.control.ik import Push, PushGeometry, push_action
from robosuite_push.env.cloning import Snapshot, StateCloningWrapper
from robosuite_push.env.factory import unwrap
from robosuite_push.metrics import pose_cost


class SerialEvaluator:
    """Evaluates candidates one after another in one search env.

    Args:
        search: the search env.
        geometry: the push geometry (rod height).
        w_l: orientation weight of eq. 3.
        horizon: control steps each candidate is simulated for; the push is held relative to
            the moving box, the cost summed over the steps (receding horizon: only the first
            step is executed).
        fast: step with the compiled OSC (default) rather than robosuite's ``env.step``.
    """

    def __init__(self, search: StateCloningWrapper, geometry: PushGeometry, w_l: float, horizon: int = 1,
                 fast: bool = True) -> None:
        self.search, self.geometry, self.w_l, self.horizon = search, geometry, w_l, horizon
        self.env = unwrap(search)
        self.evaluations = 0
        self.stepper = None
        if fast:
            from robosuite_push.search.fast_step import FastStepper

            self.stepper = FastStepper.from_env(self.env)

    def restore(self, snapshot: Snapshot) -> None:
        """Put the search env into ``snapshot`` (physics and the arm controller's state)."""
        if self.stepper is not None:
            self.stepper.restore(snapshot, controller=True)
        else:
            self.search.restore(snapshot)

    def step(self, action: np.ndarray, sync: bool = True) -> np.ndarray:
        """One control step of ``action``; returns the box pose (7,). ``sync=False`` skips
        updating the controller's cached state (fine when no IK follows before a restore)."""
        self.evaluations += 1
        if self.stepper is not None:
            return self.stepper.step(action, sync=sync)
        self.search.step(action)
        return self.env.box_pose

    def evaluate(self, snapshot: Snapshot, pushes: list[Push], targets: np.ndarray):
        """Score ``pushes`` from ``snapshot``.

        Args:
            snapshot: the execution env's state now.
            pushes: N candidates.
            targets: (H', 7) the next targets (fewer than ``horizon`` near the end).

        Returns:
            costs: (N,) eq. 3 summed over the horizon.
            actions: (N, 6) each candidate's first OSC action.
            outcomes: (N, 7) the box pose after each candidate's first step.
        """
        n, steps = len(pushes), min(self.horizon, len(targets))
        costs, actions, outcomes = np.zeros(n), np.empty((n, 6)), np.empty((n, 7))
        for k, push in enumerate(pushes):
            self.restore(snapshot)
            start = pose = self.env.box_pose
            for h in range(steps):
                current = push if h == 0 else push.moved_with(start, pose)
                action = push_action(self.env, current, self.geometry)
                pose = self.step(action, sync=h < steps - 1)
                if h == 0:
                    actions[k], outcomes[k] = action, pose
                costs[k] += pose_cost(pose, targets[h], self.w_l)[0]
        return costs, actions, outcomes

    def predict(self, snapshot: Snapshot, action: np.ndarray) -> np.ndarray:
        """(7,) box pose after one step of ``action`` from ``snapshot``."""
        self.restore(snapshot)
        return self.step(action, sync=False)
