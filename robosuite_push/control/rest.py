"""No push while the target rests.

A person's push starts after a rest and often stops on the way; the demo's targets then stay
put for a while (the video stage holds a resting box exactly still). A search that keeps
choosing pushes there can only do harm: the box is where it should be, and any push that
reaches it moves it. Nor can a rod, which only pushes, bring back a box that is level with a
resting target or past it along the push, or beside it: a push that reached it would carry it
further on (it can still turn a box that is rotated off the target, by pushing off-centre).
While the target rests and the box is on it, or not behind it and not rotated off it, the rod
waits behind the face's centre and the search does not run; a few steps before the target
moves on, the rod is pressed lightly onto the face (less than the box's friction), so the first
push starts in contact. A box left short of a stop, or turned off it, is still pushed.

Units: metres and radians.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from robosuite_push.control.ride import planar, wrap


@dataclass(frozen=True)
class RestGate:
    """When a control step holds instead of pushing.

    Attributes:
        max_step: the target moves less than this from step ``i`` to ``i + 1``, metres.
        max_turn: and turns less than this, radians.
        max_error: and the box is within this of the target now, metres; or it is less than
            this behind the target along the push and turned less than ``max_yaw_error`` off it.
        max_yaw_error: radians.
        lookahead: the rest must last this many steps more for the rod to wait behind the face;
            in the last ones of a rest it is pressed ``preload`` into the face instead, so that it
            is on the face when the target moves (less than the box's friction: it stays put).
        preload: metres.
    """

    max_step: float = 2e-5
    max_turn: float = 2e-4
    max_error: float = 0.002
    max_yaw_error: float = float(np.deg2rad(0.5))
    lookahead: int = 6
    preload: float = 0.001

    def __post_init__(self) -> None:
        if not (self.max_step >= 0 and self.max_turn >= 0 and self.max_error >= 0 and self.max_yaw_error >= 0
                and self.lookahead >= 0 and self.preload >= 0):
            raise ValueError(f"RestGate: every field must be ≥ 0, got {self}")


def rest_ahead(targets: np.ndarray, box_pose: np.ndarray, gate: RestGate, normal: np.ndarray) -> int:
    """How many control steps from now, up to ``gate.lookahead + 1``, the target rests and no
    push can bring the box, at ``box_pose`` (7,), nearer it: the box is on it, or not behind it
    along the push and not turned off it (0: the step now moves, or a push can help; see
    :class:`RestGate`). ``targets`` (L, 7) are the target now and the next ones, ``normal`` (3,)
    the pushed face's inward normal (the push's direction), world frame."""
    window = targets[: gate.lookahead + 2]
    if len(window) < 2 or not _nothing_to_push(targets[0], box_pose, gate, normal):
        return 0
    still = still_steps(window, gate)
    return int(np.argmin(still)) if not still.all() else len(still)


def still_steps(targets: np.ndarray, gate: RestGate) -> np.ndarray:
    """(L − 1,) bool: whether each step of the targets (L, 7) rests, moving less than
    ``gate.max_step`` and turning less than ``gate.max_turn``."""
    turns = np.abs(wrap(np.diff(planar(targets)[:, 2])))
    return (np.linalg.norm(np.diff(targets[:, :2], axis=0), axis=1) < gate.max_step) & (turns < gate.max_turn)


def final_rest(targets: np.ndarray, gate: RestGate) -> int:
    """The index of the target (T, 7) from which the path stays put to its end, every step on
    still (:func:`still_steps`): 0 if it never moves, ``T − 1`` if its last step moves."""
    moving = np.flatnonzero(~still_steps(targets, gate))
    return int(moving[-1]) + 1 if len(moving) else 0


def final_approach(targets: np.ndarray, radius: float) -> int:
    """The index of the target (T, 7) from which every target on to the end lies within
    ``radius`` metres of the last one, horizontally: 0 if every one does, ``T − 1`` if no other."""
    out = np.flatnonzero(np.linalg.norm(targets[:, :2] - targets[-1, :2], axis=1) > radius)
    return int(out[-1]) + 1 if len(out) else 0


def _nothing_to_push(target: np.ndarray, box_pose: np.ndarray, gate: RestGate, normal: np.ndarray) -> bool:
    """Whether a resting target (7,) is one that no push brings the box nearer (:class:`RestGate`)."""
    error = target[:2] - box_pose[:2]
    if np.linalg.norm(error) < gate.max_error:
        return True
    turned = abs(float(wrap(planar(target)[2] - planar(box_pose)[2])))
    return float(error @ np.asarray(normal)[:2]) < gate.max_error and turned < gate.max_yaw_error


def target_rests(targets: np.ndarray, box_pose: np.ndarray, gate: RestGate, normal: np.ndarray) -> bool:
    """Whether the target rests through the gate's lookahead and no push can bring the box
    nearer it (the rod waits behind the face): :func:`rest_ahead` beyond ``gate.lookahead``."""
    return rest_ahead(targets, box_pose, gate, normal) > gate.lookahead
