"""From per-frame tag poses to the box's motion, on a uniform time grid.

Pure functions on arrays. Conventions: metres, seconds, radians; quaternions ``(w, x, y, z)``;
poses ``(N, 7)`` as ``[x, y, z, qw, qx, qy, qz]``; homogeneous matrices ``(N, 4, 4)``.

The chain (report, eq. 1, without the placement ``T_O^{t_0}``)::

    track = detect_tag(video, camera)                       # T_c^{t_i}, NaN where missing
    T_c_t = interpolate_gaps(track)                         # short gaps filled
    M = relative_box_motion(T_c_t, tag_to_box_transform(box_size))   # M_i = B_0^-1 B_i
    times, poses = resample(track.times, M, control_freq)   # (T,), (T, 7)

and the target in the world is ``P_i* = T_O^{t_0} · M_i``.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from scipy.spatial.transform import Rotation, Slerp

from robosuite_push.errors import InputError

if TYPE_CHECKING:  # pragma: no cover
    from robosuite_push.vision.detect import TagTrack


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
