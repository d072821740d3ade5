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
first state.
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass, field
from typing import Any, Callable

import numpy as np
from tqdm import tqdm

from robosuite_push.config import GapConfig, SceneConfig
from robosuite_push.control.ik import Push, PushGeometry, approach_waypoints, face_frame, hold_action, push_action
from robosuite_push.env.cloning import StateCloningWrapper
from robosuite_push.env.execution import make_execution_env, read_dynamics
from robosuite_push.env.factory import CONTROL_FREQ, make_env, unwrap
from robosuite_push.env.pusher import ROD_RADIUS
from robosuite_push.metrics import summary
from robosuite_push.search.evaluate import SerialEvaluator, make_evaluator
from robosuite_push.search.identification import IdentificationConfig, OnlineIdentifier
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
        identification: fit the search env's box mass and friction online; ``None``: off.
        fast: evaluate candidates with the compiled OSC step (same results as ``env.step``).
        workers: search envs evaluating candidates in parallel (same results as 1).
    """

    seed: int = 0
    gap: GapConfig | None = field(default_factory=GapConfig)
    w_l: float = 100.0
    push_axis: int | None = None
    horizon: int = 1
    steer_gain: float = 0.0
    identification: IdentificationConfig | None = None
    fast: bool = True
    workers: int = 1


@dataclass
class ImitationResult:
    """What a run did. Step arrays have one row per push (``T − 1`` for ``T`` targets).

    Attributes:
        states: (K, 1+nq+nv) execution env states before each action (approach and pushes).
        actions: (K, 6) executed OSC actions.
        approach_steps: how many of the first actions are the approach.
        achieved: (T, 7) execution env box pose at each target time (row 0: the start).
        targets: (T, 7) the target poses.
        forces: (T−1,) executed push force f, newtons.
        contacts: (T−1, 3) executed contact points, world frame, metres.
        normals: (T−1, 3) inward normals of the pushed face, world frame.
        directions: (T−1, 3) executed force directions, world frame.
        costs: (T−1,) eq. 3 cost of the executed push in the search env (NaN: no search).
        predicted: (T−1, 7) the search env's prediction of the box pose after each push.
        execution_dynamics: nominal and drawn dynamics of the execution env.
        metrics: :func:`robosuite_push.metrics.summary` plus counts and wall time.
    """

    states: np.ndarray
    actions: np.ndarray
    approach_steps: int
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


def dominant_push_axis(target_poses: np.ndarray) -> int:
    """Signed box axis (``±1`` = ±x, ``±2`` = ±y) closest to the net displacement of the
    target trajectory, expressed in the box's initial frame."""
    from scipy.spatial.transform import Rotation

    rot0 = Rotation.from_quat(np.roll(target_poses[0, 3:], -1))
    d = rot0.inv().apply(target_poses[-1, :3] - target_poses[0, :3])
    axis = int(np.argmax(np.abs(d[:2])))
    return int(np.sign(d[axis]) or 1) * (axis + 1)


def imitate(
    env_info: dict[str, Any],
    target_poses: np.ndarray,
    method: Method,
    config: ImitationConfig = ImitationConfig(),
    progress: bool = True,
    on_step: Callable[[int], None] | None = None,
) -> ImitationResult:
    """Imitate ``target_poses`` (T, 7) with ``method``; see the module docstring.

    Args:
        env_info: the demo's ``robosuite.make`` kwargs (the box starts at ``target_poses[0]``).
        target_poses: (T, 7) world-frame targets at the control frequency.
        method: proposes candidate pushes per step (ask/tell).
        config: seed, gap, objective weight, horizon, identification.
        progress: show a tqdm progress bar.
        on_step: called with the step index after each executed push.
    """
    start = time.perf_counter()
    target_poses = np.asarray(target_poses, dtype=float)
    scene = SceneConfig.from_dict(env_info["scene"])
    geometry = PushGeometry(box_size=scene.box_size, table_z=scene.table_top_z)
    push_axis = config.push_axis or dominant_push_axis(target_poses)
    face_axis = abs(push_axis) - 1
    face_half_width = 0.5 * float(scene.box_size[1 - face_axis])
    rng = np.random.default_rng(config.seed)

    execution, dynamics = make_execution_env(env_info, config.gap, config.seed)
    exe = unwrap(execution)
    evaluator = make_evaluator(lambda: StateCloningWrapper(make_env(env_info)), config.workers, geometry,
                               config.w_l, config.horizon, fast=config.fast)
    identifier = None
    if config.identification is not None:
        identifier = OnlineIdentifier(evaluator, read_dynamics(evaluator.env), config.identification, config.seed)

    states: list[np.ndarray] = []
    actions: list[np.ndarray] = []

    def execute(action: np.ndarray) -> None:
        states.append(exe.sim.get_state().flatten())
        actions.append(action)
        execution.step(action)

    # Approach: rod up, across and down behind the pushed face, the box untouched.
    exe.set_target(target_poses[0])
    centre, normal, _ = face_frame(exe.box_pose, push_axis, scene.box_size)
    pre_contact = centre - normal * (ROD_RADIUS + geometry.standoff)
    pre_contact[2] = geometry.site_z
    eef = np.array(exe.sim.data.site_xpos[exe.robots[0].eef_site_id["right"]])
    for goal in approach_waypoints(eef, pre_contact, geometry, CONTROL_FREQ):
        execute(hold_action(goal))
    approach_steps = len(actions)

    if hasattr(method, "calibrate"):
        method.calibrate(_open_loop_error(evaluator, execution.snapshot(), target_poses, push_axis, scene))

    steps = len(target_poses) - 1
    achieved = np.empty_like(target_poses)
    achieved[0] = exe.box_pose
    forces, costs = np.empty(steps), np.full(steps, np.nan)
    contacts, normals, directions = np.empty((steps, 3)), np.empty((steps, 3)), np.empty((steps, 3))
    predicted, nominal_predicted = np.full((steps, 7), np.nan), np.full((steps, 7), np.nan)
    for i in tqdm(range(steps), desc=f"imitate ({method.name})", disable=not progress, unit="step"):
        exe.set_target(target_poses[i + 1])
        box_pose = exe.box_pose
        centre, normal, tangent = face_frame(box_pose, push_axis, scene.box_size)
        ctx = StepContext(step=i, box_pose=box_pose, target_now=target_poses[i], target_next=target_poses[i + 1],
                          error=float(np.linalg.norm(box_pose[:3] - target_poses[i, :3])),
                          face_centre=centre, normal=normal, tangent=tangent, face_half_width=face_half_width)
        snapshot = execution.snapshot() if (method.searches or identifier) else None
        method.begin(ctx, rng)
        best_push, best_action, best_cost = None, None, np.inf
        while pushes := method.ask():
            if not method.searches:
                best_push, best_action = pushes[0], push_action(exe, pushes[0], geometry)
                continue
            aims = steer_targets(box_pose, target_poses[i + 1 : i + 1 + config.horizon], config.steer_gain)
            cand_costs, cand_actions, outcomes = evaluator.evaluate(snapshot, pushes, aims)
            cand_costs += np.array([p.penalty for p in pushes])
            method.tell(pushes, cand_costs)
            k = int(np.argmin(cand_costs))
            if cand_costs[k] < best_cost:
                best_push, best_action, best_cost = pushes[k], cand_actions[k], float(cand_costs[k])
                predicted[i] = outcomes[k]
        if identifier is not None:
            if not method.searches:
                predicted[i] = evaluator.predict(snapshot, best_action)
            identifier.apply(np.zeros(2))
            nominal_predicted[i] = evaluator.predict(snapshot, best_action)
            identifier.apply()
        execute(best_action)
        achieved[i + 1] = exe.box_pose
        if identifier is not None:
            identifier.record(snapshot, best_action, achieved[i + 1])
        forces[i], costs[i] = best_push.f, best_cost if method.searches else np.nan
        contacts[i], normals[i] = best_push.contact, best_push.normal
        directions[i] = best_push.normal if best_push.direction is None else best_push.direction
        if on_step is not None:
            on_step(i)

    evaluator.close()
    metrics: dict[str, Any] = summary(achieved[1:], target_poses[1:])
    metrics.update(
        steps=steps,
        approach_steps=approach_steps,
        candidate_evaluations=evaluator.evaluations,
        wall_time_s=time.perf_counter() - start,
        execution_dynamics=dynamics,
    )
    if identifier is not None:
        metrics["identification"] = _identification_report(identifier, dynamics, predicted, nominal_predicted,
                                                            achieved[1:])
    return ImitationResult(
        states=np.array(states), actions=np.array(actions), approach_steps=approach_steps,
        achieved=achieved, targets=target_poses, forces=forces, contacts=contacts, normals=normals,
        directions=directions, costs=costs, predicted=predicted, execution_dynamics=dynamics, metrics=metrics,
    )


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
    true = dynamics["drawn"]
    return {
        "estimated": identifier.estimate(),
        "true": {"box_mass": true["box_mass"], "contact_friction": true["contact_friction"],
                 "friction_force_n": true["box_mass"] * true["contact_friction"] * 9.81},
        "nominal": {"box_mass": identifier.nominal_mass, "contact_friction": identifier.nominal_friction},
        "prediction_error_mm": {"first_half": float(err[:half].mean()), "second_half": float(err[half:].mean())},
        "nominal_prediction_error_mm": {"first_half": float(nom[:half].mean()),
                                        "second_half": float(nom[half:].mean())},
        "history": [list(h) for h in identifier.history],
    }


def config_dict(method: Method, config: ImitationConfig) -> dict[str, Any]:
    """The search configuration as JSON-able values, for result files."""
    return {"method": asdict(method), "imitation": asdict(config)}


__all__ = ["ImitationConfig", "ImitationResult", "imitate", "dominant_push_axis"]
