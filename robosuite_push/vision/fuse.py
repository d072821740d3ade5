"""One box pose per frame from all the tags seen in it.

Each frame's box pose ``B = T_c^box`` is the weighted least-squares fit of the projections of
every visible tag's corners (placed on the box by the layout) to their detected positions — a
joint perspective-n-point over all tags, so a foreshortened or noisy tag counts for what its
corners are worth, and tags on two faces fix the pose far better than one.

Weights: each tag's corner noise is estimated from its edge fit — the scatter of the edge samples
about their lines, divided by the square root of the number of samples, times the factor that
carries a line's uncertainty to its end — on top of a floor (compression, blur and modelling
errors the fit cannot see), and raised by the tag's foreshortening (a tag seen at 60° counts for
half: its edges are blurred and sampled coarsely across the foreshortened direction). The global scale of that noise is estimated from the residuals of all
frames (:attr:`BoxMeasurements.noise_scale`).

Ambiguity: a single square tag has two poses that fit its corners almost equally well (IPPE
returns both, mirror images about the line of sight). Every frame's candidates (both poses of each
tag, as box poses) are scored by how well they fit all the frame's tags, and the sequence over the
clip that minimises misfit plus the turns between consecutive frames is chosen (Viterbi,
:func:`~robosuite_push.vision.detect.consistent_choice`): tags on two faces leave no doubt, and a
run of frames in which both poses fit alike follows the side that fits better over the run. A frame
is reported *ambiguous* when it has one tag face and its second pose fits nearly as well.

Outliers: a tag whose corners fit consistently worse than its edge fits suggest (a layout that is a
little off, a tag seen very obliquely) has its noise raised to its typical misfit; a tag whose
residuals in one frame are far above its typical misfit while another tag is seen is dropped from
that frame and the frame refitted (a misread or partly hidden tag).

Conventions: the camera frame is OpenCV's, poses (F, 4, 4) in metres; the 6-vector of a pose
perturbation is ``[δω, δt]``, ``δω`` a rotation vector in the camera frame applied on the left of
the box's rotation (about the box centre), ``δt`` the box centre's displacement.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from robosuite_push.vision.detect import TagDetections, consistent_choice, tag_pose_candidates

#: Corner-noise floor, pixels (errors the edge fit does not see: compression, blur, the layout).
NOISE_FLOOR_PX = 0.05
#: A tag whose RMS normalised residual in a frame exceeds this many times its typical level over
#: the clip is dropped from that frame (when another tag is seen).
TAG_OUTLIER = 4.0


def skew(v: np.ndarray) -> np.ndarray:
    """(..., 3) vectors → (..., 3, 3) cross-product matrices."""
    v = np.asarray(v, dtype=float)
    out = np.zeros(v.shape[:-1] + (3, 3))
    out[..., 0, 1], out[..., 0, 2] = -v[..., 2], v[..., 1]
    out[..., 1, 0], out[..., 1, 2] = v[..., 2], -v[..., 0]
    out[..., 2, 0], out[..., 2, 1] = -v[..., 1], v[..., 0]
    return out


def rotvec_to_matrix(w: np.ndarray) -> np.ndarray:
    """(..., 3) rotation vectors → (..., 3, 3) matrices (Rodrigues)."""
    w = np.asarray(w, dtype=float)
    theta = np.linalg.norm(w, axis=-1)[..., None, None]
    k = skew(w)
    small = theta < 1e-8
    t = np.where(small, 1.0, theta)
    a = np.where(small, 1.0, np.sin(t) / t)
    b = np.where(small, 0.5, (1.0 - np.cos(t)) / t**2)
    return np.eye(3) + a * k + b * (k @ k)


def matrix_to_rotvec(r: np.ndarray) -> np.ndarray:
    """(..., 3, 3) rotation matrices → (..., 3) rotation vectors."""
    from scipy.spatial.transform import Rotation

    r = np.asarray(r, dtype=float)
    return Rotation.from_matrix(r.reshape(-1, 3, 3)).as_rotvec().reshape(r.shape[:-2] + (3,))


def foreshortening(corners: np.ndarray) -> np.ndarray:
    """(...,) the ratio of a quad's narrower width to its wider one (1 for a tag seen face on,
    about the cosine of the viewing angle for an oblique one), from corners (..., 4, 2)."""
    c = np.asarray(corners, dtype=float)
    # widths: distances between the midpoints of opposite edges
    mid = 0.5 * (c + np.roll(c, -1, axis=-2))
    w1 = np.linalg.norm(mid[..., 0, :] - mid[..., 2, :], axis=-1)
    w2 = np.linalg.norm(mid[..., 1, :] - mid[..., 3, :], axis=-1)
    return np.minimum(w1, w2) / np.maximum(np.maximum(w1, w2), 1e-9)


def corner_sigma(edge_rms_px: np.ndarray, side_px: np.ndarray, floor_px: float = NOISE_FLOOR_PX,
                 aspect: np.ndarray | float = 1.0) -> np.ndarray:
    """Corner noise (pixels, per coordinate) of tags from their edge fits (module docstring),
    raised for obliquely seen tags (``aspect``: :func:`foreshortening`) by ``1 / aspect``: their
    edges are blurred and sampled more coarsely across the foreshortened direction."""
    k = np.clip(side_px / 1.25, 8.0, 60.0)  # profiles per edge (corners.refine_quad)
    base = np.sqrt((2.4 * edge_rms_px) ** 2 / k + floor_px**2)
    return base / np.clip(aspect, 0.1, 1.0)


@dataclass
class BoxMeasurements:
    """Per-frame box poses fused from the tags (the measurements the smoother works on).

    Attributes:
        poses: (F, 4, 4) ``T_c^box``, metres; NaN where no tag was used.
        cov: (F, 6, 6) covariance of ``[δω, δt]`` (rad², m²), noise scale included; NaN where none.
        used: (F, T) bool, tags that went into each frame's fit.
        seen: (F, T) bool, tags detected (``used`` minus the outliers dropped).
        n_used: (F,) number of tags used.
        rms_px: (F,) RMS reprojection error of the used tags' corners, pixels; NaN where none.
        chi2: (F,) sum of squared normalised residuals; dof: (F,) residual degrees of freedom.
        ambiguous: (F,) bool, frames whose pose was chosen by temporal consistency (one tag, both
            IPPE solutions fitting).
        sigma_px: (F, T) the corner noise used for each tag, pixels (before ``noise_scale``).
        noise_scale: the global factor on ``sigma_px`` estimated from all residuals (≥ 1).
    """

    poses: np.ndarray
    cov: np.ndarray
    used: np.ndarray
    seen: np.ndarray
    n_used: np.ndarray
    rms_px: np.ndarray
    chi2: np.ndarray
    dof: np.ndarray
    ambiguous: np.ndarray
    sigma_px: np.ndarray
    noise_scale: float

    @property
    def valid(self) -> np.ndarray:
        """(F,) bool, frames with a pose."""
        return self.n_used > 0


def project(points_cam: np.ndarray, matrix: np.ndarray) -> np.ndarray:
    """(..., 3) camera-frame points → (..., 2) pixels (pinhole, no distortion)."""
    z = points_cam[..., 2:3]
    return points_cam[..., :2] / z * np.array([matrix[0, 0], matrix[1, 1]]) + np.array([matrix[0, 2], matrix[1, 2]])


def pose_jacobian(points_cam: np.ndarray, centres: np.ndarray, matrix: np.ndarray) -> np.ndarray:
    """d(pixels)/d[δω, δt] of camera-frame points of a body whose centre is ``centres``.

    ``points_cam`` (..., N, 3), ``centres`` (..., 3) → (..., N, 2, 6).
    """
    fx, fy = matrix[0, 0], matrix[1, 1]
    x, y, z = points_cam[..., 0], points_cam[..., 1], points_cam[..., 2]
    dproj = np.zeros(points_cam.shape[:-1] + (2, 3))
    dproj[..., 0, 0] = fx / z
    dproj[..., 0, 2] = -fx * x / z**2
    dproj[..., 1, 1] = fy / z
    dproj[..., 1, 2] = -fy * y / z**2
    arm = points_cam - centres[..., None, :]
    dp = np.concatenate([-skew(arm), np.broadcast_to(np.eye(3), arm.shape + (3,))], axis=-1)  # (..., N, 3, 6)
    return dproj @ dp


def _gauss_newton(poses, obj, obs, wts, matrix, iterations=10):
    """Weighted GN over many frames at once.

    poses (F, 4, 4) start; obj (F, N, 3) box-frame points; obs (F, N, 2) pixels; wts (F, N) weights
    (1/σ², 0 for unused points). Returns poses, information matrices (F, 6, 6), residuals (F, N, 2).
    """
    r = poses[:, :3, :3].copy()
    t = poses[:, :3, 3].copy()
    for _ in range(iterations):
        pc = np.einsum("fij,fnj->fni", r, obj) + t[:, None, :]
        res = obs - project(pc, matrix)
        jac = pose_jacobian(pc, t, matrix)  # (F, N, 2, 6)
        jw = jac * wts[:, :, None, None]
        info = np.einsum("fnai,fnaj->fij", jw, jac)
        grad = np.einsum("fnai,fna->fi", jw, res)
        info_reg = info + 1e-12 * np.eye(6)
        step = np.linalg.solve(info_reg, grad[..., None])[..., 0]
        r = rotvec_to_matrix(step[:, :3]) @ r
        t = t + step[:, 3:]
        if np.max(np.abs(step)) < 1e-10:
            break
    pc = np.einsum("fij,fnj->fni", r, obj) + t[:, None, :]
    res = obs - project(pc, matrix)
    jac = pose_jacobian(pc, t, matrix)
    info = np.einsum("fnai,fnaj->fij", jac * wts[:, :, None, None], jac)
    out = np.tile(np.eye(4), (len(r), 1, 1))
    out[:, :3, :3] = r
    out[:, :3, 3] = t
    return out, info, res


def _frame_arrays(det: TagDetections, use: np.ndarray, sigma: np.ndarray):
    """Padded per-frame arrays of all tags' corners: obj (F, 4T, 3), obs (F, 4T, 2), wts (F, 4T)."""
    layout = det.layout
    n, n_tags = det.detected.shape
    obj_tags = np.stack([layout.tag_corners(t) for t in det.tag_ids])  # (T, 4, 3)
    obj = np.broadcast_to(obj_tags.reshape(1, 4 * n_tags, 3), (n, 4 * n_tags, 3))
    obs = np.where(use[:, :, None, None], det.corners, 0.0).reshape(n, 4 * n_tags, 2)
    w = np.where(use, 1.0 / np.where(use, sigma, 1.0) ** 2, 0.0)
    wts = np.repeat(w, 4, axis=1)
    return obj, obs, wts


def fuse_box_poses(det: TagDetections, floor_px: float = NOISE_FLOOR_PX) -> BoxMeasurements:
    """Fuse every frame's tags into one box pose (module docstring)."""
    layout, K = det.layout, det.camera.matrix
    n, n_tags = det.detected.shape
    seen = det.detected.copy()
    aspect = np.where(seen, foreshortening(np.nan_to_num(det.corners)), 1.0)
    sigma = np.where(seen, corner_sigma(det.edge_rms_px, det.side_px, floor_px, aspect), np.nan)
    faces = np.array([layout.tag(t).face for t in det.tag_ids])

    # Candidates: both IPPE poses of every seen tag, as box poses.
    obj_tags = np.stack([layout.tag_corners(t) for t in det.tag_ids])
    tag_in_box_inv = [np.linalg.inv(layout.tag_pose(t)) for t in det.tag_ids]
    start = np.full((n, 4, 4), np.nan)
    cands_per_frame: list[list[tuple[np.ndarray, float]]] = []
    sure = np.zeros(n, dtype=bool)
    for i in range(n):
        ks = np.flatnonzero(seen[i])
        if ks.size == 0:
            cands_per_frame.append([])
            continue
        cands = []
        for k in ks:
            for pose, _ in tag_pose_candidates(det.corners[i, k], layout.tag(det.tag_ids[k]).size, K):
                box = pose @ tag_in_box_inv[k]
                pc = np.einsum("ij,knj->kni", box[:3, :3], obj_tags[ks]) + box[:3, 3]
                if np.any(pc[..., 2] <= 0):
                    continue
                err = (project(pc, K) - det.corners[i, ks]) / sigma[i, ks][:, None, None]
                cands.append((box, float(np.sqrt(np.mean(err**2)))))
        cands.sort(key=lambda c: c[1])
        # Distinct candidates only (tags on several faces agree on one pose).
        distinct: list[tuple[np.ndarray, float]] = []
        for c in cands:
            if all(_rot_angle(c[0], d[0]) > np.radians(2.0) for d in distinct):
                distinct.append(c)
        cands_per_frame.append(distinct)
        several_faces = len(set(faces[ks])) > 1
        sure[i] = several_faces or len(distinct) == 1 or distinct[1][1] >= 3.0 * max(distinct[0][1], 0.3)
    # The most consistent sequence: misfit (χ² of all the frame's tags) plus turns between frames.
    n_res = 8 * seen.sum(axis=1)
    choice = consistent_choice([[c[0][:3, :3] for c in cs] for cs in cands_per_frame],
                               [[n_res[i] * c[1] ** 2 for c in cs] for i, cs in enumerate(cands_per_frame)])
    for i, c in enumerate(cands_per_frame):
        if c:
            start[i] = c[choice[i]][0]

    valid = seen.any(axis=1)
    ambiguous = valid & ~sure
    used = seen.copy()
    poses = np.full((n, 4, 4), np.nan)
    info = np.full((n, 6, 6), np.nan)
    res = np.zeros((n, 4 * n_tags, 2))
    tag_scale = np.ones(n_tags)
    for round_ in range(4):
        idx = np.flatnonzero(used.any(axis=1))
        obj, obs, wts = _frame_arrays(det, used, sigma * tag_scale)
        p, inf, r = _gauss_newton(start[idx], obj[idx], obs[idx], wts[idx], K)
        poses[idx], info[idx], res[idx] = p, inf, r
        norm = res * np.sqrt(wts)[:, :, None]
        tag_rms = np.sqrt(np.mean(norm.reshape(n, n_tags, 8) ** 2, axis=2))  # (F, T), normalised
        # Each tag's typical misfit (a tag whose corners fit worse than its edges suggest, e.g.
        # a layout that is a little off, weighs less), then frames where a tag is far off its
        # typical misfit while another tag is seen: that tag is dropped from the frame.
        level = np.array([np.median(tag_rms[used[:, k], k]) if used[:, k].any() else 1.0 for k in range(n_tags)])
        if round_ < 2 and n_tags > 1:
            tag_scale = tag_scale * np.maximum(level / max(float(level.min()), 1e-9), 1.0)
            start[idx] = poses[idx]
            continue
        bad = used & (used.sum(axis=1, keepdims=True) > 1) & (tag_rms > TAG_OUTLIER * np.maximum(level, 1.0))
        # Only the worst tag of a frame goes per round.
        worst = np.zeros_like(bad)
        rows = np.flatnonzero(bad.any(axis=1))
        worst[rows, np.argmax(np.where(bad, tag_rms, -1.0)[rows], axis=1)] = True
        if not worst.any():
            break
        used &= ~worst
        start[rows] = poses[rows]
    sigma = sigma * tag_scale

    obj, obs, wts = _frame_arrays(det, used, sigma)
    norm = res * np.sqrt(wts)[:, :, None]
    chi2 = np.sum(norm**2, axis=(1, 2))
    n_used = used.sum(axis=1)
    dof = np.maximum(8 * n_used - 6, 0)
    pix = np.sqrt(np.sum(np.where(wts[:, :, None] > 0, res**2, 0.0), axis=(1, 2)) / np.maximum(4 * n_used, 1))
    rms_px = np.where(n_used > 0, pix, np.nan)
    # Global noise scale from the pooled residuals of frames with spare degrees of freedom.
    pooled = dof > 0
    scale2 = float(np.sum(chi2[pooled]) / np.sum(dof[pooled])) if pooled.any() else 1.0
    scale2 = max(scale2, 1.0)
    cov = np.full((n, 6, 6), np.nan)
    ok = n_used > 0
    cov[ok] = np.linalg.inv(info[ok] + 1e-18 * np.eye(6)) * scale2
    poses[~ok] = np.nan
    chi2 = np.where(ok, chi2, np.nan)
    return BoxMeasurements(
        poses=poses, cov=cov, used=used, seen=seen, n_used=n_used, rms_px=rms_px, chi2=chi2, dof=dof,
        ambiguous=ambiguous, sigma_px=sigma, noise_scale=float(np.sqrt(scale2)),
    )


def _rot_angle(a: np.ndarray, b: np.ndarray) -> float:
    c = 0.5 * (np.trace(a[:3, :3].T @ b[:3, :3]) - 1.0)
    return float(np.arccos(np.clip(c, -1.0, 1.0)))
