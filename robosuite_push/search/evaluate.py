"""Candidate evaluation: restore the search env to the execution env's snapshot, simulate a
candidate push for H control steps, score it by eq. 3 against the next H targets.

The search env steps through :class:`~robosuite_push.search.fast_step.FastStepper` — robosuite's
own OSC control step, compiled — or, with ``fast=False``, through robosuite's ``env.step``;
the two agree to 1e-11 (``tests/test_search_fast_step.py``).
"""

from __future__ import annotations

import mujoco
import numpy as np

from robosuite_push.control.ik import DOWN_ROTVEC, Push, PushGeometry, push_action
from robosuite_push.env.cloning import Snapshot, StateCloningWrapper
from robosuite_push.env.factory import unwrap
from robosuite_push.env.pusher import ROD_RADIUS
from robosuite_push.metrics import pose_cost


def fault(pose: np.ndarray, rest_z: float, table_half: np.ndarray, table_xy: np.ndarray) -> str | None:
    """Why a simulated box pose (7,) is not to be trusted, or None: NaN, the box tipped (tilt
    over 15°), lifted or sank by over 1 cm, or left the table."""
    if not np.all(np.isfinite(pose)):
        return "nan"
    w, x, y, z = pose[3:7]
    tilt_cos = 1.0 - 2.0 * (x * x + y * y)  # z axis of the box against world z
    if tilt_cos < np.cos(np.deg2rad(15.0)):
        return "tipped"
    if abs(pose[2] - rest_z) > 0.01:
        return "height"
    if np.any(np.abs(pose[:2] - table_xy) > table_half):
        return "off_table"
    return None


class SerialEvaluator:
    """Evaluates candidates one after another in one search env.

    Args:
        search: the search env.
        geometry: the push geometry (rod height).
        w_l: orientation weight of eq. 3.
        horizon: control steps each candidate is simulated for; the push is held relative to
            the moving box, the cost summed over the steps (receding horizon: only the first
            step is executed).
        fast: step with the compiled OSC (default) rather than robosuite's ``env.step``.
        w_v: weight of the box's velocity error in the cost, seconds: ``w_v ‖v − v*‖`` is added
            to eq. 3 at every step (0: eq. 3 alone).
    """

    def __init__(self, search: StateCloningWrapper, geometry: PushGeometry, w_l: float, horizon: int = 1,
                 fast: bool = True, w_v: float = 0.0) -> None:
        self.search, self.geometry, self.w_l, self.horizon, self.w_v = search, geometry, w_l, horizon, w_v
        self.env = unwrap(search)
        self.evaluations = 0
        self.rejected: dict[str, int] = {}
        scene = self.env.scene
        self._rest_z = scene.box_rest_z()
        self._table_xy = np.asarray(scene.table_offset[:2], dtype=float)
        self._table_half = 0.5 * np.asarray(scene.table_full_size[:2], dtype=float)
        self._site_id = self.env.robots[0].eef_site_id["right"]
        self.stepper = None
        if fast:
            from robosuite_push.search.fast_step import FastStepper, FaultLimits

            self.stepper = FastStepper.from_env(self.env)
            self._limits = FaultLimits(self._rest_z, self._table_xy, self._table_half)

    def restore(self, snapshot: Snapshot) -> None:
        """Put the search env into ``snapshot`` (physics and the arm controller's state)."""
        if self.stepper is not None:
            self.stepper.restore(snapshot, controller=True)
        else:
            self.search.restore(snapshot)

    def step(self, action: np.ndarray, sync: bool = True) -> np.ndarray:
        """One control step of ``action``; returns the box pose (7,). ``sync=False`` skips
        updating the controller's cached state (fine when no IK follows before a restore)."""
        self.evaluations += 1
        if self.stepper is not None:
            return self.stepper.step(action, sync=sync)
        self.search.step(action)
        return self.env.box_pose

    def evaluate(self, snapshot: Snapshot, pushes: list[Push], targets: np.ndarray,
                 velocities: np.ndarray | None = None):
        """Score ``pushes`` from ``snapshot``.

        Args:
            snapshot: the execution env's state now.
            pushes: N candidates.
            targets: (H', 7) the next targets (fewer than ``horizon`` near the end).
            velocities: (H', 3) the targets' linear velocities, m/s (for ``w_v``; default zeros).

        Returns:
            costs: (N,) eq. 3 summed over the horizon; ``inf`` for a candidate whose simulation
                faulted (MuJoCo warning, NaN, box tipped, lifted, sunk or off the table) — such a
                candidate is never chosen, and :attr:`rejected` counts it by reason.
            actions: (N, 6) each candidate's first OSC action.
            outcomes: (N, 7) the box pose after each candidate's first step.
        """
        steps = min(self.horizon, len(targets))
        velocities = np.zeros((steps, 3)) if velocities is None else np.asarray(velocities, dtype=float)[:steps]
        if self.stepper is not None:
            return self._evaluate_compiled(snapshot, pushes, targets[:steps], velocities)
        box_vel = self.env.sim.data.qvel[self.env.box_qvel_adr : self.env.box_qvel_adr + 3]
        n = len(pushes)
        costs, actions, outcomes = np.zeros(n), np.empty((n, 6)), np.empty((n, 7))
        warnings = self.env.sim.data._data.warning
        for k, push in enumerate(pushes):
            self.restore(snapshot)
            before = int(warnings.number.sum())
            start = pose = self.env.box_pose
            for h in range(steps):
                current = push if h == 0 else push.moved_with(start, pose)
                action = push_action(self.env, current, self.geometry)
                pose = self.step(action, sync=h < steps - 1)
                if h == 0:
                    actions[k], outcomes[k] = action, pose
                reason = fault(pose, self._rest_z, self._table_half, self._table_xy)
                if reason is None and int(warnings.number.sum()) > before:
                    reason = "mujoco_warning"
                if reason is not None:
                    self.rejected[reason] = self.rejected.get(reason, 0) + 1
                    costs[k] = np.inf
                    break
                costs[k] += pose_cost(pose, targets[h], self.w_l)[0]
                if self.w_v:
                    costs[k] += self.w_v * float(np.linalg.norm(box_vel - velocities[h]))
        return costs, actions, outcomes

    def _evaluate_compiled(self, snapshot: Snapshot, pushes: list[Push], targets: np.ndarray,
                           velocities: np.ndarray):
        """:meth:`evaluate` in one compiled call (:meth:`FastStepper.push_batch`), GIL released."""
        from robosuite_push.search.fast_step import FAULTS, PushArrays

        if not pushes:
            return np.zeros(0), np.empty((0, 6)), np.empty((0, 7))
        normals = np.array([p.normal for p in pushes], dtype=float)
        batch = PushArrays(
            contacts=np.array([p.contact for p in pushes], dtype=float),
            normals=normals,
            directions=np.array([p.normal if p.direction is None else p.direction for p in pushes], dtype=float),
            forces=np.array([p.f for p in pushes], dtype=float),
            rod_radius=ROD_RADIUS, site_z=self.geometry.site_z, rotvec=DOWN_ROTVEC)
        costs, goals, outcomes, codes, simulated = self.stepper.push_batch(snapshot, batch, targets, self.w_l,
                                                                           self._limits, velocities, self.w_v)
        self.evaluations += simulated
        for code in codes[codes > 0]:
            reason = FAULTS[code]
            self.rejected[reason] = self.rejected.get(reason, 0) + 1
        actions = np.concatenate([goals, np.tile(DOWN_ROTVEC, (len(pushes), 1))], axis=1)
        return costs, actions, outcomes

    def predict(self, snapshot: Snapshot, action: np.ndarray) -> np.ndarray:
        """(7,) box pose after one step of ``action`` from ``snapshot``."""
        self.restore(snapshot)
        return self.step(action, sync=False)

    def simulate(self, snapshot: Snapshot, pushes: list[Push] = (), paths: np.ndarray | None = None,
                 horizon: int = 1) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Simulate candidates from ``snapshot`` for ``horizon`` control steps each; no cost.

        Args:
            snapshot: the execution env's state now.
            pushes: force pushes, each held relative to the box (as :meth:`evaluate` does).
            paths: (M, H, 3) end-effector goal positions per step, world frame, metres (pushes by
                position, :mod:`robosuite_push.control.ride`; the rod held down).
            horizon: H.

        Returns:
            poses: (N + M, H, 7) the box after every step (pushes first, then paths).
            actions: (N + M, 6) each candidate's first OSC action.
            ok: (N + M,) False where the simulation faulted (see :meth:`evaluate`; counted in
                :attr:`rejected`).
            rods: (N + M, 3) the end-effector site after the last step, world frame, metres (where
                the rod ends up on the face); NaN for the force pushes.
        """
        paths = np.zeros((0, horizon, 3)) if paths is None else np.asarray(paths, dtype=float)
        n, m = len(pushes), len(paths)
        poses, actions, ok = np.empty((n + m, horizon, 7)), np.empty((n + m, 6)), np.ones(n + m, dtype=bool)
        rods = np.full((n + m, 3), np.nan)
        if n:
            if self.stepper is None:
                raise NotImplementedError("simulate: force pushes need the compiled stepper (fast=True)")
            from robosuite_push.search.fast_step import FAULTS, PushArrays

            batch = PushArrays(
                contacts=np.array([p.contact for p in pushes], dtype=float),
                normals=np.array([p.normal for p in pushes], dtype=float),
                directions=np.array([p.normal if p.direction is None else p.direction for p in pushes], dtype=float),
                forces=np.array([p.f for p in pushes], dtype=float),
                rod_radius=ROD_RADIUS, site_z=self.geometry.site_z, rotvec=DOWN_ROTVEC)
            _, goals, _, codes, simulated = self.stepper.push_batch(snapshot, batch, np.zeros((horizon, 7)), 0.0,
                                                                    self._limits, poses=poses[:n])
            self.evaluations += simulated
            actions[:n] = np.concatenate([goals, np.tile(DOWN_ROTVEC, (n, 1))], axis=1)
            ok[:n] = codes == 0
            for code in codes[codes > 0]:
                self.rejected[FAULTS[code]] = self.rejected.get(FAULTS[code], 0) + 1
        warnings = self.env.sim.data._data.warning
        for k in range(m):
            sequence = np.concatenate([paths[k], np.tile(DOWN_ROTVEC, (horizon, 1))], axis=1)
            actions[n + k] = sequence[0]
            self.restore(snapshot)
            before = int(warnings.number.sum())
            if self.stepper is not None:
                poses[n + k] = self.stepper.rollout(sequence)
                self.evaluations += horizon
            else:
                for h in range(horizon):
                    poses[n + k, h] = self.step(sequence[h])
            rods[n + k] = self._site()
            reasons = [fault(pose, self._rest_z, self._table_half, self._table_xy) for pose in poses[n + k]]
            reason = next((r for r in reasons if r is not None), None)
            if reason is None and int(warnings.number.sum()) > before:
                reason = "mujoco_warning"
            if reason is not None:
                ok[n + k] = False
                self.rejected[reason] = self.rejected.get(reason, 0) + 1
        return poses, actions, ok, rods

    def _site(self) -> np.ndarray:
        """(3,) the end-effector site's world position in the search env's state now, metres
        (kinematics recomputed: after a step MuJoCo's are those of the last substep's start)."""
        sim = self.env.sim
        mujoco.mj_kinematics(sim.model._model, sim.data._data)
        return np.array(sim.data.site_xpos[self._site_id])

    def set_dynamics(self, mass: float, box_friction: float, table_friction: float | None = None) -> None:
        """Set the search env's box mass (kg) and the box's and table's sliding friction
        (``table_friction`` default: the box's; with the table's contact priority, which
        identification gives it, this is the box–table contact's coefficient)."""
        from robosuite_push.search.identification import set_box_dynamics

        set_box_dynamics(self.env, mass, box_friction, table_friction)

    def map(self, fn, items: list) -> list:
        """``[fn(worker, item) for item in items]`` with this evaluator as the only worker."""
        return [fn(self, item) for item in items]

    def set_counts(self, evaluations: int, rejected: dict[str, int]) -> None:
        """Continue counting from a checkpoint's figures."""
        self.evaluations, self.rejected = evaluations, dict(rejected)

    def close(self) -> None:
        """Nothing to release (the parallel evaluator's workers have threads)."""


class ParallelEvaluator:
    """Splits each batch of candidates among persistent workers, one search env each.

    Workers are threads: the compiled control step releases the GIL, so two search envs step
    at the same time on two cores, with no copies of snapshots between processes. Each worker's
    env is built once for the whole run. Candidates are split in order and their results joined
    in order, and every candidate starts from the same snapshot, so the results are those of
    :class:`SerialEvaluator`, bit for bit.

    Args:
        make_search: builds one search env (called once per worker).
        workers: number of workers (≥ 1).
        geometry, w_l, horizon, fast: as :class:`SerialEvaluator`.
    """

    def __init__(self, make_search, workers: int, geometry: PushGeometry, w_l: float, horizon: int = 1,
                 fast: bool = True, w_v: float = 0.0) -> None:
        from concurrent.futures import ThreadPoolExecutor

        self.workers = [SerialEvaluator(make_search(), geometry, w_l, horizon, fast, w_v) for _ in range(workers)]
        self.geometry, self.horizon = geometry, horizon
        self._pool = ThreadPoolExecutor(max_workers=max(workers - 1, 1), thread_name_prefix="search")

    @property
    def env(self):
        """Worker 0's search env (for reading the model; all workers' models are kept equal)."""
        return self.workers[0].env

    @property
    def evaluations(self) -> int:
        return sum(w.evaluations for w in self.workers)

    @property
    def rejected(self) -> dict[str, int]:
        out: dict[str, int] = {}
        for w in self.workers:
            for k, v in w.rejected.items():
                out[k] = out.get(k, 0) + v
        return out

    def _split(self, fn, items: list) -> list:
        """``fn(worker, chunk)`` for consecutive chunks of ``items``, one per worker (empty
        chunks skipped), results in order. The calling thread takes the first chunk itself:
        one thread wake-up fewer per batch."""
        chunks = [[items[i] for i in idx] for idx in np.array_split(np.arange(len(items)), len(self.workers))]
        jobs = [self._pool.submit(fn, w, chunk) for w, chunk in zip(self.workers[1:], chunks[1:]) if chunk]
        return [fn(self.workers[0], chunks[0])] + [job.result() for job in jobs]

    def evaluate(self, snapshot: Snapshot, pushes: list[Push], targets: np.ndarray,
                 velocities: np.ndarray | None = None):
        """As :meth:`SerialEvaluator.evaluate`, the batch split among the workers."""
        parts = self._split(lambda w, chunk: w.evaluate(snapshot, chunk, targets, velocities), pushes)
        return tuple(np.concatenate([p[j] for p in parts]) for j in range(3))

    def map(self, fn, items: list) -> list:
        """``[fn(worker, item) for item in items]``, the items split among the workers (each
        worker's :class:`SerialEvaluator` and search env), results in order."""
        return [out for part in self._split(lambda w, chunk: [fn(w, item) for item in chunk], items)
                for out in part]

    def simulate(self, snapshot: Snapshot, pushes: list[Push] = (), paths: np.ndarray | None = None,
                 horizon: int = 1) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """As :meth:`SerialEvaluator.simulate`, pushes and paths split among the workers."""
        paths = np.zeros((0, horizon, 3)) if paths is None else np.asarray(paths, dtype=float)
        items = [("push", p) for p in pushes] + [("path", q) for q in paths]

        def run(worker, chunk):
            mine = [p for kind, p in chunk if kind == "push"]
            theirs = np.array([q for kind, q in chunk if kind == "path"]).reshape(-1, horizon, 3)
            return worker.simulate(snapshot, mine, theirs, horizon)

        parts = self._split(run, items)
        return tuple(np.concatenate([part[j] for part in parts]) for j in range(4))

    def restore(self, snapshot: Snapshot) -> None:
        self.workers[0].restore(snapshot)

    def step(self, action: np.ndarray, sync: bool = True) -> np.ndarray:
        return self.workers[0].step(action, sync)

    def predict(self, snapshot: Snapshot, action: np.ndarray) -> np.ndarray:
        return self.workers[0].predict(snapshot, action)

    def set_dynamics(self, mass: float, box_friction: float, table_friction: float | None = None) -> None:
        for w in self.workers:
            w.set_dynamics(mass, box_friction, table_friction)

    def set_counts(self, evaluations: int, rejected: dict[str, int]) -> None:
        """Continue counting from a checkpoint's figures (kept on worker 0)."""
        self.workers[0].set_counts(evaluations, rejected)
        for w in self.workers[1:]:
            w.set_counts(0, {})

    def close(self) -> None:
        """Stop the worker threads."""
        self._pool.shutdown(wait=True)


def make_evaluator(make_search, workers: int, geometry: PushGeometry, w_l: float, horizon: int = 1,
                   fast: bool = True, w_v: float = 0.0):
    """A :class:`SerialEvaluator` for one worker, else a :class:`ParallelEvaluator`."""
    if workers <= 1:
        return SerialEvaluator(make_search(), geometry, w_l, horizon, fast, w_v)
    return ParallelEvaluator(make_search, workers, geometry, w_l, horizon, fast, w_v)
