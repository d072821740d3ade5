"""One imitation job, as ``scripts/imitate.py`` runs it: read a demo, imitate it, write the
result folder. Batch tools call :func:`run_job` directly.

A job's folder gets ``result.hdf5`` (the executed run as a replayable robosuite-style demo),
``metrics.json`` and ``trajectory.png``; each is written whole or not at all, and the folder
only once the run has finished.
"""

from __future__ import annotations

import dataclasses
import json
import math
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import h5py

from robosuite_push.config import GapConfig
from robosuite_push.control.faces import FaceSwitching
from robosuite_push.demo.io import Demo, read_demo, write_demo
from robosuite_push.env.execution import make_execution_env, perturbed_parameters
from robosuite_push.env.factory import unwrap
from robosuite_push.env.model_xml import execution_model_xml
from robosuite_push.errors import InputError
from robosuite_push.imitation import ImitationConfig, ImitationResult, config_dict, imitate
from robosuite_push.outputs.checkpoint import CHECKPOINT_EVERY_S
from robosuite_push.outputs.files import write_json
from robosuite_push.outputs.plots import PlotProcess, plot_trajectory
from robosuite_push.outputs.result import result_demo
from robosuite_push.phases import PhaseTimer
from robosuite_push.search.identification import IdentificationConfig
from robosuite_push.cli import METHOD_NAMES
from robosuite_push.search.methods import ConstantPush, Method, make_method

OUTPUT_FILES = ("result.hdf5", "metrics.json", "trajectory.png")
#: Progress of a running job, in its folder (removed when the outputs are written): plain data in
#: HDF5 (:mod:`robosuite_push.outputs.checkpoint`), never pickle.
CHECKPOINT = "checkpoint.h5"

#: How many control steps ahead the face switch looks, by search method (``--switch-lookahead``
#: sets one for all). The ride-sequence planner (``auto``, the default) switches at the first few
#: millimetres of drift, before the box runs wide of a turn or of a straight path: a push on a
#: side face is how it corrects a sideways error. The others look 3 steps ahead, where an early
#: switch is a disturbance to them: ``paper`` on the real straight push is at 0.278 cm looking 3
#: steps ahead and 0.300 looking 1 (README, "Why the switch looks 1 step ahead").
SWITCH_LOOKAHEAD = {"mpc": 1}
OTHER_SWITCH_LOOKAHEAD = 3


@dataclass(frozen=True)
class JobSettings:
    """Everything that decides a job's result besides the demo.

    Attributes:
        method: ``auto`` (the default, :data:`~robosuite_push.search.methods.AUTO_METHOD`:
            ``mpc`` on every push), ``mpc`` (ride sequences,
            :mod:`robosuite_push.search.mpc`), ``plan`` (the one-ride planner,
            :mod:`robosuite_push.search.planner`), ``paper``, ``cem``, ``cma`` or ``baseline``.
        samples: candidate evaluations per step (``None``: the method's own,
            :data:`~robosuite_push.search.methods.DEFAULT_SAMPLES`).
        seed: seeds the execution env's dynamics and the search.
        gap: ``default``, ``strong`` or ``none``.
        horizon: control steps each candidate of ``paper``, ``cem`` and ``cma`` is scored over.
        mpc_horizon: control steps each of ``mpc``'s ride sequences spans (``None``: its own, 3,
            :class:`~robosuite_push.search.mpc.RideMPC`; 10 was the default until d96dc1a).
        mpc_decay: fraction of the box's error to the path ``mpc``'s aims leave a control step on,
            in [0, 1) (``None``: its own, 0.5, :attr:`~robosuite_push.search.mpc.RideMPC.decay`; 0.7 until stop 35).
        mpc_backoff: whether ``mpc`` plans a push the rod leaves the face after with the back-off
            that follows (``None``: its own, on,
            :attr:`~robosuite_push.search.mpc.RideMPC.plan_backoff`; off until stop 38).
        mpc_contact: metres of ``mpc``'s cost per metre its rod ends a sequence from where on
            the face the path's motion wants it, ≥ 0 (``None``: its own, 0.3,
            :attr:`~robosuite_push.search.mpc.RideMPC.w_contact`; 0 until stop 40).
        steer_gain: rad/m, see :class:`~robosuite_push.imitation.ImitationConfig`.
        w_l: orientation weight of eq. 3.
        w_v: weight of the box's velocity error in the search's cost, seconds (0: eq. 3 alone).
        force_cost: metres per newton of push force added to the search's cost (0: none).
        identify: fit the box's mass and friction online.
        switch_faces: re-contact another face when the path leaves the pushed one's reach (the
            baseline beside a run never does).
        switch_lookahead: control steps ahead the path is looked at for that
            (:meth:`~robosuite_push.control.faces.FaceSwitching.looking`); ``None``: by the
            method, :data:`SWITCH_LOOKAHEAD`.
        switch_keep_angle: degrees; the pushed face is kept while the wanted motion is within this
            angle of its push axis (above 45 and below 180; ``None``: 47,
            :attr:`~robosuite_push.control.faces.FaceSwitching.keep_angle`).
        switch_place_gain: where on a new face the rod lands, as a fraction of the offset the
            path's motion wants (in [0, 1]; ``None``: 0.7,
            :attr:`~robosuite_push.control.faces.FaceSwitching.place_gain`; 0, the face's centre,
            until stop 37).
        switch_round: whether a re-contact far out goes round the box at pushing height (``None``:
            on, :attr:`~robosuite_push.control.faces.FaceSwitching.go_round`; off until stop 41).
        switch_at_end: whether, once the path has come to its end (``switch_end_radius``), the
            face may change to one far out too (``None``: no, only to a face whose staging point
            is within ``ApproachSettings.far_reach`` of the robot's base,
            :attr:`~robosuite_push.control.faces.FaceSwitching.at_end`; to any until stop 42).
        switch_end_radius: millimetres; the path's end, for ``switch_at_end``, starts where every
            target left lies within this of the last one, or at its final rest if that comes first
            (``None``: 10, :attr:`~robosuite_push.control.faces.FaceSwitching.end_radius`; 0: at
            the final rest, as until stop 43).
        pusher_friction: the rod's sliding friction against the box (e.g. 0.1, a PTFE tip);
            ``None``: the box's own, by MuJoCo's max rule (see :class:`~robosuite_push.env.push_box.PushBox`).
        workers: parallel search envs (results do not depend on it).
        baseline: also run the baseline for comparison.
    """

    method: str = "auto"
    samples: int | None = None
    seed: int = 0
    gap: str = "default"
    horizon: int = 1
    mpc_horizon: int | None = None
    mpc_decay: float | None = None
    mpc_backoff: bool | None = None
    mpc_contact: float | None = None
    steer_gain: float = 0.0
    w_l: float = 100.0
    w_v: float = 0.05
    force_cost: float = 1e-5
    identify: bool = False
    switch_faces: bool = True
    switch_lookahead: int | None = None
    switch_keep_angle: float | None = None
    switch_place_gain: float | None = None
    switch_round: bool | None = None
    switch_at_end: bool | None = None
    switch_end_radius: float | None = None
    pusher_friction: float | None = None
    workers: int = 1
    baseline: bool = False

    def __post_init__(self) -> None:
        if self.method not in METHOD_NAMES:
            raise InputError(f"--method: unknown method {self.method!r} (one of {', '.join(METHOD_NAMES)})")
        if self.samples is not None and self.samples < 1:
            raise InputError(f"--samples: must be at least 1, got {self.samples}")
        for option, value in (("--horizon", self.horizon), ("--workers", self.workers),
                              ("--switch-lookahead", self.switch_lookahead), ("--mpc-horizon", self.mpc_horizon)):
            if value is not None and value < 1:
                raise InputError(f"{option}: must be at least 1, got {value}")
        for option, value in (("--w-v", self.w_v), ("--force-cost", self.force_cost)):
            if not value >= 0.0:  # also NaN
                raise InputError(f"{option}: must be a number ≥ 0, got {value}")
        if self.switch_keep_angle is not None and not 45.0 < self.switch_keep_angle < 180.0:
            raise InputError(f"--switch-keep-angle: must be above 45 and below 180 degrees, got {self.switch_keep_angle}")
        if self.switch_place_gain is not None and not 0.0 <= self.switch_place_gain <= 1.0:
            raise InputError(f"--switch-place-gain: must be in [0, 1], got {self.switch_place_gain}")
        if self.switch_end_radius is not None and not 0.0 <= self.switch_end_radius < float("inf"):
            raise InputError(f"--switch-end-radius: must be a number ≥ 0, got {self.switch_end_radius}")
        if self.mpc_decay is not None and not 0.0 <= self.mpc_decay < 1.0:
            raise InputError(f"--mpc-decay: must be in [0, 1), got {self.mpc_decay}")
        if self.mpc_contact is not None and not 0.0 <= self.mpc_contact < float("inf"):
            raise InputError(f"--mpc-contact-weight: must be a number ≥ 0, got {self.mpc_contact}")
        if self.pusher_friction is not None and not 0.0 <= self.pusher_friction < float("inf"):
            raise InputError(f"--pusher-friction: must be a number ≥ 0, got {self.pusher_friction}")
        GapConfig.named(self.gap)

    def search(self) -> tuple[Method, ImitationConfig]:
        """The run's search method (``auto`` resolved) and its configuration."""
        method = make_method(self.method, self.samples, self.force_cost, self.pusher_friction, self.mpc_horizon,
                             self.mpc_decay, self.mpc_backoff, self.mpc_contact)
        return method, self.imitation_config(method.name)

    def imitation_config(self, method: str) -> ImitationConfig:
        """The run's configuration for the search method ``method`` (``auto`` resolved)."""
        lookahead = self.switch_lookahead
        if lookahead is None:
            lookahead = SWITCH_LOOKAHEAD.get(method, OTHER_SWITCH_LOOKAHEAD)
        switching = FaceSwitching.looking(lookahead)
        if self.switch_keep_angle is not None:
            switching = dataclasses.replace(switching, keep_angle=math.radians(self.switch_keep_angle))
        if self.switch_place_gain is not None:
            switching = dataclasses.replace(switching, place_gain=self.switch_place_gain)
        if self.switch_round is not None:
            switching = dataclasses.replace(switching, go_round=self.switch_round)
        if self.switch_at_end is not None:
            switching = dataclasses.replace(switching, at_end=self.switch_at_end)
        if self.switch_end_radius is not None:
            switching = dataclasses.replace(switching, end_radius=self.switch_end_radius / 1000.0)
        return ImitationConfig(seed=self.seed, gap=GapConfig.named(self.gap), w_l=self.w_l, horizon=self.horizon,
                               steer_gain=self.steer_gain, w_v=self.w_v, workers=self.workers,
                               identification=IdentificationConfig() if self.identify else None,
                               face_switching=switching if self.switch_faces else None)


def search_config(method: Method, config: ImitationConfig, settings: JobSettings) -> dict[str, Any]:
    """What a run searched with, as its ``result.hdf5`` records it (``search_config``): the
    method's and the imitation's configuration, and the settings they were built from."""
    return {**config_dict(method, config), "settings": dataclasses.asdict(settings)}


#: Fields of the search configuration a result does not depend on (parallel search envs give
#: the same results as one).
RESULT_INDEPENDENT = frozenset({"workers"})


#: Fields of the search configuration added after results were first written, each with the
#: value the code had before it: a stored configuration without the field was made with that.
ADDED_FIELDS: dict[tuple[str, ...], Any] = {("imitation", "face_switching", "place_gain"): 0.0,
                                            ("imitation", "face_switching", "go_round"): False,
                                            ("imitation", "face_switching", "at_end"): True,
                                            ("imitation", "face_switching", "end_radius"): 0.0,
                                            ("method", "plan_backoff"): False, ("method", "w_contact"): 0.0}


def stale_result(folder: str | Path, settings: JobSettings) -> str | None:
    """Why the finished result in ``folder`` is not what a run of ``settings`` searches with now
    (``None``: it is, or its ``result.hdf5`` records no configuration to tell by).

    The method's and the imitation's configuration recorded in the result are compared with
    the ones this code builds from ``settings``, field by field where both have the field, but
    for what the method fills in as it runs (its ``carried`` fields). So a default that changed
    after the result was made (what ``auto`` resolves to, a planner's horizon) is caught, though
    the folder's name and the settings are the same. So is a run whose gap drew fewer
    parameters than today's gap draws for its settings
    (:func:`~robosuite_push.env.execution.perturbed_parameters`): a rod tip's friction was
    kept nominal before stop 33.
    """
    try:
        with h5py.File(Path(folder) / "result.hdf5", "r") as f:
            data = f["data"]
            attrs = data[next(iter(data))].attrs
            stored = json.loads(attrs["search_config"])
            dynamics = json.loads(attrs.get("execution_dynamics", "null"))
    except (OSError, KeyError, ValueError, TypeError, StopIteration):
        return None
    if not isinstance(stored, dict) or not isinstance(stored.get("method"), dict):
        return None
    if isinstance(dynamics, dict) and dynamics.get("gap"):
        drawn = dynamics.get("drawn") or {}
        missing = [name for name in perturbed_parameters(settings.pusher_friction is not None) if name not in drawn]
        if missing:
            return f"execution_dynamics: the gap that made it did not draw {', '.join(missing)}"
    method, config = settings.search()
    now = json.loads(json.dumps(search_config(method, config, settings)))
    run_state = set(method.carried)  # filled in by the run (a calibrated force, a warm start)
    there = {"method": {k: v for k, v in stored["method"].items() if k not in run_state},
             "imitation": stored.get("imitation")}
    for path, old in ADDED_FIELDS.items():  # a result from before a field was added had its old value
        node = there
        for key in path[:-1]:
            node = node.get(key) if isinstance(node, dict) else None
        if isinstance(node, dict):
            node.setdefault(path[-1], old)
    return first_difference(there, {"method": now["method"], "imitation": now["imitation"]}, "")


def first_difference(there: Any, now: Any, path: str = "") -> str | None:
    """``"path.to.field X there, Y now"`` for the first field that differs between two JSON
    trees (fields only one of them has, and :data:`RESULT_INDEPENDENT`, skipped); ``None``."""
    if isinstance(there, dict) and isinstance(now, dict):
        for key in (k for k in now if k in there and k not in RESULT_INDEPENDENT):
            why = first_difference(there[key], now[key], f"{path}.{key}" if path else key)
            if why is not None:
                return why
        return None
    if there == now:
        return None
    shown = ["{…}" if isinstance(v, dict) else repr(v) for v in (there, now)]
    return f"{path} {shown[0]} there, {shown[1]} now"


def check_output(out: Path, force: bool) -> None:
    """Raise :class:`InputError` if ``out`` cannot take a result (a file, holds one, no parent)."""
    if out.exists() and not out.is_dir():
        raise InputError(f"{out}: not a folder")
    if not force and any((out / name).exists() for name in OUTPUT_FILES):
        raise InputError(f"{out}: already holds results (use --force to overwrite)")
    parent = out.parent
    if not parent.is_dir() and not out.is_dir():
        raise InputError(f"{out}: folder {parent} does not exist")


def with_pusher_friction(demo: Demo, mu: float | None) -> Demo:
    """``demo`` whose ``env_info`` gives the rod friction ``mu`` against the box (unchanged if
    ``None``), so that every env of the run and the result's playback are built with it."""
    if mu is None:
        return demo
    return dataclasses.replace(demo, env_info={**demo.env_info, "pusher_friction": float(mu)})


def check_demo_reachable(demo, source: str, env=None) -> None:
    """Raise :class:`InputError` if the demo's target or its box's start (the first target, unless
    the start was moved) leaves the table or the Panda's reach, or its box starts where the robot's
    start pose would touch it.

    ``env``: a fresh (reset, not stepped) unwrapped env of the demo's world to read the robot's
    and the box's start from, e.g. the run's execution env (its dynamics may be drawn: only
    poses are read); ``None`` builds one (≈ 0.5 s)."""
    import numpy as np

    from robosuite_push.config import SceneConfig
    from robosuite_push.control.faces import dominant_push_axis
    from robosuite_push.demo.placement import RobotStart, check_clear_start, check_reachable
    from robosuite_push.env.factory import make_env

    scene = SceneConfig.from_dict(demo.env_info["scene"], source=source)
    env = make_env(demo.env_info) if env is None else env
    robot = RobotStart.of_env(env)
    axis, base = dominant_push_axis(demo.target_poses), np.array(robot.base_xy)
    check_reachable(demo.target_poses, scene, axis, base, source)
    check_reachable(env.box_pose[None], scene, axis, base, f"{source}, its start")
    check_clear_start(env.box_pose, scene, robot, source)


def run_job(demo_path: str | Path, settings: JobSettings, out: str | Path, force: bool = False,
            progress: bool = False, resume: bool = False, video: bool = False,
            source_video: str | Path | None = None,
            checkpoint_every_s: float = CHECKPOINT_EVERY_S,
            plots: PlotProcess | None = None) -> tuple[dict[str, Any], dict[str, ImitationResult]]:
    """Imitate the demo at ``demo_path`` and write ``out/`` (see the module docstring).

    While it runs, ``out/checkpoint.h5`` holds its progress, written at most every
    ``checkpoint_every_s`` seconds and at once when the run is interrupted or faults (then it is
    left there); ``resume=True`` continues from it.
    ``video=True`` also renders ``out/run.mp4`` (green box, red target; beside ``source_video``,
    by default the demo's own video if it lies next to the demo file) and a still, ``run_frame.png``.
    ``plots``: draw ``trajectory.png`` there, beside writing ``result.hdf5`` (``None``: here).

    Returns:
        the metrics written to ``metrics.json``, and the runs by method name.
    """
    started = time.perf_counter()
    demo_path, out = Path(demo_path), Path(out)
    check_output(out, force or resume)
    if source_video is not None and not Path(source_video).is_file():
        raise InputError(f"{source_video}: source video not found")
    demo = with_pusher_friction(read_demo(demo_path), settings.pusher_friction)
    method, config = settings.search()
    # The run's execution env, built here so that the reach check reads its start poses instead
    # of building a world of its own.
    execution = make_execution_env(demo.env_info, config.gap, config.seed)
    check_demo_reachable(demo, str(demo_path), unwrap(execution[0]))
    out.mkdir(parents=True, exist_ok=True)
    checkpoint = out / CHECKPOINT
    read_s = time.perf_counter() - started
    result = imitate(demo.env_info, demo.target_poses, method, config, progress=progress, checkpoint=checkpoint,
                     resume=resume, execution=execution, checkpoint_every_s=checkpoint_every_s)
    runs = {method.name: result}
    phases = PhaseTimer(result.metrics["phase_times_s"])
    phases.add("setup", read_s)  # reading and checking the demo
    if settings.baseline and method.name != "baseline":
        baseline_config = dataclasses.replace(config, horizon=1, steer_gain=0.0, identification=None,
                                              face_switching=None)
        with phases("baseline"):
            runs["baseline"] = imitate(demo.env_info, demo.target_poses, ConstantPush(), baseline_config,
                                       progress=progress)

    writing = time.perf_counter()
    metrics = dict(result.metrics)
    metrics.update(method=method.name, samples=method.samples, seed=settings.seed, demo=str(demo_path),
                   settings=dataclasses.asdict(settings))
    if "baseline" in runs and method.name != "baseline":
        metrics["baseline"] = {k: v for k, v in runs["baseline"].metrics.items() if k != "execution_dynamics"}

    model_file = execution_model_xml(demo.env_info, result.execution_dynamics, env=unwrap(execution[0]))
    executed = result_demo(demo, result, search_config(method, config, settings), model_file)
    plot = (out / "trajectory.png", demo.target_times, demo.target_poses, {name: r.achieved for name, r in runs.items()},
            f"{demo_path.name}: {method.name}, seed {settings.seed}, gap {settings.gap}")
    drawing = plots.submit(plot_trajectory, *plot) if plots is not None else None
    write_demo(out / "result.hdf5", executed)
    drawing.result() if drawing is not None else plot_trajectory(*plot)
    if video:
        render_outputs(executed, demo_path, out, source_video)
    # metrics.json last, with the time the other outputs took (its own few ms not counted)
    phases.add("writing_outputs", time.perf_counter() - writing)
    metrics["phase_times_s"] = phases.seconds
    write_json(out / "metrics.json", metrics)
    checkpoint.unlink(missing_ok=True)
    return metrics, runs


def render_outputs(executed, demo_path: Path, out: Path, source_video: str | Path | None = None) -> None:
    """``out/run.mp4`` of an executed run and ``out/run_frame.png``, a still from its push."""
    import cv2

    from robosuite_push.outputs.files import atomic_path
    from robosuite_push.outputs.video import render_run_video

    if source_video is None:
        name = executed.attrs.get("source_demo", {}).get("video_name")
        candidate = demo_path.parent / name if name else None
        source_video = candidate if candidate is not None and candidate.is_file() else None
    info = render_run_video(executed, out / "run.mp4", source_video=source_video)
    cap = cv2.VideoCapture(info["path"])
    approach = int(executed.attrs.get("approach_steps", 0))
    cap.set(cv2.CAP_PROP_POS_FRAMES, approach + int(0.6 * (info["frames"] - approach)))
    ok, frame = cap.read()
    cap.release()
    if ok:
        with atomic_path(out / "run_frame.png") as tmp:
            cv2.imwrite(str(tmp), frame)
