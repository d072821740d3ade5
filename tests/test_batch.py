"""Batch imitation (robosuite_push.batch, scripts/batch_imitate.py): job lists, resuming, failures,
and a two-node Ray cluster on this machine giving the same results as the jobs run serially.

The Ray tests need the ``ray`` extra and skip without it. Jobs are short: the default demo cut
to 15 steps, 4 candidates per step.
"""

from __future__ import annotations

import dataclasses
import json
import os
import signal
import subprocess
import sys
import threading

# Before ray is first imported: its nodes here use 127.0.0.1, not the machine's routable address.
os.environ.setdefault("RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER", "0")

import h5py  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

from robosuite_push.batch import (  # noqa: E402
    JobRunner, cross_product, import_ray, is_finished, make_job, plan, read_jobs, run_batch,
)
from robosuite_push.demo.io import read_demo, write_demo  # noqa: E402
from robosuite_push.errors import InputError  # noqa: E402
from robosuite_push.run import JobSettings, run_job  # noqa: E402
from robosuite_push.search.mpc import RideMPC  # noqa: E402
from tests.conftest import DEFAULT_DEMO, ROOT  # noqa: E402

STEPS = 15
SAMPLES = 4


@pytest.fixture(scope="module")
def tiny_demo(tmp_path_factory):
    """The default demo's first STEPS pushes (a ≈1 s job)."""
    demo = read_demo(DEFAULT_DEMO)
    short = dataclasses.replace(demo, target_times=demo.target_times[: STEPS + 1],
                                target_poses=demo.target_poses[: STEPS + 1])
    return write_demo(tmp_path_factory.mktemp("demo") / "tiny.hdf5", short)


def tiny_jobs(demo):
    return cross_product([demo], ["paper", "cma"], [0, 1], samples=SAMPLES)


@pytest.fixture(scope="module")
def reference(tiny_demo, tmp_path_factory):
    """The tiny jobs run serially with run_job, without Ray: folder -> (states, actions)."""
    out = tmp_path_factory.mktemp("serial")
    for job in tiny_jobs(tiny_demo):
        (out / job.folder).parent.mkdir(parents=True, exist_ok=True)
        run_job(job.demo, job.settings, out / job.folder)
    return {job.folder: arrays(out / job.folder) for job in tiny_jobs(tiny_demo)}


def arrays(folder):
    with h5py.File(folder / "result.hdf5", "r") as f:
        return f["data/demo_1/states"][()], f["data/demo_1/actions"][()]


def assert_same_as_reference(out, folder, reference):
    states, actions = arrays(out / folder)
    ref_states, ref_actions = reference[folder]
    assert np.array_equal(states, ref_states), folder
    assert np.array_equal(actions, ref_actions), folder


# ---- job lists -------------------------------------------------------------------------------


def test_cross_product_folders(tiny_demo):
    jobs = tiny_jobs(tiny_demo)
    assert [j.folder for j in jobs] == ["tiny/paper_s0", "tiny/paper_s1", "tiny/cma_s0", "tiny/cma_s1"]
    assert all(j.demo.is_absolute() and j.settings.samples == SAMPLES for j in jobs)
    with pytest.raises(InputError, match="both write tiny/paper_s0"):
        cross_product([tiny_demo], ["paper"], [0, 0])
    with pytest.raises(InputError, match="nope.hdf5: demo file not found"):
        cross_product([tiny_demo.parent / "nope.hdf5"], ["paper"], [0])
    with pytest.raises(InputError, match="--method: unknown method"):
        cross_product([tiny_demo], ["nope"], [0])


def test_read_jobs_json(tiny_demo, tmp_path):
    path = tmp_path / "jobs.json"
    path.write_text(json.dumps({
        "defaults": {"samples": 8, "gap": "strong"},
        "jobs": [{"demo": str(tiny_demo), "method": ["paper", "cem"], "seed": [0, 1, 2]},
                 {"demo": os.path.relpath(tiny_demo, tmp_path), "seed": 5, "samples": 60, "out": "long/one"}],
    }))
    jobs = read_jobs(path, {"horizon": 2, "gap": "none"})
    assert len(jobs) == 7
    assert jobs[0].folder == "tiny/paper_s0" and jobs[5].folder == "tiny/cem_s2"
    assert {j.settings.samples for j in jobs[:6]} == {8}
    assert all(j.settings.horizon == 2 and j.settings.gap == "none" for j in jobs)  # command line over file defaults
    last = jobs[6]
    assert last.folder == "long/one" and last.settings.samples == 60 and last.settings.seed == 5
    assert last.demo == tiny_demo.resolve()  # relative to the job file's folder


@pytest.mark.parametrize("key, value, field, rule", [("switch_round", False, "go_round", False),
                                                     ("switch_at_end", True, "at_end", True),
                                                     ("switch_end_radius", 25.0, "end_radius", 0.025)])
def test_read_jobs_takes_the_face_switch_s_options(tiny_demo, tmp_path, key, value, field, rule):
    path = tmp_path / "jobs.json"
    path.write_text(json.dumps([{"demo": str(tiny_demo), key: value}, {"demo": str(tiny_demo), "out": "b"}]))
    first, second = (job.settings for job in read_jobs(path))
    assert getattr(first, key) == value and type(getattr(first, key)) is type(value) and getattr(second, key) is None
    switching = first.imitation_config("mpc").face_switching
    assert getattr(switching, field) == rule and type(getattr(switching, field)) is type(rule)


def test_read_jobs_takes_the_planner_s_options(tiny_demo, tmp_path):
    path = tmp_path / "jobs.json"
    path.write_text(json.dumps([{"demo": str(tiny_demo), "mpc_backoff": False, "mpc_decay": 0.7, "mpc_contact": 0}]))
    settings = read_jobs(path)[0].settings
    assert settings.mpc_backoff is False and settings.mpc_decay == 0.7 and settings.mpc_contact == 0.0
    assert settings.search()[0] == RideMPC(decay=0.7, plan_backoff=False, w_contact=0.0)


def test_read_jobs_yaml(tiny_demo, tmp_path):
    pytest.importorskip("yaml")
    path = tmp_path / "jobs.yaml"
    path.write_text(f"- {{demo: {tiny_demo}, method: cma, seed: [3, 4], w_l: 50, pusher_friction: 0.1}}\n")
    jobs = read_jobs(path)
    assert [j.folder for j in jobs] == ["tiny/cma_s3", "tiny/cma_s4"]
    assert jobs[0].settings.w_l == 50.0 and jobs[0].settings.pusher_friction == 0.1


@pytest.mark.parametrize("content, needle", [
    (None, "jobs.json: job file not found"),
    ("{not json", "not valid JSON"),
    ('{"jobs": []}', "non-empty list 'jobs'"),
    ('[{"method": "paper"}]', "job 1: expected a mapping with at least 'demo'"),
    ('[{"demo": "DEMO", "sample": 4}]', "job 1: unknown key 'sample'"),
    ('[{"demo": "DEMO", "samples": "4"}]', "job 1: samples must be int"),
    ('[{"demo": "DEMO", "identify": 1}]', "job 1: identify must be bool"),
    ('[{"demo": "DEMO", "pusher_friction": "low"}]', "job 1: pusher_friction must be float"),
    ('[{"demo": "DEMO", "mpc_backoff": "no"}]', "job 1: mpc_backoff must be bool"),
    ('[{"demo": "DEMO", "switch_round": "yes"}]', "job 1: switch_round must be bool"),
    ('[{"demo": "DEMO", "switch_at_end": 0}]', "job 1: switch_at_end must be bool"),
    ('[{"demo": "DEMO", "method": "nope"}]', "job 1: --method: unknown method"),
    ('[{"demo": "DEMO", "seed": [0, 1], "out": "x"}]', "'out' must be one folder"),
    ('[{"demo": "DEMO", "out": "../x"}]', "must be a relative folder"),
    ('[{"demo": "DEMO"}, {"demo": "DEMO"}]', "jobs 1 and 2 both write tiny/auto_s0/"),  # the default method
    ('{"jobs": [{"demo": "DEMO"}], "default": {}}', "unknown top-level key 'default'"),
])
def test_read_jobs_errors(tiny_demo, tmp_path, content, needle):
    path = tmp_path / "jobs.json"
    if content is not None:
        path.write_text(content.replace("DEMO", str(tiny_demo)))
    with pytest.raises(InputError) as err:
        read_jobs(path)
    assert needle in str(err.value) and "\n" not in str(err.value)


def test_ray_missing_is_one_line(monkeypatch):
    monkeypatch.setitem(sys.modules, "ray", None)  # import ray -> ImportError
    with pytest.raises(InputError, match=r"Ray is not installed: pip install '\.\[ray\]'"):
        import_ray()


# ---- serial, and the script --------------------------------------------------------------------


def run_script(*args, cwd=None):
    env = {**os.environ, "MUJOCO_GL": "egl", "OPENBLAS_NUM_THREADS": "1"}
    return subprocess.run([sys.executable, str(ROOT / "scripts" / "batch_imitate.py"), *map(str, args)],
                          capture_output=True, text=True, env=env, timeout=300, cwd=cwd)


def test_script_serial_failure_and_resume(tiny_demo, reference, tmp_path):
    """--serial: a job that fails while running (a file where its folder should be) fails alone
    (exit 1, its error reported); a rerun redoes only it. (A bad demo is an input error, found
    before any job starts: tests/test_bad_inputs.py.)"""
    jobs = tmp_path / "jobs.json"
    jobs.write_text(json.dumps({"defaults": {"samples": SAMPLES, "method": "paper"},
                                "jobs": [{"demo": str(tiny_demo), "seed": 0},
                                         {"demo": str(tiny_demo), "seed": 1, "out": "blocked"}]}))
    out = tmp_path / "out"
    out.mkdir()
    (out / "blocked").write_text("in the way\n")
    proc = run_script("--jobs", jobs, "--out", out, "--serial", "--no-progress")
    assert proc.returncode == 1, proc.stderr
    assert "failed: " in proc.stderr and "blocked: not a folder" in proc.stderr
    assert "1 done, 0 already finished, 1 failed" in proc.stdout
    assert is_finished(out / "tiny/paper_s0") and not is_finished(out / "blocked")
    assert_same_as_reference(out, "tiny/paper_s0", reference)
    summary = json.loads((out / "batch.json").read_text())
    assert [j["status"] for j in summary["jobs"]] == ["done", "failed"]

    proc = run_script("--jobs", jobs, "--out", out, "--serial", "--no-progress", "--list")
    assert proc.returncode == 0 and "finished" in proc.stdout and "1 to run" in proc.stdout
    (out / "blocked").unlink()  # fixed: the rerun runs only this one
    proc = run_script("--jobs", jobs, "--out", out, "--serial", "--no-progress")
    assert proc.returncode == 0, proc.stderr
    assert "1 done, 1 already finished, 0 failed" in proc.stdout
    assert_same_as_reference(out, "tiny/paper_s0", reference)
    assert is_finished(out / "blocked")


def test_script_errors(tmp_path):
    (tmp_path / "j.json").write_text("[]")
    proc = run_script("--jobs", tmp_path / "j.json", "--seed", "1")
    assert proc.returncode == 2 and "either a job file or --demo" in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1


# ---- Ray ---------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def cluster():
    """A two-node Ray cluster on this machine, one CPU per node."""
    pytest.importorskip("ray")
    from ray.cluster_utils import Cluster

    node = {"num_cpus": 1, "object_store_memory": 100 * 1024**2, "include_dashboard": False}
    c = Cluster(initialize_head=True, head_node_args=node)
    c.add_node(**node)
    c.wait_for_nodes()
    yield c
    c.shutdown()


def test_cluster_batch_equals_serial(cluster, tiny_demo, reference, tmp_path):
    """Four jobs and a failing one on two nodes: same states and actions as run serially."""
    jobs = tiny_jobs(tiny_demo) + [make_job(tiny_demo, JobSettings(samples=SAMPLES, seed=9), folder="blocked")]
    out = tmp_path / "out"
    out.mkdir()
    (out / "blocked").write_text("in the way\n")  # the job fails in its worker
    report = run_batch(jobs, out, address=cluster.address, progress=False)
    assert [o.status for o in report.outcomes] == ["done"] * 4 + ["failed"]
    assert "not a folder" in report.failed[0].error
    assert report.workers == 2 and len(report.nodes) == 2  # one runner on each node
    for job in jobs[:4]:
        assert_same_as_reference(out, job.folder, reference)

    again = run_batch(jobs, out, address=cluster.address, progress=False)
    assert len(again.skipped) == 4 and len(again.failed) == 1
    with pytest.raises(InputError, match="other settings \\(samples 4 there, 8 now\\)"):
        plan(cross_product([tiny_demo], ["paper"], [0], samples=8), out)


def test_cluster_killed_worker_loses_nothing_else(cluster, tiny_demo, reference, tmp_path):
    """SIGKILL the worker of the second job mid-run: the others finish; a rerun redoes only it."""
    jobs = tiny_jobs(tiny_demo)
    out = tmp_path / "out"
    victim = jobs[1]

    def on_start(job, info):
        if job == victim:
            threading.Timer(0.5, os.kill, (info["pid"], signal.SIGKILL)).start()

    report = run_batch(jobs, out, address=cluster.address, progress=False, on_start=on_start)
    status = {o.job.folder: o.status for o in report.outcomes}
    assert status == {j.folder: "failed" if j == victim else "done" for j in jobs}
    assert "worker died" in report.failed[0].error
    assert not is_finished(out / victim.folder)
    for job in jobs:
        if job != victim:
            assert_same_as_reference(out, job.folder, reference)

    rerun = run_batch(jobs, out, address=cluster.address, progress=False)
    assert [o.job.folder for o in rerun.done] == [victim.folder]
    assert len(rerun.skipped) == 3
    for job in jobs:
        assert_same_as_reference(out, job.folder, reference)


def test_script_local_ray(tiny_demo, reference, tmp_path):
    """The script's own local Ray (no --address): two jobs, then a rerun that runs nothing."""
    pytest.importorskip("ray")
    out = tmp_path / "out"
    args = ("--demo", tiny_demo, "--method", "paper", "--seed", "0", "1", "--samples", SAMPLES, "--out", out)
    proc = run_script(*args, "--ray-workers", "2", "--no-progress")
    assert proc.returncode == 0, proc.stderr
    assert "2 done, 0 already finished, 0 failed" in proc.stdout and "with 2 workers" in proc.stdout
    for folder in ("tiny/paper_s0", "tiny/paper_s1"):
        assert_same_as_reference(out, folder, reference)
    proc = run_script(*args)
    assert proc.returncode == 0 and "0 done, 2 already finished" in proc.stdout


def test_runner_reports_errors_instead_of_raising(tiny_demo, tmp_path):
    with pytest.raises(InputError, match="does not exist"):
        run_batch(tiny_jobs(tiny_demo), tmp_path / "no" / "such" / "out", serial=True)
    runner = JobRunner()
    result = runner.run(str(tmp_path / "missing.hdf5"), JobSettings(), str(tmp_path / "o"))
    assert not result["ok"] and "demo file not found" in result["error"]
    result = runner.run(str(tiny_demo), JobSettings(samples=SAMPLES), str(tmp_path / "no" / "o"))
    assert result["ok"] and is_finished(tmp_path / "no" / "o")


def test_a_finished_result_is_judged_by_its_settings_but_not_its_workers(tmp_path):
    """The settings a result's metrics.json records are compared field by field; ``workers``
    changes no result, so a finished run is reused whatever it was run with."""
    from robosuite_push.batch import _settings_mismatch

    (tmp_path / "metrics.json").write_text(json.dumps({"settings": dataclasses.asdict(JobSettings(samples=4))}))
    assert _settings_mismatch(tmp_path, JobSettings(samples=4, workers=2)) is None
    assert _settings_mismatch(tmp_path, JobSettings(samples=8)) == "samples 4 there, 8 now"
    assert _settings_mismatch(tmp_path, JobSettings(samples=4, pusher_friction=0.2)) == \
        "pusher_friction None there, 0.2 now"
