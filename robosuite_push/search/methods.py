"""Search methods: each chooses the push of one control step by ask/tell, like ``cma``.

Per step the imitation loop calls :meth:`Method.begin` with a :class:`StepContext`, then
alternates :meth:`Method.ask` (a batch of candidate pushes) and :meth:`Method.tell` (their
costs, eq. 3 in the search env) until ``ask`` returns nothing; the best candidate seen is
executed. Methods:

- :class:`PaperSearch` — the report's adaptive random search (eq. 4–6) in physical units;
- :class:`CEMSearch` — the cross-entropy method over the :class:`PushParameterization`;
- :class:`CMASearch` — CMA-ES through the ``cma`` package, over the same parameters;
- :class:`ConstantPush` — the report's baseline: the same push every step, no search;
- :class:`~robosuite_push.search.planner.PushPlanner` — rides the rod on an aim pose (its own
  module: it plans by simulating rides, not by ask/tell).

CEM and CMA-ES search a small, well-scaled vector ``x ∈ [-1, 1]³`` (force, contact point
along the face, push angle) and warm-start from the previous step's solution.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable, ClassVar, Protocol

import numpy as np

from robosuite_push.control.ik import Push
from robosuite_push.search.planner import PushPlanner
from robosuite_push.search.mpc import RideMPC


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
        tangent: (3,) unit vector along the face (horizontal), normal turned +90° about z.
        face_half_width: half the face's horizontal width, metres.
        push_axis: the face pushed (signed box axis, ``+1`` = +x … ``-2`` = −y).
        box_size: (3,) box extents, metres.
        targets: (L, 7) the targets from step ``i`` on (row 0 is ``target_now``).
        velocities: (L, 3) their linear velocities, m/s.
        rod: (3,) the end-effector site's position now, world frame, metres.
        lag: (3,) the controller's ``kd / kp`` per axis, seconds (how far it trails a moving goal
            per m/s).
        site_z: world height of the end-effector site while pushing, metres.
        control_freq: control steps per second.
        leave_step: ``None`` if the rod is expected to stay on the face after this push; else
            it is expected to leave it (the path a step on runs out of the face's reach, as
            :func:`~robosuite_push.control.faces.choose_face` decides) and to back off its
            normal by this many metres a control step (the re-contact's first leg).
    """

    step: int
    box_pose: np.ndarray
    target_now: np.ndarray
    target_next: np.ndarray
    error: float
    face_centre: np.ndarray
    normal: np.ndarray
    tangent: np.ndarray
    face_half_width: float
    push_axis: int = 1
    box_size: tuple[float, float, float] = (0.0, 0.0, 0.0)
    targets: np.ndarray | None = None
    velocities: np.ndarray | None = None
    rod: np.ndarray | None = None
    lag: np.ndarray | None = None
    site_z: float = 0.0
    control_freq: float = 20.0
    leave_step: float | None = None


class Method(Protocol):
    """A search method. ``samples`` is its budget of candidate evaluations per step; ``carried``
    names the attributes it changes and keeps from one step to the next (a warm start, a
    calibration), which a checkpoint saves (plain data: numbers, arrays)."""

    name: str
    samples: int
    searches: bool  # False: the one candidate is executed without being simulated
    carried: tuple[str, ...]

    def begin(self, ctx: StepContext, rng: np.random.Generator) -> None: ...

    def ask(self) -> list[Push]: ...

    def tell(self, pushes: list[Push], costs: np.ndarray) -> None: ...


@dataclass(frozen=True)
class PushParameterization:
    """``x ∈ [-1, 1]³`` ↔ a push on the current face, so that every search sees unit scales.

    ``x[0]``: force, ``f = f_min + (x0 + 1)/2 · (f_max − f_min)`` newtons;
    ``x[1]``: contact point along the face, ``x1 · (half_width − margin)`` metres from its centre;
    ``x[2]``: push direction, turned ``x2 · max_angle`` radians from the face normal about z.

    Attributes:
        f_min, f_max: force range, newtons.
        margin: distance kept from the face's edges, metres.
        max_angle: largest angle between push direction and face normal, radians (inside the
            rod–box friction cone, so the rod does not slip).
        regularization: cost (metres) of ``x1 = ±1`` or ``x2 = ±1``, quadratic in between: when
            the outcome does not tell (the rod not yet touching), the push stays central.
        force_cost: metres per newton added to the cost (see :class:`PaperSearch`).
    """

    f_min: float = 0.0
    f_max: float = 30.0
    margin: float = 0.005
    max_angle: float = 0.3
    regularization: float = 0.0005
    force_cost: float = 0.0
    dim: ClassVar[int] = 3

    #: Where a search starts before its first step: no force, face centre, along the normal.
    start: ClassVar[tuple[float, float, float]] = (-1.0, 0.0, 0.0)

    def to_push(self, x: np.ndarray, ctx: StepContext) -> Push:
        x = np.clip(x, -1.0, 1.0)
        f = self.f_min + 0.5 * (x[0] + 1.0) * (self.f_max - self.f_min)
        contact = ctx.face_centre + x[1] * max(ctx.face_half_width - self.margin, 0.0) * ctx.tangent
        angle = x[2] * self.max_angle
        direction = np.cos(angle) * ctx.normal + np.sin(angle) * ctx.tangent
        penalty = self.regularization * float(x[1] ** 2 + x[2] ** 2) + self.force_cost * float(f)
        return Push(float(f), contact, ctx.normal, direction, x=np.array(x), penalty=penalty)


@dataclass
class PaperSearch:
    """The report's adaptive random search, eq. 4–6, in newtons and metres.

    ``f ~ U(f_min, f_max)`` (eq. 4). The contact point is sampled uniformly in a square of
    half-width ``half_width`` (in the face's normal and tangent directions) centred on
    ``c − O + I · w_p · e · n`` (eq. 6): ``c − O`` is the default contact, the face centre;
    ``e`` the current position error; ``I = −1`` if the box is ahead of its target along the
    push direction, else ``+1`` (eq. 5, with the report's x axis generalised to the push
    direction ``n``). The report's cube loses its vertical side: the rod's height is fixed by
    the table. All ``samples`` candidates come in one batch.

    Attributes:
        samples: candidates per step (the report's ``N``).
        f_min, f_max: force range, newtons (the report's 100–200 was a joint-torque cap).
        half_width: half-width of the sampling square, metres.
        w_p: weight of the error in the centre's shift (dimensionless).
        force_cost: metres per newton added to a candidate's cost (0: the report). Breaks the
            ties of a step whose candidates do not yet touch the box towards the gentlest push,
            so that the rod does not arrive at speed and knock the box ahead of its target.
    """

    samples: int = 30
    f_min: float = 0.0
    f_max: float = 20.0
    half_width: float = 0.01
    w_p: float = 1.0
    force_cost: float = 0.0
    name: str = "paper"
    searches: ClassVar[bool] = True
    carried: ClassVar[tuple[str, ...]] = ()

    def begin(self, ctx: StepContext, rng: np.random.Generator) -> None:
        self._ctx, self._rng, self._asked = ctx, rng, False

    def ask(self) -> list[Push]:
        if self._asked:
            return []
        self._asked = True
        ctx, rng = self._ctx, self._rng
        ahead = float((ctx.box_pose[:3] - ctx.target_now[:3]) @ ctx.normal) >= 0.0
        indicator = -1.0 if ahead else 1.0
        centre = ctx.face_centre + indicator * self.w_p * ctx.error * ctx.normal
        forces = rng.uniform(self.f_min, self.f_max, self.samples)
        offsets = rng.uniform(-self.half_width, self.half_width, (self.samples, 2))
        contacts = centre + offsets[:, :1] * ctx.normal + offsets[:, 1:] * ctx.tangent
        return [Push(float(f), c, ctx.normal, penalty=self.force_cost * float(f)) for f, c in zip(forces, contacts)]

    def tell(self, pushes: list[Push], costs: np.ndarray) -> None:
        """Random search keeps no state between steps."""


@dataclass
class CEMSearch:
    """Cross-entropy method over :class:`PushParameterization`, warm-started each step.

    Each iteration samples ``popsize`` vectors from a diagonal Gaussian, keeps the
    ``elite`` best and refits mean and standard deviation to them (smoothed by ``alpha``).

    Attributes:
        samples: evaluations per step (``samples // popsize`` iterations).
        popsize: candidates per iteration.
        elite: fraction of each population kept.
        sigma0: initial standard deviation, in units of the unit box.
        alpha: weight of the new estimate in the smoothed update.
    """

    samples: int = 30
    popsize: int = 10
    elite: float = 0.3
    sigma0: float = 0.5
    alpha: float = 0.8
    params: PushParameterization = field(default_factory=PushParameterization)
    name: str = "cem"
    searches: ClassVar[bool] = True
    carried: ClassVar[tuple[str, ...]] = ("_x_prev",)

    def __post_init__(self) -> None:
        self._x_prev = np.array(self.params.start)

    def begin(self, ctx: StepContext, rng: np.random.Generator) -> None:
        self._ctx, self._rng = ctx, rng
        self._mean, self._std = self._x_prev.copy(), np.full(self.params.dim, self.sigma0)
        self._left = self.samples
        self._best_x, self._best_cost = self._x_prev.copy(), np.inf

    def ask(self) -> list[Push]:
        n = min(self.popsize, self._left)
        if n <= 0:
            self._x_prev = self._best_x
            return []
        self._left -= n
        xs = np.clip(self._mean + self._std * self._rng.standard_normal((n, self.params.dim)), -1.0, 1.0)
        if self._left + n == self.samples:
            xs[0] = self._mean  # the warm start itself is always tried
        return [self.params.to_push(x, self._ctx) for x in xs]

    def tell(self, pushes: list[Push], costs: np.ndarray) -> None:
        xs = np.array([p.x for p in pushes])
        order = np.argsort(costs)
        if costs[order[0]] < self._best_cost:
            self._best_cost, self._best_x = float(costs[order[0]]), xs[order[0]].copy()
        elite = xs[order[: max(2, int(round(self.elite * len(xs))))]]
        self._mean = self.alpha * elite.mean(0) + (1 - self.alpha) * self._mean
        self._std = self.alpha * elite.std(0) + (1 - self.alpha) * self._std + 1e-3
        if self._left <= 0:
            self._x_prev = self._best_x


@dataclass
class CMASearch:
    """CMA-ES (``cma.CMAEvolutionStrategy``) over :class:`PushParameterization`, bounded to the
    unit box, restarted each step from the previous step's best with step size ``sigma0``.

    Attributes:
        samples: evaluations per step.
        popsize: candidates per generation.
        sigma0: initial step size, in units of the unit box.
    """

    samples: int = 30
    popsize: int = 8
    sigma0: float = 0.5
    params: PushParameterization = field(default_factory=PushParameterization)
    name: str = "cma"
    searches: ClassVar[bool] = True
    carried: ClassVar[tuple[str, ...]] = ("_x_prev",)

    def __post_init__(self) -> None:
        self._x_prev = np.array(self.params.start)

    def begin(self, ctx: StepContext, rng: np.random.Generator) -> None:
        self._ctx = ctx
        self._left = self.samples
        import cma  # here: it imports scipy.stats, 1.5 s, which no other method needs

        self._es = cma.CMAEvolutionStrategy(
            self._x_prev, self.sigma0,
            # its own random state, seeded from rng (cma's "seed" would seed numpy's global one)
            {"popsize": self.popsize, "bounds": [-1.0, 1.0], "verbose": -9, "seed": np.nan,
             "randn": np.random.RandomState(int(rng.integers(1, 2**31 - 1))).randn, "CMA_stds": None},
        )
        self._best_x, self._best_cost, self._first = self._x_prev.copy(), np.inf, True

    def ask(self) -> list[Push]:
        n = min(self.popsize, self._left)
        if n <= 0:
            self._x_prev = self._best_x
            return []
        xs = np.array(self._es.ask(self.popsize))
        if self._first:
            xs[0], self._first = self._x_prev, False
        self._pending = xs
        self._left -= n
        return [self.params.to_push(x, self._ctx) for x in xs[:n]]

    def tell(self, pushes: list[Push], costs: np.ndarray) -> None:
        xs = self._pending
        full = np.full(len(xs), np.max(costs) if len(costs) else 0.0)
        full[: len(costs)] = costs
        i = int(np.argmin(costs))
        if costs[i] < self._best_cost:
            self._best_cost, self._best_x = float(costs[i]), xs[i].copy()
        if len(costs) == len(xs):
            self._es.tell(list(xs), list(full))
        if self._left <= 0:
            self._x_prev = self._best_x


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
    searches: ClassVar[bool] = False
    carried: ClassVar[tuple[str, ...]] = ("f",)

    def calibrate(self, open_loop_error: Callable[[float], float], iterations: int = 12) -> float:
        """Set ``f`` by bounded scalar minimisation of ``open_loop_error(f)`` (metres)."""
        if self.f is None:
            from scipy.optimize import minimize_scalar

            result = minimize_scalar(open_loop_error, bounds=self.f_range, method="bounded",
                                     options={"maxiter": iterations, "xatol": 0.05})
            self.f = float(result.x)
        return self.f

    def begin(self, ctx: StepContext, rng: np.random.Generator) -> None:
        self._ctx, self._asked = ctx, False

    def ask(self) -> list[Push]:
        if self._asked:
            return []
        self._asked = True
        return [Push(float(self.f if self.f is not None else 0.5 * sum(self.f_range)), self._ctx.face_centre,
                     self._ctx.normal)]

    def tell(self, pushes: list[Push], costs: np.ndarray) -> None:
        """Nothing to learn."""


METHODS = {"mpc": RideMPC, "plan": PushPlanner, "paper": PaperSearch, "cem": CEMSearch, "cma": CMASearch,
           "baseline": ConstantPush}

#: Candidate evaluations per step of each method when none is asked for (``--samples``).
DEFAULT_SAMPLES = {"mpc": RideMPC().samples, "plan": PushPlanner().samples, "paper": 32, "cem": 100, "cma": 100,
                   "baseline": 1}

#: What ``auto``, the default method, runs: the ride-sequence planner, on every push. (Until
#: d96dc1a ``auto`` took the report's search, ``paper``, for a push whose box turned less than
#: 10°; with the planner looking 3 steps ahead it is better on those too: README, "One planner
#: for every push".) ``auto`` stays the default's name so that commands and job files written
#: for it keep meaning "the default".
AUTO_METHOD = "mpc"


def make_method(name: str, samples: int | None = None, force_cost: float = 0.0,
                pusher_friction: float | None = None, mpc_horizon: int | None = None,
                mpc_decay: float | None = None, mpc_backoff: bool | None = None,
                mpc_contact: float | None = None) -> Method:
    """A method by its ``--method`` name, with ``samples`` evaluations per step (default:
    :data:`DEFAULT_SAMPLES`) and ``force_cost`` (m/N) added to each candidate's cost (force
    pushes only). ``pusher_friction``: the rod's friction
    against the box if it is set (see ``PushBox``); CEM's and CMA-ES's push angle then stays
    inside its cone, ``atan(μ)``, when that is narrower than the default ``max_angle``.
    ``mpc_horizon``: the steps each of ``mpc``'s sequences spans, ``mpc_decay`` the fraction of
    the box's error its aims leave a step on, ``mpc_backoff`` whether it plans the back-off after
    a push the rod leaves the face after, ``mpc_contact`` its cost per metre of the rod's
    distance from the contact the path wants (``None``: its own).
    ``"auto"`` is :data:`AUTO_METHOD`."""
    cls = METHODS[AUTO_METHOD if name == "auto" else name]
    if cls is ConstantPush:
        return cls()
    if cls is RideMPC:  # samples: sequences per step, over at most its two rounds
        given = {key: value for key, value in (("horizon", mpc_horizon), ("decay", mpc_decay),
                                               ("plan_backoff", mpc_backoff), ("w_contact", mpc_contact))
                 if value is not None}
        if not samples:
            return RideMPC(**given)
        iterations = min(RideMPC.iterations, samples)
        return RideMPC(samples=samples, iterations=iterations, elites=min(RideMPC.elites, samples // iterations),
                       **given)
    if cls is PushPlanner:  # samples: candidates per step, as contact offsets at every depth (+ the slants)
        planner = PushPlanner()
        if not samples:
            return planner
        return PushPlanner(offsets=max(1, round((samples - len(planner.laterals)) / len(planner.depths))))
    kwargs: dict = {"samples": samples or DEFAULT_SAMPLES[name]}
    if cls is PaperSearch:
        return cls(force_cost=force_cost, **kwargs)
    max_angle = PushParameterization.max_angle
    if pusher_friction is not None:
        max_angle = min(max_angle, float(np.arctan(pusher_friction)))
    return cls(params=PushParameterization(force_cost=force_cost, max_angle=max_angle), **kwargs)
