"""stale_result: a finished result that this code would not make for the same settings is caught.

A study or a batch reuses a finished folder by its name. When a default changes (what ``auto``
resolves to, a planner's horizon), the name and the settings stay the same while the run would
not: the configuration the result records says so. One real run (the default demo cut to 10
steps, 4 sequences per step) is made once and its record edited as an older version's would be.
"""

from __future__ import annotations

import dataclasses
import json
import shutil
import subprocess
import sys

import h5py
import pytest

from robosuite_push.batch import make_job, plan
from robosuite_push.demo.io import read_demo, write_demo
from robosuite_push.errors import InputError
from robosuite_push.run import JobSettings, first_difference, run_job, stale_result
from tests.conftest import DEFAULT_DEMO, ROOT

SETTINGS = JobSettings(samples=4)


@pytest.fixture(scope="module")
def finished(tmp_path_factory):
    """(demo, folder) of one finished run of SETTINGS (auto → mpc)."""
    demo = read_demo(DEFAULT_DEMO)
    short = dataclasses.replace(demo, target_times=demo.target_times[:11], target_poses=demo.target_poses[:11])
    root = tmp_path_factory.mktemp("stale")
    path = write_demo(root / "tiny.hdf5", short)
    folder = root / "tiny" / "auto_n4_h1_s0"  # the folder study.py gives it
    folder.parent.mkdir()
    run_job(path, SETTINGS, folder)
    return path, folder


def copy_with(folder, dest, edit):
    """A copy of the finished ``folder`` at ``dest`` whose recorded search configuration is
    ``edit``-ed in place (as a run of other code would have recorded it)."""
    shutil.copytree(folder, dest)
    with h5py.File(dest / "result.hdf5", "r+") as f:
        group = f["data/demo_1"]
        config = json.loads(group.attrs["search_config"])
        edit(config)
        group.attrs["search_config"] = json.dumps(config)
    return dest


def test_a_result_of_the_same_settings_is_current(finished):
    _, folder = finished
    assert stale_result(folder, SETTINGS) is None
    assert stale_result(folder, dataclasses.replace(SETTINGS, workers=2)) is None  # results do not depend on it


def test_other_settings_are_named(finished):
    _, folder = finished
    assert stale_result(folder, JobSettings(samples=8)) == "method.samples 4 there, 8 now"
    assert stale_result(folder, JobSettings(samples=4, method="paper")) == "method.name 'mpc' there, 'paper' now"
    assert stale_result(folder, JobSettings(samples=4, switch_lookahead=3)) == \
        "imitation.face_switching.lookahead 1 there, 3 now"


def test_a_default_that_changed_is_caught(finished, tmp_path):
    """The folder of d96dc1a's default: the same settings, its planner 10 steps long."""
    old = copy_with(finished[1], tmp_path / "old", lambda c: c["method"].update(horizon=10))
    assert stale_result(old, SETTINGS) == "method.horizon 10 there, 3 now"
    assert stale_result(old, dataclasses.replace(SETTINGS, mpc_horizon=10)) is None


def test_a_result_from_before_the_re_contact_place_is_caught(finished, tmp_path):
    """Before stop 37 a re-contact landed at the face's centre and the record had no place_gain:
    such a result is gain 0's, not today's."""
    old = copy_with(finished[1], tmp_path / "old", lambda c: c["imitation"]["face_switching"].pop("place_gain"))
    assert stale_result(old, SETTINGS) == "imitation.face_switching.place_gain 0.0 there, 0.7 now"
    assert stale_result(old, dataclasses.replace(SETTINGS, switch_place_gain=0.0)) is None


def test_a_result_from_before_the_planned_back_off_is_caught(finished, tmp_path):
    """Before stop 38 the push before a face switch was planned as a ride and the record had no
    plan_backoff: such a result is ``--no-mpc-backoff``'s, not today's."""
    old = copy_with(finished[1], tmp_path / "old", lambda c: c["method"].pop("plan_backoff"))
    assert stale_result(old, SETTINGS) == "method.plan_backoff False there, True now"
    assert stale_result(old, dataclasses.replace(SETTINGS, mpc_backoff=False)) is None


def test_a_result_from_before_the_contact_cost_is_caught(finished, tmp_path):
    """Before stop 40 a sequence paid nothing for where its rod ended on the face and the record
    had no w_contact: such a result is ``--mpc-contact-weight 0``'s, not today's."""
    old = copy_with(finished[1], tmp_path / "old", lambda c: c["method"].pop("w_contact"))
    assert stale_result(old, SETTINGS) == "method.w_contact 0.0 there, 0.3 now"
    assert stale_result(old, dataclasses.replace(SETTINGS, mpc_contact=0.0)) is None


def test_a_result_from_before_the_way_round_is_caught(finished, tmp_path):
    """Before stop 41 every re-contact went over the box and the record had no go_round: such
    a result is ``--no-switch-round``'s, not today's."""
    old = copy_with(finished[1], tmp_path / "old", lambda c: c["imitation"]["face_switching"].pop("go_round"))
    assert stale_result(old, SETTINGS) == "imitation.face_switching.go_round False there, True now"
    assert stale_result(old, dataclasses.replace(SETTINGS, switch_round=False)) is None


def test_a_result_from_before_the_end_s_reach_rule_is_caught(finished, tmp_path):
    """Until stop 42 the face could change to any face at the path's final rest and the record had no at_end:
    such a result is ``--switch-at-end``'s, not today's."""
    old = copy_with(finished[1], tmp_path / "old", lambda c: c["imitation"]["face_switching"].pop("at_end"))
    assert stale_result(old, SETTINGS) == "imitation.face_switching.at_end True there, False now"
    assert stale_result(old, dataclasses.replace(SETTINGS, switch_at_end=True)) is None


def test_a_result_from_before_the_end_s_radius_is_caught(finished, tmp_path):
    """Until stop 43 the path's end began at its final rest and the record had no end_radius:
    such a result is ``--switch-end-radius 0``'s, not today's."""
    old = copy_with(finished[1], tmp_path / "old", lambda c: c["imitation"]["face_switching"].pop("end_radius"))
    assert stale_result(old, SETTINGS) == "imitation.face_switching.end_radius 0.0 there, 0.01 now"
    assert stale_result(old, dataclasses.replace(SETTINGS, switch_end_radius=0.0)) is None


def test_a_tip_the_gap_left_alone_is_caught(finished, tmp_path):
    """Before stop 33 the gap did not perturb a rod tip's friction: such a run is not today's."""
    path, _ = finished
    tipped = dataclasses.replace(SETTINGS, pusher_friction=0.2)
    folder = tmp_path / "tiny" / "auto_n4_h1_mu0.2_s0"
    folder.parent.mkdir()
    run_job(path, tipped, folder)
    assert stale_result(folder, tipped) is None
    with h5py.File(folder / "result.hdf5", "r+") as f:
        group = f["data/demo_1"]
        dynamics = json.loads(group.attrs["execution_dynamics"])
        del dynamics["drawn"]["rod_friction"]
        group.attrs["execution_dynamics"] = json.dumps(dynamics)
    assert stale_result(folder, tipped) == "execution_dynamics: the gap that made it did not draw rod_friction"


def test_a_result_whose_gap_drew_less_than_todays_is_caught(finished, tmp_path):
    """The rule is the gap's own list of what it draws, not a case per parameter."""
    folder = copy_with(finished[1], tmp_path / "older", lambda c: None)
    with h5py.File(folder / "result.hdf5", "r+") as f:
        group = f["data/demo_1"]
        dynamics = json.loads(group.attrs["execution_dynamics"])
        del dynamics["drawn"]["table_friction"], dynamics["drawn"]["box_mass"]
        group.attrs["execution_dynamics"] = json.dumps(dynamics)
    assert stale_result(folder, SETTINGS) == "execution_dynamics: the gap that made it did not draw box_mass, table_friction"


def test_fields_only_one_side_has_are_not_judged(finished, tmp_path):
    """A result from before a field existed (or after one was dropped) is judged on the rest."""
    def edit(config):
        del config["method"]["start_depth"]
        config["imitation"]["a_later_field"] = 1
    assert stale_result(copy_with(finished[1], tmp_path / "older", edit), SETTINGS) is None


def test_nothing_to_judge_by_is_not_stale(tmp_path):
    assert stale_result(tmp_path, SETTINGS) is None  # no result.hdf5
    (tmp_path / "result.hdf5").write_bytes(b"not hdf5")
    assert stale_result(tmp_path, SETTINGS) is None


def test_the_first_difference_is_found_in_order():
    there = {"a": 1, "b": {"c": [1, 2], "workers": 1}, "d": {"e": 1}}
    assert first_difference(there, {"a": 1, "b": {"c": [1, 2], "workers": 2}, "d": {"e": 1}}, "") is None
    assert first_difference(there, {"a": 1, "b": {"c": [1, 3]}, "d": {"e": 2}}, "") == "b.c [1, 2] there, [1, 3] now"
    assert first_difference(there, {"d": None}, "x") == "x.d {…} there, None now"


def test_a_batch_refuses_to_reuse_it(finished, tmp_path):
    demo, folder = finished
    job = make_job(demo, SETTINGS)
    copy_with(folder, tmp_path / "out" / job.folder, lambda c: c["method"].update(horizon=10))
    with pytest.raises(InputError, match=r"auto_s0: holds a finished result of another search configuration "
                                         r"\(method.horizon 10 there, 3 now\); use --force"):
        plan([job], tmp_path / "out")
    assert plan([job], tmp_path / "out", force=True) == ([job], [])


def test_a_study_stops_before_any_work(finished, tmp_path):
    """Exit 2 and one line naming the folder and the field; nothing run, no table written."""
    demo, folder = finished
    out = tmp_path / "study"
    shutil.copy(demo, tmp_path / "tiny.hdf5")
    copy_with(folder, out / "tiny" / "auto_n4_h1_s0", lambda c: c["method"].update(horizon=10))
    before = {p: p.stat().st_mtime_ns for p in out.rglob("*")}
    command = [sys.executable, str(ROOT / "scripts" / "study.py"), "--demos", str(tmp_path / "tiny.hdf5"),
               "--methods", "auto", "--samples", "4", "--seeds", "0", "1", "--out", str(out), "--name", "t"]
    proc = subprocess.run(command, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 2, proc.stderr
    (line,) = proc.stderr.strip().splitlines()
    assert "auto_n4_h1_s0: holds a result of another search configuration (method.horizon 10 there, 3 now)" in line
    assert {p: p.stat().st_mtime_ns for p in out.rglob("*")} == before  # seed 1 not run, no t.md
