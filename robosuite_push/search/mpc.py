"""Receding-horizon sampling over ride sequences: the push planner that looks 3 steps ahead.

The ride planner (:mod:`robosuite_push.search.planner`) chooses one ride — a contact offset, a
press depth and a slant held for three steps — by trying a grid of them. A box pushed on one
face corrects a sideways error only by a manoeuvre: turn a little towards the path, slide back,
straighten up; and a held ride cannot make it. Here each candidate is a *sequence* of rides,
one ``[offset, depth, lateral]`` per step of a ``horizon`` of three (0.15 s), and the search is
the cross-entropy method with a warm start (as MuJoCo MPC's samplers and MPPI, Williams et al.
2017):

1. the sequence planned last step, shifted by one (its last step repeated), is the mean;
2. ``samples / iterations`` sequences are drawn about it, with time-correlated Gaussian noise (a
   random walk scaled to ``sigma`` per step), clipped to the face, the depths and the slants; the
   mean itself and the best so far among them;
3. each is simulated ``horizon`` steps in the search env restored to the execution env's state
   and scored as the ride planner scores (:func:`~robosuite_push.search.planner.ride_cost`);
4. the mean of the ``elites`` best is the next round's mean, for ``iterations`` rounds;
5. the best sequence simulated is kept: its first step is executed, the rest warm-starts the
   next step. If every sequence tips or lifts the box, the rod backs off for a step.

A push after which the rod is expected to leave the face (``ctx.leave_step``: a side
correction's, or the last before a corner) is followed not by the rest of its sequence but by
the re-contact's back-off, and the arm, pressed towards a goal that leads the rod by its lag,
carries the box on by millimetres meanwhile. Such a push is simulated as its first step and
the back-off (``plan_backoff``), and scored against the target the ghost waits at.

Where the rod ends up on the face is a slow state three steps do not see the price of. Parked
off the face's centre on a straight path, the rod can still hold the box's yaw by pressing at a
slant, its force's line through the box's centre, but the slant slides the box sideways, a
fraction of a millimetre a step, until a side correction. Bringing the rod back to the centre
costs a few steps of turning, which a 3-step sum never repays. So every sequence also pays
``w_contact`` times how far along the face its rod ends from the contact the path's motion over
the horizon wants of the quasi-static model (:func:`~robosuite_push.control.faces.recontact_offset`,
the same rule that places the rod on a new face; the centre on a straight path): a terminal cost
on the contact (README, "Where the rod ends up on the face").

The simulations are the search env's (nominal mass and friction), so what is planned is what
the arm and the box do, compliance and sideslip included; the execution env then differs by
the gap.

Why three steps, when the manoeuvre takes longer: since the face switch looks 1 step ahead
(:data:`robosuite_push.run.SWITCH_LOOKAHEAD`), a few millimetres of sideways error are
corrected by a push on a side face, not by the manoeuvre. A long sequence then mostly plans what
a switch will cut short, and (plausibly) 32 samples cover 3 steps' 9 numbers better than 10
steps' 30. On the dev draws (README, "One planner for every push") the mean error was 0.311 cm
at 1 step, 0.250 at 2, 0.263 at 3, 0.265 at 4, 0.297 at 6 and 0.330 at 10; three is the middle
of the flat part.

Units: metres, seconds, radians.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from robosuite_push.control.faces import recontact_offset
from robosuite_push.control.ride import aim_poses, face_axes, planar, ride_goals
from robosuite_push.search.planner import Choice, Simulate, padded, retreat_choice, ride_choice, ride_cost


@dataclass
class RideMPC:
    """Cross-entropy search over ride sequences, warm-started (see the module docstring).

    Attributes:
        horizon: control steps each sequence spans (and is simulated for).
        samples: sequences simulated per control step, split evenly among the rounds.
        iterations: rounds per control step.
        elites: best sequences of a round whose mean is the next round's.
        sigma: ``[offset, depth, lateral]`` standard deviations of the sampling noise, metres.
        depth_max: deepest press into the face, metres (depths are in ``[0, depth_max]``).
        lateral_max: largest slant of the rod along the face against its contact, metres.
        decay: fraction of the box's error to the targets left a step on, in the aims.
        w_yaw: metres per radian of yaw error to the aim.
        w_v: seconds; weight of the box's velocity error to the targets'.
        margin: distance kept from the face's edges, metres.
        retreat: how far the rod backs off when every sequence faulted, metres.
        start_depth: the press of a fresh plan (a new face), metres.
        plan_backoff: plan a push the rod is expected to leave the face after
            (``ctx.leave_step``: a side correction's, or the last before a corner) as that push
            and the back-off that follows, every step scored against the target the ghost waits
            at (README, "The push before a face switch plans the back-off"); ``False`` (until
            stop 38): as a ride the switch cuts short.
        w_contact: metres of cost per metre the rod ends the sequence away from the contact the
            path's motion wants (:func:`contact_error`; README, "Where the rod ends up on the
            face"); 0 (until stop 40): none.
    """

    horizon: int = 3
    samples: int = 32
    iterations: int = 2
    elites: int = 4
    sigma: tuple[float, float, float] = (0.004, 0.003, 0.003)
    depth_max: float = 0.012
    lateral_max: float = 0.012
    decay: float = 0.5  # 0.7 until stop 35 (README, "Aims that close half the error")
    w_yaw: float = 0.25
    w_v: float = 0.0
    margin: float = 0.008
    retreat: float = 0.005
    start_depth: float = 0.003
    plan_backoff: bool = True
    w_contact: float = 0.3
    name: str = "mpc"
    searches: ClassVar[bool] = True
    carried: ClassVar[tuple[str, ...]] = ("_plan",)

    def __post_init__(self) -> None:
        #: (horizon, 3) the sequence the next step starts from; None before the first push on a face.
        self._plan: np.ndarray | None = None
        if min(self.horizon, self.iterations, self.elites) < 1 or self.elites > self.per_round:
            raise ValueError(f"RideMPC: horizon, iterations ≥ 1 and 1 ≤ elites ≤ samples / iterations, got "
                             f"{self.horizon}, {self.iterations}, {self.elites}, {self.samples}")

    def replan(self) -> None:
        """The rod was moved without the plan (it re-contacted another face, or waited behind
        the face's centre while the target rested): plan afresh from where it is on the face."""
        self._plan = None

    @property
    def per_round(self) -> int:
        """Sequences simulated per round."""
        return self.samples // self.iterations

    def plan(self, ctx, rng: np.random.Generator, simulate: Simulate) -> Choice:
        """The action of control step ``ctx.step`` (``ctx`` a
        :class:`~robosuite_push.search.methods.StepContext` with ``targets``, ``velocities``,
        ``rod`` and ``lag``); ``simulate`` runs rides in the search env from this step's state."""
        h = self.horizon
        targets = padded(ctx.targets, h + 1)
        velocities = padded(ctx.velocities, h + 1)[1:]
        aims = aim_poses(ctx.box_pose, targets, self.decay)
        box = planar(ctx.box_pose)
        half_width = ctx.face_half_width - self.margin
        low = np.array([-half_width, 0.0, -self.lateral_max])
        high = np.array([half_width, self.depth_max, self.lateral_max])
        if self._plan is None:
            measured = float((ctx.rod[:2] - box[:2]) @ face_axes(box[2], ctx.push_axis)[1])
            self._plan = np.tile([measured, self.start_depth, 0.0], (h, 1))
        mean = np.clip(self._plan, low, high)
        # a random walk over the steps, scaled back to sigma: neighbouring steps move together
        scale = np.asarray(self.sigma, dtype=float) / np.sqrt(np.arange(1, h + 1))[:, None]

        # a push the rod leaves the face after: the rod backs off next, and the box — carried on
        # by the arm's momentum — is scored against the target the ghost waits at meanwhile
        leaving = self.plan_backoff and ctx.leave_step is not None and h > 1
        scored = np.repeat(targets[1:2], h, axis=0) if leaving else targets[1:]
        scored_aims = np.repeat(aims[:1], h, axis=0) if leaving else aims

        # where on the face the path's motion over the horizon wants the rod (quasi-static)
        wanted = recontact_offset(ctx.box_pose, targets[0], targets[h], h / ctx.control_freq, ctx.push_axis,
                                  ctx.box_size, 1.0, self.margin) if self.w_contact else 0.0

        best_cost, best = np.inf, None
        for _ in range(self.iterations):
            x = mean[None] + np.cumsum(rng.standard_normal((self.per_round, h, 3)), axis=1) * scale[None]
            x[0] = mean
            if best is not None and self.per_round > 1:
                x[1] = best[0]
            x = np.clip(x, low, high)
            # the rod's goal stays on the face too: a slant past its edge would slip round the corner
            x[..., 2] = np.clip(x[..., 0] + x[..., 2], -half_width, half_width) - x[..., 0]
            paths = ride_goals(aims, ctx.push_axis, ctx.box_size, x[..., 0] + x[..., 2], x[..., 1], ctx.rod, ctx.lag,
                               ctx.site_z, ctx.control_freq)
            if leaving:
                paths[:, 1:] = self._backoff(aims, ctx, x)
            poses, actions, ok, rods = simulate([], paths, h)
            cost = ride_cost(poses, ctx.box_pose, scored, velocities, scored_aims, ctx.control_freq, self.w_yaw,
                             self.w_v)
            if self.w_contact:
                cost += self.w_contact * contact_error(rods, poses[:, -1], ctx.push_axis, wanted)
            cost[~ok] = np.inf
            k = int(np.argmin(cost))
            if cost[k] < best_cost:
                best_cost, best = float(cost[k]), (x[k].copy(), paths[k, 0], actions[k], poses[k, 0])
            elites = np.argsort(cost, kind="stable")[:self.elites]
            elites = elites[np.isfinite(cost[elites])]
            if len(elites):
                mean = x[elites].mean(axis=0)
        if best is None:  # every sequence tips or lifts the box: ease off instead
            self._plan = None
            return retreat_choice(ctx, self.retreat)
        sequence, goal, action, predicted = best
        self._plan = np.concatenate([sequence[1:], sequence[-1:]])
        return ride_choice(ctx, aims[0], goal, action, best_cost, predicted, sequence[0])

    def _backoff(self, aims: np.ndarray, ctx, x: np.ndarray) -> np.ndarray:
        """(N, H − 1, 3) goals backing the rod off the face after each ride's first step, from
        where that step places it, ``ctx.leave_step`` metres a step."""
        h = self.horizon
        rods = ride_goals(aims[:1], ctx.push_axis, ctx.box_size, x[:, :1, 0] + x[:, :1, 2], x[:, :1, 1], ctx.rod,
                          np.zeros(3), ctx.site_z, ctx.control_freq)  # (N, 1, 3), no lead
        normal = face_axes(planar(ctx.box_pose)[2], ctx.push_axis)[0]
        back = ctx.leave_step * np.arange(1, h)[:, None] * np.array([normal[0], normal[1], 0.0])
        return rods - back[None]


def contact_error(rods: np.ndarray, poses: np.ndarray, push_axis: int, wanted: float) -> np.ndarray:
    """(N,) how far along the pushed face the rod is from where the path's motion wants it,
    metres: ``|(rod − box) · tangent − wanted|``.

    Args:
        rods: (N, 3) the end-effector site, world frame, metres.
        poses: (N, 7) the box then.
        push_axis: the pushed face.
        wanted: the contact offset along the face's tangent from its centre, metres
            (:func:`~robosuite_push.control.faces.recontact_offset`).
    """
    box = planar(poses)
    tangent = face_axes(box[:, 2], push_axis)[1]
    return np.abs(((rods[:, :2] - box[:, :2]) * tangent).sum(axis=1) - wanted)
