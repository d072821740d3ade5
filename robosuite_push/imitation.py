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
from robosuite_push.env.execution import make_execution_env
from robosuite_push.env.factory import CONTROL_FREQ, make_env, unwrap
from robosuite_push.env.pusher import ROD_RADIUS
from robosuite_push.metrics import pose_cost, position_errors, summary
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
    """

    seed: int = 0
    gap: GapConfig | None = field(default_factory=GapConfig)
    w_l: float = 100.0
    push_axis: int | None = None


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
        normals: (T−1, 3) executed push directions, world frame.
        costs: (T−1,) eq. 3 cost of the executed push in the search env.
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
    costs: np.ndarray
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
        method: proposes candidate pushes per step.
        config: seed, gap and objective weight.
        progress: show a tqdm progress bar.
        on_step: called with the step index after each executed push.
    """
    start = time.perf_counter()
    scene = SceneConfig.from_dict(env_info["scene"])
    geometry = PushGeometry(box_size=scene.box_size, table_z=scene.table_top_z)
    push_axis = config.push_axis or dominant_push_axis(target_poses)
    rng = np.random.default_rng(config.seed)

    search = StateCloningWrapper(make_env(env_info))
    execution, dynamics = make_execution_env(env_info, config.gap, config.seed)
    exe = unwrap(execution)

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

    evaluations = 0
    if hasattr(method, "calibrate"):
        start_snapshot = execution.snapshot()

        def open_loop_error(f: float) -> float:
            nonlocal evaluations
            search.restore(start_snapshot)
            env = unwrap(search)
            errors = []
            for target in target_poses[1:]:
                centre, normal, _ = face_frame(env.box_pose, push_axis, scene.box_size)
                search.step(push_action(env, Push(f, centre, normal), geometry))
                errors.append(np.linalg.norm(env.box_pose[:3] - target[:3]))
            evaluations += len(target_poses) - 1
            return float(np.mean(errors))

        method.calibrate(open_loop_error)

    steps = len(target_poses) - 1
    achieved = np.empty_like(target_poses)
    achieved[0] = exe.box_pose
    forces, contacts, normals, costs = (np.empty(steps), np.empty((steps, 3)), np.empty((steps, 3)), np.empty(steps))
    for i in tqdm(range(steps), desc=f"imitate ({method.name})", disable=not progress, unit="step"):
        target_next = target_poses[i + 1]
        exe.set_target(target_next)
        box_pose = exe.box_pose
        centre, normal, tangent = face_frame(box_pose, push_axis, scene.box_size)
        ctx = StepContext(
            step=i,
            box_pose=box_pose,
            target_now=target_poses[i],
            target_next=target_next,
            error=float(np.linalg.norm(box_pose[:3] - target_poses[i, :3])),
            face_centre=centre,
            normal=normal,
            tangent=tangent,
        )
        pushes = method.propose(ctx, rng)
        if len(pushes) == 1:
            best, best_action, cost = 0, push_action(exe, pushes[0], geometry), np.nan
        else:
            snapshot = execution.snapshot()
            candidate_actions, outcomes = [], np.empty((len(pushes), 7))
            for k, push in enumerate(pushes):
                search.restore(snapshot)
                action = push_action(unwrap(search), push, geometry)
                search.step(action)
                candidate_actions.append(action)
                outcomes[k] = unwrap(search).box_pose
            candidate_costs = pose_cost(outcomes, target_next, config.w_l)
            evaluations += len(pushes)
            method.tell(ctx, pushes, candidate_costs)
            best = int(np.argmin(candidate_costs))
            best_action, cost = candidate_actions[best], float(candidate_costs[best])
        execute(best_action)
        achieved[i + 1] = exe.box_pose
        forces[i], contacts[i], normals[i], costs[i] = pushes[best].f, pushes[best].contact, pushes[best].normal, cost
        if on_step is not None:
            on_step(i)

    metrics: dict[str, Any] = summary(achieved[1:], target_poses[1:])
    metrics.update(
        steps=steps,
        approach_steps=approach_steps,
        candidate_evaluations=evaluations,
        wall_time_s=time.perf_counter() - start,
        execution_dynamics=dynamics,
    )
    return ImitationResult(
        states=np.array(states),
        actions=np.array(actions),
        approach_steps=approach_steps,
        achieved=achieved,
        targets=np.asarray(target_poses, dtype=float),
        forces=forces,
        contacts=contacts,
        normals=normals,
        costs=costs,
        execution_dynamics=dynamics,
        metrics=metrics,
    )


def config_dict(method: Method, config: ImitationConfig) -> dict[str, Any]:
    """The search configuration as JSON-able values, for result files."""
    return {"method": asdict(method), "imitation": asdict(config)}


__all__ = ["ImitationConfig", "ImitationResult", "imitate", "dominant_push_axis", "position_errors"]
