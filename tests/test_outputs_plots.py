"""trajectory.png, drawn here or in a PlotProcess: the same file, the same errors, and no
matplotlib in a process that leaves its plots to one."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from robosuite_push.demo.io import read_demo
from robosuite_push.errors import InputError
from robosuite_push.outputs.plots import PlotProcess, plot_trajectory
from tests.conftest import DEFAULT_DEMO, ROOT


@pytest.fixture(scope="module")
def plot_args():
    demo = read_demo(DEFAULT_DEMO)
    achieved = demo.target_poses + np.array([0.003, -0.002, 0, 0, 0, 0, 0])
    return demo.target_times, demo.target_poses, {"paper": achieved}


@pytest.mark.skipif(not PlotProcess.available(), reason="no fork on this platform")
def test_a_plot_process_draws_the_file_drawn_here(tmp_path, plot_args):
    plot_trajectory(tmp_path / "here.png", *plot_args, title="t")
    with PlotProcess() as plots:
        plots.submit(plot_trajectory, tmp_path / "there.png", *plot_args, title="t").result()
    assert (tmp_path / "there.png").read_bytes() == (tmp_path / "here.png").read_bytes()


@pytest.mark.skipif(not PlotProcess.available(), reason="no fork on this platform")
def test_a_plot_process_raises_what_the_plot_raised_and_writes_nothing(tmp_path, plot_args):
    with PlotProcess() as plots:
        with pytest.raises(InputError, match="missing"):
            plots.submit(plot_trajectory, tmp_path / "missing" / "t.png", *plot_args).result()
        # and goes on drawing
        plots.submit(plot_trajectory, tmp_path / "t.png", *plot_args).result()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["t.png"]


def test_running_a_job_imports_no_matplotlib_until_it_draws():
    code = ("import sys; import robosuite_push.run, robosuite_push.outputs.plots; "
            "print('matplotlib' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"
