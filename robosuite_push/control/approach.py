"""The rod's way to a face of the box, without touching it: from the robot's start pose before
the first push, or from another face when the pusher changes face.

The way is up to a safe height above the box, across, down behind the face and in to a few
millimetres from it. Out beyond :attr:`ApproachSettings.far_reach` of the robot's base, a
re-contact goes round the box at pushing height instead, at the staging's distance from its
faces: held up at the safe height that far out, the arm's elbow locks straight on its joint
limit (0.79 m out at 35° to the side), and a straight arm is one the operational-space
controller cannot shorten again (README, "The re-contact goes round the box far out"). Two
forms:

- :class:`ApproachPath`, closed loop (what a run executes): each leg's goals move at a set
  speed, then the leg's end is held until the rod is within the leg's tolerance of it. The
  OSC lags a moving goal by centimetres and the rod tilts and swings as it descends (most near
  the ends of the arm's reach, see :mod:`robosuite_push.demo.placement`), so the rod comes down
  :attr:`ApproachSettings.gap` further back than its place, waits until it has settled there,
  and only then moves in, slowly, at pushing height. Lowered straight onto its place, it can
  catch the face's top edge and knock the box by millimetres before the first push. A leg
  whose hold runs out with the rod still far from its end has *stalled* (far out, the arm's
  elbow can lock straight, and the OSC cannot shorten a straight arm). A stalled way down
  ends where the rod is: the move in then goes from there straight towards the face, or, if
  the rod is beside it, not at all. Moved in towards a place centimetres to its side, the rod
  drags along the face and slides the box (README, "A stalled re-contact no longer knocks the
  box").
- :func:`approach_waypoints`, open loop (a fixed goal sequence, for recordings that must not
  depend on the arm: the synthetic demo, benchmark set-ups).

Frames and units: world frame, metres, seconds; goals are end-effector site positions (3,).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from robosuite_push.control.faces import EDGE_MARGIN
from robosuite_push.control.ik import PushGeometry, face_frame, pre_contact
from robosuite_push.control.ride import planar
from robosuite_push.env.pusher import TIP_TO_SITE


@dataclass(frozen=True)
class ApproachSettings:
    """How :class:`ApproachPath` moves (the safe height, travel speed and back-off are
    :class:`~robosuite_push.control.ik.PushGeometry`'s).

    Attributes:
        gap: how far behind its place the rod comes down to pushing height, metres.
        descent_speed: end-effector speed of the way down, m/s.
        in_speed: end-effector speed of the last move in, m/s.
        travel_tolerance: how close the rod must be to the end of the way up, across and back
            before the next leg starts, metres.
        descent_tolerance: the same at the bottom of the way down, metres.
        final_tolerance: the same behind the face, metres.
        max_hold: most control steps a leg's end is held waiting for the rod (then the path goes
            on regardless).
        stall_distance: metres; a leg whose hold runs out with the rod further than this from
            its end has stalled (:attr:`ApproachPath.stalls`).
        far_reach: metres from the robot's base; a re-contact whose way over the box would
            rise or come down further out goes round the box at pushing height.
    """

    gap: float = 0.04
    descent_speed: float = 0.1
    in_speed: float = 0.03
    travel_tolerance: float = 0.005
    descent_tolerance: float = 0.002
    final_tolerance: float = 0.001
    max_hold: int = 40
    stall_distance: float = 0.02
    far_reach: float = 0.75


def _steps(distance: float, speed: float, control_freq: float) -> int:
    """Control steps a leg of ``distance`` metres takes at up to ``speed`` m/s (at least one)."""
    return max(1, int(np.ceil(distance / (speed / control_freq))))


def _segment(a: np.ndarray, b: np.ndarray, speed: float, control_freq: float) -> np.ndarray:
    """Goals (K, 3) from ``a`` (exclusive) to ``b`` (inclusive) at ``speed`` m/s, one per step."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    n = _steps(float(np.linalg.norm(b - a)), speed, control_freq)
    return a + (b - a) * (np.arange(1, n + 1)[:, None] / n)


def backoff_step(geometry: PushGeometry, control_freq: float) -> float:
    """How far the goal moves a control step, metres, on the leg that backs the rod straight
    off the face it leaves (the first of :meth:`ApproachPath.to_face` with ``leave_normal``):
    ``geometry.backoff`` in whole steps of at most ``approach_speed / control_freq``."""
    return geometry.backoff / _steps(geometry.backoff, geometry.approach_speed, control_freq)


def staging_point(box_pose: np.ndarray, push_axis: int, geometry: PushGeometry,
                  settings: ApproachSettings = ApproachSettings(), offset: float = 0.0) -> np.ndarray:
    """(3,) where an approach to face ``push_axis`` of the box at ``box_pose`` (7,) comes down
    to pushing height, world frame, metres: ``settings.gap`` behind the
    :func:`~robosuite_push.control.ik.pre_contact` place ``offset`` metres along the face."""
    normal = face_frame(box_pose, push_axis, geometry.box_size)[1]
    return pre_contact(box_pose, push_axis, geometry, offset) - settings.gap * normal


def _safe_z(eef_pos: np.ndarray, geometry: PushGeometry) -> float:
    """Height of the end-effector site for moving above the box (never below where it is), m."""
    return max(geometry.table_z + float(geometry.box_size[2]) + geometry.safe_height + TIP_TO_SITE, float(eef_pos[2]))


class ApproachPath:
    """A closed-loop way for the end-effector: legs of goals, each held at its end until the
    rod is there.

    >>> path = ApproachPath.to_face(eef, box_pose, push_axis, geometry, control_freq=20)
    >>> while (goal := path.next_goal(eef_now())) is not None:
    ...     env.step(hold_action(goal))

    Args:
        legs: ``(goals (K, 3), tolerance m)`` per leg, in order.
        max_hold: most steps each leg's end is held.
        stall_distance: metres from its end the rod must be, when a leg's hold runs out, for the
            leg to count as stalled.
        last_from: if the leg before the last stalls, the last leg is rebuilt from where the rod
            is: ``last_from(eef_pos (3,))`` gives its goals (K, 3).
    """

    def __init__(self, legs: list[tuple[np.ndarray, float]], max_hold: int, stall_distance: float = np.inf,
                 last_from: Callable[[np.ndarray], np.ndarray] | None = None) -> None:
        self.legs = [(np.asarray(goals, dtype=float), float(tol)) for goals, tol in legs]
        self.max_hold, self.stall_distance, self._last_from = int(max_hold), float(stall_distance), last_from
        self._leg, self._k, self._held = 0, 0, 0
        #: Indices of the legs that stalled so far.
        self.stalls: list[int] = []

    @property
    def end(self) -> np.ndarray:
        """(3,) where the path ends."""
        return self.legs[-1][0][-1]

    def next_goal(self, eef_pos: np.ndarray) -> np.ndarray | None:
        """The goal of the next control step, given the end-effector's position now (3,);
        ``None`` once the path is done."""
        while self._leg < len(self.legs):
            goals, tolerance = self.legs[self._leg]
            if self._k < len(goals):
                self._k += 1
                return goals[self._k - 1]
            off = float(np.linalg.norm(np.asarray(eef_pos) - goals[-1]))
            if self._held < self.max_hold and off > tolerance:
                self._held += 1
                return goals[-1]
            if off > tolerance and off > self.stall_distance:
                self.stalls.append(self._leg)
                if self._leg == len(self.legs) - 2 and self._last_from is not None:
                    self.legs[-1] = (np.asarray(self._last_from(np.asarray(eef_pos, dtype=float)), dtype=float),
                                     self.legs[-1][1])
            self._leg, self._k, self._held = self._leg + 1, 0, 0
        return None

    @classmethod
    def to_face(cls, eef_pos: np.ndarray, box_pose: np.ndarray, push_axis: int, geometry: PushGeometry,
                control_freq: float, settings: ApproachSettings = ApproachSettings(),
                leave_normal: np.ndarray | None = None, offset: float = 0.0,
                base_xy: np.ndarray | None = None) -> "ApproachPath":
        """The way from ``eef_pos`` (3,) to behind face ``push_axis`` (see
        :func:`~robosuite_push.control.ik.face_frame`) of the box at ``box_pose`` (7,), ``offset``
        metres along the face from its centre: back off the face being left (``leave_normal``,
        its inward normal (3,), if the rod is on one) by ``geometry.backoff``, up to the safe
        height, across, down ``settings.gap`` behind the place, in to
        :func:`~robosuite_push.control.ik.pre_contact`. With ``base_xy`` (2,), the robot's base,
        a way over the box that rises or comes down more than ``settings.far_reach`` from it
        goes round the box at pushing height instead (out from the old face, round one corner
        or two, along the new face to the staging point). If the way down stalls, the move in goes
        from where the rod is along the face's inward normal, to the place at the rod's own
        offset along the face, or nowhere if the rod is beside the face (within
        :data:`~robosuite_push.control.faces.EDGE_MARGIN` of its edges or beyond)."""
        s, speed = settings, geometry.approach_speed
        eef = np.asarray(eef_pos, dtype=float)
        legs: list[tuple[np.ndarray, float]] = []
        if leave_normal is not None:
            away = eef - geometry.backoff * np.asarray(leave_normal, dtype=float)
            legs.append((_segment(eef, away, speed, control_freq), s.travel_tolerance))
            eef = away
        place = pre_contact(box_pose, push_axis, geometry, offset)
        staging = staging_point(box_pose, push_axis, geometry, s, offset)
        up = np.array([eef[0], eef[1], _safe_z(eef, geometry)])
        above = np.array([staging[0], staging[1], up[2]])
        far = base_xy is not None and leave_normal is not None and max(
            np.linalg.norm(up[:2] - base_xy), np.linalg.norm(above[:2] - base_xy)) > s.far_reach
        if far:
            corners = _round(eef, box_pose, np.asarray(leave_normal, dtype=float), push_axis, staging, geometry,
                             np.asarray(base_xy, dtype=float))
            for a, b in zip([eef, *corners[:-1]], corners):
                legs.append((_segment(a, b, s.descent_speed, control_freq), s.travel_tolerance))
            legs.append((_segment(corners[-1], staging, s.descent_speed, control_freq), s.descent_tolerance))
        else:
            legs += [(_segment(eef, up, speed, control_freq), s.travel_tolerance),
                     (_segment(up, above, speed, control_freq), s.travel_tolerance),
                     (_segment(above, staging, s.descent_speed, control_freq), s.descent_tolerance)]
        legs.append((_segment(staging, place, s.in_speed, control_freq), s.final_tolerance))
        centre, _, tangent = face_frame(box_pose, push_axis, geometry.box_size)
        half_width = 0.5 * float(geometry.box_size[2 - abs(push_axis)]) - EDGE_MARGIN

        def straight_in(rod: np.ndarray) -> np.ndarray:
            along = float((rod - centre) @ tangent)
            if abs(along) > half_width:
                return rod[None]
            return _segment(rod, pre_contact(box_pose, push_axis, geometry, along), s.in_speed, control_freq)

        return cls(legs, s.max_hold, s.stall_distance, straight_in)


def _round(eef: np.ndarray, box_pose: np.ndarray, leave_normal: np.ndarray, push_axis: int, staging: np.ndarray,
           geometry: PushGeometry, base_xy: np.ndarray) -> list[np.ndarray]:
    """Corners (3,) of the way round the box at the rod's height, from ``eef`` (backed off the
    face whose inward normal is ``leave_normal``) to ``staging`` behind face ``push_axis``: out
    to the staging's distance from the old face, round one corner (a neighbouring face) or two
    (the opposite face, on the side whose corners are nearer the robot's base), at that
    distance from the box's faces."""
    yaw = planar(box_pose)[2]
    rot = np.array([[np.cos(yaw), -np.sin(yaw)], [np.sin(yaw), np.cos(yaw)]])  # box → world
    centre = np.asarray(box_pose[:2], dtype=float)
    half = 0.5 * np.asarray(geometry.box_size[:2], dtype=float)
    k_new = abs(push_axis) - 1
    clear = half + abs((rot.T @ (staging[:2] - centre))[k_new]) - half[k_new]  # the staging's distance from its face
    inward = rot.T @ leave_normal[:2]  # the old face's inward normal, box frame
    k_old = int(np.argmax(np.abs(inward)))
    old = -np.sign(inward[k_old]) * np.eye(2)[k_old]  # the side of the box the rod is on (±1 on one axis)
    new = -np.sign(push_axis) * np.eye(2)[k_new]  # the side it goes to
    start = rot.T @ (eef[:2] - centre)
    out = start.copy()
    out[k_old] = old[k_old] * max(abs(start[k_old]), clear[k_old])
    if abs(old @ new) < 0.5:  # a neighbouring face: one corner
        ways = [[clear * (old + new)]]
    else:
        perp = np.eye(2)[1 - k_old]
        ways = [[clear * (old + t * perp), clear * (new + t * perp)] for t in (1.0, -1.0)]
    world = [[centre + rot @ c for c in way] for way in ways]
    best = min(world, key=lambda way: max(np.linalg.norm(c - base_xy) for c in way))
    z = float(staging[2])  # pushing height
    return [np.array([*(centre + rot @ out), z])] + [np.array([*c, z]) for c in best]


def approach_waypoints(
    eef_pos: np.ndarray, pre_contact: np.ndarray, geometry: PushGeometry, control_freq: float, settle_steps: int = 10
) -> np.ndarray:
    """End-effector goals (K, 3) that bring the rod from ``eef_pos`` to ``pre_contact``, open
    loop: up to the safe height, across above the box, down behind the face, then hold.

    Args:
        eef_pos: (3,) current end-effector position, metres.
        pre_contact: (3,) end-effector position to end at (behind the face, pushing height).
        geometry: gives the safe height and speed.
        control_freq: control steps per second; one goal per step.
        settle_steps: steps holding the final goal so the arm comes to rest.
    """
    eef_pos = np.asarray(eef_pos, dtype=float)
    safe_z = _safe_z(eef_pos, geometry)
    corners = [eef_pos, [eef_pos[0], eef_pos[1], safe_z], [pre_contact[0], pre_contact[1], safe_z], pre_contact]
    points = [np.asarray(eef_pos, dtype=float)[None]]
    for a, b in zip(corners[:-1], corners[1:]):
        points.append(_segment(a, b, geometry.approach_speed, control_freq))
    points.append(np.tile(np.asarray(pre_contact, dtype=float), (settle_steps, 1)))
    return np.concatenate(points)[1:]
