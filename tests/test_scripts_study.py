"""scripts/study.py: its table reports what each run did, read from the runs' own metrics.json."""

from __future__ import annotations

import json
import subprocess
import sys

from tests.conftest import ROOT

L_TURN = ROOT / "demos" / "l_turn.hdf5"


def test_the_table_counts_face_switches_from_the_runs(tmp_path):
    out = tmp_path / "study"
    # the L-turn's second leg is sideways: paper re-contacts another face to follow it
    proc = subprocess.run([sys.executable, str(ROOT / "scripts" / "study.py"), "--demos", str(L_TURN),
                           "--methods", "paper", "--samples", "8", "--seeds", "0", "1", "--workers", "2",
                           "--out", str(out), "--name", "t"], capture_output=True, text=True, timeout=900)
    assert proc.returncode == 0, proc.stderr
    runs = [json.loads(p.read_text()) for p in sorted(out.glob("l_turn/*/metrics.json"))]
    assert len(runs) == 2 and all(m["face_switches"] >= 1 for m in runs)
    (row,) = json.loads((out / "t.json").read_text())
    assert row["face_switches_mean"] == sum(m["face_switches"] for m in runs) / 2
    header, _, line = (out / "t.md").read_text().splitlines()[:3]
    columns = [c.strip() for c in header.strip("|").split("|")]
    cells = [c.strip() for c in line.strip("|").split("|")]
    assert len(cells) == len(columns)
    assert float(cells[columns.index("face switches")]) == round(row["face_switches_mean"], 1)
    assert float(cells[columns.index("infeasible steps")]) == round(row["infeasible_steps_mean"], 1)
    count = sum(m["face_switches"] for m in runs)
    assert row["recontact_motion_mm_mean"] == sum(m["recontact_motion_mm_mean"] * m["face_switches"] for m in runs) / count
    assert cells[columns.index("re-contact motion, mean / max (mm)")] == "{:.2f} / {:.2f}".format(
        row["recontact_motion_mm_mean"], max(m["recontact_motion_mm_max"] for m in runs))
