# Two commands on a fresh machine:
#   make demo   set up .venv and imitate the shipped default demo (and the baseline beside it)
#   make test   set up .venv and run the test suite
VENV ?= .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed

.PHONY: venv demo test benchmark clean

venv: $(STAMP)

$(STAMP): setup.py constraints.txt
	python3 -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -c constraints.txt -e ".[test,video,ray]"
	@# robosuite depends on opencv-python, we on opencv-python-headless: both are installed at
	@# the same version (constraints.txt) and the headless build goes in last, so cv2 is headless.
	$(PY) -m pip install -q --force-reinstall --no-deps -c constraints.txt opencv-python-headless
	$(PY) -c "import cv2, sys; sys.exit('cv2 is not the headless build' if 'NONE' not in cv2.getBuildInformation().split('GUI:')[1].split()[0] else 0)"
	@# robosuite warns at every import until it has a private macro file.
	$(PY) -c "import pathlib, shutil, robosuite as r; d = pathlib.Path(r.__file__).parent; p = d / 'macros_private.py'; p.exists() or shutil.copy(d / 'macros.py', p)" 2>/dev/null
	@# numba compiles the search's and the vision's kernels at their first call (~11 s): now,
	@# into its cache, so the first run is as fast as the next (robosuite_push/warmup.py).
	$(PY) -m robosuite_push.warmup
	@# the package's bytecode, once: with PYTHONDONTWRITEBYTECODE set (as on these machines) every
	@# run would compile it again (≈ 0.1 s of each run's start).
	$(PY) -m compileall -q robosuite_push > /dev/null
	touch $(STAMP)

demo: $(STAMP)
	$(PY) scripts/imitate.py --baseline --force

test: $(STAMP)
	$(PY) -m pytest -q tests

benchmark: $(STAMP)
	$(VENV)/bin/pip install -q -e ".[benchmark]"
	$(PY) scripts/benchmark.py --json bench.json --batch 8

clean:
	rm -rf $(VENV) out .pytest_cache
