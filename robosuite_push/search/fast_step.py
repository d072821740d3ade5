"""A fast search path that is robosuite's OSC_POSE control step, without robosuite's Python.

robosuite's ``env.step`` at 20 Hz costs ≈ 6.5 ms, of which MuJoCo is ≈ 1 ms: at each of the 25
physics substeps its Python controller re-reads the arm's state, inverts the mass matrix, builds
the operational-space matrices and writes the torques (DESIGN.md, last section). A candidate
evaluation needs only the *physics* of that step. :class:`FastStepper` performs it on the env's
raw ``mujoco.MjModel`` / ``MjData`` with the same controller, the same order of operations and the
same MuJoCo calls, the whole control step compiled with numba.

What robosuite 1.5.2 does in ``env.step(action)`` with ``lite_physics=True`` — the reading this
module follows (``environments/base.py``, ``environments/robot_env.py``,
``robots/fixed_base_robot.py``, ``controllers/parts/controller.py``,
``controllers/parts/arm/osc.py``, ``utils/control_utils.py``):

* ``int(control_timestep / model_timestep)`` = 25 substeps, each ``mj_step1`` → controller →
  ``mj_step2``; *not* ``mj_forward`` + ``mj_step``. ``mj_step1`` computes the kinematics, ``qM``
  and ``qfrc_bias`` of the current state, which the controller reads; ``controller.update()``
  calls no ``sim.forward()`` under lite physics. (After ``mj_step2`` MjData's derived quantities
  describe the state *before* the integration.)
* First substep only: ``set_goal(action)`` — absolute input in the world frame: ``goal_pos =
  action[:3]``, ``goal_ori = scipy Rotation.from_rotvec(action[3:6]).as_matrix()``; no input
  clipping or scaling, no interpolator. Its ``update()`` call refreshes a state that the substep's
  ``run_controller`` then reuses (``new_update`` is False), the same numbers either way.
* State update: site position / rotation from ``site_xpos`` / ``site_xmat``; site velocities
  ``jacp @ qvel`` and ``jacr @ qvel`` over *all* nv dofs (``mj_jacSite``); the arm's Jacobian
  columns, ``mj_fullM`` block, ``qpos`` and ``qvel``.
* Torque: ``F = kp (goal_pos − p) + kd (−v)``, ``T = kp·orientation_error(goal_ori, R) + kd (−ω)``
  (robosuite subtracts the base site's velocity, exactly zero for a fixed base; checked at
  build); ``Λ = pinv(J M⁻¹ Jᵀ)`` and its position / orientation blocks ``pinv(J_p M⁻¹ J_pᵀ)``,
  ``pinv(J_o M⁻¹ J_oᵀ)``; uncoupled wrench ``[Λ_p F, Λ_o T]`` (or ``Λ [F, T]``);
  ``τ = Jᵀ w + qfrc_bias[arm] + Nᵀ M (10 (q₀ − q) − 2√10 q̇)``, ``N = I − M⁻¹ Jᵀ Λ J``, ``q₀``
  the controller's ``initial_joint``; then ``ctrl[arm] = clip(τ, actuator_ctrlrange)``.
* The gripper (the passive rod) has no actuator and no DoF: its part controller writes nothing.
  Observables, reward and the robots' history buffers read the state and change no physics.

Linear algebra: the SPD matrices ``M`` and ``J M⁻¹ Jᵀ`` (and its blocks) are inverted by
Cholesky in plain loops. That *is* robosuite's ``pinv`` unless a singular value falls below
``1e-15·σ_max``; whenever a Cholesky pivot is below ``pivot_fallback`` (default
:data:`PIVOT_FALLBACK`) of the matrix's largest diagonal entry — near a singularity — that
matrix goes to LAPACK's ``pinv`` / ``inv`` instead (robosuite's own calls, via numba). Results
differ from robosuite's by rounding only. Measured on the 2-core machine (median, rod pushing
the box): robosuite's jitted ``opspace_matrices`` alone ≈ 27 µs a call (LAPACK ``inv`` + three
SVD-based ``pinv``), so ``pivot_fallback=inf`` (always LAPACK) reaches only ≈ 0.65 of the physics
limit; with the Cholesky loops the whole per-substep overhead — ``mj_jacSite``, ``mj_fullM``,
controller, ``ctrl`` — is ≈ 2 µs against ≈ 38 µs of physics. A numpy version pays ≈ 1–3 µs of
call overhead per array operation, tens per substep.

Loop: ``loop="numba"`` (default) runs the H control steps — ``mj_step1``, ``mj_jacSite``,
``mj_fullM``, controller, ``mj_step2`` — in one compiled function calling MuJoCo's C library on the
raw ``mjModel*`` / ``mjData*``; ``loop="python"`` calls the same MuJoCo functions through the Python
bindings, only the controller compiled (a fallback, bit-identical results, ≈ 4 µs a substep
slower).

Contract of use (how the search uses it): restore a snapshot (:meth:`FastStepper.restore`, a lean
physics-only restore, or :func:`~robosuite_push.env.cloning.restore_snapshot`), step with
:meth:`FastStepper.step` / :meth:`FastStepper.rollout`, read :meth:`FastStepper.box_pose`. The
MuJoCo state afterwards is the one robosuite's ``env.step`` would leave (to rounding). The env's
*bookkeeping* is not advanced — ``env.timestep``, ``cur_time``, observables and their cache, the
robots' history buffers — and the arm controller's cached state (goal, Jacobians, mass matrix,
end-effector velocity) only by :meth:`FastStepper.sync_controller` (``step(..., sync=True)``) or
``restore(..., controller=True)``: code that reads it between steps needs them
(``control.ik.press_offset``, so ``push_action``). So a search env stepped this way is restored
from a snapshot before each candidate, and the execution env steps with robosuite's
``env.step`` numbers exactly (:class:`~robosuite_push.env.lean_step.LeanStepper`). A closed-loop
horizon (IK recomputed every step) is ``restore(snap, controller=True)`` then
``step(push_action(env, ...), sync=True)`` per step; :meth:`FastStepper.rollout` is for actions
known in advance. The stepper holds views of the env's MjData: rebuild it if ``env.sim``
is replaced (a hard reset, ``reset_from_xml_string``). A MuJoCo *fatal* error (``mju_error``, not a
warning) inside the compiled loop does not become a Python exception and may end the process;
``loop="python"`` raises it.

Batches: :meth:`FastStepper.push_batch` evaluates a whole batch of pushes — restore, the IK of
``control.ik.push_action`` at every step, the control steps, the fault checks and eq. 3 — in one
compiled call that releases the GIL, so the search's worker threads run on all cores.
"""

from __future__ import annotations

import ctypes
import glob
import os
import statistics
import time
from dataclasses import dataclass, field
from typing import Any, Callable, Sequence

import mujoco
import numba
import numpy as np
from llvmlite import ir
from numba import types
from numba.extending import intrinsic
from scipy.spatial.transform import Rotation

from robosuite_push.env.cloning import PHYSICS_STATE, Snapshot, restore_snapshot, take_snapshot
from robosuite_push.env.lean_step import check_supported

#: Nullspace gains of robosuite's OSC: ``nullspace_torques``' default ``joint_kp = 10`` and its
#: critically damped ``joint_kv = 2·√10``.
NULLSPACE_KP = 10.0

#: A Cholesky pivot ``L_ii²`` below this fraction of the matrix's largest diagonal entry sends the
#: inversion to LAPACK (robosuite's ``pinv`` / ``inv``): near a singularity pinv's cut-off matters.
PIVOT_FALLBACK = 1e-10


# ---------------------------------------------------------------------------------------------
# MuJoCo's C functions, callable from numba. Their addresses in libmujoco (the library the Python
# bindings load: the process maps it once) are passed in as integers and called through these intrinsics: numba cannot
# cache a function that uses ctypes globals, and calls through ctypes objects passed as
# first-class function arguments cost ≈ 2.5 µs each.


def _load_libmujoco() -> ctypes.CDLL:
    version = tuple(int(v) for v in mujoco.__version__.split(".")[:2])
    if version >= (3, 10):  # mj_fullM's signature changed (DESIGN.md)
        raise RuntimeError(f"fast_step needs MuJoCo < 3.10, found {mujoco.__version__}")
    paths = sorted(glob.glob(os.path.join(os.path.dirname(mujoco.__file__), "libmujoco.so*")))
    if not paths:
        raise RuntimeError("libmujoco.so not found next to the mujoco package")
    return ctypes.CDLL(paths[0])


_LIB = _load_libmujoco()

#: Addresses of mj_step1, mj_step2, mj_jacSite, mj_fullM, mj_setState (MuJoCo 3.3 signatures,
#: mujoco.h).
_MJ_FUNCS = np.array(
    [ctypes.cast(getattr(_LIB, f), ctypes.c_void_p).value
     for f in ("mj_step1", "mj_step2", "mj_jacSite", "mj_fullM", "mj_setState")],
    dtype=np.intp,
)


def _c_caller(n_ptr: int, trailing_int: bool):
    """An intrinsic ``call(fn, *args)``: ``void fn(void*, ... [, int])``, all arguments intp."""
    n_args = n_ptr + int(trailing_int)

    def typer(typingctx, *args):
        def codegen(context, builder, signature, llargs):
            vp, i32 = ir.IntType(8).as_pointer(), ir.IntType(32)
            fnty = ir.FunctionType(ir.VoidType(), [vp] * n_ptr + [i32] * int(trailing_int))
            fn = builder.inttoptr(llargs[0], fnty.as_pointer())
            call_args = [builder.inttoptr(x, vp) for x in llargs[1 : 1 + n_ptr]]
            if trailing_int:
                call_args.append(builder.trunc(llargs[-1], i32))
            builder.call(fn, call_args)
            return context.get_dummy_value()

        return types.void(*([types.intp] * (1 + n_args))), codegen

    return typer


@intrinsic
def _call_pp(typingctx, fn, a, b):
    """``fn(a, b)`` for ``void fn(void*, void*)`` (mj_step1, mj_step2)."""
    return _c_caller(2, False)(typingctx, fn, a, b)


@intrinsic
def _call_ppp(typingctx, fn, a, b, c):
    """``fn(a, b, c)`` for ``void fn(void*, void*, void*)`` (mj_fullM)."""
    return _c_caller(3, False)(typingctx, fn, a, b, c)


@intrinsic
def _call_pppi(typingctx, fn, a, b, c, i):
    """``fn(a, b, c, i)`` for ``void fn(void*, void*, void*, int)`` (mj_setState)."""
    return _c_caller(3, True)(typingctx, fn, a, b, c, i)


@intrinsic
def _call_ppppi(typingctx, fn, a, b, c, d, i):
    """``fn(a, b, c, d, i)`` for ``void fn(void*, void*, void*, void*, int)`` (mj_jacSite)."""
    return _c_caller(4, True)(typingctx, fn, a, b, c, d, i)


# ---------------------------------------------------------------------------------------------
# The controller, compiled.

# Workspace layout: ws (_WS_N, k, k), k = max(n, 10). ws[_VEC] rows: q, q̇, p, v, ω, [F T],
# orientation error, wrench, nullspace error, M·error. The rest are matrices.
_VEC, _M, _J, _R, _MINV, _A, _LF, _LP, _LO, _N, _LI, _LSUB, _WORK, _JBAR = range(14)
_WS_N = 14


def _workspace(n: int) -> np.ndarray:
    """(14, k, k) zeros, k = max(n, 10): the scratch of :func:`_osc_torques`."""
    k = max(n, 10)
    return np.zeros((_WS_N, k, k))


@numba.njit(cache=True, nogil=True)
def _chol_inverse(a, out, work, rel_tol) -> bool:
    """Inverse of the SPD matrix ``a`` (k, k) into ``out`` by Cholesky; ``work`` (k, k) scratch.

    Returns False (``out`` undefined) if a pivot ``L_jj²`` is not above ``rel_tol · max diag(a)``.
    """
    k = a.shape[0]
    scale = 0.0
    for i in range(k):
        if a[i, i] > scale:
            scale = a[i, i]
    tol = rel_tol * scale
    L = work
    for j in range(k):
        s = a[j, j]
        for p in range(j):
            s -= L[j, p] * L[j, p]
        if not s > tol:  # also catches NaN
            return False
        d = np.sqrt(s)
        L[j, j] = d
        for i in range(j + 1, k):
            s = a[i, j]
            for p in range(j):
                s -= L[i, p] * L[j, p]
            L[i, j] = s / d
    # X = L⁻¹ (lower triangular) into out, column by column
    for c in range(k):
        for i in range(c):
            out[i, c] = 0.0
        for i in range(c, k):
            s = 1.0 if i == c else 0.0
            for p in range(c, i):
                s -= L[i, p] * out[p, c]
            out[i, c] = s / L[i, i]
    # a⁻¹ = Xᵀ X, symmetric
    for i in range(k):
        for j in range(k):
            work[i, j] = out[i, j]
    for i in range(k):
        for j in range(i, k):
            s = 0.0
            for p in range(j, k):
                s += work[p, i] * work[p, j]
            out[i, j] = s
            out[j, i] = s
    return True


@numba.njit(cache=True, nogil=True)
def _spd_inverse(a, out, work, rel_tol, use_pinv) -> None:
    """``a⁻¹`` by Cholesky, or LAPACK's ``pinv`` (``use_pinv``) / ``inv`` near singularity."""
    if not _chol_inverse(a, out, work, rel_tol):
        if use_pinv:
            out[:, :] = np.linalg.pinv(np.ascontiguousarray(a))
        else:
            out[:, :] = np.linalg.inv(np.ascontiguousarray(a))


@numba.njit(cache=True, nogil=True)
def _osc_torques(jacp, jacr, mfull, qpos, qvel, qfrc_bias, site_xpos, site_xmat, sid, dofs, qadr,
                 goal_pos, goal_ori, kp, kd, q0, uncouple, rel_tol, ws, tau) -> None:
    """robosuite's OSC torques (before clipping) into ``tau`` (n,), from MuJoCo's data after
    ``mj_step1``, ``mj_jacSite`` (``jacp``, ``jacr`` (3, nv)) and ``mj_fullM`` (``mfull`` (nv, nv)).

    ``goal_pos`` (3,) m, ``goal_ori`` (3, 3), ``kp`` / ``kd`` (6,), ``q0`` (n,) rad. On return ``ws``
    holds this substep's arm state (read by :meth:`FastStepper.sync_controller`).
    """
    n = dofs.shape[0]
    nv = qvel.shape[0]
    vec, M, J, R = ws[_VEC], ws[_M], ws[_J], ws[_R]
    q, qd, p, v, w, F, oe, wr, e, g = vec[0], vec[1], vec[2], vec[3], vec[4], vec[5], vec[6], vec[7], vec[8], vec[9]
    # state (Controller.update / update_reference_data)
    for i in range(3):
        p[i] = site_xpos[sid, i]
        for j in range(3):
            R[i, j] = site_xmat[sid, 3 * i + j]
        sv = 0.0
        sw = 0.0
        for j in range(nv):
            sv += jacp[i, j] * qvel[j]
            sw += jacr[i, j] * qvel[j]
        v[i] = sv
        w[i] = sw
    for a in range(n):
        q[a] = qpos[qadr[a]]
        qd[a] = qvel[dofs[a]]
        for i in range(3):
            J[i, a] = jacp[i, dofs[a]]
            J[3 + i, a] = jacr[i, dofs[a]]
        for b in range(n):
            M[a, b] = mfull[dofs[a], dofs[b]]
    # desired force and torque; orientation_error = 0.5 Σ_c (current_c × desired_c), by columns
    for i in range(3):
        i1 = (i + 1) % 3
        i2 = (i + 2) % 3
        s = 0.0
        for c in range(3):
            s += R[i1, c] * goal_ori[i2, c] - R[i2, c] * goal_ori[i1, c]
        oe[i] = 0.5 * s
    for i in range(3):
        F[i] = (goal_pos[i] - p[i]) * kp[i] + (-v[i]) * kd[i]
        F[3 + i] = oe[i] * kp[3 + i] + (-w[i]) * kd[3 + i]
    # opspace_matrices: M⁻¹, Λ⁻¹ = J M⁻¹ Jᵀ (its diagonal blocks are the pos / ori ones), Λ's
    Minv, A, Li, Lsub, work = ws[_MINV], ws[_A], ws[_LI], ws[_LSUB], ws[_WORK]
    Lf, Lp, Lo = ws[_LF], ws[_LP], ws[_LO]
    _spd_inverse(M[:n, :n], Minv[:n, :n], work[:n, :n], rel_tol, False)
    for r in range(6):  # A = J M⁻¹ (6, n)
        for b in range(n):
            s = 0.0
            for c in range(n):
                s += J[r, c] * Minv[c, b]
            A[r, b] = s
    for r in range(6):
        for c in range(6):
            s = 0.0
            for b in range(n):
                s += A[r, b] * J[c, b]
            Li[r, c] = s
    for r in range(6):  # symmetric in exact arithmetic; make it so in floating point
        for c in range(r + 1, 6):
            s = 0.5 * (Li[r, c] + Li[c, r])
            Li[r, c] = s
            Li[c, r] = s
    for r in range(3):
        for c in range(3):
            Lsub[r, c] = Li[r, c]
            Lsub[3 + r, 3 + c] = Li[3 + r, 3 + c]
    _spd_inverse(Li[:6, :6], Lf[:6, :6], work[:6, :6], rel_tol, True)
    _spd_inverse(Lsub[:3, :3], Lp[:3, :3], work[:3, :3], rel_tol, True)
    _spd_inverse(Lsub[3:6, 3:6], Lo[:3, :3], work[:3, :3], rel_tol, True)
    # decoupled wrench
    if uncouple:
        for r in range(3):
            s = 0.0
            so = 0.0
            for c in range(3):
                s += Lp[r, c] * F[c]
                so += Lo[r, c] * F[3 + c]
            wr[r] = s
            wr[3 + r] = so
    else:
        for r in range(6):
            s = 0.0
            for c in range(6):
                s += Lf[r, c] * F[c]
            wr[r] = s
    # nullspace matrix N = I − Jbar J, Jbar = M⁻¹ Jᵀ Λ = Aᵀ Λ (n, 6)
    Jbar, N = ws[_JBAR], ws[_N]
    for a in range(n):
        for c in range(6):
            s = 0.0
            for r in range(6):
                s += A[r, a] * Lf[r, c]
            Jbar[a, c] = s
    for a in range(n):
        for b in range(n):
            s = 0.0
            for c in range(6):
                s += Jbar[a, c] * J[c, b]
            N[a, b] = (1.0 if a == b else 0.0) - s
    # τ = Jᵀ w + qfrc_bias + Nᵀ M (kp (q₀ − q) − kv q̇)
    kv_null = np.sqrt(NULLSPACE_KP) * 2.0
    for a in range(n):
        e[a] = NULLSPACE_KP * (q0[a] - q[a]) - kv_null * qd[a]
    for a in range(n):
        s = 0.0
        for b in range(n):
            s += M[a, b] * e[b]
        g[a] = s
    for a in range(n):
        s = 0.0
        for r in range(6):
            s += J[r, a] * wr[r]
        s += qfrc_bias[dofs[a]]
        ns = 0.0
        for b in range(n):
            ns += N[b, a] * g[b]
        tau[a] = s + ns


@numba.njit(cache=True, nogil=True)
def _apply_ctrl(tau, ctrl, acts, lo, hi) -> None:
    """``ctrl[acts] = clip(tau, lo, hi)`` (np.clip's semantics; NaN passes)."""
    for a in range(acts.shape[0]):
        x = tau[a]
        if x < lo[a]:
            x = lo[a]
        if x > hi[a]:
            x = hi[a]
        ctrl[acts[a]] = x


@numba.njit(cache=True, nogil=True)
def _substep_ctrl(jacp, jacr, mfull, qpos, qvel, qfrc_bias, site_xpos, site_xmat, sid, dofs, qadr, goal_pos,
                  goal_ori, kp, kd, q0, uncouple, rel_tol, ws, tau, ctrl, acts, lo, hi) -> None:
    """:func:`_osc_torques` then :func:`_apply_ctrl` in one dispatch (the Python loop's substep)."""
    _osc_torques(jacp, jacr, mfull, qpos, qvel, qfrc_bias, site_xpos, site_xmat, sid, dofs, qadr,
                 goal_pos, goal_ori, kp, kd, q0, uncouple, rel_tol, ws, tau)
    _apply_ctrl(tau, ctrl, acts, lo, hi)


@numba.njit(cache=True, nogil=True)
def _control_steps(mj, m_ptr, d_ptr, n_sub, qpos, qvel, qfrc_bias, site_xpos, site_xmat, qM, ctrl,
                   sid, dofs, qadr, acts, lo, hi, goals_pos, goals_ori, kp, kd, q0, uncouple, rel_tol,
                   ws, jacp, jacr, mfull, tau, box_adr, box_out) -> None:
    """H control steps (goals (H, 3) and (H, 3, 3)), each ``n_sub`` × (``mj_step1``, controller,
    ``mj_step2``), MuJoCo's C functions ``mj`` (:data:`_MJ_FUNCS`) called on the raw ``m_ptr`` /
    ``d_ptr``; the box pose after each step into ``box_out`` (H, 7). The numpy arguments
    ``qpos`` … ``ctrl`` are views of the same mjData's buffers."""
    for h in range(goals_pos.shape[0]):
        _control_step(mj, m_ptr, d_ptr, n_sub, qpos, qvel, qfrc_bias, site_xpos, site_xmat, qM, ctrl, sid, dofs,
                      qadr, acts, lo, hi, goals_pos[h], goals_ori[h], kp, kd, q0, uncouple, rel_tol, ws, jacp, jacr,
                      mfull, tau)
        for i in range(7):
            box_out[h, i] = qpos[box_adr + i]


@numba.njit(cache=True, nogil=True)
def _control_step(mj, m_ptr, d_ptr, n_sub, qpos, qvel, qfrc_bias, site_xpos, site_xmat, qM, ctrl, sid, dofs, qadr,
                  acts, lo, hi, gp, go, kp, kd, q0, uncouple, rel_tol, ws, jacp, jacr, mfull, tau) -> None:
    """One control step towards goal ``gp`` (3,) / ``go`` (3, 3): ``n_sub`` × (``mj_step1``,
    ``mj_jacSite``, ``mj_fullM``, controller, ``mj_step2``)."""
    for _ in range(n_sub):
        _call_pp(mj[0], m_ptr, d_ptr)  # mj_step1
        _call_ppppi(mj[2], m_ptr, d_ptr, jacp.ctypes.data, jacr.ctypes.data, sid)  # mj_jacSite
        _call_ppp(mj[3], m_ptr, mfull.ctypes.data, qM.ctypes.data)  # mj_fullM
        _osc_torques(jacp, jacr, mfull, qpos, qvel, qfrc_bias, site_xpos, site_xmat, sid, dofs, qadr,
                     gp, go, kp, kd, q0, uncouple, rel_tol, ws, tau)
        _apply_ctrl(tau, ctrl, acts, lo, hi)
        _call_pp(mj[1], m_ptr, d_ptr)  # mj_step2


#: Fault codes of :func:`_push_batch` (index into :data:`FAULTS`).
FAULTS = ("", "nan", "tipped", "height", "off_table", "mujoco_warning")


@numba.njit(cache=True, nogil=True)
def _quat_matrix(q, out) -> None:
    """Rotation matrix (3, 3) of the quaternion ``q`` (4,) ``[w, x, y, z]`` (normalised first)."""
    n = np.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
    w, x, y, z = q[0] / n, q[1] / n, q[2] / n, q[3] / n
    out[0, 0] = 1 - 2 * (y * y + z * z)
    out[0, 1] = 2 * (x * y - z * w)
    out[0, 2] = 2 * (x * z + y * w)
    out[1, 0] = 2 * (x * y + z * w)
    out[1, 1] = 1 - 2 * (x * x + z * z)
    out[1, 2] = 2 * (y * z - x * w)
    out[2, 0] = 2 * (x * z - y * w)
    out[2, 1] = 2 * (y * z + x * w)
    out[2, 2] = 1 - 2 * (x * x + y * y)


@numba.njit(cache=True, nogil=True)
def _box_fault(pose, rest_z, table_xy, table_half, cos_tilt) -> int:
    """:func:`robosuite_push.search.evaluate.fault` as a code of :data:`FAULTS` (0: none)."""
    for i in range(7):
        if not np.isfinite(pose[i]):
            return 1
    if 1.0 - 2.0 * (pose[4] * pose[4] + pose[5] * pose[5]) < cos_tilt:
        return 2
    if abs(pose[2] - rest_z) > 0.01:
        return 3
    for i in range(2):
        if abs(pose[i] - table_xy[i]) > table_half[i]:
            return 4
    return 0


@numba.njit(cache=True, nogil=True)
def _push_batch(mj, m_ptr, d_ptr, physics, spec, n_sub, qpos, qvel, qfrc_bias, site_xpos, site_xmat, qM, ctrl,
                sid, dofs, qadr, acts, lo, hi, goal_ori, kp, kd, q0, uncouple, rel_tol, ws, jacp, jacr, mfull, tau,
                box_adr, box_vadr, warnings, press0, vel0, contacts, normals, directions, forces, rod_radius,
                site_z, targets, target_vel, w_l, w_v, w_yaw, step_w, rest_z, table_xy, table_half, cos_tilt, costs,
                goals, outcomes, poses, codes) -> int:
    """Evaluate N push sequences from one state, each H = len(targets) control steps long.

    Per push ``k``: ``mj_setState(physics)``; then at each step the IK of
    :func:`robosuite_push.control.ik.push_action` — the rod's axis ``rod_radius`` behind the
    contact along the normal at height ``site_z``, plus the press offset ``(Λ⁻¹ F + kd v) / kp`` —
    a control step, the fault check and the cost against ``targets[h]``. Step 0 uses the
    state's ``press0`` (Λ⁻¹, (3, 3)) and ``vel0`` (end-effector velocity, (3,)); later steps move
    the step's contact, normal and direction with the box since the start
    (:meth:`~robosuite_push.control.ik.Push.moved_with`) and read Λ⁻¹ and v from the last
    substep, as the controller's synced state holds them.

    Inputs: ``contacts``, ``normals``, ``directions`` (N, H, 3) world frame at the start, m and
    unit vectors; ``forces`` (N, H) N (a push held for H steps repeats its row); ``targets``
    (H, 7); ``target_vel`` (H, 3) the targets' velocities, m/s. The cost of a step is
    ``step_w[h] (‖p − p*‖ + w_l (1 − |q·q*|) + w_yaw θ + w_v ‖v − v*‖)``, θ the angle between
    the orientations (rad). Outputs (written): ``costs`` (N,) (``inf`` on a fault), ``goals``
    (N, 3) step 0's goal position, ``outcomes`` (N, 7) the box after step 0, ``poses`` (N, H, 7)
    the box after every step (rows after a fault repeat the last pose), ``codes`` (N,) fault
    codes. Returns the number of control steps simulated.
    """
    n_push, horizon = contacts.shape[0], targets.shape[0]
    vec, Lsub = ws[_VEC], ws[_LSUB]
    start = np.empty(7)
    pose = np.empty(7)
    r0 = np.empty((3, 3))
    r1 = np.empty((3, 3))
    turn = np.empty((3, 3))
    c, nrm, d, gp, rel = np.empty(3), np.empty(3), np.empty(3), np.empty(3), np.empty(3)
    simulated = 0
    for k in range(n_push):
        _call_pppi(mj[4], m_ptr, d_ptr, physics.ctypes.data, spec)  # mj_setState
        before = 0
        for i in range(warnings.shape[0]):
            before += warnings[i]
        for i in range(7):
            start[i] = qpos[box_adr + i]
        _quat_matrix(start[3:7], r0)
        costs[k] = 0.0
        codes[k] = 0
        for h in range(horizon):
            if h == 0:
                for i in range(3):
                    c[i], nrm[i], d[i] = contacts[k, 0, i], normals[k, 0, i], directions[k, 0, i]
            else:  # the push held relative to the box: turn = R_now R_startᵀ
                _quat_matrix(pose[3:7], r1)
                for i in range(3):
                    for j in range(3):
                        s = 0.0
                        for m in range(3):
                            s += r1[i, m] * r0[j, m]
                        turn[i, j] = s
                for i in range(3):
                    rel[i] = contacts[k, h, i] - start[i]
                for i in range(3):
                    sc, sn, sd = pose[i], 0.0, 0.0
                    for j in range(3):
                        sc += turn[i, j] * rel[j]
                        sn += turn[i, j] * normals[k, h, j]
                        sd += turn[i, j] * directions[k, h, j]
                    c[i], nrm[i], d[i] = sc, sn, sd
            for i in range(3):
                rel[i] = forces[k, h] * d[i]  # the force vector, N
            for i in range(3):
                s = 0.0
                for j in range(3):
                    s += (press0[i, j] if h == 0 else Lsub[i, j]) * rel[j]
                v = vel0[i] if h == 0 else vec[3, i]
                site = site_z if i == 2 else c[i] - rod_radius * nrm[i]
                gp[i] = site + (s + kd[i] * v) / kp[i]
            if h == 0:
                for i in range(3):
                    goals[k, i] = gp[i]
            _control_step(mj, m_ptr, d_ptr, n_sub, qpos, qvel, qfrc_bias, site_xpos, site_xmat, qM, ctrl, sid,
                          dofs, qadr, acts, lo, hi, gp, goal_ori, kp, kd, q0, uncouple, rel_tol, ws, jacp, jacr,
                          mfull, tau)
            simulated += 1
            for i in range(7):
                pose[i] = qpos[box_adr + i]
            for hh in range(h, horizon):
                for i in range(7):
                    poses[k, hh, i] = pose[i]
            if h == 0:
                for i in range(7):
                    outcomes[k, i] = pose[i]
            code = _box_fault(pose, rest_z, table_xy, table_half, cos_tilt)
            if code == 0:
                after = 0
                for i in range(warnings.shape[0]):
                    after += warnings[i]
                if after > before:
                    code = 5
            if code != 0:
                codes[k] = code
                costs[k] = np.inf
                break
            dist, dot = 0.0, 0.0
            for i in range(3):
                dist += (pose[i] - targets[h, i]) ** 2
            for i in range(4):
                dot += pose[3 + i] * targets[h, 3 + i]
            step_cost = np.sqrt(dist) + w_l * (1.0 - abs(dot))
            if w_yaw != 0.0:
                step_cost += w_yaw * 2.0 * np.arccos(min(1.0, abs(dot)))
            if w_v != 0.0:
                dv = 0.0
                for i in range(3):
                    dv += (qvel[box_vadr + i] - target_vel[h, i]) ** 2
                step_cost += w_v * np.sqrt(dv)
            costs[k] += step_w[h] * step_cost
    return simulated


# ---------------------------------------------------------------------------------------------
# The batch evaluation's inputs.


@dataclass(frozen=True)
class PushArrays:
    """N pushes as arrays, for :meth:`FastStepper.push_batch`.

    Attributes:
        contacts: (N, 3) contact points, world frame, m.
        normals: (N, 3) inward face normals, world frame, unit.
        directions: (N, 3) force directions, world frame, unit.
        forces: (N,) force magnitudes, N.
        rod_radius: m; the rod's axis is this far behind the contact along the normal.
        site_z: world height of the end-effector site while pushing, m.
        rotvec: (3,) the end-effector's orientation goal, axis-angle, rad.
    """

    contacts: np.ndarray
    normals: np.ndarray
    directions: np.ndarray
    forces: np.ndarray
    rod_radius: float
    site_z: float
    rotvec: np.ndarray


@dataclass(frozen=True)
class FaultLimits:
    """When a simulated box pose is not to be trusted (:func:`robosuite_push.search.evaluate.fault`).

    Attributes:
        rest_z: the box centre's resting height, m; more than 1 cm off is a fault.
        table_xy: (2,) table centre, world frame, m.
        table_half: (2,) table half extents, m; the box centre beyond them is a fault.
        cos_tilt: cosine of the largest tilt of the box's z axis from the world's (15°).
    """

    rest_z: float
    table_xy: np.ndarray
    table_half: np.ndarray
    cos_tilt: float = float(np.cos(np.deg2rad(15.0)))


# ---------------------------------------------------------------------------------------------
# The stepper.


@dataclass(eq=False)
class FastStepper:
    """robosuite's control step (OSC_POSE, absolute world-frame goals) on the env's raw MuJoCo.

    Build it once per env with :meth:`from_env`, which resolves every index and reads the gains;
    it stays bound to that env's ``MjModel`` / ``MjData`` (their buffers are cached as views).

    Attributes:
        model, data: the env's raw MuJoCo structs (``env.sim.model._model``, ``env.sim.data._data``).
        n_substeps: physics steps per control step, ``int(control_timestep / model_timestep)`` (25).
        site_id: the end-effector site the OSC tracks (``gripper0_right_grip_site``).
        dofs: (n,) the arm's dof (qvel) indices, n = 7.
        qpos_adr: (n,) the arm's qpos indices.
        actuators: (n,) the arm's actuator indices.
        ctrl_low, ctrl_high: (n,) their ``actuator_ctrlrange``, N·m (read at build).
        kp: (6,) OSC stiffness, position then orientation, 1/s² (task force Λ (kp e − kd v)).
        kd: (6,) OSC damping, 1/s (``2 √kp · damping_ratio``).
        initial_joint: (n,) nullspace target, rad (the controller's; :meth:`restore` sets it).
        uncouple: robosuite's ``uncouple_pos_ori``.
        box_qpos_adr: qpos address of the box's free joint (7 values).
        box_qvel_adr: qvel address of the box's free joint (6 values: linear m/s, angular rad/s).
        loop: ``"numba"`` (one compiled function per call) or ``"python"`` (module docstring).
        pivot_fallback: relative Cholesky pivot under which an inversion goes to LAPACK
            (``inf``: always, i.e. robosuite's own inv/pinv calls).
        controller: the env's arm controller (for :meth:`sync_controller`).
        snapshot_index: index of that controller in :class:`Snapshot` ``.controllers``.
    """

    model: mujoco.MjModel
    data: mujoco.MjData
    n_substeps: int
    site_id: int
    dofs: np.ndarray
    qpos_adr: np.ndarray
    actuators: np.ndarray
    ctrl_low: np.ndarray
    ctrl_high: np.ndarray
    kp: np.ndarray
    kd: np.ndarray
    initial_joint: np.ndarray
    uncouple: bool
    box_qpos_adr: int
    box_qvel_adr: int = 0
    loop: str = "numba"
    pivot_fallback: float = PIVOT_FALLBACK
    controller: Any = field(default=None, repr=False)
    snapshot_index: int = 0
    _views: tuple = field(default=(), repr=False)
    _ws: np.ndarray | None = field(default=None, repr=False)
    _jacp: np.ndarray | None = field(default=None, repr=False)
    _jacr: np.ndarray | None = field(default=None, repr=False)
    _mfull: np.ndarray | None = field(default=None, repr=False)
    _tau: np.ndarray | None = field(default=None, repr=False)
    _goal_pos: np.ndarray = field(default_factory=lambda: np.zeros((1, 3)), repr=False)
    _goal_ori: np.ndarray = field(default_factory=lambda: np.zeros((1, 3, 3)), repr=False)
    _box: np.ndarray = field(default_factory=lambda: np.zeros((1, 7)), repr=False)
    _rotvec_cache: tuple = field(default=(b"", None), repr=False)
    _last_h: int = field(default=0, repr=False)
    _warnings: np.ndarray | None = field(default=None, repr=False)

    # ------------------------------------------------------------------ building

    @classmethod
    def from_env(cls, env, loop: str = "numba", pivot_fallback: float = PIVOT_FALLBACK) -> "FastStepper":
        """Resolve everything once from a reset PushBox env (unwrapped, or inside wrappers).

        Raises:
            NotImplementedError: the env's control is not what this path reproduces (one
                fixed-base arm, OSC_POSE with absolute world-frame input, fixed impedance, no
                interpolator or limits, lite physics, nothing else actuated).
        """
        while hasattr(env, "env"):
            env = env.env
        if loop not in ("numba", "python"):
            raise ValueError(f"loop must be 'numba' or 'python', got {loop!r}")
        if len(env.robots) != 1:
            raise NotImplementedError("fast_step: one robot only")
        robot = env.robots[0]
        arm = robot.arms[0]
        controller = robot.composite_controller.part_controllers[arm]
        try:
            check_supported(env, robot, controller, arm)
        except NotImplementedError as e:
            raise NotImplementedError(f"fast_step: {e}") from None
        model, data = env.sim.model._model, env.sim.data._data
        acts = np.asarray(robot._ref_actuators_indexes_dict[arm], dtype=np.intp)
        n = len(controller.qvel_index)
        all_parts = [id(c) for r in env.robots for c in r.composite_controller.part_controllers.values()]
        stepper = cls(
            model=model,
            data=data,
            n_substeps=int(env.control_timestep / env.model_timestep),
            site_id=int(model.site(controller.ref_name).id),
            dofs=np.asarray(controller.qvel_index, dtype=np.intp),
            qpos_adr=np.asarray(controller.qpos_index, dtype=np.intp),
            actuators=acts,
            ctrl_low=np.array(model.actuator_ctrlrange[acts, 0]),
            ctrl_high=np.array(model.actuator_ctrlrange[acts, 1]),
            kp=np.array(controller.kp, dtype=float),
            kd=np.array(controller.kd, dtype=float),
            initial_joint=np.array(controller.initial_joint, dtype=float),
            uncouple=bool(controller.uncoupling),
            box_qpos_adr=int(env.box_qpos_adr),
            box_qvel_adr=int(env.box_qvel_adr),
            loop=loop,
            pivot_fallback=float(pivot_fallback),
            controller=controller,
            snapshot_index=all_parts.index(id(controller)),
        )
        stepper._views = (data.qpos, data.qvel, data.qfrc_bias, data.site_xpos, data.site_xmat, data.qM, data.ctrl)
        stepper._ws = _workspace(n)
        stepper._jacp = np.zeros((3, model.nv))
        stepper._jacr = np.zeros((3, model.nv))
        stepper._mfull = np.zeros((model.nv, model.nv))
        stepper._tau = np.zeros(n)
        stepper._warnings = data.warning.number  # a view of mjData.warning[:].number
        return stepper

    # ------------------------------------------------------------------ state

    def restore(self, snapshot: Snapshot, controller: bool = False) -> None:
        """Lean physics-only restore (≈ 2 µs): ``mj_setState(mjSTATE_INTEGRATION)`` and the
        nullspace target. No ``mj_forward`` (``mj_step1`` recomputes everything the step reads)
        and none of the deep copies of observables and histories that ``restore_snapshot``
        makes. Enough for :meth:`step`; *not* for robosuite's ``env.step`` (use
        :func:`~robosuite_push.env.cloning.restore_snapshot` for that).

        Args:
            snapshot: taken from an env built the same way.
            controller: also put the arm controller's attributes back as in the snapshot (what
                ``restore_snapshot`` does for it; ≈ 10 µs), for code that reads them before
                stepping, e.g. ``control.ik.push_action``.
        """
        mujoco.mj_setState(self.model, self.data, snapshot.physics, PHYSICS_STATE)
        state = snapshot.controllers[self.snapshot_index]
        self.initial_joint[:] = state["initial_joint"]
        if controller:
            c = self.controller
            for k, v in state.items():
                setattr(c, k, v.copy() if isinstance(v, np.ndarray) else v)

    def restore_physics(self, physics: np.ndarray) -> None:
        """``mj_setState`` of a (mj_stateSize(mjSTATE_INTEGRATION),) vector; nothing else."""
        mujoco.mj_setState(self.model, self.data, physics, PHYSICS_STATE)

    def box_pose(self) -> np.ndarray:
        """(7,) box pose in the world frame ``[x, y, z, qw, qx, qy, qz]`` (m; a copy)."""
        return np.array(self.data.qpos[self.box_qpos_adr : self.box_qpos_adr + 7])

    # ------------------------------------------------------------------ stepping

    def _set_goal(self, action: np.ndarray, h: int) -> None:
        """robosuite's ``set_goal`` for absolute world-frame input, into goal slot ``h``."""
        self._goal_pos[h] = action[0:3]
        self._goal_ori[h] = self._orientation(action[3:6])

    def _orientation(self, rotvec: np.ndarray) -> np.ndarray:
        """(3, 3) ``Rotation.from_rotvec(rotvec)``; the search holds the rod's orientation, so
        the last one is cached."""
        key = np.asarray(rotvec, dtype=float).tobytes()
        if self._rotvec_cache[0] != key:
            self._rotvec_cache = (key, Rotation.from_rotvec(rotvec).as_matrix())
        return self._rotvec_cache[1]

    def step(self, action: Sequence[float], sync: bool = False) -> np.ndarray:
        """One control step: the physics of robosuite's ``env.step(action)``.

        Args:
            action: (6,) ``[goal_pos (m, world), goal_rotvec (rad, world)]``.
            sync: also write the controller's cached state (:meth:`sync_controller`).

        Returns:
            (7,) the box pose afterwards, as :meth:`box_pose`.
        """
        return self.rollout(np.asarray(action, dtype=float).reshape(1, -1), sync=sync)[0]

    def rollout(self, actions: np.ndarray, sync: bool = False) -> np.ndarray:
        """H consecutive control steps.

        Args:
            actions: (H, 6) OSC actions, as for :meth:`step`.
            sync: write the controller's cached state after the last step.

        Returns:
            (H, 7) the box pose after each step, ``[x, y, z, qw, qx, qy, qz]``.
        """
        actions = np.asarray(actions, dtype=float)
        if actions.ndim != 2 or actions.shape[1] != 6 or actions.shape[0] == 0:
            raise ValueError(f"actions must be (H, 6) with H ≥ 1, got {actions.shape}")
        H = actions.shape[0]
        if self._goal_pos.shape[0] < H:
            self._goal_pos, self._goal_ori, self._box = np.zeros((H, 3)), np.zeros((H, 3, 3)), np.zeros((H, 7))
        for h in range(H):
            self._set_goal(actions[h], h)
        qpos, qvel, bias, sxpos, sxmat, qM, ctrl = self._views
        if self.loop == "numba":
            _control_steps(_MJ_FUNCS, self.model._address, self.data._address, self.n_substeps, qpos, qvel, bias,
                           sxpos, sxmat, qM, ctrl, self.site_id, self.dofs, self.qpos_adr, self.actuators,
                           self.ctrl_low, self.ctrl_high, self._goal_pos[:H], self._goal_ori[:H], self.kp, self.kd,
                           self.initial_joint, self.uncouple, self.pivot_fallback, self._ws, self._jacp, self._jacr,
                           self._mfull, self._tau, self.box_qpos_adr, self._box[:H])
        else:
            m, d, sid, ws, tau = self.model, self.data, self.site_id, self._ws, self._tau
            jacp, jacr, mfull = self._jacp, self._jacr, self._mfull
            for h in range(H):
                gp, go = self._goal_pos[h], self._goal_ori[h]
                for _ in range(self.n_substeps):
                    mujoco.mj_step1(m, d)
                    mujoco.mj_jacSite(m, d, jacp, jacr, sid)
                    mujoco.mj_fullM(m, mfull, qM)
                    _substep_ctrl(jacp, jacr, mfull, qpos, qvel, bias, sxpos, sxmat, sid, self.dofs, self.qpos_adr,
                                  gp, go, self.kp, self.kd, self.initial_joint, self.uncouple, self.pivot_fallback,
                                  ws, tau, ctrl, self.actuators, self.ctrl_low, self.ctrl_high)
                    mujoco.mj_step2(m, d)
                self._box[h] = qpos[self.box_qpos_adr : self.box_qpos_adr + 7]
        self._last_h = H - 1
        if sync:
            self.sync_controller()
        return np.array(self._box[:H])

    def push_batch(self, snapshot: Snapshot, pushes: "PushArrays", targets: np.ndarray, w_l: float,
                   limits: "FaultLimits", target_vel: np.ndarray | None = None, w_v: float = 0.0,
                   w_yaw: float = 0.0, step_weights: np.ndarray | None = None,
                   poses: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, int]:
        """Evaluate N pushes from ``snapshot``, IK and all, in one compiled call that releases
        the GIL (so workers in threads run in parallel).

        The same numbers as restoring, :func:`~robosuite_push.control.ik.push_action` and
        :meth:`step` per control step, to rounding. The controller's cached state is left stale
        (restore before reading it).

        Args:
            snapshot: the state every push starts from (its controller state gives step 0's
                press offset).
            pushes: the N pushes as arrays: each held for the H steps, or (rows (N, H, ...)) a
                sequence of H pushes given in the world frame of the start and moved with the box.
            targets: (H, 7) the targets of the H steps.
            w_l: orientation weight of eq. 3.
            limits: when a simulated box pose counts as a fault.
            target_vel: (H, 3) the targets' velocities, m/s (default zeros).
            w_v: weight of the box's velocity error ``‖v − v*‖`` in the cost, seconds (0: eq. 3).
            w_yaw: weight of the angle between the box's and the target's orientation, m/rad.
            step_weights: (H,) weight of each step's cost (default ones).
            poses: if given, (N, H, 7) filled with the box after every step of each push.

        Returns:
            costs (N,) eq. 3 summed over the steps, ``inf`` on a fault; goals (N, 3) step 0's
            goal position, m, world; outcomes (N, 7) the box after step 0; codes (N,) fault codes
            (:data:`FAULTS`); the number of control steps simulated.
        """
        from robosuite_push.control.ik import press_terms

        targets = np.ascontiguousarray(targets, dtype=float)
        target_vel = (np.zeros((len(targets), 3)) if target_vel is None
                      else np.ascontiguousarray(target_vel, dtype=float).reshape(len(targets), 3))

        state = snapshot.controllers[self.snapshot_index]
        self.initial_joint[:] = state["initial_joint"]
        press, velocity = press_terms(state["J_pos"], state["mass_matrix"], state["ref_pos_vel"])
        n, horizon = len(pushes.forces), len(targets)
        costs, goals, outcomes, codes = np.empty(n), np.empty((n, 3)), np.empty((n, 7)), np.zeros(n, dtype=np.int64)
        poses = np.empty((n, horizon, 7)) if poses is None else poses
        step_weights = np.ones(horizon) if step_weights is None else np.ascontiguousarray(step_weights, dtype=float)
        per_step = lambda a, width: np.ascontiguousarray(  # noqa: E731  (N, H, width), a held push repeated
            np.repeat(a.reshape(n, 1, width), horizon, axis=1) if a.ndim == (1 if width == 1 else 2)
            else a.reshape(n, horizon, width), dtype=float)
        contacts, normals, directions = (per_step(a, 3) for a in (pushes.contacts, pushes.normals, pushes.directions))
        forces = per_step(pushes.forces, 1).reshape(n, horizon)
        qpos, qvel, bias, sxpos, sxmat, qM, ctrl = self._views
        simulated = _push_batch(
            _MJ_FUNCS, self.model._address, self.data._address, snapshot.physics, int(PHYSICS_STATE),
            self.n_substeps, qpos, qvel, bias, sxpos, sxmat, qM, ctrl, self.site_id, self.dofs, self.qpos_adr,
            self.actuators, self.ctrl_low, self.ctrl_high, self._orientation(pushes.rotvec), self.kp, self.kd,
            self.initial_joint,
            self.uncouple, self.pivot_fallback, self._ws, self._jacp, self._jacr, self._mfull, self._tau,
            self.box_qpos_adr, self.box_qvel_adr, self._warnings, press, velocity, contacts, normals,
            directions, forces, pushes.rod_radius, pushes.site_z, targets, target_vel, float(w_l), float(w_v),
            float(w_yaw), step_weights, limits.rest_z, limits.table_xy, limits.table_half, limits.cos_tilt, costs,
            goals, outcomes, poses, codes)
        return costs, goals, outcomes, codes, int(simulated)

    def sync_controller(self) -> None:
        """Write into the env's arm controller what robosuite's would hold after the last step:
        the goal, the last substep's arm state (site pose and velocities, Jacobians, mass
        matrix, joint positions and velocities), the unclipped torques, ``new_update = True``.
        The env's bookkeeping (timestep, observables, histories) stays as it was."""
        c, n = self.controller, len(self.dofs)
        vec, M, J, R = self._ws[_VEC], self._ws[_M], self._ws[_J], self._ws[_R]
        c.goal_pos = np.array(self._goal_pos[self._last_h])
        c.goal_ori = np.array(self._goal_ori[self._last_h])
        c.ref_pos[:] = vec[2, :3]
        c.ref_ori_mat[:, :] = R[:3, :3]
        c.ref_pos_vel[:] = vec[3, :3]
        c.ref_ori_vel[:] = vec[4, :3]
        c.J_pos[:, :] = J[:3, :n]
        c.J_ori[:, :] = J[3:6, :n]
        c.J_full[:, :] = J[:6, :n]
        c.joint_pos = np.array(vec[0, :n])
        c.joint_vel = np.array(vec[1, :n])
        c.mass_matrix = np.asfortranarray(M[:n, :n])
        c.torques = np.array(self._tau)
        c.new_update = True


# ---------------------------------------------------------------------------------------------
# A pushing state and the benchmark.


def pushing_state(info: dict[str, Any] | None = None, pushes: int = 5, force: float = 10.0, push_axis: int = 2):
    """An env whose rod is pushing the box: approach (up, across, down behind the face), then
    ``pushes`` steps of ``force`` newtons along ``push_axis``.

    Args:
        info: :func:`~robosuite_push.env.factory.env_info` output; default: the nominal scene,
            box at (-0.15, -0.1) on the table, axis-aligned.

    Returns:
        env (a reset PushBox, unwrapped), its :class:`Snapshot`, and the
        :class:`~robosuite_push.control.ik.PushGeometry` used.
    """
    from robosuite_push.config import SceneConfig
    from robosuite_push.control.approach import approach_waypoints
    from robosuite_push.control.ik import Push, PushGeometry, face_frame, hold_action, pre_contact, push_action
    from robosuite_push.env.factory import CONTROL_FREQ, env_info, make_env

    if info is None:
        scene = SceneConfig()
        info = env_info(scene, np.array([-0.15, -0.1, scene.box_rest_z(), 1.0, 0.0, 0.0, 0.0]))
    scene = SceneConfig.from_dict(info["scene"])
    env = make_env(info)
    geometry = PushGeometry(scene.box_size, scene.table_top_z)
    pre = pre_contact(env.box_pose, push_axis, geometry)
    eef = np.array(env.sim.data.site_xpos[env.robots[0].eef_site_id["right"]])
    for goal in approach_waypoints(eef, pre, geometry, CONTROL_FREQ):
        env.step(hold_action(goal))
    for _ in range(pushes):
        centre, normal, _ = face_frame(env.box_pose, push_axis, scene.box_size)
        env.step(push_action(env, Push(force, centre, normal), geometry))
    return env, take_snapshot(env), geometry


def measure(info: dict[str, Any] | None = None, repeats: int = 7, evaluations: int = 40,
            candidates: int = 8, seed: int = 0) -> dict[str, Any]:
    """Candidate evaluations per second, side by side, from a pushing state (rod on the box).

    One evaluation = restore the snapshot + one control step (25 physics substeps) of one
    candidate action (random pushes of 5–25 N around the face centre). Paths:

    * ``limit``: ``mj_setState`` + 25 × ``mj_step``, no controller (the physics limit);
    * ``robosuite``: :func:`restore_snapshot` + robosuite's ``env.step``;
    * ``fast``: :meth:`FastStepper.restore` + :meth:`FastStepper.step`;
    * ``fast_full_restore``: :func:`restore_snapshot` + :meth:`FastStepper.step`;
    * ``fast_python_loop``: lean restore + the ``loop="python"`` stepper;
    * ``lean``: :func:`restore_snapshot` + :class:`~robosuite_push.env.lean_step.LeanStepper`
      (how the execution env steps: ``env.step``'s numbers exactly);
    * ``limit_search`` and ``fast_search``: the limit and the fast path in a search env's world,
      which collides only what a push touches (``PushBox(push_contacts_only=True)``).

    The paths run interleaved, ``repeats`` rounds of ``evaluations`` each; the figures are medians
    over rounds, so a busy machine slows all paths alike. Wall-clock figures, and the process's
    CPU time (``time.process_time``), which other processes on a shared machine disturb less.

    Returns:
        ``{"evals_per_s": {path: median}, "us_per_eval": {path: median wall µs},
        "ratio_to_limit": {path: limit time / path time}, "cpu_us_per_eval": {...},
        "cpu_ratio_to_limit": {...}, "restore_us": {"restore_snapshot": .., "lean": ..},
        "repeats": .., "evaluations": .., "n_substeps": ..}``.
    """
    from robosuite_push.control.ik import Push, face_frame, push_action
    from robosuite_push.env.factory import env_info, make_env
    from robosuite_push.env.lean_step import LeanStepper

    env, snapshot, geometry = pushing_state(info)
    scene_size = env.scene.box_size
    rng = np.random.default_rng(seed)
    centre, normal, tangent = face_frame(env.box_pose, 2, scene_size)
    actions = [push_action(env, Push(rng.uniform(5, 25), centre + tangent * rng.uniform(-0.03, 0.03), normal), geometry)
               for _ in range(candidates)]
    fast = FastStepper.from_env(env)
    fast_py = FastStepper.from_env(env, loop="python")
    lean = LeanStepper(env)
    search = make_env(env_info(env.scene, env.box_init_pose), push_contacts_only=True)
    fast_search = FastStepper.from_env(search)

    def physics(stepper: FastStepper) -> None:
        mujoco.mj_setState(stepper.model, stepper.data, snapshot.physics, PHYSICS_STATE)
        for _ in range(stepper.n_substeps):
            mujoco.mj_step(stepper.model, stepper.data)

    def limit(k: int) -> None:
        physics(fast)

    def limit_search(k: int) -> None:
        physics(fast_search)

    def lean_path(k: int) -> None:
        restore_snapshot(env, snapshot)
        lean.step(actions[k % candidates])

    def fast_search_path(k: int) -> None:
        fast_search.restore(snapshot)
        fast_search.step(actions[k % candidates])

    def robosuite(k: int) -> None:
        restore_snapshot(env, snapshot)
        env.step(actions[k % candidates])

    def fast_path(k: int) -> None:
        fast.restore(snapshot)
        fast.step(actions[k % candidates])

    def fast_full_restore(k: int) -> None:
        restore_snapshot(env, snapshot)
        fast.step(actions[k % candidates])

    def fast_python_loop(k: int) -> None:
        fast_py.restore(snapshot)
        fast_py.step(actions[k % candidates])

    paths: dict[str, Callable[[int], None]] = {
        "limit": limit, "robosuite": robosuite, "fast": fast_path,
        "fast_full_restore": fast_full_restore, "fast_python_loop": fast_python_loop, "lean": lean_path,
        "limit_search": limit_search, "fast_search": fast_search_path,
    }
    for f in paths.values():  # compile / warm up
        f(0)
    wall: dict[str, list[float]] = {k: [] for k in paths}
    cpu: dict[str, list[float]] = {k: [] for k in paths}
    restores: dict[str, list[float]] = {"restore_snapshot": [], "lean": []}

    def timed(f: Callable[[int], None]) -> tuple[float, float]:
        w0, c0 = time.perf_counter(), time.process_time()
        for k in range(evaluations):
            f(k)
        return (time.perf_counter() - w0) / evaluations, (time.process_time() - c0) / evaluations

    for _ in range(repeats):
        for name, f in paths.items():
            w, c = timed(f)
            wall[name].append(w)
            cpu[name].append(c)
        restores["restore_snapshot"].append(timed(lambda k: restore_snapshot(env, snapshot))[0])
        restores["lean"].append(timed(lambda k: fast.restore(snapshot))[0])
    med = {k: statistics.median(v) for k, v in wall.items()}
    med_cpu = {k: statistics.median(v) for k, v in cpu.items()}
    restore_snapshot(env, snapshot)
    return {
        "evals_per_s": {k: 1.0 / v for k, v in med.items()},
        "us_per_eval": {k: v * 1e6 for k, v in med.items()},
        "ratio_to_limit": {k: med["limit"] / v for k, v in med.items()},
        "cpu_us_per_eval": {k: v * 1e6 for k, v in med_cpu.items()},
        "cpu_ratio_to_limit": {k: med_cpu["limit"] / v for k, v in med_cpu.items()},
        "restore_us": {k: statistics.median(v) * 1e6 for k, v in restores.items()},
        "repeats": repeats,
        "evaluations": evaluations,
        "n_substeps": fast.n_substeps,
    }


if __name__ == "__main__":  # python -m robosuite_push.search.fast_step
    import json

    print(json.dumps(measure(), indent=2))
