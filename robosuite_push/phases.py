"""Wall time per phase of a run, so the next bottleneck shows (``phase_times_s`` in metrics.json).

The phases, seconds of wall time (``time.perf_counter``), taken once per action or per file, never
inside the search's loops:

- ``setup``: reading and checking the demo, building the execution env and the search envs;
- ``approach``: the rod's way to the box, and re-contacts: choosing and executing those actions;
- ``search``: choosing each push (every candidate simulated in the search envs);
- ``execution``: executing the pushes in the execution env (and recording its state);
- ``identification``: the fit of the box's dynamics, and the one-step predictions it reports;
- ``checkpoints``: taking the run's progress after every push, writing it now and then;
- ``other``: the rest of the run (bookkeeping, the metrics);
- ``writing_outputs``: result.hdf5, trajectory.png (and the video), metrics.json;
- ``baseline``: the constant-push baseline run beside it (``--baseline`` only).
"""

from __future__ import annotations

import time
from collections.abc import Iterator, Mapping
from contextlib import contextmanager

#: The phases, in the order of a run.
PHASES = ("setup", "approach", "search", "execution", "identification", "checkpoints", "other",
          "writing_outputs", "baseline")


class PhaseTimer:
    """Seconds of wall time accumulated per phase (:data:`PHASES`).

    Args:
        seconds: a start (e.g. what a checkpoint kept); missing phases start at 0.
    """

    def __init__(self, seconds: Mapping[str, float] | None = None) -> None:
        self.seconds: dict[str, float] = dict.fromkeys(PHASES, 0.0)
        for phase, value in (seconds or {}).items():
            self.add(phase, float(value))

    def add(self, phase: str, seconds: float) -> None:
        """Count ``seconds`` to ``phase``."""
        if phase not in self.seconds:
            raise KeyError(f"unknown phase {phase!r} (one of {', '.join(PHASES)})")
        self.seconds[phase] += seconds

    @contextmanager
    def __call__(self, phase: str) -> Iterator[None]:
        """``with timer("search"): ...`` counts the block's wall time to ``phase``."""
        start = time.perf_counter()
        try:
            yield
        finally:
            self.add(phase, time.perf_counter() - start)

    def merged(self, *others: "PhaseTimer") -> dict[str, float]:
        """This timer's seconds plus ``others``', per phase."""
        out = dict(self.seconds)
        for other in others:
            for phase, value in other.seconds.items():
                out[phase] += value
        return out


__all__ = ["PHASES", "PhaseTimer"]
