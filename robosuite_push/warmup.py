"""Compile every numba kernel a run uses into numba's on-disk cache, once, at install time.

The search's compiled control step (:mod:`robosuite_push.search.fast_step`), the tag corners'
kernels (:mod:`robosuite_push.vision.corners`) and robosuite's own jitted controller maths are
``@numba.njit(cache=True)``: compiled at their first call, then loaded from ``__pycache__``
beside their source. Without this step the first run on a fresh install waits ≈ 11 s at its
first push while they compile. ``make venv`` runs ``python -m robosuite_push.warmup``.

Each kernel is called through the very code a run calls it with (the evaluator's batch, the
stepper's control steps, robosuite's ``env.step``, the corner refinement on a uint8 frame), so
the cached signatures are the run's: numba keys a cache entry by the argument types and, since
0.58, its index by a hash of the source file's contents (not its timestamp), so the cache holds
for every later process on this install until the source changes. ``loaded`` in the report
says which kernels were already cached. It also builds matplotlib's font list, which its first
import otherwise builds (the result's plot).
"""

from __future__ import annotations

import os
import sys
import time

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")


def entry_kernels() -> dict:
    """The numba dispatchers that Python code calls directly, by name (the kernels they call are
    compiled into them). robosuite's jitted functions are found in its modules."""
    import numba.core.registry

    from robosuite_push.search import fast_step
    from robosuite_push.vision import corners

    ours = {f"fast_step.{name}": getattr(fast_step, name) for name in ("_control_steps", "_push_batch", "_substep_ctrl")}
    ours.update({f"corners.{name}": getattr(corners, name) for name in ("_refine", "_read_cells")})
    return {**ours, **{name: f for name, f in robosuite_kernels().items()
                       if isinstance(f, numba.core.registry.CPUDispatcher)}}


def robosuite_kernels() -> dict:
    """robosuite's jitted functions (its ``jit_decorator``) in the modules a run imports."""
    import numba.core.registry

    import robosuite.utils.control_utils as control_utils
    import robosuite.utils.transform_utils as transform_utils

    return {f"robosuite.{module.__name__.rsplit('.', 1)[-1]}.{name}": f
            for module in (control_utils, transform_utils) for name, f in vars(module).items()
            if isinstance(f, numba.core.registry.CPUDispatcher)}


def _warm_search() -> None:
    """A pushing state, then the evaluator's batch, single, multi-step (the planner's) and Python-loop
    control steps."""
    import numpy as np

    from robosuite_push.control.ik import Push, face_frame, push_action
    from robosuite_push.env.cloning import StateCloningWrapper
    from robosuite_push.search.evaluate import SerialEvaluator
    from robosuite_push.search.fast_step import FastStepper, pushing_state

    env, snapshot, geometry = pushing_state(pushes=2)  # robosuite's env.step: its OSC's kernels
    evaluator = SerialEvaluator(StateCloningWrapper(env), geometry, w_l=100.0, w_v=0.05)
    centre, normal, _ = face_frame(env.box_pose, 2, env.scene.box_size)
    pushes = [Push(f, centre, normal) for f in (5.0, 10.0)]
    targets = np.tile(env.box_pose, (2, 1))
    evaluator.evaluate(snapshot, pushes, targets[:1], np.zeros((1, 3)))  # _push_batch
    evaluator.restore(snapshot)
    action = push_action(env, pushes[0], geometry)
    evaluator.predict(snapshot, action)  # _control_steps
    evaluator.simulate(snapshot, pushes, paths=np.tile(action[:3], (1, 2, 1)), horizon=2)  # the planner's
    python_loop = FastStepper.from_env(env, loop="python")
    python_loop.restore(snapshot)
    python_loop.step(action)  # _substep_ctrl


def _warm_vision() -> None:
    """The corner refinement and the code reading on a synthetic uint8 frame with one square."""
    import numpy as np

    from robosuite_push.vision.corners import read_code, refine_quad

    gray = np.full((160, 160), 230, dtype=np.uint8)
    gray[40:120, 40:120] = 20
    quad = np.array([[40.0, 40.0], [120.0, 40.0], [120.0, 120.0], [40.0, 120.0]])
    refine_quad(gray, quad)
    read_code(gray, quad)


def warm() -> dict[str, str]:
    """Call every kernel once; returns, per entry kernel, ``loaded`` (from the cache),
    ``compiled`` (now, and written to the cache) or ``unused``."""
    _warm_search()
    _warm_vision()
    import matplotlib.font_manager  # noqa: F401  (builds the font list on a first import)

    report = {}
    for name, kernel in entry_kernels().items():
        stats = kernel.stats
        report[name] = "compiled" if stats.cache_misses else "loaded" if stats.cache_hits else "unused"
    return report


def main() -> int:
    start = time.perf_counter()
    report = warm()
    counts = {state: sum(v == state for v in report.values()) for state in ("compiled", "loaded", "unused")}
    print(f"numba kernels: {counts['compiled']} compiled into the cache, {counts['loaded']} already cached "
          f"({time.perf_counter() - start:.1f} s)")
    return 0


if __name__ == "__main__":  # python -m robosuite_push.warmup
    sys.exit(main())
