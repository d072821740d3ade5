"""Planar motion: a box sliding on a table moves in x, y and yaw only.

The table is fixed in the camera frame, so every box pose is ``B = [P·Rz(ψ) | P·(x, y, d)]``:
``P`` the table frame (columns ``e1, e2, n``, ``n`` the box's up axis, the table normal) and ``d``
the height of the box centre along ``n`` — both shared by all frames — and ``(x, y, ψ)`` per frame.

:func:`fit_planar` estimates all of them at once from every frame's tag corners: a bundle
adjustment (Gauss–Newton on the reprojection errors, the shared parameters eliminated by a Schur
complement), so the table's tilt and height come from the whole clip and each frame's three
numbers are fitted to its own corners *under* that constraint — better than fitting six and
throwing three away.

:func:`planarity` decides whether the data support the constraint: it compares each frame's
tilt and height (from the unconstrained 6-DoF fit) about the clip's plane with the spread the
fits' own covariances predict (a χ² with 3 degrees of freedom per frame).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from robosuite_push.vision.detect import TagDetections
from robosuite_push.vision.fuse import BoxMeasurements, _frame_arrays, pose_jacobian, project, rotvec_to_matrix


@dataclass(frozen=True)
class Plane:
    """The table in the camera frame.

    Attributes:
        frame: (3, 3) rotation whose columns are the table axes ``e1, e2`` and its normal ``n``
            (the box's up axis), camera frame.
        height: box centres satisfy ``n · c = height`` (metres).
    """

    frame: np.ndarray
    height: float

    @property
    def normal(self) -> np.ndarray:
        return self.frame[:, 2]

    def poses(self, xy_yaw: np.ndarray) -> np.ndarray:
        """(F, 4, 4) box poses in the camera frame from (F, 3) ``(x, y, ψ)``."""
        xy_yaw = np.asarray(xy_yaw, dtype=float)
        n = len(xy_yaw)
        c, s = np.cos(xy_yaw[:, 2]), np.sin(xy_yaw[:, 2])
        rz = np.zeros((n, 3, 3))
        rz[:, 0, 0], rz[:, 0, 1], rz[:, 1, 0], rz[:, 1, 1], rz[:, 2, 2] = c, -s, s, c, 1.0
        out = np.tile(np.eye(4), (n, 1, 1))
        out[:, :3, :3] = self.frame @ rz
        local = np.column_stack([xy_yaw[:, :2], np.full(n, self.height)])
        out[:, :3, 3] = local @ self.frame.T
        return out

    def coordinates(self, poses: np.ndarray) -> np.ndarray:
        """(F, 3) ``(x, y, ψ)`` of box poses (F, 4, 4) projected onto the plane (ψ unwrapped)."""
        local = poses[:, :3, 3] @ self.frame
        r_loc = np.einsum("ji,fjk->fik", self.frame, poses[:, :3, :3])
        yaw = np.arctan2(r_loc[:, 1, 0] - r_loc[:, 0, 1], r_loc[:, 0, 0] + r_loc[:, 1, 1])
        ok = np.isfinite(yaw)
        yaw[ok] = np.unwrap(yaw[ok])
        return np.column_stack([local[:, :2], yaw])


def initial_plane(meas: BoxMeasurements) -> Plane:
    """The plane of the fused 6-DoF poses: the weighted mean up axis, the first frame's x axis
    projected on it, the weighted mean height."""
    ok = meas.valid
    z_axes = meas.poses[ok, :3, 2]
    # weight by the inverse tilt variance (the rotation covariance's trace)
    w = 1.0 / np.maximum(np.trace(meas.cov[ok, :3, :3], axis1=1, axis2=2), 1e-12)
    n = (w[:, None] * z_axes).sum(axis=0)
    n /= np.linalg.norm(n)
    x0 = meas.poses[ok][0, :3, 0]
    e1 = x0 - (x0 @ n) * n
    e1 /= np.linalg.norm(e1)
    frame = np.column_stack([e1, np.cross(n, e1), n])
    wh = 1.0 / np.maximum(np.einsum("i,fij,j->f", n, meas.cov[ok, 3:, 3:], n), 1e-16)
    height = float(np.sum(wh * (meas.poses[ok, :3, 3] @ n)) / np.sum(wh))
    return Plane(frame, height)


def planarity(meas: BoxMeasurements, plane: Plane | None = None, cov_scale: float = 1.0) -> dict:
    """How well the fused 6-DoF poses fit one plane, against their own noise.

    ``cov_scale`` multiplies the measurements' covariances (e.g. the smoother's maximum-likelihood
    factor when the frames scatter more about a smooth path than the covariances say).

    Returns a dict: ``median_chi2`` (per frame, 3 dof: two tilt angles and the height about the
    plane, normalised by their predicted covariance; about 2.37 for pure noise),
    ``tilt_rms_deg``, ``height_rms_mm`` (raw spreads), ``predicted_tilt_rms_deg``,
    ``predicted_height_rms_mm`` (what the covariances predict), ``frames``.
    """
    plane = plane or initial_plane(meas)
    ok = meas.valid
    p = plane.frame
    z_axes = meas.poses[ok, :3, 2]
    tilt = np.column_stack([z_axes @ p[:, 0], z_axes @ p[:, 1]])  # small-angle tilt components (rad)
    height = meas.poses[ok, :3, 3] @ p[:, 2] - plane.height
    # Covariance of (tilt about e2 -> z moves along e1, tilt about e1 -> z moves along e2, height):
    # δz = δω × n, so δz·e1 = δω·(n × e1) = δω·e2 and δz·e2 = δω·(n × e2) = -δω·e1.
    c = np.zeros((3, 6))
    c[0, :3] = p[:, 1]
    c[1, :3] = -p[:, 0]
    c[2, 3:] = p[:, 2]
    cov = np.einsum("ij,fjk,lk->fil", c, meas.cov[ok], c) * cov_scale
    r = np.column_stack([tilt, height])
    chi = np.einsum("fi,fij,fj->f", r, np.linalg.inv(cov), r)
    return {
        "median_chi2": float(np.median(chi)),
        "tilt_rms_deg": float(np.degrees(np.sqrt(np.mean(np.sum(tilt**2, axis=1))))),
        "height_rms_mm": float(1000 * np.sqrt(np.mean(height**2))),
        "predicted_tilt_rms_deg": float(np.degrees(np.sqrt(np.mean(cov[:, 0, 0] + cov[:, 1, 1])))),
        "predicted_height_rms_mm": float(1000 * np.sqrt(np.mean(cov[:, 2, 2]))),
        "frames": int(ok.sum()),
    }


#: Median per-frame χ² (3 dof) up to which the planar constraint is taken as supported: four
#: times the noise-only median (2.37), for corner noise that is not quite Gaussian.
PLANAR_CHI2_LIMIT = 4 * 2.366


@dataclass
class PlanarFit:
    """The result of :func:`fit_planar`.

    Attributes:
        plane: the table.
        coords: (F, 3) ``(x, y, ψ)`` per frame (NaN where no tag was used).
        cov: (F, 3, 3) their covariances (noise scale included; the plane's own uncertainty,
            common to all frames, left out).
        rms_px: (F,) RMS reprojection error of each frame under the constraint, pixels.
        chi2: (F,) its sum of squared normalised residuals; dof: (F,) residual degrees of freedom.
        noise_scale: the factor on the corner noise estimated from the residuals (≥ 1).
    """

    plane: Plane
    coords: np.ndarray
    cov: np.ndarray
    rms_px: np.ndarray
    chi2: np.ndarray
    dof: np.ndarray
    noise_scale: float


def _rz(yaw: np.ndarray) -> np.ndarray:
    c, s = np.cos(yaw), np.sin(yaw)
    out = np.zeros(yaw.shape + (3, 3))
    out[..., 0, 0], out[..., 0, 1], out[..., 1, 0], out[..., 1, 1], out[..., 2, 2] = c, -s, s, c, 1.0
    return out


def fit_planar(det: TagDetections, meas: BoxMeasurements, plane: Plane | None = None, iterations: int = 15) -> PlanarFit:
    """Bundle-adjust the plane and every frame's ``(x, y, ψ)`` to the corners (module docstring).

    Uses the tags and corner noise of ``meas`` (its outliers stay out); frames whose residuals
    are far above the clip's typical level are down-weighted (Huber-like) so they cannot tilt
    the plane.
    """
    K = det.camera.matrix
    plane = plane or initial_plane(meas)
    ok = meas.valid
    idx = np.flatnonzero(ok)
    obj, obs, wts = _frame_arrays(det, meas.used, meas.sigma_px)
    obj, obs, wts = obj[idx], obs[idx], wts[idx]
    coords = plane.coordinates(meas.poses[idx])
    frame, height = plane.frame.copy(), float(plane.height)
    robust = np.ones(len(idx))

    def evaluate(frame, height, coords):
        r = frame[None] @ _rz(coords[:, 2])
        t = np.column_stack([coords[:, :2], np.full(len(coords), height)]) @ frame.T
        pc = np.einsum("fij,fnj->fni", r, obj) + t[:, None, :]
        return pc, t, obs - project(pc, K)

    for it in range(iterations):
        pc, t, res = evaluate(frame, height, coords)
        j6 = pose_jacobian(pc, t, K)  # (F, N, 2, 6)
        e1, e2, n = frame[:, 0], frame[:, 1], frame[:, 2]
        # per-frame parameters: x, y (translation along e1, e2), yaw (rotation about n)
        b = np.stack([j6[..., 3:] @ e1, j6[..., 3:] @ e2, j6[..., :3] @ n], axis=-1)  # (F, N, 2, 3)
        # shared: tilt about e1, about e2 (rotating the plane about the camera origin), height
        arm1 = np.cross(e1, t)  # (F, 3): δc = (δω_P) × c
        arm2 = np.cross(e2, t)
        a = np.stack([
            j6[..., :3] @ e1 + np.einsum("fnaj,fj->fna", j6[..., 3:], arm1),
            j6[..., :3] @ e2 + np.einsum("fnaj,fj->fna", j6[..., 3:], arm2),
            j6[..., 3:] @ n,
        ], axis=-1)  # (F, N, 2, 3)
        if it > 0:  # Huber-like frame weights after the first pass
            per_dof = np.sum(wts[:, :, None] * res**2, axis=(1, 2)) / np.maximum(8 * meas.n_used[idx] - 3, 1)
            ratio = per_dof / max(float(np.median(per_dof)), 1e-12)
            robust = np.where(ratio > 9.0, 3.0 / np.sqrt(ratio), 1.0)
        w = wts * robust[:, None]
        aw = a * w[:, :, None, None]
        bw = b * w[:, :, None, None]
        u = np.einsum("fnai,fnaj->ij", aw, a)
        v = np.einsum("fnai,fnaj->fij", bw, b) + 1e-12 * np.eye(3)
        wab = np.einsum("fnai,fnaj->fij", aw, b)
        ga = np.einsum("fnai,fna->i", aw, res)
        gb = np.einsum("fnai,fna->fi", bw, res)
        v_inv = np.linalg.inv(v)
        s = u - np.einsum("fij,fjk,flk->il", wab, v_inv, wab)
        rhs = ga - np.einsum("fij,fjk,fk->i", wab, v_inv, gb)
        dg = np.linalg.solve(s + 1e-12 * np.eye(3), rhs)
        dth = np.einsum("fij,fj->fi", v_inv, gb - np.einsum("fji,j->fi", wab, dg))
        frame = rotvec_to_matrix(dg[0] * e1 + dg[1] * e2) @ frame
        height += dg[2]
        coords = coords + dth
        if np.max(np.abs(dg)) < 1e-10 and np.max(np.abs(dth)) < 1e-10:
            break

    pc, t, res = evaluate(frame, height, coords)
    j6 = pose_jacobian(pc, t, K)
    n = frame[:, 2]
    b = np.stack([j6[..., 3:] @ frame[:, 0], j6[..., 3:] @ frame[:, 1], j6[..., :3] @ n], axis=-1)
    v = np.einsum("fnai,fnaj->fij", b * wts[:, :, None, None], b)
    chi = np.sum(wts[:, :, None] * res**2, axis=(1, 2))
    dof = np.maximum(8 * meas.n_used[idx] - 3, 0)
    pooled = dof > 0
    scale2 = max(float(np.sum(chi[pooled]) / np.sum(dof[pooled])), 1.0) if pooled.any() else 1.0
    nf = det.n_frames
    out_coords = np.full((nf, 3), np.nan)
    out_cov = np.full((nf, 3, 3), np.nan)
    out_rms = np.full(nf, np.nan)
    out_chi = np.full(nf, np.nan)
    out_dof = np.zeros(nf, dtype=int)
    out_coords[idx] = coords
    out_cov[idx] = np.linalg.inv(v + 1e-18 * np.eye(3)) * scale2
    npts = np.maximum(np.sum(wts > 0, axis=1), 1)
    out_rms[idx] = np.sqrt(np.sum(np.where(wts[:, :, None] > 0, res**2, 0.0), axis=(1, 2)) / npts)
    out_chi[idx] = chi
    out_dof[idx] = dof
    return PlanarFit(Plane(frame, height), out_coords, out_cov, out_rms, out_chi, out_dof, float(np.sqrt(scale2)))
