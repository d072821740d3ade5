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


def imitate_cmd(demo, out, *extra):
    return [sys.executable, str(ROOT / "scripts" / "imitate.py"), "--demo", str(demo), "--out", str(out),
            "--samples", "6", "--seed", "4", "--no-progress", *extra]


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
    while time.time() < deadline and proc.poll() is None:
        if checkpoint.exists():
            from robosuite_push.imitation import load_checkpoint

            try:
                if load_checkpoint(checkpoint).step >= at:
                    break
            except Exception:
                pass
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
    if demo is not None:
        assert len(set(b.datasets["push/face_axis"][:at].tolist())) > 1  # the switch came before the interrupt


def test_resume_refuses_another_configuration(tmp_path):
    """Interrupted early in a long run (the default demo, 30 candidates per step), then resumed
    with another gap: refused."""
    from robosuite_push.imitation import load_checkpoint

    out = tmp_path / "run"
    proc = subprocess.Popen(imitate_cmd(DEFAULT_DEMO, out, "--samples", "30"), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE)
    checkpoint = out / CHECKPOINT
    deadline = time.time() + 300
    while proc.poll() is None and time.time() < deadline:
        try:
            if checkpoint.exists() and load_checkpoint(checkpoint).step >= 3:
                break
        except Exception:
            pass
        time.sleep(0.05)
    assert proc.poll() is None, "the run finished before it could be interrupted"
    proc.send_signal(signal.SIGINT)
    proc.communicate(timeout=120)
    assert proc.returncode == 130 and checkpoint.exists()
    other = subprocess.run(imitate_cmd(DEFAULT_DEMO, out, "--samples", "30", "--resume", "--gap", "strong"),
                           capture_output=True, text=True, timeout=600)
    assert other.returncode == 2 and "checkpoint of another" in other.stderr
