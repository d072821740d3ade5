"""The push planner: rides the rod on an aim pose, chooses the contact and the depth by short
look-ahead simulations in the search env.

Why not a force push (:mod:`robosuite_push.search.methods`): pressed with a force, the box's
speed is whatever the unknown friction and mass make of it, and the operational-space
controller's compliance lets the rod be dragged along the face, so a one-step search over
force, contact and angle can hold the box's position or its yaw, but on a turn rarely both.
A *ride* (:mod:`robosuite_push.control.ride`) puts the rod where the aim's face will be: the
box's speed follows the targets whatever the friction, and the contact offset along the face
sets how it turns.

Each step (:meth:`PushPlanner.plan`):

1. the aims of the next ``horizon`` steps: the targets with the box's error to them decayed by
   ``decay`` a step (:func:`~robosuite_push.control.ride.aim_poses`); with ``steer_gain`` their
   yaw is turned towards the path by ``atan(k · lateral error)`` — a box pushed on one face
   corrects a sideways error mostly by turning;
2. candidates, in two rounds: the contact offset of the last step and ``offsets − 1`` around
   it (``offset_step`` apart, so the rod slides along the face at most that much a step), each
   at every press ``depth``; then the best of those with the rod shifted by each of ``laterals``
   along the face against its contact (a slant: the box drifts sideways without turning). The
   offset mostly turns the box, the depth sets its speed, the slant its sideways drift, so one
   round each is about as good as the whole grid, at a fraction of the simulations;
3. each candidate's ride simulated ``horizon`` steps in the search env restored to the
   execution env's state; the cost per step is the distance to the target, plus ``w_yaw`` times
   the yaw error to the aim, plus ``w_v`` times the velocity error to the target's;
4. the best candidate's first action is executed; its offset is the next step's centre. If
   every ride tips or lifts the box in the search env, the rod backs off a few millimetres for
   a step instead.

Units: metres, seconds, radians.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable, ClassVar

import numpy as np

from robosuite_push.control.ik import DOWN_ROTVEC, Push
from robosuite_push.env.pusher import ROD_RADIUS
from robosuite_push.control.ride import aim_poses, face_axes, planar, ride_goals, wrap


@dataclass(frozen=True)
class Choice:
    """What :meth:`PushPlanner.plan` chose.

    Attributes:
        action: (6,) the OSC action to execute.
        push: the push for the record: the contact point (world, m), the face's inward normal and
            the rod's direction of travel; ``f`` NaN (a ride commands a position, not a force).
        cost: its cost in the search env, metres.
        predicted: (7,) the search env's box pose after the first step.
        x: ``[offset, depth, lateral]`` of the ride, metres.
    """

    action: np.ndarray
    push: Push
    cost: float
    predicted: np.ndarray
    x: np.ndarray


#: ``simulate(pushes, paths, horizon) -> (poses (N, H, 7), actions (N, 6), ok (N,), rods (N, 3))``,
#: as :meth:`~robosuite_push.search.evaluate.SerialEvaluator.simulate` from the step's snapshot.
Simulate = Callable[[list, np.ndarray, int], tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]]


@dataclass
class PushPlanner:
    """The ride planner (see the module docstring).

    Attributes:
        horizon: control steps each candidate is simulated for.
        offsets: contact offsets tried per step.
        offset_step: spacing of the offsets, metres (the most the contact slides in a step).
        depths: how far the rod presses into the face, metres.
        laterals: shifts of the rod along the face against its contact tried in the second
            round, metres (empty: no second round).
        decay: fraction of the box's error to the targets left a step on, in the aims.
        steer_gain: rad/m; the aims' yaw turned towards the path by ``atan(k · lateral)``.
        w_yaw: metres per radian of yaw error to the aim.
        w_v: seconds; weight of the box's velocity error to the targets'.
        margin: distance kept from the face's edges, metres.
        retreat: how far the rod backs off when every candidate faulted, metres.
    """

    horizon: int = 3
    offsets: int = 5
    offset_step: float = 0.004
    depths: tuple[float, ...] = (0.0, 0.003, 0.006, 0.010)
    laterals: tuple[float, ...] = (-0.006, 0.006)
    decay: float = 0.7
    steer_gain: float = 0.0
    w_yaw: float = 0.25
    w_v: float = 0.0
    margin: float = 0.008
    retreat: float = 0.005
    name: str = "plan"
    searches: ClassVar[bool] = True
    carried: ClassVar[tuple[str, ...]] = ("_offset",)
    _offset: float | None = field(default=None, repr=False)

    def replan(self) -> None:
        """The rod was moved without the planner (re-contact, or a rest behind the face's
        centre): start from where it is on the face."""
        self._offset = None

    @property
    def samples(self) -> int:
        """Candidates per step."""
        return self.offsets * len(self.depths) + len(self.laterals)

    def plan(self, ctx, rng: np.random.Generator, simulate: Simulate) -> Choice:
        """The action of control step ``ctx.step`` (``ctx`` a
        :class:`~robosuite_push.search.methods.StepContext` with ``targets``, ``velocities``,
        ``rod`` and ``lag``)."""
        h = self.horizon
        targets = padded(ctx.targets, h + 1)
        velocities = padded(ctx.velocities, h + 1)[1:]
        aims = aim_poses(ctx.box_pose, targets, self.decay)
        if self.steer_gain:
            now = planar(targets[0])
            left = np.array([-np.sin(now[2]), np.cos(now[2])])
            aims[:, 2] += np.arctan(self.steer_gain * float((now[:2] - ctx.box_pose[:2]) @ left))
        box = planar(ctx.box_pose)
        _, tangent = face_axes(box[2], ctx.push_axis)
        half_width = ctx.face_half_width - self.margin
        measured = float(np.clip((ctx.rod[:2] - box[:2]) @ tangent, -half_width, half_width))
        centre = measured if self._offset is None else self._offset
        steps = (np.arange(self.offsets) - 0.5 * (self.offsets - 1)) * self.offset_step
        offset, depth = (a.ravel() for a in np.meshgrid(np.clip(centre + steps, -half_width, half_width), self.depths,
                                                        indexing="ij"))
        lateral = np.zeros_like(offset)

        def rides(offset, depth, lateral):
            paths = ride_goals(aims, ctx.push_axis, ctx.box_size, offset + lateral, depth, ctx.rod, ctx.lag, ctx.site_z,
                               ctx.control_freq)
            poses, actions, ok, _ = simulate([], paths, h)
            cost = self.cost(poses, ctx.box_pose, targets[1:], velocities, aims, ctx.control_freq)
            cost[~ok] = np.inf
            return paths, poses, actions, cost

        paths, poses, actions, cost = rides(offset, depth, lateral)
        k = int(np.argmin(cost))
        if self.laterals and np.isfinite(cost[k]):
            slant = np.asarray(self.laterals, dtype=float)
            more = rides(np.full(len(slant), offset[k]), np.full(len(slant), depth[k]), slant)
            paths, poses, actions, cost = (np.concatenate([a, b]) for a, b in zip((paths, poses, actions, cost), more))
            offset = np.concatenate([offset, np.full(len(slant), offset[k])])
            depth = np.concatenate([depth, np.full(len(slant), depth[k])])
            lateral = np.concatenate([lateral, slant])
            k = int(np.argmin(cost))
        if not np.isfinite(cost[k]):  # every ride tips or lifts the box: ease off instead
            return retreat_choice(ctx, self.retreat)
        self._offset = float(offset[k])
        x = np.array([offset[k], depth[k], lateral[k]])
        return ride_choice(ctx, aims[0], paths[k, 0], actions[k], float(cost[k]), poses[k, 0], x)

    def cost(self, poses: np.ndarray, box_pose: np.ndarray, targets: np.ndarray, velocities: np.ndarray,
             aims: np.ndarray, control_freq: float) -> np.ndarray:
        """(N,) the cost of N simulated rides (:func:`ride_cost` with this planner's weights)."""
        return ride_cost(poses, box_pose, targets, velocities, aims, control_freq, self.w_yaw, self.w_v)


def ride_cost(poses: np.ndarray, box_pose: np.ndarray, targets: np.ndarray, velocities: np.ndarray, aims: np.ndarray,
              control_freq: float, w_yaw: float, w_v: float = 0.0) -> np.ndarray:
    """(N,) the cost of N simulated rides, metres: the distance of the box to the target plus
    ``w_yaw`` (m/rad) times its yaw error to the aim, plus ``w_v`` (s) times its velocity error
    to the target's, summed over the steps.

    Args:
        poses: (N, H, 7) the box after each simulated step.
        box_pose: (7,) the box now (the first step's velocity is from it).
        targets: (H, 7) the targets of those steps.
        velocities: (H, 3) their velocities, m/s.
        aims: (H, 3) ``[x, y, yaw]`` aims of those steps.
        control_freq: control steps per second.
    """
    position = np.linalg.norm(poses[..., :2] - targets[None, :, :2], axis=2)
    yaw = np.abs(wrap(planar(poses)[..., 2] - aims[None, :, 2]))
    cost = (position + w_yaw * yaw).sum(axis=1)
    if w_v:
        previous = np.concatenate([np.broadcast_to(box_pose[:2], (len(poses), 1, 2)), poses[:, :-1, :2]], axis=1)
        speed = (poses[..., :2] - previous) * control_freq
        cost += w_v * np.linalg.norm(speed - velocities[None, :, :2], axis=2).sum(axis=1)
    return cost


def ride_choice(ctx, aim: np.ndarray, goal: np.ndarray, action: np.ndarray, cost: float, predicted: np.ndarray,
                x: np.ndarray) -> Choice:
    """The :class:`Choice` of a ride whose first goal is ``goal`` (3,) on the face of ``aim``
    (3,) ``[x, y, yaw]``, at ``x = [offset, depth, lateral]`` (its first step's): the push it
    records touches the aim's face there and travels towards the goal."""
    normal = face_axes(planar(ctx.box_pose)[2], ctx.push_axis)[0]
    aim_normal, aim_tangent = face_axes(aim[2], ctx.push_axis)
    face = aim[:2] - aim_normal * 0.5 * float(ctx.box_size[abs(ctx.push_axis) - 1])
    contact = np.array([*(face + aim_tangent * (x[0] + x[2])), ctx.box_pose[2]])
    travel = goal[:2] - ctx.rod[:2]
    direction = np.array([*(travel / max(float(np.linalg.norm(travel)), 1e-12)), 0.0])
    push = Push(float("nan"), contact, np.array([normal[0], normal[1], 0.0]), direction, x=x)
    return Choice(action, push, cost, predicted, x)


def retreat_choice(ctx, distance: float) -> Choice:
    """When every ride faulted in the search env: the rod backs off the face by ``distance``
    (metres) and holds there (a step without pushing)."""
    normal = face_axes(planar(ctx.box_pose)[2], ctx.push_axis)[0]
    goal = np.array([*(ctx.rod[:2] - normal * distance), ctx.site_z])
    action = np.concatenate([goal, DOWN_ROTVEC])
    push = Push(float("nan"), np.array([*(ctx.rod[:2] + normal * ROD_RADIUS), ctx.box_pose[2]]),
                np.array([normal[0], normal[1], 0.0]), np.array([-normal[0], -normal[1], 0.0]))
    return Choice(action, push, float("inf"), np.full(7, np.nan), np.full(3, np.nan))


def padded(rows: np.ndarray, n: int) -> np.ndarray:
    """The first ``n`` rows of ``rows``, the last one repeated if there are fewer."""
    rows = np.asarray(rows, dtype=float)
    return rows[np.minimum(np.arange(n), len(rows) - 1)]
