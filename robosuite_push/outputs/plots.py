"""Plots of a run (matplotlib, headless): top view of the paths and errors over time."""

from __future__ import annotations

from pathlib import Path

import numpy as np
# The object-oriented Figure, not pyplot: no global figure state, no GUI backend to choose, and
# 0.4 s less to import on every run.
from matplotlib.figure import Figure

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
