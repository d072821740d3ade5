"""Interrupted runs: a killed imitate.py leaves its checkpoint and no result; --resume continues
it to the result an uninterrupted run gives, state for state."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from robosuite_push.demo.io import read_demo, write_demo
from robosuite_push.run import CHECKPOINT
from tests.conftest import DEFAULT_DEMO, ROOT


@pytest.fixture(scope="module")
def short_demo(tmp_path_factory):
    demo = read_demo(DEFAULT_DEMO)
    demo.target_poses, demo.target_times = demo.target_poses[:60], demo.target_times[:60]
    demo.states, demo.actions = demo.states[:60], demo.actions[:60]
    return write_demo(tmp_path_factory.mktemp("demo") / "short.hdf5", demo)


def imitate_cmd(demo, out, *extra, every="0"):
    """imitate.py at 6 candidates per step, its checkpoint written after every push (``every``
    seconds apart; ``None``: imitate.py's default)."""
    every = () if every is None else ("--checkpoint-every", every)
    return [sys.executable, str(ROOT / "scripts" / "imitate.py"), "--demo", str(demo), "--out", str(out),
            "--samples", "6", "--seed", "4", "--no-progress", *every, *extra]


def checkpoint_step(checkpoint) -> int | None:
    """The next push of a checkpoint being written by another process (None: none yet)."""
    from robosuite_push.imitation import load_checkpoint

    try:
        return load_checkpoint(checkpoint).step if checkpoint.exists() else None
    except Exception:  # replaced while read
        return None


@pytest.mark.parametrize("sig, extra, demo, at", [
    (signal.SIGINT, (), None, 15),
    (signal.SIGTERM, ("--identify",), None, 15),
    (signal.SIGINT, ("--switch-faces",), ROOT / "demos" / "l_turn.hdf5", 95),
], ids=["sigint", "sigterm-identify", "sigint-switch-faces"])
def test_kill_and_resume_equals_uninterrupted(tmp_path, short_demo, sig, extra, demo, at):
    """With --identify the checkpoint also carries the identifier's window and its optimizer;
    on the L-turn, interrupted after the pusher changed face, it carries the face."""
    short_demo = demo or short_demo
    full = tmp_path / "full"
    subprocess.run(imitate_cmd(short_demo, full, *extra), check=True, capture_output=True, timeout=600)

    out = tmp_path / "interrupted"
    proc = subprocess.Popen(imitate_cmd(short_demo, out, *extra), stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)
    checkpoint = out / CHECKPOINT
    deadline = time.time() + 300
    while time.time() < deadline and proc.poll() is None and (checkpoint_step(checkpoint) or 0) < at:
        time.sleep(0.05)
    assert proc.poll() is None, "the run finished before it could be interrupted"
    os.kill(proc.pid, sig)
    _, stderr = proc.communicate(timeout=120)
    assert proc.returncode == 130, stderr
    assert "--resume" in stderr
    assert checkpoint.exists() and not (out / "result.hdf5").exists() and not (out / "metrics.json").exists()

    subprocess.run(imitate_cmd(short_demo, out, *extra, "--resume"), check=True, capture_output=True, timeout=600)
    assert not checkpoint.exists()
    a, b = read_demo(full / "result.hdf5"), read_demo(out / "result.hdf5")
    np.testing.assert_array_equal(a.states, b.states)
    np.testing.assert_array_equal(a.actions, b.actions)
    np.testing.assert_array_equal(a.datasets["push/f"], b.datasets["push/f"])
    np.testing.assert_array_equal(a.datasets["push/action_index"], b.datasets["push/action_index"])
    assert a.attrs["metrics"]["approach_stalls"] == b.attrs["metrics"]["approach_stalls"]
    if demo is not None:
        assert len(set(b.datasets["push/face_axis"][:at].tolist())) > 1  # the switch came before the interrupt


def test_resume_refuses_another_configuration(tmp_path):
    """Interrupted early in a long run (the default demo, 30 candidates per step), then resumed
    with another gap: refused."""
    out = tmp_path / "run"
    proc = subprocess.Popen(imitate_cmd(DEFAULT_DEMO, out, "--samples", "30"), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE)
    checkpoint = out / CHECKPOINT
    deadline = time.time() + 300
    while proc.poll() is None and time.time() < deadline and (checkpoint_step(checkpoint) or 0) < 3:
        time.sleep(0.05)
    assert proc.poll() is None, "the run finished before it could be interrupted"
    proc.send_signal(signal.SIGINT)
    proc.communicate(timeout=120)
    assert proc.returncode == 130 and checkpoint.exists()
    other = subprocess.run(imitate_cmd(DEFAULT_DEMO, out, "--samples", "30", "--resume", "--gap", "strong"),
                           capture_output=True, text=True, timeout=600)
    assert other.returncode == 2 and "checkpoint of another" in other.stderr


def test_an_interrupt_writes_the_progress_at_once(tmp_path):
    """At the default interval the checkpoint is written after the first push and then seconds
    apart; a SIGTERM in between writes the progress up to the last push at once, and resuming
    from it gives the uninterrupted result."""
    full = tmp_path / "full"
    subprocess.run(imitate_cmd(DEFAULT_DEMO, full, every=None), check=True, capture_output=True, timeout=600)
    out = tmp_path / "interrupted"
    proc = subprocess.Popen(imitate_cmd(DEFAULT_DEMO, out, every=None), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    checkpoint, deadline = out / CHECKPOINT, time.time() + 300
    while time.time() < deadline and proc.poll() is None and checkpoint_step(checkpoint) is None:
        time.sleep(0.02)
    first = checkpoint_step(checkpoint)
    time.sleep(1.0)  # pushes on, well inside the 5 s before the next write
    assert proc.poll() is None, "the run finished before it could be interrupted"
    assert checkpoint_step(checkpoint) == first == 1  # not rewritten after every push
    proc.send_signal(signal.SIGTERM)
    _, stderr = proc.communicate(timeout=120)
    assert proc.returncode == 130, stderr
    at = checkpoint_step(checkpoint)
    assert at is not None and at > first, (first, at)
    subprocess.run(imitate_cmd(DEFAULT_DEMO, out, "--resume", every=None), check=True, capture_output=True,
                   timeout=600)
    a, b = read_demo(full / "result.hdf5"), read_demo(out / "result.hdf5")
    np.testing.assert_array_equal(a.states, b.states)
    np.testing.assert_array_equal(a.actions, b.actions)
