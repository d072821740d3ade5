"""Plots of a run (matplotlib, headless): top view of the paths and errors over time.

matplotlib is imported when the first plot is drawn (≈ 0.4 s): a run that draws its plots in a
:class:`PlotProcess` never imports it at all.
"""

from __future__ import annotations

import multiprocessing
import signal
from concurrent.futures import Future, ProcessPoolExecutor
from pathlib import Path
from typing import Any, Callable

import numpy as np

from robosuite_push.metrics import position_errors, yaw_errors
from robosuite_push.outputs.files import atomic_path


def plot_trajectory(
    path: str | Path,
    times: np.ndarray,
    target: np.ndarray,
    runs: dict[str, np.ndarray],
    title: str = "",
) -> None:
    """Top view of target and achieved box paths, and position / yaw error over time.

    Args:
        path: PNG to write (atomically).
        times: (T,) seconds.
        target: (T, 7) target poses, world frame.
        runs: label → (T, 7) achieved poses (e.g. ``{"paper": ..., "baseline": ...}``).
        title: figure title.
    """
    # The object-oriented Figure, not pyplot: no global figure state, no GUI backend to choose,
    # and 0.4 s less to import.
    from matplotlib.figure import Figure

    fig = Figure(figsize=(15, 4.5))
    top, pos, yaw = fig.subplots(1, 3, gridspec_kw={"width_ratios": [1.2, 1, 1]})
    top.plot(100 * target[:, 0], 100 * target[:, 1], "r-", lw=3, alpha=0.5, label="target (video)")
    for label, achieved in runs.items():
        top.plot(100 * achieved[:, 0], 100 * achieved[:, 1], "-", lw=1.5, label=label)
        pos.plot(times, 100 * position_errors(achieved, target), label=label)
        yaw.plot(times, np.degrees(yaw_errors(achieved, target)), label=label)
    top.plot(100 * target[0, 0], 100 * target[0, 1], "ko", ms=4)
    top.set(xlabel="x (cm, world)", ylabel="y (cm, world)", title="top view")
    top.set_aspect("equal", adjustable="datalim")
    pos.set(xlabel="time (s)", ylabel="position error (cm)", title="position error")
    yaw.set(xlabel="time (s)", ylabel="yaw error (deg)", title="yaw error")
    for ax in (top, pos, yaw):
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    if title:
        fig.suptitle(title)
    # fixed margins, not tight_layout(): that draws the figure once more to measure its text,
    # which on a run's first figure (fonts not loaded yet) cost ≈ 0.3 s of the run's outputs
    fig.subplots_adjust(left=0.05, right=0.99, bottom=0.12, top=0.85 if title else 0.9, wspace=0.25)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110, format="png")


def _plot_process_signals() -> None:
    """In the plot process: Ctrl-C ignored and SIGTERM the default, not the run's handlers it
    was forked with (a signal to the process group then ends the run's way, once)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)


def _import_matplotlib() -> None:
    """The plot process's first task: what its plots need, imported while the run goes on."""
    import matplotlib.backends.backend_agg  # noqa: F401
    import matplotlib.figure  # noqa: F401


class PlotProcess:
    """Draws plots in a process of its own, forked when this is made: matplotlib's import
    (≈ 0.4 s) runs on another core beside the run, and the drawing (≈ 0.2 s) beside the writing
    of the other outputs, instead of both after the run.

    Make it before the run starts threads (a fork copies only the calling thread); a script's
    ``main`` is the place. The process ignores Ctrl-C and takes SIGTERM as the default (the run's
    own handling decides) and ends with :meth:`close` or the ``with`` block.

    >>> with PlotProcess() as plots:
    ...     drawing = plots.submit(plot_trajectory, path, times, target, runs)
    ...     ...  # write the other outputs meanwhile
    ...     drawing.result()  # the file is written; raises what plot_trajectory raised
    """

    def __init__(self) -> None:
        self._pool = ProcessPoolExecutor(max_workers=1, mp_context=multiprocessing.get_context("fork"),
                                         initializer=_plot_process_signals)
        self._pool.submit(_import_matplotlib)  # forks now

    @staticmethod
    def available() -> bool:
        """Whether this platform can fork (not Windows)."""
        return "fork" in multiprocessing.get_all_start_methods()

    def submit(self, plot: Callable[..., None], *args: Any, **kwargs: Any) -> Future:
        """``plot(*args, **kwargs)`` in the plot process; its future."""
        return self._pool.submit(plot, *args, **kwargs)

    def close(self) -> None:
        """End the process (after the plots submitted are drawn)."""
        self._pool.shutdown(wait=True)

    def __enter__(self) -> "PlotProcess":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
