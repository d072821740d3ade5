"""Search methods: each proposes candidate pushes for one control step.

A method sees a :class:`StepContext` (where the box is, where it should be next, the last
error) and returns candidate :class:`~robosuite_push.control.ik.Push` es; the imitation loop
scores each in the search env with the report's objective (eq. 3) and executes the best.

- :class:`PaperSearch`: the report's adaptive random search (eq. 4–6) in physical units.
- :class:`ConstantPush`: the report's baseline, the same push every step (no search).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Protocol

import numpy as np
from scipy.optimize import minimize_scalar

from robosuite_push.control.ik import Push


@dataclass(frozen=True)
class StepContext:
    """What a method knows when it chooses the push of control step ``i``.

    Attributes:
        step: control step index ``i`` (0 = first push).
        box_pose: (7,) the execution env's box pose now, world frame.
        target_now: (7,) target pose at step ``i`` (``P_i*``).
        target_next: (7,) target pose after this step (``P_{i+1}*``), what the search aims at.
        error: ‖p_i − p_i*‖, the current position error, metres (the report's ``e_{i-1}``).
        face_centre: (3,) centre of the pushed face, world frame, metres.
        normal: (3,) inward unit normal of the pushed face (horizontal).
        tangent: (3,) unit vector along the face (horizontal).
    """

    step: int
    box_pose: np.ndarray
    target_now: np.ndarray
    target_next: np.ndarray
    error: float
    face_centre: np.ndarray
    normal: np.ndarray
    tangent: np.ndarray


class Method(Protocol):
    """A search method: ``propose`` candidates; the loop scores them and calls ``tell``."""

    name: str

    def propose(self, ctx: StepContext, rng: np.random.Generator) -> list[Push]: ...

    def tell(self, ctx: StepContext, pushes: list[Push], costs: np.ndarray) -> None: ...


@dataclass
class PaperSearch:
    """The report's adaptive random search, eq. 4–6, in newtons and metres.

    ``f ~ U(f_min, f_max)`` (eq. 4). The contact point is sampled uniformly in a square of
    half-width ``half_width`` (in the face's normal and tangent directions) centred on
    ``c − O + I · w_p · e · n`` (eq. 6): ``c − O`` is the default contact, the face centre;
    ``e`` the current position error; ``I = −1`` if the box is ahead of its target along the
    push direction, else ``+1`` (eq. 5, with the report's x axis generalised to the push
    direction ``n``). The report's cube loses its vertical side: the rod's height is fixed by
    the table.

    Attributes:
        samples: candidates per step (the report's ``N``).
        f_min, f_max: force range, newtons (the report's 100–200 was a joint-torque cap).
        half_width: half-width of the sampling square, metres.
        w_p: weight of the error in the centre's shift (dimensionless).
    """

    samples: int = 30
    f_min: float = 0.0
    f_max: float = 20.0
    half_width: float = 0.01
    w_p: float = 1.0
    name: str = "paper"

    def propose(self, ctx: StepContext, rng: np.random.Generator) -> list[Push]:
        ahead = float((ctx.box_pose[:3] - ctx.target_now[:3]) @ ctx.normal) >= 0.0
        indicator = -1.0 if ahead else 1.0
        centre = ctx.face_centre + indicator * self.w_p * ctx.error * ctx.normal
        forces = rng.uniform(self.f_min, self.f_max, self.samples)
        offsets = rng.uniform(-self.half_width, self.half_width, (self.samples, 2))
        contacts = centre + offsets[:, :1] * ctx.normal + offsets[:, 1:] * ctx.tangent
        return [Push(float(f), c, ctx.normal) for f, c in zip(forces, contacts)]

    def tell(self, ctx: StepContext, pushes: list[Push], costs: np.ndarray) -> None:
        """Random search keeps no state between steps."""


@dataclass
class ConstantPush:
    """The baseline: push the centre of the face with a constant force, every step.

    Attributes:
        f: force, newtons. ``None`` (default): calibrated once before the run, as the force
            whose open-loop push in the *search* env (nominal dynamics) follows the target best
            — the strongest constant push one can choose without seeing the real dynamics.
        f_range: interval searched by the calibration, newtons.
    """

    f: float | None = None
    f_range: tuple[float, float] = (0.0, 20.0)
    samples: int = 1
    name: str = "baseline"

    def calibrate(self, open_loop_error: Callable[[float], float], iterations: int = 12) -> float:
        """Set ``f`` by golden-section search of ``open_loop_error(f)`` (metres) over ``f_range``."""
        if self.f is not None:
            return self.f
        result = minimize_scalar(open_loop_error, bounds=self.f_range, method="bounded",
                                 options={"maxiter": iterations, "xatol": 0.05})
        self.f = float(result.x)
        return self.f

    def propose(self, ctx: StepContext, rng: np.random.Generator) -> list[Push]:
        return [Push(self.f, ctx.face_centre, ctx.normal)]

    def tell(self, ctx: StepContext, pushes: list[Push], costs: np.ndarray) -> None:
        """Nothing to learn."""


METHODS = {"paper": PaperSearch, "baseline": ConstantPush}
