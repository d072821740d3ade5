"""Online identification of the box's mass and friction from the executed steps.

The search env starts with the nominal scene; the execution env has other, unknown dynamics.
After each executed step the identifier keeps ``(snapshot before, action, box pose after)``;
every ``every`` steps it fits a mass factor and a friction factor so that the search env,
restored to each kept snapshot and stepped with the executed action, predicts the observed
box poses best (a few generations of CMA-ES on the log-factors, warm-started from the last
estimate). The estimate is written into the search env's model.

Identifiability: while the box slides quasi-statically, what resists the push is the friction
force ``μ·m·g``; mass alone shows only through acceleration. So the product is identified well
and the split between the two less so — :meth:`OnlineIdentifier.estimate` reports both and
their product.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass
from typing import Any

import cma
import numpy as np

from robosuite_push.env.cloning import Snapshot
from robosuite_push.env.factory import unwrap


@dataclass(frozen=True)
class IdentificationConfig:
    """Attributes:
    window: executed steps in the fit (a sliding window), ≥ 1.
    every: refit period, control steps.
    generations: CMA-ES generations per refit.
    popsize: candidates per generation.
    log_bound: the factors stay within ``[e^-b, e^b]`` of nominal.
    """

    window: int = 8
    every: int = 4
    generations: int = 3
    popsize: int = 6
    log_bound: float = 1.0


def set_box_dynamics(env, mass: float, friction: float) -> None:
    """Set the box mass (kg) and the sliding friction of box and table (MuJoCo uses the larger)."""
    env = unwrap(env)
    model = env.sim.model
    model.body_mass[env.box_body_id] = mass
    model.geom_friction[env.box_geom_id, 0] = friction
    model.geom_friction[env.table_geom_id, 0] = friction


class OnlineIdentifier:
    """Fits the search env's box mass and friction to what the execution env did.

    Args:
        evaluator: steps the search env (:class:`~robosuite_push.search.evaluate.SerialEvaluator`).
        nominal: ``{"box_mass": kg, "contact_friction": μ}`` the search env starts with.
        config: window, schedule and optimizer budget.
        seed: seeds the optimizer.
    """

    def __init__(self, evaluator, nominal: dict[str, Any], config: IdentificationConfig, seed: int) -> None:
        self.evaluator, self.config = evaluator, config
        self.nominal_mass, self.nominal_friction = float(nominal["box_mass"]), float(nominal["contact_friction"])
        self._log = np.zeros(2)  # log factors (mass, friction)
        self._steps: deque[tuple[Snapshot, np.ndarray, np.ndarray]] = deque(maxlen=config.window)
        self._rng = np.random.default_rng(seed)
        self._count = 0
        self.history: list[tuple[int, float, float]] = []

    @property
    def mass(self) -> float:
        return self.nominal_mass * float(np.exp(self._log[0]))

    @property
    def friction(self) -> float:
        return self.nominal_friction * float(np.exp(self._log[1]))

    def apply(self, log_factors: np.ndarray | None = None) -> None:
        """Write the current (or the given) estimate into the search env's model."""
        log = self._log if log_factors is None else log_factors
        self.evaluator.set_dynamics(self.nominal_mass * np.exp(log[0]), self.nominal_friction * np.exp(log[1]))

    def record(self, snapshot: Snapshot, action: np.ndarray, observed: np.ndarray) -> None:
        """Keep an executed step; refit every ``config.every`` steps."""
        self._steps.append((snapshot, np.array(action), np.array(observed)))
        self._count += 1
        if self._count % self.config.every == 0 and len(self._steps) >= min(3, self.config.window):
            self._fit()
            self.history.append((self._count, self.mass, self.friction))

    def _prediction_error(self, log_factors: np.ndarray) -> float:
        self.apply(log_factors)
        error = 0.0
        for snapshot, action, observed in self._steps:
            error += float(np.sum((self.evaluator.predict(snapshot, action)[:2] - observed[:2]) ** 2))
        return error

    def _fit(self) -> None:
        b = self.config.log_bound
        es = cma.CMAEvolutionStrategy(self._log, 0.3, {
            "popsize": self.config.popsize, "bounds": [-b, b], "verbose": -9,
            "seed": int(self._rng.integers(1, 2**31 - 1))})
        best, best_cost = self._log.copy(), self._prediction_error(self._log)
        for _ in range(self.config.generations):
            xs = es.ask()
            costs = [self._prediction_error(np.asarray(x)) for x in xs]
            es.tell(xs, costs)
            i = int(np.argmin(costs))
            if costs[i] < best_cost:
                best, best_cost = np.asarray(xs[i]).copy(), costs[i]
        self._log = best
        self.apply()

    def state(self) -> dict[str, Any]:
        """What a checkpoint keeps of the identifier."""
        return {"log": self._log.copy(), "steps": list(self._steps), "count": self._count,
                "history": list(self.history), "rng": self._rng}

    def load_state(self, state: dict[str, Any]) -> None:
        """Continue from :meth:`state` (and write the estimate into the search env)."""
        self._log = np.array(state["log"])
        self._steps = deque(state["steps"], maxlen=self.config.window)
        self._count, self.history, self._rng = state["count"], list(state["history"]), state["rng"]
        self.apply()

    def estimate(self) -> dict[str, float]:
        """The current estimate (SI units) and the product that the motion pins down."""
        return {"box_mass": self.mass, "contact_friction": self.friction,
                "friction_force_n": self.mass * self.friction * 9.81}
