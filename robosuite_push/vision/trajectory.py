"""From per-frame tag poses to the box's motion, on a uniform time grid.

The chain (report, eq. 1, without the placement ``T_O^{t_0}``), every tag of the box fused::

    det = detect_tags(video, camera, layout)       # every tag of the box in every frame (corners)
    traj = extract_box_trajectory(det)             # fused, IPPE ambiguity resolved, outliers out,
                                                   # planar when supported, RTS-smoothed
    M = planar_motion(traj)                        # M_i = B_ref^-1 B_i on the table
    times, poses = resample(traj.times, M, control_freq)   # (T,), (T, 7)

and the target in the world is ``P_i* = T_O^{t_0} · M_i``. The single-tag functions of the first
version (:func:`interpolate_gaps`, :func:`tag_to_box_transform`, :func:`relative_box_motion`) are
kept: pure functions on one tag's poses.

Conventions: metres, seconds, radians; quaternions ``(w, x, y, z)``; poses ``(N, 7)`` as
``[x, y, z, qw, qx, qy, qz]``; homogeneous matrices ``(N, 4, 4)``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from scipy.spatial.transform import Rotation, Slerp

from robosuite_push.errors import InputError

if TYPE_CHECKING:  # pragma: no cover
    from robosuite_push.vision.detect import TagDetections, TagTrack
    from robosuite_push.vision.fuse import BoxMeasurements
    from robosuite_push.vision.planar import Plane


# --------------------------------------------------------------------------- pose conversions


def matrices_to_poses(matrices: np.ndarray) -> np.ndarray:
    """(N, 4, 4) homogeneous matrices → (N, 7) poses ``[x, y, z, qw, qx, qy, qz]``.

    A single (4, 4) gives (7,). Quaternion signs are made continuous along the sequence (each
    one in the hemisphere of the previous one), the first with ``qw >= 0``.
    """
    m = np.asarray(matrices, dtype=float)
    single = m.ndim == 2
    m = m.reshape(-1, 4, 4)
    q = _continuous(Rotation.from_matrix(m[:, :3, :3]).as_quat()[:, [3, 0, 1, 2]])
    out = np.concatenate([m[:, :3, 3], q], axis=1)
    return out[0] if single else out


def _continuous(q: np.ndarray) -> np.ndarray:
    """(N, 4) quaternions with signs flipped so each is in the previous one's hemisphere and
    the first has a non-negative first component."""
    if len(q) == 0:
        return q
    dots = np.einsum("ij,ij->i", q[1:], q[:-1])
    signs = np.concatenate([[1.0 if q[0, 0] >= 0 else -1.0], np.where(dots < 0, -1.0, 1.0)])
    return q * np.cumprod(signs)[:, None]


def poses_to_matrices(poses: np.ndarray) -> np.ndarray:
    """(N, 7) poses ``[x, y, z, qw, qx, qy, qz]`` → (N, 4, 4) matrices (a (7,) gives (4, 4)).

    Quaternions need not be unit length (they are normalised). A zero quaternion raises
    :class:`InputError`.
    """
    p = np.asarray(poses, dtype=float)
    single = p.ndim == 1
    p = p.reshape(-1, 7)
    if np.any(np.linalg.norm(p[:, 3:], axis=1) < 1e-12):
        raise InputError("poses: zero-length quaternion")
    out = np.zeros((len(p), 4, 4))
    out[:, :3, :3] = Rotation.from_quat(p[:, [4, 5, 6, 3]]).as_matrix()
    out[:, :3, 3] = p[:, :3]
    out[:, 3, 3] = 1.0
    return out[0] if single else out


def invert_transforms(matrices: np.ndarray) -> np.ndarray:
    """Inverse of rigid transforms, (..., 4, 4) → (..., 4, 4)."""
    m = np.asarray(matrices, dtype=float)
    out = np.zeros_like(m)
    r_t = np.swapaxes(m[..., :3, :3], -1, -2)
    out[..., :3, :3] = r_t
    out[..., :3, 3] = -np.einsum("...ij,...j->...i", r_t, m[..., :3, 3])
    out[..., 3, 3] = 1.0
    return out


# --------------------------------------------------------------------------- gaps


def missing_frame_ranges(detected: np.ndarray) -> list[tuple[int, int]]:
    """Inclusive ``(first, last)`` frame ranges where ``detected`` (F,) bool is False."""
    miss = ~np.asarray(detected, dtype=bool)
    edges = np.diff(np.concatenate([[0], miss.view(np.int8), [0]]))
    starts = np.flatnonzero(edges == 1)
    ends = np.flatnonzero(edges == -1) - 1
    return [(int(a), int(b)) for a, b in zip(starts, ends)]


def format_ranges(ranges: list[tuple[int, int]]) -> str:
    """``[(3, 50), (60, 60)]`` → ``"3-50, 60"``."""
    return ", ".join(f"{a}" if a == b else f"{a}-{b}" for a, b in ranges)


def interpolate_gaps(
    track: "TagTrack", max_gap_frames: int = 5, max_missing_fraction: float = 0.2
) -> np.ndarray:
    """Fill short detection gaps of ``track.camera_poses``; return a complete (F, 4, 4) copy.

    Each gap is filled from the detections either side of it, at the frames' times: linear
    interpolation of the translation, slerp of the rotation. Frames and units as in
    ``track.camera_poses`` (tag in the camera frame, metres).

    Raises:
        InputError: tag never detected; more than ``max_missing_fraction`` of the frames
            missing; missing frames at the start or end of the clip (nothing to interpolate
            from); a gap longer than ``max_gap_frames``. The message lists the ranges.
    """
    poses = np.array(track.camera_poses, dtype=float)
    detected = np.asarray(track.detected, dtype=bool)
    times = np.asarray(track.times, dtype=float)
    n = detected.shape[0]
    where = f"{track.video_name}: tag {track.tag_id}"
    if n == 0 or not detected.any():
        raise InputError(f"{where} never detected")
    ranges = missing_frame_ranges(detected)
    if not ranges:
        return poses
    n_missing = n - int(np.count_nonzero(detected))
    if n_missing > max_missing_fraction * n:
        raise InputError(
            f"{where} missing in too many frames ({n_missing} of {n}): {format_ranges(ranges)}"
        )
    ends = [r for r in ranges if r[0] == 0 or r[1] == n - 1]
    if ends:
        raise InputError(
            f"{where} missing at the start or end of the clip (cannot interpolate): "
            f"{format_ranges(ends)}"
        )
    long_gaps = [r for r in ranges if r[1] - r[0] + 1 > max_gap_frames]
    if long_gaps:
        raise InputError(
            f"{where} missing for more than {max_gap_frames} frames in a row: "
            f"{format_ranges(long_gaps)}"
        )

    idx = np.arange(n)
    miss = np.flatnonzero(~detected)
    # Index of the last detection before / first detection after each missing frame.
    before = np.maximum.accumulate(np.where(detected, idx, -1))[miss]
    after = np.minimum.accumulate(np.where(detected, idx, n)[::-1])[::-1][miss]
    alpha = (times[miss] - times[before]) / (times[after] - times[before])

    poses[miss, :3, 3] = (1 - alpha)[:, None] * poses[before, :3, 3] + alpha[:, None] * poses[
        after, :3, 3
    ]
    r0 = Rotation.from_matrix(poses[before, :3, :3])
    r1 = Rotation.from_matrix(poses[after, :3, :3])
    step = (r0.inv() * r1).as_rotvec()
    poses[miss, :3, :3] = (r0 * Rotation.from_rotvec(alpha[:, None] * step)).as_matrix()
    poses[miss, 3] = (0.0, 0.0, 0.0, 1.0)
    return poses


# --------------------------------------------------------------------------- box motion


def tag_to_box_transform(box_size: np.ndarray) -> np.ndarray:
    """The fixed (4, 4) transform ``T_tag^box`` from the top-face tag's frame to the box centre.

    ``box_size`` (3,) metres: the box's extents along the tag's x, y and along the face normal.
    The tag frame is OpenCV's marker convention (z out of the top face, i.e. up, away from the
    table; checked on the real video). The box frame has the tag's axes (x along the tag's x, z up)
    and its origin half the box height below the tag's centre along the face normal; the tag is
    assumed centred on the top face. So ``B = T_c^t · T_tag^box`` is the box centre in the camera
    frame.
    """
    size = np.asarray(box_size, dtype=float)
    if size.shape != (3,) or not np.all(np.isfinite(size)) or np.any(size <= 0):
        raise InputError(f"box_size: expected 3 positive lengths in metres, got {box_size!r}")
    out = np.eye(4)
    out[2, 3] = -0.5 * size[2]
    return out


def estimate_table_normal(box_poses: np.ndarray) -> np.ndarray:
    """(3,) unit table normal in the camera frame: the normalised mean of the box z axes.

    ``box_poses`` (F, 4, 4): box (or top-face tag) poses in the camera frame. Averaging over the
    clip cancels most of the per-frame orientation noise that frame 0's normal alone carries.
    """
    z = np.asarray(box_poses, dtype=float)[:, :3, 2]
    mean = z.mean(axis=0)
    norm = np.linalg.norm(mean)
    if not np.isfinite(norm) or norm < 1e-9:
        raise InputError("box poses: cannot estimate the table normal (no consistent z axis)")
    return mean / norm


def relative_box_motion(
    camera_poses: np.ndarray, tag_to_box: np.ndarray, planar: bool = True
) -> np.ndarray:
    """The box's motion relative to frame 0, ``M_i = B_0^-1 B_i`` with ``B_i = T_c^{t_i} · tag_to_box``.

    ``camera_poses`` (F, 4, 4): the tag in the camera frame (metres), complete (no NaN; fill gaps
    with :func:`interpolate_gaps`). ``tag_to_box`` (4, 4): from :func:`tag_to_box_transform`.
    Returns (F, 4, 4) motions in metres, expressed in the box's initial frame.

    ``planar=False``: exactly ``B_0^-1 B_i``.

    ``planar=True`` (a box sliding on a table): the motion is expressed in table axes whose z is
    the table normal estimated from all frames (:func:`estimate_table_normal`, not frame 0's
    noisy normal alone) and whose x is the box's initial x axis projected on the table, and
    projected onto the table: z translation 0, rotation only about z (each frame's best-fitting
    yaw). Each box centre is the tag centre plus the tag→box offset turned by the *levelled*
    rotation (yaw only), so per-frame tilt noise does not move the centre through the lever arm.
    The result is exactly the identity at frame 0 and has no height change or tilt. For a box
    that truly slides flat, it equals ``B_0^-1 B_i``.
    """
    t_ct = np.asarray(camera_poses, dtype=float)
    if t_ct.ndim != 3 or t_ct.shape[1:] != (4, 4) or t_ct.shape[0] == 0:
        raise InputError(f"camera_poses: expected an (F, 4, 4) array, got shape {t_ct.shape}")
    if not np.all(np.isfinite(t_ct)):
        raise InputError("camera_poses: contains NaN or inf (fill gaps with interpolate_gaps first)")
    b = t_ct @ np.asarray(tag_to_box, dtype=float)  # (F, 4, 4) box in the camera frame
    if not planar:
        return invert_transforms(b[0]) @ b

    n = estimate_table_normal(b)
    x0 = b[0, :3, 0] - np.dot(b[0, :3, 0], n) * n
    x_norm = np.linalg.norm(x0)
    if x_norm < 1e-6:
        raise InputError("camera_poses: the box's x axis is perpendicular to the table in frame 0")
    x0 /= x_norm
    r_w = np.column_stack([x0, np.cross(n, x0), n])  # table axes in the camera frame

    # Box orientation in table axes, reduced to the closest turn about z (2-D Procrustes on the
    # top-left block): this drops the per-frame tilt, which is estimation noise for a box on a table.
    r_loc = r_w.T @ b[:, :3, :3]
    yaw = np.arctan2(r_loc[:, 1, 0] - r_loc[:, 0, 1], r_loc[:, 0, 0] + r_loc[:, 1, 1])
    c, s = np.cos(yaw), np.sin(yaw)
    r_level = np.zeros((len(yaw), 3, 3))
    r_level[:, 0, 0], r_level[:, 0, 1], r_level[:, 1, 0], r_level[:, 1, 1] = c, -s, s, c
    r_level[:, 2, 2] = 1.0
    # Box centre = tag centre + the levelled tag rotation applied to the tag→box offset, so the
    # tilt noise is not multiplied by the lever arm (half the box height).
    x = np.asarray(tag_to_box, dtype=float)
    r_tag_level = r_level @ x[:3, :3].T
    centre = t_ct[:, :3, 3] @ r_w + r_tag_level @ x[:3, 3]  # (F, 3) in table axes

    # Relative to frame 0's planar pose, so that M_0 is exactly the identity.
    c0, s0 = c[0], s[0]
    xy = (centre[:, :2] - centre[0, :2]) @ np.array([[c0, -s0], [s0, c0]])  # rotated by -yaw0
    yaw = yaw - yaw[0]
    c, s = np.cos(yaw), np.sin(yaw)
    out = np.zeros((len(yaw), 4, 4))
    out[:, 0, 0], out[:, 0, 1], out[:, 1, 0], out[:, 1, 1] = c, -s, s, c
    out[:, 2, 2] = 1.0
    out[:, :2, 3] = xy
    out[:, 3, 3] = 1.0
    return out


# --------------------------------------------------------------------------- resampling


def resample(
    times: np.ndarray, poses: np.ndarray, rate_hz: float
) -> tuple[np.ndarray, np.ndarray]:
    """Resample poses onto a uniform grid at ``rate_hz`` (e.g. the control frequency).

    ``times`` (F,) seconds, strictly increasing; ``poses`` (F, 7) ``[x, y, z, qw, qx, qy, qz]`` or
    (F, 4, 4) matrices. The grid is ``times[0] + k / rate_hz`` (``times[0]`` is 0 for a track's
    times), up to and including the last point at or before ``times[-1]``. Position: linear
    interpolation; rotation: slerp. Returns ``(T,)`` grid times and ``(T, 7)`` poses.
    """
    t = np.asarray(times, dtype=float)
    p = np.asarray(poses, dtype=float)
    if p.ndim == 3 and p.shape[1:] == (4, 4):
        p = matrices_to_poses(p)
    if p.ndim != 2 or p.shape[1] != 7:
        raise InputError(f"poses: expected (F, 7) or (F, 4, 4), got shape {np.shape(poses)}")
    if t.ndim != 1 or t.shape[0] != p.shape[0]:
        raise InputError(f"times: expected shape ({p.shape[0]},), got {t.shape}")
    if t.shape[0] < 2:
        raise InputError("times: need at least 2 samples to resample")
    if not (np.all(np.isfinite(t)) and np.all(np.isfinite(p))):
        raise InputError("times/poses: contain NaN or inf")
    if np.any(np.diff(t) <= 0):
        raise InputError("times: must be strictly increasing")
    if not (np.isfinite(rate_hz) and rate_hz > 0):
        raise InputError(f"rate_hz: must be > 0, got {rate_hz!r}")

    span = t[-1] - t[0]
    n_out = int(np.floor(span * rate_hz + 1e-9)) + 1
    grid = t[0] + np.arange(n_out) / rate_hz
    grid = np.minimum(grid, t[-1])  # guard against rounding past the end

    pos = np.column_stack([np.interp(grid, t, p[:, k]) for k in range(3)])
    q = p[:, 3:]
    if np.any(np.linalg.norm(q, axis=1) < 1e-12):
        raise InputError("poses: zero-length quaternion")
    slerp = Slerp(t, Rotation.from_quat(q[:, [1, 2, 3, 0]]))
    q_out = _continuous(slerp(grid).as_quat()[:, [3, 0, 1, 2]])
    return grid, np.concatenate([pos, q_out], axis=1)


# --------------------------------------------------------------------------- the box's trajectory


#: Motion models of :func:`extract_box_trajectory`.
MOTION_MODES = ("auto", "planar", "full")


@dataclass
class BoxTrajectory:
    """The box's trajectory from a video: every tag fused, ambiguities resolved, outliers out,
    smoothed without lag (:func:`extract_box_trajectory`).

    Attributes:
        times: (F,) seconds from the first frame.
        mode: ``"planar"`` (x, y, yaw on the fitted table plane) or ``"full"`` (6 DoF).
        camera_poses: (F, 4, 4) smoothed box pose in the camera frame, ``T_c^box``, metres.
        measured_poses: (F, 4, 4) each frame's own fit (under the planar constraint in planar
            mode), NaN where no tag was seen or the frame was rejected.
        motion: (F, 4, 4) the box's motion relative to its starting pose, ``M_i = B_ref⁻¹ B_i``, in
            the starting box frame; ``B_ref`` is the mean of the first ``rest_frames`` measured
            frames when the box rests at the start (those frames are exactly the identity), else
            the smoothed first frame. ``M_0`` is the identity.
        position_std_m: (F,) standard deviation of the smoothed box centre (root of the
            covariance's trace), metres; rotation_std_rad: (F,) the same for the rotation.
        outliers: (F,) bool, frames whose fit was rejected by the smoother's gate.
        rest_frames: initial frames in which the box rests (averaged as the reference).
        plane: the fitted table (also computed in full mode, for the planarity figures).
        planarity: :func:`~robosuite_push.vision.planar.planarity` figures and ``"supported"``.
        smoother: process noise, measurement factor and log-likelihood of the smoother.
        measurements: the per-frame 6-DoF fusion (:class:`~robosuite_push.vision.fuse.BoxMeasurements`).
        detections: the tags in every frame (:class:`~robosuite_push.vision.detect.TagDetections`).
    """

    times: np.ndarray
    mode: str
    camera_poses: np.ndarray
    measured_poses: np.ndarray
    motion: np.ndarray
    position_std_m: np.ndarray
    rotation_std_rad: np.ndarray
    outliers: np.ndarray
    rest_frames: int
    plane: "Plane"
    planarity: dict
    smoother: dict
    measurements: "BoxMeasurements"
    detections: "TagDetections"

    @property
    def n_frames(self) -> int:
        return int(len(self.times))

    def frame_quality(self) -> dict[str, np.ndarray]:
        """Per-frame quality figures, (F,) each: ``tags_used``, ``reprojection_rms_px``,
        ``normalised_rms`` (RMS residual over its predicted noise; about 1 when the noise model
        holds), ``position_std_mm``, ``rotation_std_deg``, ``outlier``, ``ambiguous``."""
        m = self.measurements
        norm = np.sqrt(m.chi2 / np.maximum(8 * m.n_used, 1)) / max(m.noise_scale, 1e-12)
        return {
            "tags_used": m.n_used.astype(np.int64),
            "reprojection_rms_px": m.rms_px,
            "normalised_rms": np.where(m.n_used > 0, norm, np.nan),
            "position_std_mm": 1000 * self.position_std_m,
            "rotation_std_deg": np.degrees(self.rotation_std_rad),
            "outlier": self.outliers.copy(),
            "ambiguous": m.ambiguous.copy(),
        }

    def tag_camera_poses(self, tag_id: int) -> np.ndarray:
        """(F, 4, 4) pose of a layout tag in the camera frame from the smoothed box pose."""
        return self.camera_poses @ self.detections.layout.tag_pose(tag_id)


def check_coverage(detections: "TagDetections", max_gap_frames: int = 5, max_missing_fraction: float = 0.2) -> None:
    """Raise :class:`InputError` unless the box (any of its tags) is seen often enough: in all but
    ``max_missing_fraction`` of the frames, never missing for more than ``max_gap_frames`` in a
    row (at the start or the end either)."""
    seen = detections.detected.any(axis=1)
    n = len(seen)
    ids = ", ".join(str(t) for t in detections.tag_ids)
    what = f"{detections.video_name}: the box's tag{'s' if len(detections.tag_ids) > 1 else ''} ({ids})"
    if not seen.any():
        raise InputError(f"{what} never detected")
    ranges = missing_frame_ranges(seen)
    n_missing = n - int(seen.sum())
    if n_missing > max_missing_fraction * n:
        raise InputError(
            f"{what} seen in too few frames ({n - n_missing} of {n}; missing {format_ranges(ranges)})"
        )
    if int(seen.sum()) < 2:
        raise InputError(f"{what} seen in too few frames ({int(seen.sum())} of {n})")
    long_gaps = [r for r in ranges if r[1] - r[0] + 1 > max_gap_frames]
    if long_gaps:
        raise InputError(
            f"{what} missing for more than {max_gap_frames} frames in a row: {format_ranges(long_gaps)}"
        )


def _rest_frames(times, positions, pos_std, angles, ang_std, tol_m=5e-5, tol_rad=np.radians(0.005)) -> int:
    """Initial frames in which the smoothed box stays within its noise (2σ) of where it started
    (at least 3 of them, else 0)."""
    dp = np.linalg.norm(positions - positions[0], axis=1)
    da = np.abs(angles - angles[0])
    still = (dp <= 2.0 * np.hypot(pos_std, pos_std[0]) + tol_m) & (da <= 2.0 * np.hypot(ang_std, ang_std[0]) + tol_rad)
    if not still[0]:
        return 0
    k = int(np.argmin(still)) if not still.all() else len(still)
    return k if k >= 3 else 0


def extract_box_trajectory(
    detections: "TagDetections",
    motion: str = "auto",
    max_gap_frames: int = 5,
    max_missing_fraction: float = 0.2,
) -> BoxTrajectory:
    """The box's trajectory from its tags' detections.

    1. :func:`~robosuite_push.vision.fuse.fuse_box_poses`: one 6-DoF box pose per frame from all
       its visible tags (weighted, IPPE ambiguity resolved by the neighbouring frames, outlier
       tags dropped).
    2. ``motion``: ``"planar"`` fits the table plane and every frame's (x, y, yaw) under it
       (:func:`~robosuite_push.vision.planar.fit_planar`); ``"full"`` keeps 6 DoF; ``"auto"``
       (default) is planar when the 6-DoF fits' tilt and height scatter about one plane is within
       what their noise explains (:func:`~robosuite_push.vision.planar.planarity`).
    3. :func:`~robosuite_push.vision.smooth.smooth`: constant-velocity Kalman filter and RTS
       smoother over the whole clip (noise by maximum likelihood, outlier frames gated out).
    4. The motion relative to the box's starting pose (the mean of the resting frames at the start).

    Raises:
        InputError: the box is seen in too few frames, or missing for too long
            (:func:`check_coverage`); an unknown ``motion``.
    """
    from robosuite_push.vision.fuse import fuse_box_poses, matrix_to_rotvec, rotvec_to_matrix
    from robosuite_push.vision.planar import PLANAR_CHI2_LIMIT, fit_planar, initial_plane, planarity
    from robosuite_push.vision.smooth import smooth

    if motion not in MOTION_MODES:
        raise InputError(f"motion: unknown mode {motion!r} (one of {', '.join(MOTION_MODES)})")
    check_coverage(detections, max_gap_frames, max_missing_fraction)
    times = detections.times
    n = len(times)
    meas = fuse_box_poses(detections)
    valid = meas.valid
    plane0 = initial_plane(meas)
    grid = np.geomspace(1e-8, 10.0, 19)

    # 6 DoF first: the smoother's noise level also tells whether the motion is planar.
    rot_ref = Rotation.from_matrix(meas.poses[valid, :3, :3]).mean().as_matrix()
    z6 = np.zeros((n, 6))
    z6[valid, :3] = matrix_to_rotvec(meas.poses[valid, :3, :3] @ rot_ref.T)
    z6[valid, 3:] = meas.poses[valid, :3, 3]
    r6 = np.where(valid[:, None, None], np.nan_to_num(meas.cov), np.eye(6))
    sm6 = smooth(times, z6, r6, valid, [[0, 1, 2], [3, 4, 5]], [grid, grid])
    # Planar when the tilt and height scatter about one plane is within the per-frame fits' noise
    # (their covariances, scaled up if the smoother finds the frames noisier than that, never down:
    # a slowly varying error is not noise the smoother can see).
    plan = planarity(meas, plane0, cov_scale=max(sm6.r_scale, 1.0))
    plan["supported"] = bool(plan["median_chi2"] <= PLANAR_CHI2_LIMIT)
    plan["limit_median_chi2"] = PLANAR_CHI2_LIMIT
    planar = motion == "planar" or (motion == "auto" and plan["supported"])
    fit = fit_planar(detections, meas, plane0)
    plane = fit.plane

    if planar:
        z, r = fit.coords, fit.cov
        sm = smooth(times, z, r, valid, [[0, 1], [2]], [grid, grid])
        keep = valid & ~sm.outliers
        coords = sm.x
        poses = plane.poses(coords)
        measured = np.full((n, 4, 4), np.nan)
        measured[keep] = plane.poses(z[keep])
        pos_std = np.sqrt(sm.cov[:, 0, 0] + sm.cov[:, 1, 1])
        rot_std = np.sqrt(sm.cov[:, 2, 2])
        k = _rest_frames(times, coords[:, :2], pos_std, coords[:, 2], rot_std)
        if k:
            rest = np.arange(k)[keep[:k]]
            if rest.size:
                w = 1.0 / np.einsum("fii->fi", r[rest])
                ref_c = np.sum(w * z[rest], axis=0) / np.sum(w, axis=0)
                poses[:k] = plane.poses(ref_c[None])[0]
            else:
                poses[:k] = poses[0]
        q_named = {"q_translation_m2_s3": float(sm.q[0]), "q_yaw_rad2_s3": float(sm.q[2])}
    else:
        sm, z, r = sm6, z6, r6
        keep = valid & ~sm.outliers
        poses = np.tile(np.eye(4), (n, 1, 1))
        poses[:, :3, :3] = rotvec_to_matrix(sm.x[:, :3]) @ rot_ref
        poses[:, :3, 3] = sm.x[:, 3:]
        measured = np.full((n, 4, 4), np.nan)
        measured[keep] = meas.poses[keep]
        pos_std = np.sqrt(np.trace(sm.cov[:, 3:, 3:], axis1=1, axis2=2))
        rot_std = np.sqrt(np.trace(sm.cov[:, :3, :3], axis1=1, axis2=2))
        angle = np.linalg.norm(sm.x[:, :3] - sm.x[0, :3], axis=1)
        k = _rest_frames(times, sm.x[:, 3:], pos_std, angle, rot_std)
        if k:
            rest = np.arange(k)[keep[:k]]
            if rest.size:
                w = 1.0 / np.einsum("fii->fi", r[rest])
                mean = np.sum(w * z[rest], axis=0) / np.sum(w, axis=0)
                ref = np.eye(4)
                ref[:3, :3] = rotvec_to_matrix(mean[:3]) @ rot_ref
                ref[:3, 3] = mean[3:]
                poses[:k] = ref
            else:
                poses[:k] = poses[0]
        q_named = {"q_rotation_rad2_s3": float(sm.q[0]), "q_translation_m2_s3": float(sm.q[3])}

    motion_rel = invert_transforms(poses[0]) @ poses
    motion_rel[0] = np.eye(4)
    if planar:  # exactly planar: no height, no tilt (the box frame's z is the plane normal)
        motion_rel[:, 2, :3] = (0.0, 0.0, 1.0)
        motion_rel[:, :2, 2] = 0.0
        motion_rel[:, 2, 3] = 0.0
    return BoxTrajectory(
        times=times.copy(), mode="planar" if planar else "full", camera_poses=poses, measured_poses=measured,
        motion=motion_rel, position_std_m=pos_std, rotation_std_rad=rot_std, outliers=sm.outliers.copy(),
        rest_frames=int(k), plane=plane, planarity=plan,
        smoother={**q_named, "measurement_scale": float(sm.r_scale), "log_likelihood": float(sm.log_likelihood),
                  "outlier_frames": int(sm.outliers.sum()), "noise_scale_px": float(meas.noise_scale)},
        measurements=meas, detections=detections,
    )


def planar_motion(traj: BoxTrajectory) -> np.ndarray:
    """(F, 4, 4) the trajectory's motion on the table: x, y and yaw about the plane normal, no
    height change or tilt. In planar mode it is :attr:`BoxTrajectory.motion`; in full mode the
    smoothed poses projected onto the fitted plane (each frame's best-fitting yaw), relative to
    the first frame."""
    if traj.mode == "planar":
        return traj.motion.copy()
    coords = traj.plane.coordinates(traj.camera_poses)
    rel = coords - coords[0]
    c0, s0 = np.cos(coords[0, 2]), np.sin(coords[0, 2])
    xy = rel[:, :2] @ np.array([[c0, -s0], [s0, c0]])  # into the starting box frame (rotate by -yaw0)
    c, s = np.cos(rel[:, 2]), np.sin(rel[:, 2])
    out = np.zeros((len(coords), 4, 4))
    out[:, 0, 0], out[:, 0, 1], out[:, 1, 0], out[:, 1, 1] = c, -s, s, c
    out[:, 2, 2] = 1.0
    out[:, :2, 3] = xy
    out[:, 3, 3] = 1.0
    out[0] = np.eye(4)
    return out
