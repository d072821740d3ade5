"""A policy that imitates a demo's box trajectory, for a user's own ``env.step`` loop.

    policy = VideoImitationPolicy.from_settings(demo, JobSettings())
    policy.reset(env)                   # env: a PushBox env built from policy.env_info
    while not policy.done:
        obs, reward, done, info = env.step(policy.act(obs))

The env is the world the policy acts in (for :func:`~robosuite_push.imitation.imitate`, the
dynamics-randomized execution env). The policy keeps *search* envs of its own, with the demo's
nominal dynamics, and at every push restores them to a complete snapshot of the env's state
(:mod:`robosuite_push.env.cloning`) to score the candidates: it reads the env directly, so the
observation handed to :meth:`~VideoImitationPolicy.act` is not used.

The actions, in order (OSC actions (6,): an absolute world-frame end-effector position, metres,
and an axis-angle orientation, rod down):

1. the approach: rod up, across above the box and down behind the pushed face (box untouched);
2. per target step ``i`` (:meth:`~VideoImitationPolicy.plan_step`, the per-step decision): with
   face switching, a re-contact first if the path has left the pushed face's reach (back off,
   around the box, down behind another face; the demo's clock waits), then one push, searched
   for the box to reach target ``i + 1`` (report, eq. 2–3). With online identification, each
   executed push is kept and the search envs' box mass and friction refitted.
"""

from __future__ import annotations

import copy
import os
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterator

import mujoco
import numpy as np

from robosuite_push.config import GapConfig, SceneConfig
from robosuite_push.control.approach import ApproachPath, ApproachSettings, backoff_step, staging_point
from robosuite_push.control.faces import FaceSwitching, choose_face, dominant_push_axis, recontact_offset
from robosuite_push.control.ik import Push, PushGeometry, face_frame, hold_action, pre_contact, push_action
from robosuite_push.control.rest import RestGate, final_approach, final_rest, rest_ahead
from robosuite_push.env.cloning import StateCloningWrapper, take_snapshot
from robosuite_push.env.execution import read_dynamics
from robosuite_push.env.factory import CONTROL_FREQ, make_env, unwrap
from robosuite_push.env.pusher import ROD_RADIUS
from robosuite_push.errors import SimulationFault
from robosuite_push.phases import PhaseTimer
from robosuite_push.search.evaluate import make_evaluator
from robosuite_push.search.identification import IdentificationConfig, OnlineIdentifier
from robosuite_push.search.methods import Method, StepContext

@dataclass(frozen=True)
class ImitationConfig:
    """How a run imitates a demo.

    Attributes:
        seed: seeds the search's sampling and the identifier (and, in
            :func:`~robosuite_push.imitation.imitate`, the execution env's dynamics draw).
        gap: the sim-to-real gap of the execution env :func:`~robosuite_push.imitation.imitate`
            builds; ``None`` for none (debugging only). The policy itself acts in whatever env it
            is given and does not use it.
        w_l: weight of the orientation term of eq. 3 (metres per unit of ``1 − |q·q*|``;
            100 makes 1° of yaw cost as much as 3.8 mm).
        push_axis: signed box axis to push along (``+1`` = +x … ``-2`` = −y); ``None``: the
            axis closest to the demo's net displacement.
        horizon: control steps each candidate is scored over (receding horizon; 1 = the report).
        steer_gain: rad/m. A pushed box corrects a sideways error only by turning first; with a
            gain ``k`` the orientation targets of the search are turned towards the path by
            ``atan(k · l)``, ``l`` the box's offset across the path's heading (the targets'
            velocity; :func:`steer_targets`). 0 = eq. 3 as the report has it. Metrics always use
            the true targets.
        w_v: seconds. Adds ``w_v ‖v − v*‖`` to each candidate's cost, ``v`` the box's simulated
            velocity and ``v*`` the targets' (central differences): a one-step search that sees
            only positions catches up too hard and overshoots — a pushed box cannot be braked.
        identification: fit the search env's box mass and friction online; ``None``: off.
        face_switching: re-contact another face when the path leaves the pushed one's reach
            (see :mod:`robosuite_push.control.faces`); ``None``: push one face all along.
        rest_gate: while the target rests and the box is on it, the rod waits behind the face and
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


@dataclass(frozen=True)
class ActionInfo:
    """What the action :meth:`VideoImitationPolicy.act` returned last is for.

    Attributes:
        kind: ``"approach"``, ``"recontact"`` or ``"push"`` (one per target step; a held push
            while the target rests too).
        step: the target step it serves: push ``step`` aims at target ``step + 1``; a re-contact
            comes before push ``step``; the approach before push 0.
        push_axis: the face pushed (push), or being gone to (re-contact, approach).
        push: the push chosen (force, contact, direction; world frame, SI); pushes only.
        cost: its cost in the search env (eq. 3 plus the cost's extra terms, metres); NaN if the
            method does not search.
        predicted: (7,) the search env's box pose after the push; NaN if not simulated.
        nominal_predicted: (7,) the same with the nominal dynamics (identification only, else NaN).
        held: the push holds the rod behind the face while the target rests (no search).
    """

    kind: str
    step: int
    push_axis: int
    push: Push | None = None
    cost: float = float("nan")
    predicted: np.ndarray = field(default_factory=lambda: np.full(7, np.nan))
    nominal_predicted: np.ndarray = field(default_factory=lambda: np.full(7, np.nan))
    held: bool = False


def target_velocities(target_poses: np.ndarray, dt: float) -> np.ndarray:
    """(T, 3) linear velocities of the targets (T, 7), m/s: central differences, one-sided at
    the ends; ``dt`` the time between targets, s."""
    return np.gradient(np.asarray(target_poses, dtype=float)[:, :3], dt, axis=0)


def steer_targets(box_pose: np.ndarray, targets: np.ndarray, velocity: np.ndarray, gain: float) -> np.ndarray:
    """Targets (H, 7) whose yaw is turned by ``atan(gain · l)`` towards the path.

    Args:
        box_pose: (7,) the box now, world frame.
        targets: (H, 7) the next targets, world frame.
        velocity: (3,) the first target's velocity, m/s: the path's heading. A target at rest
            (under 1 mm/s) has no heading, and its targets are returned as they are.
        gain: rad/m; ``l`` is the box's signed offset (m) from the first target across the
            heading, positive with the path to the box's left (the box then turns left).
    """
    if gain == 0.0:
        return targets
    speed = float(np.hypot(velocity[0], velocity[1]))
    if speed < 1e-3:
        return targets
    from scipy.spatial.transform import Rotation

    left = np.array([-velocity[1], velocity[0]]) / speed
    lateral = float((targets[0, :2] - box_pose[:2]) @ left)
    turn = Rotation.from_euler("z", np.arctan(gain * lateral))
    out = targets.copy()
    out[:, [4, 5, 6, 3]] = (turn * Rotation.from_quat(targets[:, [4, 5, 6, 3]])).as_quat()
    return out


class VideoImitationPolicy:
    """Imitates a target box trajectory in the env it is reset with (see the module docstring).

    Args:
        demo: a :class:`~robosuite_push.demo.io.Demo`, the path of a demo file, or the target
            poses themselves, (T, 7) ``[x, y, z, qw, qx, qy, qz]`` world frame, metres, one per
            control step (then ``env_info`` is needed).
        method: proposes candidate pushes per step (:mod:`robosuite_push.search.methods`).
        config: the search's configuration (its ``gap`` is not the policy's).
        env_info: the ``robosuite.make`` kwargs of the world to search in (default: the demo's);
            the env given to :meth:`reset` must have the same model layout.

    A policy runs one episode: make another for the next.
    """

    def __init__(self, demo: Any, method: Method, config: ImitationConfig = ImitationConfig(),
                 env_info: dict[str, Any] | None = None) -> None:
        if isinstance(demo, (str, os.PathLike)):
            from robosuite_push.demo.io import read_demo

            demo = read_demo(Path(demo))
        if hasattr(demo, "target_poses"):
            env_info = env_info or demo.env_info
            demo = demo.target_poses
        if env_info is None:
            raise ValueError("env_info is needed when the targets are given as an array")
        self.env_info = env_info
        self.target_poses = np.asarray(demo, dtype=float)
        self.method, self.config = method, config
        self.steps = len(self.target_poses) - 1
        scene = SceneConfig.from_dict(env_info["scene"])
        self._box_size = scene.box_size
        self._geometry = PushGeometry(box_size=scene.box_size, table_z=scene.table_top_z)
        self.start_axis = config.push_axis or dominant_push_axis(self.target_poses)
        self._target_vel = target_velocities(self.target_poses, 1.0 / CONTROL_FREQ)
        self._end = self._path_end()

        def search_env():
            # the nominal world, colliding only what a push touches (PushBox)
            return StateCloningWrapper(make_env(env_info, push_contacts_only=True))

        self.evaluator = make_evaluator(search_env, config.workers, self._geometry, config.w_l, config.horizon,
                                        fast=config.fast, w_v=config.w_v)
        robot = unwrap(self.evaluator.env).robots[0]
        arm = robot.composite_controller.part_controllers["right"]
        self._base_xy = np.array(robot.sim.data.get_body_xpos(robot.robot_model.root_body)[:2])  # world, m
        self._lag = np.asarray(arm.kd[:3], dtype=float) / np.asarray(arm.kp[:3], dtype=float)  # s
        self.identifier = None
        if config.identification is not None:
            self.identifier = OnlineIdentifier(self.evaluator, read_dynamics(self.evaluator.env),
                                               config.identification, config.seed)
        self.push_axis = self.start_axis
        self.last: ActionInfo | None = None
        self._env = None
        self._rng = np.random.default_rng(config.seed)
        self._next_step = 0
        #: How many legs of the approach and the re-contacts stalled so far
        #: (:attr:`~robosuite_push.control.approach.ApproachPath.stalls`).
        self.stalls = 0
        self._pending = None  # (snapshot before, action) of the push executed last, not yet taken in
        self._plan: Iterator[np.ndarray] = iter(())
        #: Wall time of the policy's own work: ``approach`` (and re-contacts), ``search`` and
        #: ``identification`` (:mod:`robosuite_push.phases`), seconds.
        self.phases = PhaseTimer()

    @classmethod
    def from_settings(cls, demo: Any, settings=None) -> "VideoImitationPolicy":
        """A policy configured as ``scripts/imitate.py`` is by its options
        (:class:`~robosuite_push.run.JobSettings`; default: imitate.py's defaults). With a
        ``pusher_friction``, :attr:`env_info` holds it: build the env from that."""
        from robosuite_push.demo.io import Demo, read_demo
        from robosuite_push.run import JobSettings, with_pusher_friction
        from robosuite_push.search.methods import make_method

        settings = settings or JobSettings()
        if isinstance(demo, (str, os.PathLike)):
            demo = read_demo(Path(demo))
        if not isinstance(demo, Demo):
            raise ValueError("from_settings needs a Demo or a demo file")
        demo = with_pusher_friction(demo, settings.pusher_friction)
        method = make_method(settings.method, settings.samples, settings.force_cost, settings.pusher_friction,
                             settings.mpc_horizon, settings.mpc_decay, settings.mpc_backoff, settings.mpc_contact)
        return cls(demo, method, settings.imitation_config(method.name))

    @property
    def done(self) -> bool:
        """Whether every push of the demo has been returned."""
        return self._next_step >= self.steps

    @property
    def next_step(self) -> int:
        """The next push to choose (``steps`` when done)."""
        return self._next_step

    def reset(self, env, state: dict[str, Any] | None = None) -> None:
        """Start acting in ``env`` (any stack of robosuite wrappers around a PushBox env built
        from :attr:`env_info`, at its start), or continue where :meth:`state` was taken (``env``
        then restored to the state it had then)."""
        if self._env is not None:
            raise RuntimeError("a VideoImitationPolicy runs one episode; make a new one for the next")
        env = unwrap(env)
        if not hasattr(env, "box_pose") or getattr(env, "control_freq", None) != CONTROL_FREQ:
            raise ValueError(f"the env must be a PushBox env at control_freq={CONTROL_FREQ}")
        if env.sim.get_state().flatten().size != self.evaluator.env.sim.get_state().flatten().size:
            raise ValueError("the env's model differs from the policy's env_info (state sizes differ)")
        self._env = env
        first = 0
        if state is not None:
            first, self.push_axis = int(state["step"]), int(state["push_axis"])
            self._rng.bit_generator.state = state["rng"]
            for name, value in state["method"].items():
                setattr(self.method, name, value)
            if self.identifier is not None and state["identifier"] is not None:
                self.identifier.load_state(state["identifier"])
            self.evaluator.set_counts(int(state["evaluations"]), dict(state["rejected"]))
            self.stalls = int(state.get("stalls", 0))  # (checkpoints from before stop 41 have none)
        self._next_step = first
        self._plan = self._actions(first)

    def act(self, obs: Any = None) -> np.ndarray:
        """The next action (6,) for the env; :attr:`last` says what it is for. ``obs`` is not
        used (the policy reads the env's full state)."""
        if self._env is None:
            raise RuntimeError("reset(env) before act()")
        self.update()
        fitted, start = self.phases.seconds["identification"], time.perf_counter()
        action = next(self._plan, None)
        if action is None:
            raise RuntimeError("the demo is done: every push has been returned")
        # the identification's share of a push (its predictions) is counted to it, not the search
        elapsed = time.perf_counter() - start - (self.phases.seconds["identification"] - fitted)
        self.phases.add("search" if self.last.kind == "push" else "approach", elapsed)
        return action

    def update(self) -> None:
        """Take in the outcome of the push executed last (identification keeps it and may refit).
        :meth:`act` does this itself; call it to do it now (e.g. before :meth:`state`)."""
        if self._pending is None:
            return
        snapshot, action = self._pending
        self._pending = None
        if self.identifier is not None:
            with self.phases("identification"):
                self.identifier.record(snapshot, action, self._env.box_pose)

    def state(self) -> dict[str, Any]:
        """Plain data to continue from (:meth:`reset` with ``state``), taken after a push has
        been executed and :meth:`update` d: the next push, the face, the search's random state,
        what the method carries between steps, the identifier's state and the evaluation counts."""
        carried = getattr(self.method, "carried", ())
        return {
            "step": self._next_step,
            "push_axis": self.push_axis,
            "rng": self._rng.bit_generator.state,
            # copies: a checkpoint may be written pushes after this was taken
            "method": {name: copy.deepcopy(getattr(self.method, name)) for name in carried},
            "identifier": self.identifier.state() if self.identifier is not None else None,
            "evaluations": self.evaluator.evaluations,
            "rejected": dict(self.evaluator.rejected),
            "stalls": self.stalls,
        }

    def close(self) -> None:
        """Stop the search envs' worker threads."""
        self.evaluator.close()

    # ------------------------------------------------------------------ the plan

    def _actions(self, first: int) -> Iterator[np.ndarray]:
        """Every action from push ``first`` on (from the approach if ``first`` is 0)."""
        if first == 0:
            yield from self._approach()
            if hasattr(self.method, "calibrate"):
                self.method.calibrate(self._open_loop_error(take_snapshot(self._env)))
        for i in range(first, self.steps):
            yield from self.plan_step(i)

    def plan_step(self, i: int) -> Iterator[np.ndarray]:
        """The per-step decision: the actions of target step ``i``, each yielded when the env has
        executed the one before. With face switching, a re-contact first when the path
        ``lookahead`` steps ahead has left the pushed face's reach; then the push towards
        target ``i + 1``."""
        env, switching = self._env, self.config.face_switching
        box_pose = env.box_pose
        if switching is not None:
            face = self._choose_face(i, box_pose)
            if face != self.push_axis:
                yield from self._recontact(i, box_pose, face)
                self.push_axis, box_pose = face, env.box_pose
                if hasattr(self.method, "replan"):  # what it carries of the old face's contact
                    self.method.replan()
        yield self._push(i, box_pose)

    def _approach(self) -> Iterator[np.ndarray]:
        """Up, across above the box and down behind the pushed face, closed loop
        (:class:`~robosuite_push.control.approach.ApproachPath`; the ghost at the start)."""
        env = self._env
        env.set_target(self.target_poses[0])
        path = ApproachPath.to_face(self._eef(), env.box_pose, self.push_axis, self._geometry, CONTROL_FREQ)
        while (goal := path.next_goal(self._eef())) is not None:
            self.last = ActionInfo("approach", 0, self.push_axis)
            yield hold_action(goal)
        self.stalls += len(path.stalls)

    def _recontact(self, i: int, box_pose: np.ndarray, face: int) -> Iterator[np.ndarray]:
        """From the pushed face to behind ``face``, closed loop (the box untouched, the ghost
        waiting at target ``i``), where on it the path's next steps want the push
        (:func:`~robosuite_push.control.faces.recontact_offset`)."""
        _, old_normal, _ = face_frame(box_pose, self.push_axis, self._box_size)
        self._env.set_target(self.target_poses[i])
        rule, targets = self.config.face_switching, self.target_poses
        ahead = min(i + rule.place_ahead, self.steps)
        offset = recontact_offset(box_pose, targets[i], targets[ahead], (ahead - i) / CONTROL_FREQ, face,
                                  self._box_size, rule.place_gain)
        path = ApproachPath.to_face(self._eef(), box_pose, face, self._geometry, CONTROL_FREQ, leave_normal=old_normal,
                                    offset=offset, base_xy=self._base_xy if rule.go_round else None)
        while (goal := path.next_goal(self._eef())) is not None:
            self.last = ActionInfo("recontact", i, face)
            yield hold_action(goal)
        self.stalls += len(path.stalls)

    def _push(self, i: int, box_pose: np.ndarray) -> np.ndarray:
        """Push ``i`` from the env's state now: held while the target rests (the rest gate), else
        chosen by the method, every candidate simulated in a search env restored to this state
        (report, eq. 2–3)."""
        env, method, targets = self._env, self.method, self.target_poses
        env.set_target(targets[i + 1])
        snapshot = take_snapshot(env)
        centre, normal, tangent = face_frame(box_pose, self.push_axis, self._box_size)
        held = Push(0.0, centre, normal)
        goal = self._rest_goal(targets[i:], box_pose, centre, normal) if method.searches else None
        if goal is not None:
            if hasattr(method, "replan"):  # the rod is held at the face's centre: plan afresh from there
                method.replan()
            return self._record(i, snapshot, hold_action(goal), held, simulated=False, held=True)
        ctx = StepContext(step=i, box_pose=box_pose, target_now=targets[i], target_next=targets[i + 1],
                          error=float(np.linalg.norm(box_pose[:3] - targets[i, :3])), face_centre=centre,
                          normal=normal, tangent=tangent,
                          face_half_width=0.5 * float(self._box_size[2 - abs(self.push_axis)]),
                          push_axis=self.push_axis, box_size=tuple(self._box_size), targets=targets[i:],
                          velocities=self._target_vel[i:], rod=self._eef(), lag=self._lag, site_z=self._geometry.site_z,
                          control_freq=CONTROL_FREQ, leave_step=self._leave_step(i))
        if hasattr(method, "plan"):  # a planner simulates its own candidates
            choice = method.plan(ctx, self._rng, lambda pushes, paths, horizon: self.evaluator.simulate(
                snapshot, pushes, paths, horizon))
            push, action, cost, predicted = choice.push, choice.action, choice.cost, choice.predicted
        else:
            push, action, cost, predicted = self._ask_tell(ctx, snapshot)
        return self._record(i, snapshot, action, push, simulated=method.searches, cost=cost, predicted=predicted)

    def _leave_step(self, i: int) -> float | None:
        """How far a control step the rod is expected to back off the pushed face after push
        ``i`` (metres), or ``None`` if it is expected to stay: it leaves when the face-switching
        rule, deciding push ``i + 1`` with the box on target ``i + 1``, changes face — the path
        turns away from the face (a corner), or runs along it (a side correction's face)."""
        if self.config.face_switching is None:
            return None
        if self._choose_face(min(i + 1, self.steps), self.target_poses[min(i + 1, self.steps)]) == self.push_axis:
            return None
        return backoff_step(self._geometry, CONTROL_FREQ)

    def _choose_face(self, i: int, box_pose: np.ndarray) -> int:
        """The face-switching rule's face for push ``i`` with the box at ``box_pose`` (7,):
        :func:`~robosuite_push.control.faces.choose_face` on the path ``lookahead`` steps on;
        from the path's end on (:meth:`_path_end`), the pushed face instead of one whose staging
        point is out beyond ``far_reach`` of the robot's base (unless the rule's ``at_end``)."""
        rule = self.config.face_switching
        face = choose_face(box_pose, self.target_poses[min(i + rule.lookahead, self.steps), :2], self.push_axis, rule)
        if face == self.push_axis or rule.at_end or i < self._end:
            return face
        staging = staging_point(box_pose, face, self._geometry)
        return face if np.linalg.norm(staging[:2] - self._base_xy) <= ApproachSettings().far_reach else self.push_axis

    def _path_end(self) -> int:
        """The target index from which the face-switching rule keeps to faces within reach: the
        path's final rest, or sooner where every target left lies within the rule's
        ``end_radius`` of the last."""
        end = final_rest(self.target_poses, self.config.rest_gate or RestGate())
        rule = self.config.face_switching
        if rule is not None and rule.end_radius > 0:
            end = min(end, final_approach(self.target_poses, rule.end_radius))
        return end

    def _rest_goal(self, targets: np.ndarray, box_pose: np.ndarray, centre: np.ndarray,
                   normal: np.ndarray) -> np.ndarray | None:
        """Where the rod holds (3,), world frame, m, while the ``targets`` (L, 7) from now rest
        (:func:`~robosuite_push.control.rest.rest_ahead`): behind the face, then, once the target
        moves within the gate's lookahead, on it, pressed lightly; ``None``: push."""
        gate = self.config.rest_gate
        if gate is None:
            return None
        resting = rest_ahead(targets, box_pose, gate, normal)
        if resting > gate.lookahead:
            return pre_contact(box_pose, self.push_axis, self._geometry)
        if resting > 0:
            place = centre - normal * (ROD_RADIUS - gate.preload)
            return np.array([place[0], place[1], self._geometry.site_z])
        return None

    def _ask_tell(self, ctx: StepContext, snapshot) -> tuple[Push, np.ndarray, float, np.ndarray]:
        """The method's ask/tell loop at step ``ctx.step``: the best push, its OSC action (6,), its
        cost (NaN for a method that does not search) and the search env's box pose after it (7,)
        (NaN if not simulated)."""
        method, config, i = self.method, self.config, ctx.step
        ahead = slice(i + 1, i + 1 + config.horizon)
        targets, velocities = self.target_poses[ahead], self._target_vel[ahead]
        best_push, best_action, best_cost, predicted = None, None, np.inf, np.full(7, np.nan)
        method.begin(ctx, self._rng)
        while pushes := method.ask():
            if not method.searches:
                best_push, best_action = pushes[0], push_action(self._env, pushes[0], self._geometry)
                continue
            aims = steer_targets(ctx.box_pose, targets, velocities[0], config.steer_gain)
            costs, actions, outcomes = self.evaluator.evaluate(snapshot, pushes, aims, velocities)
            costs += np.array([p.penalty for p in pushes])
            method.tell(pushes, costs)
            k = int(np.argmin(costs))
            if costs[k] < best_cost:
                best_push, best_action, best_cost, predicted = pushes[k], actions[k], float(costs[k]), outcomes[k]
        if best_action is None:
            raise SimulationFault(f"step {i}: every candidate push faulted in the search env "
                                  f"({self.evaluator.rejected})", step=i)
        return best_push, best_action, best_cost if method.searches else float("nan"), predicted

    def _record(self, i: int, snapshot, action: np.ndarray, push: Push, simulated: bool, cost: float = float("nan"),
                predicted: np.ndarray | None = None, held: bool = False) -> np.ndarray:
        """Push ``i`` is ``action`` (6,) from ``snapshot``: keep it for identification and
        :attr:`last`. With identification, the search env's predictions of it: with the estimate
        (unless the search ``simulated`` it already, ``predicted``) and with the nominal model."""
        predicted = np.full(7, np.nan) if predicted is None else predicted
        nominal_predicted = np.full(7, np.nan)
        if self.identifier is not None:
            with self.phases("identification"):
                if not simulated:
                    predicted = self.evaluator.predict(snapshot, action)
                self.identifier.apply(np.zeros(3))
                nominal_predicted = self.evaluator.predict(snapshot, action)
                self.identifier.apply()
        self._pending = (snapshot, action)
        self._next_step = i + 1
        self.last = ActionInfo("push", i, self.push_axis, push=push, cost=cost, predicted=predicted,
                               nominal_predicted=nominal_predicted, held=held)
        return action

    # ------------------------------------------------------------------ helpers

    def _eef(self) -> np.ndarray:
        """(3,) the end-effector site's world position now, metres.

        After ``env.step`` MuJoCo's positions are those of the last substep's start (``mj_step``
        integrates after computing them), a restored snapshot's are of its state: the kinematics
        are recomputed so that both read the same. It changes nothing that follows: robosuite runs
        ``mj_forward`` before every substep."""
        env = self._env
        mujoco.mj_kinematics(env.sim.model._model, env.sim.data._data)
        return np.array(env.sim.data.site_xpos[env.robots[0].eef_site_id["right"]])

    def _open_loop_error(self, snapshot) -> Callable[[float], float]:
        """``f ↦`` mean position error (m) of pushing the face centre with ``f`` for the whole run,
        open loop, in the search env from ``snapshot`` (calibrates the constant-push baseline)."""
        evaluator, axis = self.evaluator, self.push_axis

        def error(f: float) -> float:
            evaluator.restore(snapshot)
            pose, errors = evaluator.env.box_pose, []
            for target in self.target_poses[1:]:
                centre, normal, _ = face_frame(pose, axis, self._box_size)
                pose = evaluator.step(push_action(evaluator.env, Push(f, centre, normal), evaluator.geometry))
                errors.append(np.linalg.norm(pose[:3] - target[:3]))
            return float(np.mean(errors))

        return error


__all__ = ["ActionInfo", "ImitationConfig", "VideoImitationPolicy", "dominant_push_axis", "steer_targets",
           "target_velocities"]
