"""Online identification of the box's mass and friction from the executed steps.

The search env starts with the nominal scene; the execution env has other, unknown dynamics.
After each executed step the identifier keeps ``(snapshot before, action, box pose after)``;
every ``every`` steps it fits the box's mass and friction so that the search env, restored to
each kept snapshot and stepped with the executed action, predicts the observed box positions
best: a few more generations of one CMA-ES that lives for the whole run, so that its step size
keeps shrinking (the dynamics do not change, only the window does). The estimate is written into
the search env's model.

What is fitted. MuJoCo gives a contact the larger of its two geoms' coefficients, so in the
execution env the box slides on the table with ``max(μ_box, μ_table)`` and the rod pushes it
with ``max(μ_rod, μ_box)``. Fitting the two geoms' own coefficients couples the two contacts
through the maximum (and leaves a flat half-space wherever the other coefficient is larger). So
the search env's table geom is given contact priority, and its coefficient *is* the box–table
contact's: the fit's three parameters are the box's mass, the box's coefficient (it acts only
against the rod) and the box–table contact's coefficient, each acting on its own. The table's
own coefficient is not identified: the motion only ever sees the larger of the pair.

The landscape is a needle. A one-step prediction with the true values is exact (the search env
then *is* the execution env), but at some steps the predicted position jumps (plausibly where a
contact makes, breaks or sticks within the step). In a one-off scan (real straight demo, seed 1,
a 48-step window): off by 0.5 % in mass or friction, a few steps were already off by 0.05–0.1 mm
while most were still nearly exact; beyond ≈1 % nearly every step was off by about as much as
with the nominal model. Hence a robust (L1) loss over a long window, which keeps the jumping
steps from drowning the others; a search in log (mass, box friction, friction force ``m·μ``),
which puts the mass–friction valley along an axis; and the long-lived optimizer, restarted with
a larger population when it has shrunk onto a dip that is not the needle.

Identifiability: while the box slides quasi-statically, what resists the push is the friction
force ``μ·m·g``; mass alone shows only through acceleration, and the box's own coefficient only
through the rod's contact, when it is above the rod's. :meth:`OnlineIdentifier.estimate` reports
each and the product; a Gaussian prior keeps what the data do not tell near nominal.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass
from typing import Any

import numpy as np

from robosuite_push.env.cloning import Snapshot, snapshot_from_tree, snapshot_tree
from robosuite_push.env.factory import unwrap


@dataclass(frozen=True)
class IdentificationConfig:
    """Attributes:
    window: executed steps in the fit (a sliding window), ≥ 1.
    every: refit period, control steps.
    generations: CMA-ES generations per refit (at ``popsize``; fewer, for the same number of
        evaluations, once restarts have grown the population).
    popsize: candidates per generation.
    log_bound: the mass, the box friction and the friction force ``m·μ_contact`` stay within
        ``[e^-b, e^b]`` of nominal (so the contact's coefficient within ``[e^-2b, e^2b]``).
    prior: standard deviation of the log-factors' Gaussian prior around nominal (``inf``: none).
        Along the mass–friction valley the data barely tell; the prior keeps the estimate near
        nominal there instead of letting it drift to a heavy, slippery box.
    noise_m: scale of a predicted position's error, metres, that the prior is weighed against
        (the loss is a Laplace one: the window's distances divided by it).
    restart_sigma: the optimizer restarts once its step size (log-factors) is below this.
    restart_step: the restarted optimizer's initial step size (log-factors).
    max_popsize: restarts double the population up to this.
    min_moving: fitting starts once the window holds this many steps in which the box moved
        (before, a box at rest tells nothing, and a fit on it only shrinks the step size).
    moving_m: the box moved in a step if its position changed by more than this, metres.
    """

    window: int = 40
    every: int = 2
    generations: int = 4
    popsize: int = 8
    log_bound: float = 1.0
    prior: float = 0.3
    noise_m: float = 5e-5
    restart_sigma: float = 0.02
    restart_step: float = 0.1
    max_popsize: int = 32
    min_moving: int = 3
    moving_m: float = 1e-4


def set_box_dynamics(env, mass: float, box_friction: float, table_friction: float | None = None) -> None:
    """Set the box mass (kg) and the sliding friction of the box and of the table (default: the
    box's). MuJoCo gives each contact the larger coefficient of its two geoms, unless one geom
    has the higher contact priority (:func:`give_table_priority`)."""
    env = unwrap(env)
    model = env.sim.model
    model.body_mass[env.box_body_id] = mass
    model.geom_friction[env.box_geom_id, 0] = box_friction
    model.geom_friction[env.table_geom_id, 0] = box_friction if table_friction is None else table_friction


def give_table_priority(env) -> None:
    """Make the table geom's coefficients those of its contacts with the box (MuJoCo's contact
    priority): the table's sliding friction is then the box–table contact's. The box and table
    share solref and solimp, so nothing else about the contact changes."""
    env = unwrap(env)
    env.sim.model.geom_priority[env.table_geom_id] = max(1, int(env.sim.model.geom_priority[env.box_geom_id]) + 1)


# The optimizer searches log (mass, box friction, friction force m·μ_contact): the friction force
# is what the data pin down, so the mass–friction valley lies along one of its axes.
_TO_LOG = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 1.0]])
_FROM_LOG = np.linalg.inv(_TO_LOG)


class RecordedES:
    """A CMA-ES (``cma.CMAEvolutionStrategy``) with randomness of its own, kept as the record that
    rebuilds it exactly: start, step size, population, seed and the costs told, per generation.

    ``cma`` draws its samples from numpy's *global* random state unless given a ``randn``; this
    one draws from a ``RandomState(seed)``: the very numbers cma's own ``seed`` option would draw
    from the global state, without touching it (so nothing else that uses the global state, a
    user's loop or another ES, changes this one's samples). Rebuilding replays the asks and tells.

    Args:
        x0: (3,) start, searched coordinates; sigma: initial step size; popsize: candidates per
        generation; seed: seeds its random state; bound: the coordinates stay within ``±bound``.
    """

    def __init__(self, x0: np.ndarray, sigma: float, popsize: int, seed: int, bound: float) -> None:
        self.x0, self.sigma0, self.popsize0, self.seed, self.bound = np.array(x0, dtype=float), sigma, popsize, seed, bound
        import cma  # here: it imports scipy.stats (1.5 s), needed only with --identify

        self.told: list[np.ndarray] = []
        self.es = cma.CMAEvolutionStrategy(self.x0, sigma, {
            "popsize": popsize, "bounds": [-bound, bound], "verbose": -9,
            "tolx": 1e-9, "tolfun": 0.0, "tolfunhist": 0.0, "tolstagnation": 10**9,
            "seed": np.nan, "randn": np.random.RandomState(seed).randn})

    @property
    def sigma(self) -> float:
        return self.es.sigma

    @property
    def popsize(self) -> int:
        return self.es.popsize

    def ask(self) -> list[np.ndarray]:
        return self.es.ask()

    def tell(self, zs: list[np.ndarray], costs: list[float]) -> None:
        self.es.tell(zs, list(costs))
        self.told.append(np.array(costs, dtype=float))

    def state(self) -> dict[str, Any]:
        """Plain data that :meth:`from_state` rebuilds this ES from."""
        return {"x0": self.x0.copy(), "sigma": float(self.sigma0), "popsize": int(self.popsize0),
                "seed": int(self.seed), "bound": float(self.bound), "told": [c.copy() for c in self.told]}

    @classmethod
    def from_state(cls, state: dict[str, Any]) -> "RecordedES":
        es = cls(np.asarray(state["x0"], dtype=float), float(state["sigma"]), int(state["popsize"]),
                 int(state["seed"]), float(state["bound"]))
        for costs in state["told"]:
            es.tell(es.ask(), [float(c) for c in costs])
        return es


class OnlineIdentifier:
    """Fits the search env's box mass, box friction and box–table contact friction to what the
    execution env did.

    Args:
        evaluator: steps the search env (:class:`~robosuite_push.search.evaluate.SerialEvaluator`
            or the parallel one); its table geoms get contact priority (:func:`give_table_priority`).
        nominal: :func:`~robosuite_push.env.execution.read_dynamics` of the search env.
        config: window, schedule and optimizer budget.
        seed: seeds the optimizer.
    """

    def __init__(self, evaluator, nominal: dict[str, Any], config: IdentificationConfig, seed: int) -> None:
        self.evaluator, self.config = evaluator, config
        self.nominal = np.array([nominal["box_mass"], nominal["box_friction"][0], nominal["contact_friction"]],
                                dtype=float)
        self._log = np.zeros(3)  # log factors of (mass, box friction, box–table contact friction)
        for worker in getattr(evaluator, "workers", [evaluator]):
            give_table_priority(worker.env)
        self.apply()  # the table's coefficient now stands for the contact's: nominal, the maximum
        self._steps: deque[tuple[Snapshot, np.ndarray, np.ndarray]] = deque(maxlen=config.window)
        self._rng = np.random.default_rng(seed)
        self._es: RecordedES | None = None
        self._count = 0
        self.history: list[tuple[int, float, float, float]] = []  # (step, mass, box, contact)

    @property
    def values(self) -> np.ndarray:
        """(3,) the estimate: box mass (kg), the box's sliding friction, the box–table contact's."""
        return self.nominal * np.exp(self._log)

    def apply(self, log_factors: np.ndarray | None = None) -> None:
        """Write the current (or the given, (3,)) estimate into the search env's model."""
        mass, box, contact = self.nominal * np.exp(self._log if log_factors is None else log_factors)
        self.evaluator.set_dynamics(float(mass), float(box), float(contact))

    def record(self, snapshot: Snapshot, action: np.ndarray, observed: np.ndarray) -> None:
        """Keep an executed step; refit every ``config.every`` steps once the window holds
        ``config.min_moving`` steps in which the box moved."""
        self._steps.append((snapshot, np.array(action), np.array(observed)))
        self._count += 1
        if self._count % self.config.every == 0 and self._moving_steps() >= self.config.min_moving:
            self._fit()
            self.history.append((self._count, *map(float, self.values)))

    def _moving_steps(self) -> int:
        """Steps of the window whose observed box position moved by more than ``config.moving_m``
        from the step before's (the window's first step is not counted)."""
        xy = np.array([observed[:2] for _, _, observed in self._steps])
        return int(np.sum(np.linalg.norm(np.diff(xy, axis=0), axis=1) > self.config.moving_m))

    def _costs(self, candidates: list[np.ndarray]) -> list[float]:
        """Negative log posterior (up to a constant) of each (3,) log-factor vector given the
        window (Laplace errors on the predicted positions, Gaussian prior on the log-factors),
        the candidates split among the evaluator's workers."""
        steps, config = list(self._steps), self.config

        def cost(worker, log_factors: np.ndarray) -> float:
            mass, box, contact = self.nominal * np.exp(log_factors)
            worker.set_dynamics(float(mass), float(box), float(contact))
            error = 0.0
            for snapshot, action, observed in steps:
                error += float(np.linalg.norm(worker.predict(snapshot, action)[:2] - observed[:2]))
            return error / config.noise_m + float(np.sum((log_factors / config.prior) ** 2))

        return self.evaluator.map(cost, [np.asarray(x, dtype=float) for x in candidates])

    def _new_es(self, sigma: float, popsize: int) -> RecordedES:
        """A CMA-ES in the searched coordinates, centred on the current estimate."""
        return RecordedES(_FROM_LOG @ self._log, sigma, popsize, int(self._rng.integers(1, 2**31 - 1)),
                          self.config.log_bound)

    def _fit(self) -> None:
        """A few generations more; the estimate is the best on the current window (costs on
        other windows are not comparable). When the step size has collapsed, the optimizer
        restarts from the estimate with a doubled population (IPOP-CMA-ES), the evaluations per
        refit kept: early windows, of a box hardly moving yet, can trap it in a shallow dip."""
        config = self.config
        if self._es is None:
            self._es = self._new_es(0.3, config.popsize)
        elif self._es.sigma < config.restart_sigma:
            self._es = self._new_es(config.restart_step, min(2 * self._es.popsize, config.max_popsize))
        es = self._es
        best, best_cost = self._log.copy(), self._costs([self._log])[0]
        for _ in range(max(1, round(config.generations * config.popsize / es.popsize))):
            zs = es.ask()
            candidates = [_TO_LOG @ z for z in zs]
            costs = self._costs(candidates)
            es.tell(zs, costs)
            i = int(np.argmin(costs))
            if costs[i] < best_cost:
                best, best_cost = candidates[i].copy(), costs[i]
        self._log = best
        self.apply()

    def state(self) -> dict[str, Any]:
        """What a checkpoint keeps of the identifier, as plain data: the estimate, the window,
        the counts, the random state and the optimizer's record (:meth:`RecordedES.state`)."""
        return {"log": self._log.copy(), "count": self._count,
                "steps": [(snapshot_tree(snapshot), action, observed) for snapshot, action, observed in self._steps],
                "history": [tuple(h) for h in self.history], "rng": self._rng.bit_generator.state,
                "es": self._es.state() if self._es is not None else None}

    def load_state(self, state: dict[str, Any]) -> None:
        """Continue from :meth:`state` (and write the estimate into the search env)."""
        self._log = np.array(state["log"], dtype=float)
        self._steps = deque(((snapshot_from_tree(snapshot), np.array(action), np.array(observed))
                             for snapshot, action, observed in state["steps"]), maxlen=self.config.window)
        self._count, self.history = int(state["count"]), [tuple(h) for h in state["history"]]
        self._rng.bit_generator.state = state["rng"]
        self._es = RecordedES.from_state(state["es"]) if state["es"] is not None else None
        self.apply()

    def estimate(self) -> dict[str, float | None]:
        """The current estimate (SI units) and the friction force, the product that the motion
        pins down; ``table_friction`` is ``None``: only the contact's is identified."""
        mass, box, contact = map(float, self.values)
        return {"box_mass": mass, "box_friction": box, "table_friction": None, "contact_friction": contact,
                "friction_force_n": mass * contact * 9.81}


def dynamics_summary(mass: float, box_friction: float, table_friction: float) -> dict[str, float]:
    """Box mass (kg), box and table sliding friction, the box–table contact's (their maximum)
    and the friction force on the table ``μ m g`` (N)."""
    contact = max(box_friction, table_friction)
    return {"box_mass": mass, "box_friction": box_friction, "table_friction": table_friction,
            "contact_friction": contact, "friction_force_n": mass * contact * 9.81}
