"""The imitation run: search in a cloned env, execute in the randomized one, repeat.

For each control step ``i`` of the target trajectory (report, eq. 2–3):

1. snapshot the execution env (complete state, :mod:`robosuite_push.env.cloning`);
2. the method proposes candidate pushes; each is turned into an OSC action by IK(f, n),
   simulated for one control step in the *search* env restored to the snapshot, and scored
   by eq. 3 against ``P_{i+1}*``;
3. the best action is executed in the *execution* env, whose dynamics differ;
4. the next step searches again from where the box really is, so errors are corrected
   rather than accumulated.

Before the first push the rod approaches the box (up, across, down behind the pushed face)
in both envs' shared state; those steps are recorded too, so the result replays from its
first state. With face switching on, a step whose wanted motion has left the pushed face's
cone first re-contacts another face (back off, around the box, down behind it: the box is not
touched, and the demo's clock waits for it); ``push/action_index`` then says which action
each push is.

The decisions are :class:`~robosuite_push.policy.VideoImitationPolicy`'s, the same object a user
drives in a loop of their own; :func:`imitate` builds the execution env, hands it to the policy
and keeps the books: every state and action, the achieved poses, fault checks, checkpoints
(resume gives the uninterrupted run, state for state) and the metrics.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import time
from contextlib import contextmanager
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, Callable, Iterator

import numpy as np
from tqdm import tqdm

from robosuite_push.config import SceneConfig
from robosuite_push.env.cloning import Snapshot, snapshot_from_tree, snapshot_tree
from robosuite_push.env.execution import make_execution_env
from robosuite_push.control.mechanics import wanted_motion_feasible
from robosuite_push.env.factory import CONTROL_FREQ, unwrap
from robosuite_push.env.lean_step import LeanStepper
from robosuite_push.env.pusher import ROD_FRICTION
from robosuite_push.errors import InputError, SimulationFault, check_interrupt
from robosuite_push.metrics import pre_push_motion, recontact_motion, summary
from robosuite_push.outputs.checkpoint import CHECKPOINT_EVERY_S, read_checkpoint, write_checkpoint
from robosuite_push.phases import PhaseTimer
from robosuite_push.policy import (ImitationConfig, VideoImitationPolicy, dominant_push_axis, steer_targets,
                                   target_velocities)
from robosuite_push.search.evaluate import fault
from robosuite_push.search.identification import OnlineIdentifier, dynamics_summary
from robosuite_push.search.methods import Method


@dataclass
class ImitationResult:
    """What a run did. Step arrays have one row per push (``T − 1`` for ``T`` targets).

    Attributes:
        states: (K, 1+nq+nv) execution env states before each action (approach and pushes).
        actions: (K, 6) executed OSC actions.
        approach_steps: how many of the first actions are the approach.
        action_index: (T−1,) index in ``actions`` of each push (``approach_steps + i`` unless
            the pusher re-contacted another face before some push).
        push_axes: (T−1,) the face each push was on (signed box axis, ``+1`` = +x … ``-2`` = −y).
        achieved: (T, 7) execution env box pose at each target time (row 0: the start).
        targets: (T, 7) the target poses.
        forces: (T−1,) executed push force f, newtons.
        contacts: (T−1, 3) executed contact points, world frame, metres.
        normals: (T−1, 3) inward normals of the pushed face, world frame.
        directions: (T−1, 3) executed force directions, world frame.
        costs: (T−1,) eq. 3 cost of the executed push in the search env (NaN: no search).
        held: (T−1,) whether the step held the rod behind the face while the target rested
            (no search; ``forces`` 0).
        predicted: (T−1, 7) the search env's prediction of the box pose after each push.
        execution_dynamics: nominal and drawn dynamics of the execution env.
        metrics: :func:`robosuite_push.metrics.summary` plus counts, wall time and its phases
            (``phase_times_s``, :mod:`robosuite_push.phases`).
    """

    states: np.ndarray
    actions: np.ndarray
    approach_steps: int
    action_index: np.ndarray
    push_axes: np.ndarray
    achieved: np.ndarray
    targets: np.ndarray
    forces: np.ndarray
    contacts: np.ndarray
    normals: np.ndarray
    directions: np.ndarray
    costs: np.ndarray
    predicted: np.ndarray
    execution_dynamics: dict[str, Any]
    metrics: dict[str, Any]
    held: np.ndarray | None = None


@dataclass
class _Progress:
    """The part of a run a checkpoint keeps: enough to continue it exactly.

    ``step`` is the next push to choose, ``snapshot`` the execution env's state before it and
    ``policy`` the policy's (:meth:`VideoImitationPolicy.state`); the lists hold every action so
    far and the state before it, the arrays the pushes done so far (one row per push);
    ``elapsed`` and ``phases`` the wall time so far, seconds (in all and per phase).
    """

    fingerprint: str
    step: int
    snapshot: Snapshot | None
    policy: dict[str, Any] | None
    states: list[np.ndarray]
    actions: list[np.ndarray]
    approach_steps: int | None
    arrays: dict[str, np.ndarray]
    elapsed: float
    phases: dict[str, float] = dataclasses.field(default_factory=dict)


def _fingerprint(env_info: dict[str, Any], target_poses: np.ndarray, method: Method, config: ImitationConfig) -> str:
    """What a checkpoint must have been made with to be resumed (demo, method, config)."""
    h = hashlib.sha256(json.dumps(env_info, sort_keys=True).encode())
    h.update(np.ascontiguousarray(target_poses).tobytes())
    h.update(repr((method.name, _method_state(method), dataclasses.replace(config, workers=1))).encode())
    return h.hexdigest()


def _method_state(method: Method) -> dict[str, Any]:
    """A method's configuration and what it carries between steps (warm start, calibration)."""
    return {k: v for k, v in vars(method).items() if not k.startswith("_") or k == "_x_prev"}


def load_checkpoint(path: Path) -> _Progress:
    """Read a checkpoint written by :func:`imitate` (raises InputError if unreadable). The file
    is plain data (:mod:`robosuite_push.outputs.checkpoint`): reading it runs no code from it."""
    tree = read_checkpoint(path)
    try:
        names = [f.name for f in dataclasses.fields(_Progress)]
        if not isinstance(tree, dict) or sorted(set(tree) | {"phases"}) != sorted(names):
            raise ValueError("fields")  # (checkpoints from before phases were timed have none)
        progress = _Progress(**tree)
        progress.snapshot = snapshot_from_tree(progress.snapshot)
        progress.states, progress.actions = list(progress.states), list(progress.actions)  # rows
        if not isinstance(progress.fingerprint, str) or not isinstance(progress.step, int):
            raise ValueError("fields")
        PhaseTimer(progress.phases)  # raises on a phase it does not know
    except (TypeError, ValueError, KeyError, AttributeError):
        raise InputError(f"{path}: not a robosuite_push checkpoint of imitate()") from None
    return progress


def _empty_arrays(target_poses: np.ndarray) -> dict[str, np.ndarray]:
    """The per-push arrays of a run (one row per push; ``achieved`` one per target)."""
    steps = len(target_poses) - 1
    return {
        "achieved": np.empty_like(target_poses), "forces": np.empty(steps), "costs": np.full(steps, np.nan),
        "contacts": np.empty((steps, 3)), "normals": np.empty((steps, 3)), "directions": np.empty((steps, 3)),
        "predicted": np.full((steps, 7), np.nan), "nominal_predicted": np.full((steps, 7), np.nan),
        "action_index": np.zeros(steps, dtype=np.int64), "push_axes": np.zeros(steps, dtype=np.int64),
        "held": np.zeros(steps, dtype=bool),
    }


def imitate(
    env_info: dict[str, Any],
    target_poses: np.ndarray,
    method: Method,
    config: ImitationConfig = ImitationConfig(),
    progress: bool = True,
    on_step: Callable[[int], None] | None = None,
    checkpoint: str | Path | None = None,
    resume: bool = False,
    execution: tuple[Any, dict[str, Any]] | None = None,
    checkpoint_every_s: float = CHECKPOINT_EVERY_S,
) -> ImitationResult:
    """Imitate ``target_poses`` (T, 7) with ``method``; see the module docstring.

    Args:
        env_info: the demo's ``robosuite.make`` kwargs (the box starts at ``target_poses[0]``).
        target_poses: (T, 7) world-frame targets at the control frequency.
        method: proposes candidate pushes per step (ask/tell).
        config: seed, gap, objective weight, horizon, identification.
        progress: show a tqdm progress bar.
        on_step: called with the step index after each executed push.
        checkpoint: file to write the run's progress to (atomically): after the first push, then
            at most every ``checkpoint_every_s`` seconds, and at once if the run is interrupted or
            faults (the progress up to its last executed push).
        resume: continue from ``checkpoint`` if it exists (made with the same demo, method and
            configuration): the result is the one an uninterrupted run gives, state for state.
        execution: the execution env and its dynamics as ``make_execution_env(env_info,
            config.gap, config.seed)`` returns them, fresh (not stepped); ``None``: built here.
        checkpoint_every_s: wall time between checkpoint writes, seconds (0: after every push).
    """
    if not 0.0 <= checkpoint_every_s < float("inf"):
        raise ValueError(f"imitate: checkpoint_every_s must be a number ≥ 0, got {checkpoint_every_s}")
    start = time.perf_counter()
    target_poses = np.asarray(target_poses, dtype=float)
    scene = SceneConfig.from_dict(env_info["scene"])
    table_half, table_xy = 0.5 * np.asarray(scene.table_full_size[:2]), np.asarray(scene.table_offset[:2])
    fingerprint = _fingerprint(env_info, target_poses, method, config)
    checkpoint = Path(checkpoint) if checkpoint is not None else None

    execution, dynamics = execution or make_execution_env(env_info, config.gap, config.seed)
    gap = None if config.gap is None else {"mass_ratio": config.gap.mass_ratio, "friction_ratio": config.gap.friction_ratio}
    if (dynamics["seed"], dynamics["gap"]) != (config.seed, gap):  # a prebuilt env of another draw
        raise ValueError(f"imitate: the execution env was drawn with seed {dynamics['seed']} and gap "
                         f"{dynamics['gap']}, the config asks for seed {config.seed} and gap {gap}")
    exe = unwrap(execution)
    step = _stepper(execution)
    policy = VideoImitationPolicy(target_poses, method, config, env_info=env_info)
    if resume and checkpoint is not None and checkpoint.exists():
        run = load_checkpoint(checkpoint)
        if run.fingerprint != fingerprint:
            policy.close()
            raise InputError(f"{checkpoint}: checkpoint of another demo, method or configuration")
        execution.restore(run.snapshot)
        policy.reset(execution, run.policy)
    else:
        run = _Progress(fingerprint=fingerprint, step=0, snapshot=None, policy=None, states=[], actions=[],
                        approach_steps=None, arrays=_empty_arrays(target_poses), elapsed=0.0)
        policy.reset(execution)
    a, steps = run.arrays, policy.steps
    # This process's phases: the loop's here, the policy's own in policy.phases; a resumed run
    # adds the checkpoint's.
    phases = PhaseTimer(run.phases)
    phases.add("setup", time.perf_counter() - start)

    # The decisions are the policy's; this loop records what it does, checks the execution env
    # and writes the checkpoint.
    saved: _Saved | None = None  # the progress after the last push, if not yet written
    written = -np.inf  # when the checkpoint was last written (perf_counter)

    def flush() -> None:
        if saved is not None:
            _write_checkpoint(checkpoint, run, saved)

    with tqdm(desc=f"imitate ({method.name})", disable=not progress, unit="step", initial=run.step,
              total=steps) as bar, _flushed_on_error(flush):
        while not policy.done:
            action = policy.act()
            info = policy.last
            if run.approach_steps is None and info.kind != "approach":
                run.approach_steps, a["achieved"][0] = len(run.actions), exe.box_pose
            i = info.step
            if info.kind == "push":
                a["action_index"][i], a["push_axes"][i] = len(run.actions), info.push_axis
                a["predicted"][i], a["nominal_predicted"][i] = info.predicted, info.nominal_predicted
                a["held"][i] = info.held
            stepped = time.perf_counter()
            run.states.append(exe.sim.get_state().flatten())
            run.actions.append(action)
            step(action)
            check_interrupt()  # a Ctrl-C that a finalizer swallowed
            if info.kind != "push":
                phases.add("approach", time.perf_counter() - stepped)
                continue
            a["achieved"][i + 1] = exe.box_pose
            reason = fault(a["achieved"][i + 1], scene.box_rest_z(), table_half, table_xy)
            phases.add("execution", time.perf_counter() - stepped)
            if reason is not None:
                policy.close()
                raise SimulationFault(f"step {i}: the execution env faulted ({reason}); box pose "
                                      f"{np.round(a['achieved'][i + 1], 4).tolist()}", step=i)
            policy.update()
            push = info.push
            a["forces"][i], a["costs"][i] = push.f, info.cost
            a["contacts"][i], a["normals"][i] = push.contact, push.normal
            a["directions"][i] = push.normal if push.direction is None else push.direction
            if checkpoint is not None:
                with phases("checkpoints"):
                    # taken after every push (≈ 0.3 ms), written only now and then (5–70 ms)
                    saved = _Saved(i + 1, execution.snapshot(), policy.state(), phases.merged(policy.phases),
                                   len(run.actions), time.perf_counter() - start)
                    if time.perf_counter() - written >= checkpoint_every_s:
                        _write_checkpoint(checkpoint, run, saved)
                        saved, written = None, time.perf_counter()
            if on_step is not None:
                on_step(i)
            bar.update()

    policy.close()
    evaluator, identifier = policy.evaluator, policy.identifier
    achieved = a["achieved"]
    metrics: dict[str, Any] = summary(achieved[1:], target_poses[1:])
    pushes = np.flatnonzero(~a["held"])
    first = int(pushes[0]) if len(pushes) else steps  # the box's pose before its first push
    infeasible = _infeasible_steps(env_info, achieved, target_poses, a["push_axes"], pushes)
    metrics.update(pre_push_motion(achieved[first], np.asarray(env_info["box_init_pose"], dtype=float)))
    # the pushes on another face than the push before's (the first's: the start's), each after a re-contact
    changed = np.flatnonzero(a["push_axes"] != np.concatenate([[policy.start_axis], a["push_axes"][:-1]]))
    metrics.update(_recontact_motion(run.states, a["action_index"][changed], achieved[changed], exe.box_qpos_adr))
    wall = run.elapsed + time.perf_counter() - start
    times = phases.merged(policy.phases)
    times["other"] += wall - sum(times.values())  # what no phase above took
    metrics.update(
        steps=steps,
        approach_steps=run.approach_steps,
        rest_steps=int(a["held"].sum()),
        infeasible_steps=infeasible,
        face_switches=len(changed),
        approach_stalls=policy.stalls,
        candidate_evaluations=evaluator.evaluations,
        rejected_candidates=evaluator.rejected,
        wall_time_s=wall,
        phase_times_s=times,
        execution_dynamics=dynamics,
    )
    if identifier is not None:
        metrics["identification"] = _identification_report(identifier, dynamics, a["predicted"],
                                                            a["nominal_predicted"], achieved[1:])
    return ImitationResult(
        states=np.array(run.states), actions=np.array(run.actions), approach_steps=run.approach_steps,
        action_index=a["action_index"], push_axes=a["push_axes"],
        achieved=achieved, targets=target_poses, forces=a["forces"], contacts=a["contacts"], normals=a["normals"],
        directions=a["directions"], costs=a["costs"], predicted=a["predicted"], execution_dynamics=dynamics,
        metrics=metrics, held=a["held"],
    )


#: Control steps ahead the wanted motion of a step is taken to (:func:`_infeasible_steps`).
_WANTED_AHEAD = 2


def contact_friction(env_info: dict[str, Any]) -> float:
    """The nominal rod–box sliding friction of a demo's world: its ``pusher_friction`` if set,
    else the larger of the box's and the rod's (MuJoCo takes the larger of two geoms')."""
    scene = SceneConfig.from_dict(env_info["scene"])
    return float(env_info.get("pusher_friction") or max(float(scene.box_friction[0]), ROD_FRICTION))


def _stepper(execution) -> Callable[[np.ndarray], Any]:
    """How the execution env steps: :class:`~robosuite_push.env.lean_step.LeanStepper`, robosuite's
    ``env.step`` bit for bit without the observations nobody reads here, for the control it
    reproduces; robosuite's own ``env.step`` for any other."""
    try:
        return LeanStepper(execution).step
    except NotImplementedError:
        return execution.step


def _infeasible_steps(env_info: dict[str, Any], achieved: np.ndarray, targets: np.ndarray, push_axes: np.ndarray,
                      pushes: np.ndarray) -> int:
    """How many pushes were asked for a motion the rod cannot make from its face: the box from
    where it was to the target two steps on, outside the face's motion cone by the
    quasi-static model (:func:`~robosuite_push.control.mechanics.wanted_motion_feasible`;
    friction cone of the rod–box contact's nominal coefficient)."""
    scene, mu = SceneConfig.from_dict(env_info["scene"]), contact_friction(env_info)
    last = len(targets) - 1
    return int(sum(not wanted_motion_feasible(achieved[i], targets[min(i + _WANTED_AHEAD, last)], int(push_axes[i]),
                                              scene.box_size, mu, _WANTED_AHEAD / CONTROL_FREQ) for i in pushes))


def _recontact_motion(states: list[np.ndarray], action_index: np.ndarray, after_push: np.ndarray,
                      box_qpos_adr: int) -> dict[str, float]:
    """:func:`~robosuite_push.metrics.recontact_motion` of a run's pushes that follow a re-contact:
    the box after the push before each, ``after_push`` (K, 7), and before it, from the execution
    env's recorded state (flattened ``[time, qpos, …]``) before its action ``action_index`` (K,)."""
    before = np.array([states[k][1 + box_qpos_adr:1 + box_qpos_adr + 7] for k in action_index]).reshape(-1, 7)
    return recontact_motion(after_push, before)


@dataclass(frozen=True)
class _Saved:
    """The progress after a push, as a checkpoint keeps it (see :class:`_Progress`): the next
    push, the execution env's state, the policy's, the phases' times, how many of the run's
    actions (and states) it covers, and this process's wall time so far, seconds."""

    step: int
    snapshot: Snapshot
    policy: dict[str, Any]
    phases: dict[str, float]
    actions: int
    elapsed_here: float


@contextmanager
def _flushed_on_error(flush: Callable[[], Any]) -> Iterator[None]:
    """Run ``flush`` if the block raises (Ctrl-C, SIGTERM, a fault), then let the error go on."""
    try:
        yield
    except BaseException:
        flush()
        raise


def _write_checkpoint(path: Path, run: _Progress, saved: _Saved) -> None:
    """Write ``run`` as it was at ``saved`` (its per-push arrays may hold rows of a later push
    already: a resumed run writes those again before it reads them)."""
    tree = {f.name: getattr(run, f.name) for f in dataclasses.fields(_Progress)}
    # states and actions as two (K, n) arrays, not K small ones: encoding a growing list row by
    # row made every write cost as much as the run's length
    tree.update(step=saved.step, snapshot=snapshot_tree(saved.snapshot), policy=saved.policy, phases=saved.phases,
                elapsed=run.elapsed + saved.elapsed_here, states=np.array(run.states[:saved.actions]),
                actions=np.array(run.actions[:saved.actions]))
    write_checkpoint(path, tree)


def _identification_report(identifier: OnlineIdentifier, dynamics: dict[str, Any], predicted: np.ndarray,
                           nominal_predicted: np.ndarray, achieved: np.ndarray) -> dict[str, Any]:
    """Estimated against true dynamics, and one-step prediction errors (mm) per half of the run."""
    half = len(achieved) // 2
    err = 1000 * np.linalg.norm(predicted[:, :2] - achieved[:, :2], axis=1)
    nom = 1000 * np.linalg.norm(nominal_predicted[:, :2] - achieved[:, :2], axis=1)
    true, nominal = dynamics["drawn"], dynamics["nominal"]
    return {
        "estimated": identifier.estimate(),
        "true": dynamics_summary(true["box_mass"], true["box_friction"][0], true["table_friction"][0]),
        "nominal": dynamics_summary(nominal["box_mass"], nominal["box_friction"][0], nominal["table_friction"][0]),
        "prediction_error_mm": {"first_half": float(err[:half].mean()), "second_half": float(err[half:].mean())},
        "nominal_prediction_error_mm": {"first_half": float(nom[:half].mean()),
                                        "second_half": float(nom[half:].mean())},
        "history": [list(h) for h in identifier.history],
    }


def config_dict(method: Method, config: ImitationConfig) -> dict[str, Any]:
    """The search configuration as JSON-able values, for result files."""
    return {"method": asdict(method), "imitation": asdict(config)}


__all__ = ["ImitationConfig", "ImitationResult", "SimulationFault", "contact_friction", "imitate", "dominant_push_axis",
           "steer_targets", "target_velocities"]
