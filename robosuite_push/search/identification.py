"""Online identification of the box's mass and friction from the executed steps.

The search env starts with the nominal scene; the execution env has other, unknown dynamics.
After each executed step the identifier keeps ``(snapshot before, action, box pose after)``;
every ``every`` steps it fits factors of the box's mass and friction so that the search env,
restored to each kept snapshot and stepped with the executed action, predicts the observed
box poses best: a few more generations of one CMA-ES on the log-factors that lives for the
whole run, so that its step size keeps shrinking (the dynamics do not change, only the window
does). The estimate is written into the search env's model.

Precision matters more than one would think: a one-step prediction is exact with the true
values, but 1 % off in mass or friction already costs ≈0.07–0.11 mm of it, 0.1 % ≈0.02–0.04 mm,
against ≈0.16–0.18 mm for the nominal model's 13 % (MuJoCo's soft contacts and friction cones,
measured on the real straight demo's box). Hence the long-lived optimizer.

What is fitted: the box's mass, the box's sliding friction and the table's. MuJoCo gives a
contact the larger of its two geoms' coefficients, so the box slides on the table with
``max(μ_box, μ_table)`` while the rod (μ 0.3) pushes the box with ``max(0.3, μ_box)``: one
friction factor for both — the obvious model — leaves a one-step prediction error of ≈0.1 mm
whenever the table's coefficient is the larger (measured: 0.08–0.11 mm, against 0 with the
three values right).

Identifiability: while the box slides quasi-statically, what resists the push is the friction
force ``μ·m·g``; mass alone shows only through acceleration. So the product is identified well
and the split between the two less so — :meth:`OnlineIdentifier.estimate` reports each and the
product.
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
    prior: standard deviation of the log-factors' Gaussian prior around nominal (``inf``: none).
        Along the mass–friction valley the data barely tell; the prior keeps the estimate near
        nominal there instead of letting it drift to a heavy, slippery box.
    noise_m: standard deviation of a predicted position, metres, that the prior is weighed
        against (squared errors are divided by its square).
    """

    window: int = 12
    every: int = 4
    generations: int = 4
    popsize: int = 8
    log_bound: float = 1.0
    prior: float = 0.3
    noise_m: float = 5e-5


def set_box_dynamics(env, mass: float, box_friction: float, table_friction: float | None = None) -> None:
    """Set the box mass (kg) and the sliding friction of the box and of the table (default: the
    box's). MuJoCo gives each contact the larger coefficient of its two geoms."""
    env = unwrap(env)
    model = env.sim.model
    model.body_mass[env.box_body_id] = mass
    model.geom_friction[env.box_geom_id, 0] = box_friction
    model.geom_friction[env.table_geom_id, 0] = box_friction if table_friction is None else table_friction


class OnlineIdentifier:
    """Fits the search env's box mass and box and table friction to what the execution env did.

    Args:
        evaluator: steps the search env (:class:`~robosuite_push.search.evaluate.SerialEvaluator`).
        nominal: :func:`~robosuite_push.env.execution.read_dynamics` of the search env.
        config: window, schedule and optimizer budget.
        seed: seeds the optimizer.
    """

    def __init__(self, evaluator, nominal: dict[str, Any], config: IdentificationConfig, seed: int) -> None:
        self.evaluator, self.config = evaluator, config
        self.nominal = np.array([nominal["box_mass"], nominal["box_friction"][0], nominal["table_friction"][0]],
                                dtype=float)
        self._log = np.zeros(3)  # log factors of (mass, box friction, table friction)
        self._steps: deque[tuple[Snapshot, np.ndarray, np.ndarray]] = deque(maxlen=config.window)
        self._rng = np.random.default_rng(seed)
        self._es: cma.CMAEvolutionStrategy | None = None
        self._count = 0
        self.history: list[tuple[int, float, float]] = []

    @property
    def values(self) -> np.ndarray:
        """(3,) the estimate: box mass (kg), box and table sliding friction."""
        return self.nominal * np.exp(self._log)

    def apply(self, log_factors: np.ndarray | None = None) -> None:
        """Write the current (or the given, (3,)) estimate into the search env's model."""
        mass, box, table = self.nominal * np.exp(self._log if log_factors is None else log_factors)
        self.evaluator.set_dynamics(float(mass), float(box), float(table))

    def record(self, snapshot: Snapshot, action: np.ndarray, observed: np.ndarray) -> None:
        """Keep an executed step; refit every ``config.every`` steps."""
        self._steps.append((snapshot, np.array(action), np.array(observed)))
        self._count += 1
        if self._count % self.config.every == 0 and len(self._steps) >= min(3, self.config.window):
            self._fit()
            self.history.append((self._count, *map(float, self.values)))

    def _costs(self, candidates: list[np.ndarray]) -> list[float]:
        """Negative log posterior (up to a constant) of each (3,) log-factor vector given the
        window, the candidates split among the evaluator's workers."""
        steps, config = list(self._steps), self.config

        def cost(worker, log_factors: np.ndarray) -> float:
            mass, box, table = self.nominal * np.exp(log_factors)
            worker.set_dynamics(float(mass), float(box), float(table))
            error = 0.0
            for snapshot, action, observed in steps:
                error += float(np.sum((worker.predict(snapshot, action)[:2] - observed[:2]) ** 2))
            return error / config.noise_m**2 + float(np.sum((log_factors / config.prior) ** 2))

        return self.evaluator.map(cost, [np.asarray(x, dtype=float) for x in candidates])

    def _fit(self) -> None:
        """A few generations more; the estimate is the best on the current window (costs on
        other windows are not comparable)."""
        if self._es is None:
            b = self.config.log_bound
            self._es = cma.CMAEvolutionStrategy(self._log, 0.3, {
                "popsize": self.config.popsize, "bounds": [-b, b], "verbose": -9,
                "tolx": 1e-9, "tolfun": 0.0, "tolfunhist": 0.0, "tolstagnation": 10**9,
                "seed": int(self._rng.integers(1, 2**31 - 1))})
        es = self._es
        best, best_cost = self._log.copy(), self._costs([self._log])[0]
        for _ in range(self.config.generations):
            xs = es.ask()
            costs = self._costs(xs)
            es.tell(xs, costs)
            i = int(np.argmin(costs))
            if costs[i] < best_cost:
                best, best_cost = np.asarray(xs[i]).copy(), costs[i]
        self._log = best
        self.apply()

    def state(self) -> dict[str, Any]:
        """What a checkpoint keeps of the identifier."""
        return {"log": self._log.copy(), "steps": list(self._steps), "count": self._count,
                "history": list(self.history), "rng": self._rng, "es": self._es}

    def load_state(self, state: dict[str, Any]) -> None:
        """Continue from :meth:`state` (and write the estimate into the search env)."""
        self._log = np.array(state["log"])
        self._steps = deque(state["steps"], maxlen=self.config.window)
        self._count, self.history, self._rng = state["count"], list(state["history"]), state["rng"]
        self._es = state.get("es")
        self.apply()

    def estimate(self) -> dict[str, float]:
        """The current estimate (SI units), the box–table friction it gives and the friction
        force, the product that the motion pins down."""
        return dynamics_summary(*map(float, self.values))


def dynamics_summary(mass: float, box_friction: float, table_friction: float) -> dict[str, float]:
    """Box mass (kg), box and table sliding friction, the box–table contact's (their maximum)
    and the friction force on the table ``μ m g`` (N)."""
    contact = max(box_friction, table_friction)
    return {"box_mass": mass, "box_friction": box_friction, "table_friction": table_friction,
            "contact_friction": contact, "friction_force_n": mass * contact * 9.81}
