"""Candidate evaluation: restore the search env to the execution env's snapshot, simulate a
candidate push for H control steps, score it by eq. 3 against the next H targets."""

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
    """

    def __init__(self, search: StateCloningWrapper, geometry: PushGeometry, w_l: float, horizon: int = 1) -> None:
        self.search, self.geometry, self.w_l, self.horizon = search, geometry, w_l, horizon
        self.env = unwrap(search)
        self.evaluations = 0

    def evaluate(self, snapshot: Snapshot, pushes: list[Push], targets: np.ndarray):
        """Score ``pushes`` from ``snapshot``.

        Args:
            snapshot: the execution env's state now.
            pushes: N candidates.
            targets: (H', 7) the next targets, ``H' ≤ horizon`` (fewer near the end).

        Returns:
            costs: (N,) eq. 3 summed over the horizon.
            actions: (N, 6) each candidate's first OSC action.
            outcomes: (N, 7) the box pose after each candidate's first step.
        """
        n, steps = len(pushes), min(self.horizon, len(targets))
        costs, actions, outcomes = np.zeros(n), np.empty((n, 6)), np.empty((n, 7))
        env = self.env
        for k, push in enumerate(pushes):
            self.search.restore(snapshot)
            start = env.box_pose
            for h in range(steps):
                current = push if h == 0 else push.moved_with(start, env.box_pose)
                action = push_action(env, current, self.geometry)
                self.search.step(action)
                pose = env.box_pose
                if h == 0:
                    actions[k], outcomes[k] = action, pose
                costs[k] += pose_cost(pose, targets[h], self.w_l)[0]
        self.evaluations += n * steps
        return costs, actions, outcomes

    def predict(self, snapshot: Snapshot, action: np.ndarray) -> np.ndarray:
        """(7,) box pose after one step of ``action`` from ``snapshot``."""
        self.search.restore(snapshot)
        self.search.step(action)
        self.evaluations += 1
        return self.env.box_pose
