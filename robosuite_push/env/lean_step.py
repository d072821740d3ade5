"""robosuite's ``env.step`` for the execution env: the same numbers, bit for bit, at ≈ 0.4 of its
cost (``fast_step.measure``'s ``lean`` path, BENCHMARKS.md).

robosuite's ``env.step`` at 20 Hz runs, at each of its 25 physics substeps, the composite
controller, the robot's and the OSC's Python around a handful of numeric operations: name
lookups, four ``mj_jacSite`` calls, array copies, the robots' history buffers and the
observables. :class:`LeanStepper` performs only the numeric part — the very calls robosuite
makes, in its order, on arrays of the same shapes and layouts: MuJoCo's functions, numpy's
``dot`` (so the same BLAS kernels) and robosuite's own jitted ``orientation_error``,
``opspace_matrices`` and ``nullspace_torques`` — so the MuJoCo state after a step, and every
attribute of the arm controller, are exactly what ``env.step`` leaves
(``tests/test_env_lean_step.py`` compares them with ``np.array_equal`` over a whole run). A run
executed this way replays in robosuite's own playback without a warning.

What robosuite 1.5.2's ``env.step(action)`` does, with ``lite_physics=True`` and the one OSC_POSE
arm of this package (``environments/base.py``, ``robots/fixed_base_robot.py``,
``controllers/parts/controller.py``, ``controllers/parts/arm/osc.py``): per substep
``mj_step1``; the controller's ``update()`` (on the first substep inside ``set_goal``, which also
sets ``goal_pos = action[:3]`` and ``goal_ori = Rotation.from_rotvec(action[3:6]).as_matrix()``);
its ``run_controller()``; ``ctrl[arm] = clip(torques, ctrlrange)``; ``mj_step2``. Then
``cur_time += control_timestep`` and ``_post_action`` (reward, done).

Not advanced (they feed observations only, never the physics): the observables and the
observation cache, the robots' history buffers (``recent_qpos`` …), the composite controller's
``update_origin`` (a fixed base: its pose never changes). Code that reads observations after a
lean step calls robosuite's ``env.step`` instead.
"""

from __future__ import annotations

import mujoco
import numpy as np
from robosuite.utils.control_utils import nullspace_torques, opspace_matrices, orientation_error
from scipy.spatial.transform import Rotation


def check_supported(env, robot, controller, arm) -> None:
    """Raise NotImplementedError unless the env's control is the one this package's steppers
    reproduce: one fixed-base arm, OSC_POSE with absolute world-frame input and fixed
    impedance, no interpolator or limits, lite physics, nothing else actuated."""
    from robosuite.controllers.parts.arm.osc import OperationalSpaceController

    c, problems = controller, []
    if not (env.lite_physics and c.lite_physics):
        problems.append("lite_physics must be True (robosuite's step is then mj_step1 / mj_step2)")
    if not isinstance(c, OperationalSpaceController) or not c.use_ori:
        problems.append("the arm controller must be OSC_POSE")
    else:
        if (c.input_type, c.input_ref_frame, c.impedance_mode) != ("absolute", "world", "fixed"):
            problems.append("OSC input must be absolute, in the world frame, with fixed impedance")
        if c.interpolator_pos is not None or c.interpolator_ori is not None:
            problems.append("no interpolators")
        if c.position_limits is not None or c.orientation_limits is not None:
            problems.append("no position / orientation limits")
        model = env.sim.model._model
        base_site = model.site(f"{c.naming_prefix}{c.part_name}_center").id
        if model.body_weldid[model.site_bodyid[base_site]] != 0:
            problems.append("the arm's base must be welded to the world (its velocity is taken as zero)")
    if len(env.robots) != 1:
        problems.append("one robot only")
    if robot.action_dim != 6:
        problems.append(f"the action must be 6-dim (got {robot.action_dim})")
    for name in robot.composite_controller.part_controllers:
        if name != arm and len(robot._ref_actuators_indexes_dict.get(name, [])) > 0:
            problems.append(f"part {name!r} has actuators")
    if problems:
        raise NotImplementedError("; ".join(problems))


def _index(indexes) -> slice | np.ndarray:
    """A slice for a contiguous run of indexes (the same elements, no gather), else an array."""
    indexes = np.asarray(indexes, dtype=np.intp)
    if len(indexes) and np.array_equal(indexes, np.arange(indexes[0], indexes[0] + len(indexes))):
        return slice(int(indexes[0]), int(indexes[0]) + len(indexes))
    return indexes


class LeanStepper:
    """Steps a PushBox env as robosuite's ``env.step`` does, physics and controller state bit
    for bit, without its observation bookkeeping (module docstring).

    >>> lean = LeanStepper(env)          # env: PushBox, unwrapped or inside wrappers
    >>> lean.step(action)                # instead of env.step(action); returns nothing

    The stepper holds views of the env's MjData: rebuild it if ``env.sim`` is replaced (a hard
    reset). Restoring a snapshot (``restore_snapshot``) needs nothing from it.

    Raises:
        NotImplementedError: the env's control is not the one reproduced (:func:`check_supported`).
    """

    def __init__(self, env) -> None:
        while hasattr(env, "env"):
            env = env.env
        robot = env.robots[0] if len(env.robots) else None
        arm = robot.arms[0]
        c = robot.composite_controller.part_controllers[arm]
        check_supported(env, robot, c, arm)
        self.env, self.controller = env, c
        # The other parts (the rod's "gripper": no actuator, no DoF) write no torque; their
        # controllers' state is still set as robosuite sets it, once per step (it reads no physics).
        composite = robot.composite_controller
        self._others = [(part, composite._action_split_indexes[part], composite.grippers.get(part), controller)
                        for part, controller in composite.part_controllers.items()
                        if part != arm and robot._enabled_parts.get(part, False)]
        self._model, self._data = env.sim.model._model, env.sim.data._data
        self._substeps = int(env.control_timestep / env.model_timestep)
        self._site = int(self._model.site(c.ref_name).id)
        self._base_site = int(self._model.site(f"{c.naming_prefix}{c.part_name}_center").id)
        acts = robot._ref_actuators_indexes_dict[arm]
        self._actuators = acts
        self._low = env.sim.model.actuator_ctrlrange[acts, 0]
        self._high = env.sim.model.actuator_ctrlrange[acts, 1]
        self._qpos_index, self._qvel_index = _index(c.qpos_index), _index(c.qvel_index)
        self._mass_index = np.asarray(c.qvel_index, dtype=np.intp)  # robosuite's fancy indexing, its layout
        self._kp_pos, self._kp_ori = np.array(c.kp[0:3]), np.array(c.kp[3:6])
        self._kd_pos, self._kd_ori = np.array(c.kd[0:3]), np.array(c.kd[3:6])
        d = env.sim.data
        # robosuite's own views of MjData's arrays, read as robosuite reads them
        self._qpos, self._qvel, self._qfrc_bias = d.qpos, d.qvel, d.qfrc_bias
        self._site_xpos, self._site_xmat, self._ctrl = d.site_xpos, d.site_xmat, d.ctrl
        nv = self._model.nv
        # mj_jacSite and mj_fullM overwrite every entry of their outputs, so one buffer each
        # gives what robosuite's fresh ones do
        self._jacp, self._jacr, self._mass = np.zeros((3, nv)), np.zeros((3, nv)), np.zeros((nv, nv))
        # robosuite subtracts the base site's velocity, Jacobian @ qvel, from the site's: for a
        # base welded to the world (check_supported) that Jacobian is all zeros, the velocity
        # +0.0, and x - 0.0 is x for every float x
        mujoco.mj_jacSite(self._model, self._data, self._jacp, self._jacr, self._base_site)
        if np.any(self._jacp) or np.any(self._jacr):
            raise NotImplementedError("the arm's base moves")

    def _update(self) -> None:
        """The controller's ``update()``: its reference site's pose, velocity and Jacobians, the
        joints and the mass matrix, from MjData as ``mj_step1`` left it."""
        c, qvel, idx, jacp, jacr = self.controller, self._qvel, self._qvel_index, self._jacp, self._jacr
        c.ref_pos[:] = self._site_xpos[self._site]
        c.ref_ori_mat[:, :] = self._site_xmat[self._site].reshape(3, 3)
        mujoco.mj_jacSite(self._model, self._data, jacp, jacr, self._site)
        c.ref_pos_vel[:] = np.dot(jacp, qvel)
        c.ref_ori_vel[:] = np.dot(jacr, qvel)
        c.J_pos[:, :] = jacp[:, idx]
        c.J_ori[:, :] = jacr[:, idx]
        c.J_full[:3], c.J_full[3:] = c.J_pos, c.J_ori
        c.joint_pos = self._qpos[self._qpos_index].copy()
        c.joint_vel = qvel[idx].copy()
        mujoco.mj_fullM(self._model, self._mass, self._data.qM)
        c.mass_matrix = self._mass[self._mass_index, :][:, self._mass_index]
        c.new_update = False

    def _torques(self) -> np.ndarray:
        """The OSC's ``run_controller()``: the arm's torques (n,)."""
        c = self.controller
        ori_error = orientation_error(c.goal_ori, c.ref_ori_mat)
        desired_force = (c.goal_pos - c.ref_pos) * self._kp_pos + (-c.ref_pos_vel) * self._kd_pos
        desired_torque = ori_error * self._kp_ori + (-c.ref_ori_vel) * self._kd_ori
        lambda_full, lambda_pos, lambda_ori, nullspace_matrix = opspace_matrices(c.mass_matrix, c.J_full, c.J_pos, c.J_ori)
        if c.uncoupling:
            wrench = np.concatenate([np.dot(lambda_pos, desired_force), np.dot(lambda_ori, desired_torque)])
        else:
            wrench = np.dot(lambda_full, np.concatenate([desired_force, desired_torque]))
        c.torques = np.dot(c.J_full.T, wrench) + self._qfrc_bias[self._qvel_index]
        c.torques += nullspace_torques(c.mass_matrix, nullspace_matrix, c.initial_joint, c.joint_pos, c.joint_vel)
        c.new_update = True
        return c.torques

    def step(self, action: np.ndarray) -> None:
        """One control step of ``action`` (6,): OSC_POSE goal ``[x, y, z, rotvec]`` of the
        end-effector site, world frame, metres and radians.

        Raises:
            ValueError: the episode has ended (as ``env.step`` does).
        """
        env, c = self.env, self.controller
        if env.done:
            raise ValueError("executing action in terminated episode")
        env.timestep += 1
        model, data = self._model, self._data
        for i in range(self._substeps):
            mujoco.mj_step1(model, data)
            self._update()
            if i == 0:  # set_goal: its update() is the one above; run_controller's is skipped
                c.goal_pos = action[0:3]
                c.goal_ori = Rotation.from_rotvec(action[3:6]).as_matrix()
                for _, (start, end), gripper, other in self._others:
                    part_action = action[start:end]
                    other.set_goal(gripper.format_action(part_action) if gripper is not None else part_action)
            self._ctrl[self._actuators] = np.clip(self._torques(), self._low, self._high)
            mujoco.mj_step2(model, data)
        for *_, other in self._others:
            other.run_controller()
        env.cur_time += env.control_timestep
        env._post_action(action)
