"""The install's warm-up (``python -m robosuite_push.warmup``, run by ``make venv``) leaves a run
nothing to compile: in a new process, every numba kernel a run calls — the search's, with
identification, the planner's and the baseline's, and the video stage's — loads from numba's cache."""

from __future__ import annotations

import json
import subprocess
import sys

from tests.conftest import DEFAULT_DEMO, ROOT

#: A short run of each kind in one process, then every numba dispatcher of the loaded modules,
#: with the signatures it loaded from the cache and those it had to compile.
PROBE = f"""
import json, sys
sys.path.insert(0, {str(ROOT)!r})
import numba.core.registry
from robosuite_push.config import SceneConfig
from robosuite_push.demo.io import read_demo
from robosuite_push.demo.make import demo_from_video
from robosuite_push.imitation import ImitationConfig, imitate
from robosuite_push.search.identification import IdentificationConfig
from robosuite_push.search.methods import ConstantPush, PaperSearch
from robosuite_push.search.planner import PushPlanner

demo = read_demo({str(DEFAULT_DEMO)!r})
targets = demo.target_poses[:50]
config = ImitationConfig(seed=1, w_v=0.05, workers=2, identification=IdentificationConfig(window=4, every=2))
run = imitate(demo.env_info, targets, PaperSearch(samples=4), config, progress=False)
assert run.metrics["identification"]["history"], "no refit: the fit's kernels were not called"
imitate(demo.env_info, targets, ConstantPush(), ImitationConfig(seed=1), progress=False)
imitate(demo.env_info, targets[:20], PushPlanner(), ImitationConfig(seed=1), progress=False)
demo_from_video({str(ROOT / "demos" / "default.mp4")!r}, {str(ROOT / "demos" / "default_camera.json")!r}, SceneConfig())
stats = {{}}
for name, module in list(sys.modules.items()):
    if name.split(".")[0] in ("robosuite_push", "robosuite"):
        for attr, f in list(vars(module).items()):
            if isinstance(f, numba.core.registry.CPUDispatcher):
                s = f.stats
                stats[f"{{name}}.{{attr}}"] = {{"hits": sum(s.cache_hits.values()), "misses": sum(s.cache_misses.values())}}
print(json.dumps(stats))
"""


def test_after_the_warm_up_a_run_compiles_no_kernel():
    warm = subprocess.run([sys.executable, "-m", "robosuite_push.warmup"], cwd=ROOT, capture_output=True, text=True,
                          timeout=600)
    assert warm.returncode == 0, warm.stderr
    probe = subprocess.run([sys.executable, "-c", PROBE], cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert probe.returncode == 0, probe.stderr[-2000:]
    stats = json.loads(probe.stdout.strip().splitlines()[-1])
    compiled = {name: s["misses"] for name, s in stats.items() if s["misses"]}
    assert not compiled, f"compiled by the run, not cached by the warm-up: {compiled}"
    for kernel in ("search.fast_step._push_batch", "search.fast_step._control_steps", "vision.corners._refine",
                   "vision.corners._read_cells"):
        assert stats[f"robosuite_push.{kernel}"]["hits"] > 0, f"{kernel}: the run did not load it"
    assert any(s["hits"] for name, s in stats.items() if name.startswith("robosuite.")), "robosuite's kernels"
