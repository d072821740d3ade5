"""The imitation loop: search in a cloned env, execute in the randomized one, repeat.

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
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import pickle
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Callable

import numpy as np
from tqdm import tqdm

from robosuite_push.config import GapConfig, SceneConfig
from robosuite_push.control.faces import FaceSwitching, choose_face, dominant_push_axis
from robosuite_push.control.approach import ApproachPath
from robosuite_push.control.ik import Push, PushGeometry, face_frame, hold_action, pre_contact, push_action
from robosuite_push.control.rest import RestGate, target_rests
from robosuite_push.env.cloning import Snapshot, StateCloningWrapper
from robosuite_push.env.execution import make_execution_env, read_dynamics
from robosuite_push.env.factory import CONTROL_FREQ, make_env, unwrap
from robosuite_push.errors import InputError
from robosuite_push.metrics import pre_push_motion, summary
from robosuite_push.outputs.files import atomic_path
from robosuite_push.search.evaluate import SerialEvaluator, fault, make_evaluator
from robosuite_push.search.identification import IdentificationConfig, OnlineIdentifier, dynamics_summary
from robosuite_push.search.methods import Method, StepContext


@dataclass(frozen=True)
class ImitationConfig:
    """How a run imitates a demo.

    Attributes:
        seed: seeds the execution env's dynamics draw and the search's sampling.
        gap: the sim-to-real gap; ``None`` for none (debugging only).
        w_l: weight of the orientation term of eq. 3 (metres per unit of ``1 − |q·q*|``;
            100 makes 1° of yaw cost as much as 3.8 mm).
        push_axis: signed box axis to push along (``+1`` = +x … ``-2`` = −y); ``None``: the
            axis closest to the demo's net displacement.
        horizon: control steps each candidate is scored over (receding horizon; 1 = the report).
        steer_gain: rad/m. A pushed box corrects a sideways error only by turning first; with a
            gain ``k`` the orientation targets of the search are turned towards the path by
            ``atan(k · lateral error)`` (0 = eq. 3 as the report has it). Metrics always use the
            true targets.
        w_v: seconds. Adds ``w_v ‖v − v*‖`` to each candidate's cost, ``v`` the box's simulated
            velocity and ``v*`` the targets' (central differences): a one-step search that sees
            only positions catches up too hard and overshoots — a pushed box cannot be braked.
        identification: fit the search env's box mass and friction online; ``None``: off.
        face_switching: re-contact another face when the path leaves the pushed one's reach
            (see :mod:`robosuite_push.control.faces`); ``None``: push one face all along.
        rest_gate: while the target rests and the box is on it, the rod holds behind the face and
            the search does not run (:mod:`robosuite_push.control.rest`); ``None``: search every step.
        fast: evaluate candidates with the compiled OSC step (same results as ``env.step``).
        workers: search envs evaluating candidates in parallel (same results as 1).
    """

    seed: int = 0
    gap: GapConfig | None = field(default_factory=GapConfig)
    w_l: float = 100.0
    push_axis: int | None = None
    horizon: int = 1
    steer_gain: float = 0.0
    w_v: float = 0.0
    identification: IdentificationConfig | None = None
    face_switching: FaceSwitching | None = None
    rest_gate: RestGate | None = field(default_factory=RestGate)
    fast: bool = True
    workers: int = 1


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
        metrics: :func:`robosuite_push.metrics.summary` plus counts and wall time.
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


class SimulationFault(RuntimeError):
    """The execution env went somewhere it should not (box tipped, off the table, NaN), or no
    candidate could be simulated safely. ``step`` says where the run stopped."""

    def __init__(self, message: str, step: int) -> None:
        super().__init__(message)
        self.step = step


@dataclass
class _Progress:
    """The part of a run a checkpoint keeps: enough to continue it exactly.

    ``step`` is the next push to choose and ``snapshot`` the execution env's state before it;
    ``push_axis`` the face pushed last; the arrays hold the pushes done so far (one row per push).
    """

    fingerprint: str
    step: int
    snapshot: Snapshot
    rng: np.random.Generator
    method_state: dict[str, Any]
    identifier_state: dict[str, Any] | None
    states: list[np.ndarray]
    actions: list[np.ndarray]
    approach_steps: int
    push_axis: int
    arrays: dict[str, np.ndarray]
    evaluations: int
    rejected: dict[str, int]
    elapsed: float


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
    """Read a checkpoint written by :func:`imitate` (raises InputError if unreadable)."""
    try:
        with open(path, "rb") as f:
            progress = pickle.load(f)
    except (OSError, pickle.UnpicklingError, EOFError, AttributeError) as err:
        raise InputError(f"{path}: unreadable checkpoint ({err.__class__.__name__})") from None
    if not isinstance(progress, _Progress):
        raise InputError(f"{path}: not a robosuite_push checkpoint")
    return progress


def imitate(
    env_info: dict[str, Any],
    target_poses: np.ndarray,
    method: Method,
    config: ImitationConfig = ImitationConfig(),
    progress: bool = True,
    on_step: Callable[[int], None] | None = None,
    checkpoint: str | Path | None = None,
    resume: bool = False,
) -> ImitationResult:
    """Imitate ``target_poses`` (T, 7) with ``method``; see the module docstring.

    Args:
        env_info: the demo's ``robosuite.make`` kwargs (the box starts at ``target_poses[0]``).
        target_poses: (T, 7) world-frame targets at the control frequency.
        method: proposes candidate pushes per step (ask/tell).
        config: seed, gap, objective weight, horizon, identification.
        progress: show a tqdm progress bar.
        on_step: called with the step index after each executed push.
        checkpoint: file to write the run's progress to after every executed push (atomically).
        resume: continue from ``checkpoint`` if it exists (made with the same demo, method and
            configuration): the result is the one an uninterrupted run gives, state for state.
    """
    start = time.perf_counter()
    target_poses = np.asarray(target_poses, dtype=float)
    scene = SceneConfig.from_dict(env_info["scene"])
    geometry = PushGeometry(box_size=scene.box_size, table_z=scene.table_top_z)
    start_axis = config.push_axis or dominant_push_axis(target_poses)
    table_half, table_xy = 0.5 * np.asarray(scene.table_full_size[:2]), np.asarray(scene.table_offset[:2])
    fingerprint = _fingerprint(env_info, target_poses, method, config)
    checkpoint = Path(checkpoint) if checkpoint is not None else None

    execution, dynamics = make_execution_env(env_info, config.gap, config.seed)
    exe = unwrap(execution)
    evaluator = make_evaluator(lambda: StateCloningWrapper(make_env(env_info)), config.workers, geometry,
                               config.w_l, config.horizon, fast=config.fast, w_v=config.w_v)
    target_vel = target_velocities(target_poses, 1.0 / CONTROL_FREQ)
    identifier = None
    if config.identification is not None:
        identifier = OnlineIdentifier(evaluator, read_dynamics(evaluator.env), config.identification, config.seed)

    steps = len(target_poses) - 1
    if resume and checkpoint is not None and checkpoint.exists():
        run = load_checkpoint(checkpoint)
        if run.fingerprint != fingerprint:
            raise InputError(f"{checkpoint}: checkpoint of another demo, method or configuration")
        execution.restore(run.snapshot)
        for k, v in run.method_state.items():
            setattr(method, k, v)
        if identifier is not None and run.identifier_state is not None:
            identifier.load_state(run.identifier_state)
        evaluator.set_counts(run.evaluations, run.rejected)
    else:
        run = _start(execution, exe, method, evaluator, target_poses, start_axis, scene, geometry, config, fingerprint)
    a, push_axis = run.arrays, run.push_axis

    for i in tqdm(range(run.step, steps), desc=f"imitate ({method.name})", disable=not progress, unit="step",
                  initial=run.step, total=steps):
        box_pose, switched = exe.box_pose, False
        if config.face_switching is not None:
            ahead = target_poses[min(i + config.face_switching.lookahead, steps), :2]
            face = choose_face(box_pose, ahead, push_axis, config.face_switching)
            if face != push_axis:
                _recontact(execution, exe, run, box_pose, push_axis, face, target_poses[i], scene, geometry)
                push_axis, box_pose, switched = face, exe.box_pose, True
        exe.set_target(target_poses[i + 1])
        snapshot = run.snapshot if i == run.step and not switched else execution.snapshot()
        face_half_width = 0.5 * float(scene.box_size[2 - abs(push_axis)])
        centre, normal, tangent = face_frame(box_pose, push_axis, scene.box_size)
        ctx = StepContext(step=i, box_pose=box_pose, target_now=target_poses[i], target_next=target_poses[i + 1],
                          error=float(np.linalg.norm(box_pose[:3] - target_poses[i, :3])),
                          face_centre=centre, normal=normal, tangent=tangent, face_half_width=face_half_width)
        best_push, best_action, best_cost = None, None, np.inf
        held = (config.rest_gate is not None and method.searches
                and target_rests(target_poses[i:], box_pose, config.rest_gate))
        if held:  # the rod waits behind the face; the search does not run
            best_push = Push(0.0, centre, normal)
            best_action = hold_action(pre_contact(box_pose, push_axis, geometry))
            a["predicted"][i] = evaluator.predict(snapshot, best_action) if identifier is not None else np.nan
        else:
            method.begin(ctx, run.rng)
        while not held and (pushes := method.ask()):
            if not method.searches:
                best_push, best_action = pushes[0], push_action(exe, pushes[0], geometry)
                continue
            aims = steer_targets(box_pose, target_poses[i + 1 : i + 1 + config.horizon], config.steer_gain)
            cand_costs, cand_actions, outcomes = evaluator.evaluate(snapshot, pushes, aims,
                                                                    target_vel[i + 1 : i + 1 + config.horizon])
            cand_costs += np.array([p.penalty for p in pushes])
            method.tell(pushes, cand_costs)
            k = int(np.argmin(cand_costs))
            if cand_costs[k] < best_cost:
                best_push, best_action, best_cost = pushes[k], cand_actions[k], float(cand_costs[k])
                a["predicted"][i] = outcomes[k]
        if best_action is None:
            raise SimulationFault(f"step {i}: every candidate push faulted in the search env "
                                  f"({evaluator.rejected})", step=i)
        a["held"][i] = held
        if identifier is not None:
            if not method.searches:
                a["predicted"][i] = evaluator.predict(snapshot, best_action)
            identifier.apply(np.zeros(3))
            a["nominal_predicted"][i] = evaluator.predict(snapshot, best_action)
            identifier.apply()
        a["action_index"][i], a["push_axes"][i] = len(run.actions), push_axis
        run.states.append(exe.sim.get_state().flatten())
        run.actions.append(best_action)
        execution.step(best_action)
        a["achieved"][i + 1] = exe.box_pose
        reason = fault(a["achieved"][i + 1], scene.box_rest_z(), table_half, table_xy)
        if reason is not None:
            raise SimulationFault(f"step {i}: the execution env faulted ({reason}); box pose "
                                  f"{np.round(a['achieved'][i + 1], 4).tolist()}", step=i)
        if identifier is not None:
            identifier.record(snapshot, best_action, a["achieved"][i + 1])
        a["forces"][i], a["costs"][i] = best_push.f, best_cost if method.searches else np.nan
        a["contacts"][i], a["normals"][i] = best_push.contact, best_push.normal
        a["directions"][i] = best_push.normal if best_push.direction is None else best_push.direction
        if checkpoint is not None:
            run.step, run.snapshot, run.push_axis = i + 1, execution.snapshot(), push_axis
            run.method_state = _method_state(method)
            run.identifier_state = identifier.state() if identifier is not None else None
            run.evaluations, run.rejected = evaluator.evaluations, evaluator.rejected
            _write_checkpoint(checkpoint, run, time.perf_counter() - start)
        if on_step is not None:
            on_step(i)

    evaluator.close()
    achieved = a["achieved"]
    metrics: dict[str, Any] = summary(achieved[1:], target_poses[1:])
    pushes = np.flatnonzero(~a["held"])
    first = int(pushes[0]) if len(pushes) else steps  # the box's pose before its first push
    metrics.update(pre_push_motion(achieved[first], target_poses[0]))
    metrics.update(
        steps=steps,
        approach_steps=run.approach_steps,
        rest_steps=int(a["held"].sum()),
        face_switches=int(np.count_nonzero(np.diff(np.concatenate([[start_axis], a["push_axes"]])))),
        candidate_evaluations=evaluator.evaluations,
        rejected_candidates=evaluator.rejected,
        wall_time_s=run.elapsed + time.perf_counter() - start,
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


def _start(execution, exe, method: Method, evaluator, target_poses: np.ndarray, push_axis: int,
           scene: SceneConfig, geometry: PushGeometry, config: ImitationConfig, fingerprint: str) -> _Progress:
    """The run up to its first push: the approach (rod up, across and down behind the pushed
    face, the box untouched) and, for the baseline, the force calibration."""
    states: list[np.ndarray] = []
    actions: list[np.ndarray] = []
    exe.set_target(target_poses[0])
    path = ApproachPath.to_face(_eef(exe), exe.box_pose, push_axis, geometry, CONTROL_FREQ)
    while (goal := path.next_goal(_eef(exe))) is not None:
        states.append(exe.sim.get_state().flatten())
        actions.append(hold_action(goal))
        execution.step(actions[-1])
    snapshot = execution.snapshot()
    if hasattr(method, "calibrate"):
        method.calibrate(_open_loop_error(evaluator, snapshot, target_poses, push_axis, scene))
    steps = len(target_poses) - 1
    achieved = np.empty_like(target_poses)
    achieved[0] = exe.box_pose
    arrays = {
        "achieved": achieved, "forces": np.empty(steps), "costs": np.full(steps, np.nan),
        "contacts": np.empty((steps, 3)), "normals": np.empty((steps, 3)), "directions": np.empty((steps, 3)),
        "predicted": np.full((steps, 7), np.nan), "nominal_predicted": np.full((steps, 7), np.nan),
        "action_index": np.zeros(steps, dtype=np.int64), "push_axes": np.zeros(steps, dtype=np.int64),
        "held": np.zeros(steps, dtype=bool),
    }
    return _Progress(fingerprint=fingerprint, step=0, snapshot=snapshot, rng=np.random.default_rng(config.seed),
                     method_state=_method_state(method), identifier_state=None, states=states, actions=actions,
                     approach_steps=len(actions), push_axis=push_axis, arrays=arrays, evaluations=0, rejected={},
                     elapsed=0.0)


def _recontact(execution, exe, run: _Progress, box_pose: np.ndarray, old_axis: int, new_axis: int,
               target: np.ndarray, scene: SceneConfig, geometry: PushGeometry) -> None:
    """Take the rod from face ``old_axis`` to behind face ``new_axis`` in the execution env,
    recording the steps (the ghost stays at ``target``, the box is not touched)."""
    _, old_normal, _ = face_frame(box_pose, old_axis, scene.box_size)
    exe.set_target(target)
    path = ApproachPath.to_face(_eef(exe), box_pose, new_axis, geometry, CONTROL_FREQ, leave_normal=old_normal)
    while (goal := path.next_goal(_eef(exe))) is not None:
        run.states.append(exe.sim.get_state().flatten())
        run.actions.append(hold_action(goal))
        execution.step(run.actions[-1])


def _eef(exe) -> np.ndarray:
    """(3,) the end-effector site's world position, metres."""
    return np.array(exe.sim.data.site_xpos[exe.robots[0].eef_site_id["right"]])


def _write_checkpoint(path: Path, run: _Progress, elapsed_here: float) -> None:
    saved = dataclasses.replace(run, elapsed=run.elapsed + elapsed_here)
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as f:
            pickle.dump(saved, f, protocol=pickle.HIGHEST_PROTOCOL)


def target_velocities(target_poses: np.ndarray, dt: float) -> np.ndarray:
    """(T, 3) linear velocities of the targets (T, 7), m/s: central differences, one-sided at
    the ends; ``dt`` the time between targets, s."""
    return np.gradient(np.asarray(target_poses, dtype=float)[:, :3], dt, axis=0)


def steer_targets(box_pose: np.ndarray, targets: np.ndarray, gain: float) -> np.ndarray:
    """Targets (H, 7) whose yaw is turned by ``atan(gain · l)`` towards the path, ``l`` the
    box's signed lateral offset (m) from the first target, measured across its heading."""
    if gain == 0.0:
        return targets
    from scipy.spatial.transform import Rotation

    rot = Rotation.from_quat(targets[:, [4, 5, 6, 3]])
    heading = rot[0].apply([1.0, 0.0, 0.0])
    left = np.array([-heading[1], heading[0], 0.0])
    lateral = float((targets[0, :3] - box_pose[:3]) @ left)
    turn = Rotation.from_euler("z", np.arctan(gain * lateral))
    out = targets.copy()
    out[:, [4, 5, 6, 3]] = (turn * rot).as_quat()
    return out


def _open_loop_error(evaluator: SerialEvaluator, snapshot, target_poses: np.ndarray, push_axis: int,
                     scene: SceneConfig) -> Callable[[float], float]:
    """``f ↦`` mean position error (m) of pushing the face centre with ``f`` for the whole run,
    open loop, in the search env from ``snapshot`` (calibrates the constant-push baseline)."""

    def error(f: float) -> float:
        evaluator.restore(snapshot)
        pose, errors = evaluator.env.box_pose, []
        for target in target_poses[1:]:
            centre, normal, _ = face_frame(pose, push_axis, scene.box_size)
            pose = evaluator.step(push_action(evaluator.env, Push(f, centre, normal), evaluator.geometry))
            errors.append(np.linalg.norm(pose[:3] - target[:3]))
        return float(np.mean(errors))

    return error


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


__all__ = ["ImitationConfig", "ImitationResult", "imitate", "dominant_push_axis"]
