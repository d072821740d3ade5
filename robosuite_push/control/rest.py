"""No push while the target rests.

A person's push starts after a rest and often stops on the way; the demo's targets then stay
put for a while (the video stage holds a resting box exactly still). A search that keeps
choosing pushes there can only do harm: the box is where it should be, and any push that
reaches it moves it. While the target rests and the box is on it, the rod waits behind the
face's centre (where the approach left it) and the search does not run; a few steps before the
target moves on, the rod is pressed lightly onto the face (less than the box's friction), so
the first push starts in contact.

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
        max_error: and the box is within this of the target now, metres (a box left short of
            a stop is still pushed onto it).
        lookahead: the rest must last this many steps more for the rod to wait behind the face;
            in the last ones of a rest it is pressed ``preload`` into the face instead, so that it
            is on the face when the target moves (less than the box's friction: it stays put).
        preload: metres.
    """

    max_step: float = 2e-5
    max_turn: float = 2e-4
    max_error: float = 0.002
    lookahead: int = 6
    preload: float = 0.001

    def __post_init__(self) -> None:
        if not (self.max_step >= 0 and self.max_turn >= 0 and self.max_error >= 0 and self.lookahead >= 0
                and self.preload >= 0):
            raise ValueError(f"RestGate: every field must be ≥ 0, got {self}")


def rest_ahead(targets: np.ndarray, box_pose: np.ndarray, gate: RestGate) -> int:
    """How many control steps from now, up to ``gate.lookahead + 1``, the target rests and the
    box, at ``box_pose`` (7,), is on it (0: the step now moves, or the box is off the target).
    ``targets`` (L, 7) are the target now and the next ones, world frame."""
    window = targets[: gate.lookahead + 2]
    if len(window) < 2 or np.linalg.norm(box_pose[:2] - targets[0, :2]) >= gate.max_error:
        return 0
    turns = np.abs(wrap(np.diff(planar(window)[:, 2])))
    still = (np.linalg.norm(np.diff(window[:, :2], axis=0), axis=1) < gate.max_step) & (turns < gate.max_turn)
    return int(np.argmin(still)) if not still.all() else len(still)


def target_rests(targets: np.ndarray, box_pose: np.ndarray, gate: RestGate) -> bool:
    """Whether the target rests through the gate's lookahead with the box on it (the rod waits
    behind the face): :func:`rest_ahead` beyond ``gate.lookahead``."""
    return rest_ahead(targets, box_pose, gate) > gate.lookahead
