"""Checking an extraction by eye: an annotated copy of the video and a plot of the trajectory.

- :func:`write_preview`: every frame with each found tag's outline and id (colour: how it was
  found), the fused box's projected outline and axes (x red, y green, z blue), and a quality panel
  (tags used, reprojection error, the smoothed pose's uncertainty, flags) plus a strip chart of
  the reprojection error over the clip with the current frame marked.
- :func:`plot_trajectory`: the extracted trajectory (measured frames and the smoothed path) and the
  detection quality over time, one PNG (matplotlib, Agg).

Both write to a temporary file beside the target and rename it when complete.
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from robosuite_push.errors import InputError
from robosuite_push.outputs.files import atomic_path
from robosuite_push.vision.corners import Undistorter
from robosuite_push.vision.detect import read_frames
from robosuite_push.vision.trajectory import BoxTrajectory

#: BGR colours of tag outlines by tag index (cycled).
_TAG_COLOURS = [(0, 200, 255), (255, 160, 0), (255, 0, 255), (0, 255, 120), (80, 80, 255), (255, 255, 0)]
_AXES = [(0, 0, 255), (0, 200, 0), (255, 80, 0)]  # x red, y green, z blue (BGR)
_BOX_EDGES = [(i, j) for i in range(8) for j in range(8) if i < j and bin(i ^ j).count("1") == 1]


def _project(points_cam: np.ndarray, undistorter: Undistorter) -> np.ndarray | None:
    if np.any(points_cam[..., 2] <= 1e-3) or not np.all(np.isfinite(points_cam)):
        return None
    k = undistorter.matrix
    uv = points_cam[..., :2] / points_cam[..., 2:3] * [k[0, 0], k[1, 1]] + [k[0, 2], k[1, 2]]
    return undistorter.distort(uv)


def _pt(p: np.ndarray) -> tuple[int, int]:
    return int(round(p[0] * 16)), int(round(p[1] * 16))


def annotate_frame(frame: np.ndarray, traj: BoxTrajectory, i: int, undistorter: Undistorter,
                   strip: np.ndarray | None = None) -> np.ndarray:
    """Draw frame ``i``'s annotations on a BGR frame (a copy)."""
    img = frame.copy()
    det, layout = traj.detections, traj.detections.layout
    used = traj.measurements.used[i]
    # the fused (smoothed) box: outline and axes
    pose = traj.camera_poses[i]
    corners = layout.box_corners() @ pose[:3, :3].T + pose[:3, 3]
    uv = _project(corners, undistorter)
    if uv is not None:
        for a, b in _BOX_EDGES:
            cv2.line(img, _pt(uv[a]), _pt(uv[b]), (255, 255, 255), 1, cv2.LINE_AA, shift=4)
        axis_len = 0.5 * min(layout.box_size)
        axes = pose[:3, 3] + axis_len * pose[:3, :3].T
        origin = _project(pose[:3, 3][None], undistorter)
        tips = _project(axes, undistorter)
        if origin is not None and tips is not None:
            for k in range(3):
                cv2.line(img, _pt(origin[0]), _pt(tips[k]), _AXES[k], 2, cv2.LINE_AA, shift=4)
    # tags: outline (solid: used in the fit; thin: seen but dropped as an outlier) and id
    for k, tag_id in enumerate(det.tag_ids):
        if not det.detected[i, k]:
            continue
        quad = undistorter.distort(det.corners[i, k])
        colour = _TAG_COLOURS[k % len(_TAG_COLOURS)]
        pts = np.round(quad * 16).astype(np.int32).reshape(-1, 1, 2)
        cv2.polylines(img, [pts], True, colour, 2 if used[k] else 1, cv2.LINE_AA, shift=4)
        cv2.circle(img, _pt(quad[0]), 3 * 16, colour, -1, cv2.LINE_AA, shift=4)  # top-left corner
        c = quad.mean(axis=0)
        label = f"{tag_id}" + ("" if used[k] else " x")
        cv2.putText(img, label, (int(c[0]) - 6, int(c[1]) + 5), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (0, 0, 0), 3, cv2.LINE_AA)
        cv2.putText(img, label, (int(c[0]) - 6, int(c[1]) + 5), cv2.FONT_HERSHEY_SIMPLEX, 0.5, colour, 1, cv2.LINE_AA)
    # quality panel
    q = traj.frame_quality()
    lines = [
        f"frame {i}  t={traj.times[i]:.2f}s  {traj.mode}",
        f"tags {int(q['tags_used'][i])}/{len(det.tag_ids)}: "
        + ",".join(str(t) for k, t in enumerate(det.tag_ids) if used[k]),
        "reproj " + ("-" if not np.isfinite(q["reprojection_rms_px"][i]) else f"{q['reprojection_rms_px'][i]:.2f}px"),
        f"std {q['position_std_mm'][i]:.2f}mm {q['rotation_std_deg'][i]:.2f}deg",
    ]
    flags = [name for name in ("outlier", "ambiguous") if q[name][i]]
    if not q["tags_used"][i]:
        flags.append("no tag")
    if flags:
        lines.append(" ".join(flags).upper())
    h = 16 * len(lines) + 8
    overlay = img[4 : 4 + h, 4:244].copy()
    cv2.rectangle(img, (4, 4), (244, 4 + h), (0, 0, 0), -1)
    img[4 : 4 + h, 4:244] = cv2.addWeighted(img[4 : 4 + h, 4:244], 0.6, overlay, 0.4, 0)
    for n_line, text in enumerate(lines):
        colour = (80, 80, 255) if text.isupper() else (255, 255, 255)
        cv2.putText(img, text, (10, 19 + 16 * n_line), cv2.FONT_HERSHEY_SIMPLEX, 0.42, colour, 1, cv2.LINE_AA)
    if strip is not None:
        sh, sw = strip.shape[:2]
        y0, x0 = img.shape[0] - sh - 4, 4
        img[y0 : y0 + sh, x0 : x0 + sw] = strip
        x = x0 + int(round(i / max(traj.n_frames - 1, 1) * (sw - 1)))
        cv2.line(img, (x, y0), (x, y0 + sh - 1), (0, 255, 255), 1)
    return img


def _strip(traj: BoxTrajectory, width: int = 240, height: int = 50) -> np.ndarray:
    """Strip chart of the reprojection error over the clip (green line), tags used (grey bars)."""
    q = traj.frame_quality()
    img = np.full((height, width, 3), 30, np.uint8)
    n = traj.n_frames
    xs = np.round(np.arange(n) / max(n - 1, 1) * (width - 1)).astype(int)
    n_tags = max(len(traj.detections.tag_ids), 1)
    for x, used in zip(xs, q["tags_used"]):
        top = height - 1 - int(round((height - 12) * used / n_tags))
        cv2.line(img, (x, height - 1), (x, top), (90, 90, 90), 1)
    err = np.nan_to_num(q["reprojection_rms_px"], nan=0.0)
    scale = max(float(np.nanpercentile(err, 99)), 0.05) if n else 1.0
    ys = height - 1 - np.clip(err / scale, 0, 1) * (height - 12)
    pts = np.column_stack([xs, ys]).round().astype(np.int32)
    cv2.polylines(img, [pts.reshape(-1, 1, 2)], False, (0, 220, 0), 1, cv2.LINE_AA)
    for x in xs[q["outlier"]]:
        cv2.line(img, (x, 0), (x, 6), (80, 80, 255), 1)
    cv2.putText(img, f"reproj (max {scale:.2f}px)", (4, 10), cv2.FONT_HERSHEY_SIMPLEX, 0.33, (0, 220, 0), 1, cv2.LINE_AA)
    return img


def write_preview(video_path: str | Path, traj: BoxTrajectory, out_path: str | Path) -> int:
    """Write the annotated video (MPEG-4 part 2, the video's frame rate); returns frames written.

    Raises:
        InputError: the video cannot be read (see :func:`~robosuite_push.vision.detect.read_frames`)
            or the output cannot be written.
    """
    out_path = Path(out_path)
    if not out_path.parent.is_dir():
        raise InputError(f"{out_path}: folder {out_path.parent} does not exist")
    cam = traj.detections.camera
    info, frames = read_frames(video_path, cam, color=True)
    undistorter = Undistorter(cam.matrix, cam.distortion, cam.image_size)
    strip = _strip(traj)
    n = 0
    with atomic_path(out_path) as tmp:
        writer = cv2.VideoWriter(str(tmp), cv2.VideoWriter_fourcc(*"mp4v"), float(info.fps), info.size)
        if not writer.isOpened():
            raise InputError(f"{out_path}: cannot open a video writer (mp4v)")
        try:
            for i, frame in enumerate(frames):
                if i >= traj.n_frames:
                    break
                writer.write(annotate_frame(frame, traj, i, undistorter, strip))
                n += 1
        finally:
            writer.release()
    return n


def plot_trajectory(traj: BoxTrajectory, out_path: str | Path, title: str | None = None) -> None:
    """Plot the extracted trajectory and the detection quality over time (PNG)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out_path = Path(out_path)
    if not out_path.parent.is_dir():
        raise InputError(f"{out_path}: folder {out_path.parent} does not exist")
    t = traj.times
    plane = traj.plane
    det = traj.detections
    meas = traj.measurements
    q = traj.frame_quality()
    ref = traj.camera_poses[0]
    # planar coordinates relative to the reference pose, in the reference box frame
    def rel(poses):
        m = np.linalg.inv(ref) @ np.where(np.isfinite(poses), poses, 0.0)
        m[~np.isfinite(poses[:, 0, 0])] = np.nan
        return m
    smoothed, raw = rel(traj.camera_poses), rel(meas.poses)
    yaw = lambda m: np.degrees(np.arctan2(m[:, 1, 0], m[:, 0, 0]))  # noqa: E731
    out = traj.outliers

    fig, axes = plt.subplots(5, 1, figsize=(9, 12), sharex=True, constrained_layout=True)
    ax = axes[0]
    for k, name in enumerate("xy"):
        ax.plot(t, 1000 * raw[:, k, 3], ".", ms=3, color=f"C{k}", alpha=0.35)
        ax.plot(t, 1000 * smoothed[:, k, 3], "-", color=f"C{k}", lw=1.2, label=f"{name} (smoothed)")
    if out.any():
        ax.plot(t[out], 1000 * raw[out, 0, 3], "rx", label="rejected frames")
    ax.set_ylabel("position (mm)")
    ax.legend(loc="best", fontsize=8)
    ax.set_title(title or f"{det.video_name}: box trajectory ({traj.mode} motion, {traj.rest_frames} resting frames as reference)")

    ax = axes[1]
    ax.plot(t, yaw(raw), ".", ms=3, color="C2", alpha=0.4, label="yaw, each frame's fit")
    ax.plot(t, yaw(smoothed), "-", color="C2", lw=1.2, label="yaw (smoothed)")
    ax.set_ylabel("yaw (deg)")
    ax.legend(loc="best", fontsize=8)

    ax = axes[2]
    n_ = plane.normal
    ok = meas.valid
    height = np.full(len(t), np.nan)
    height[ok] = meas.poses[ok, :3, 3] @ n_ - plane.height
    tilt = np.full(len(t), np.nan)
    tilt[ok] = np.degrees(np.arccos(np.clip(meas.poses[ok, :3, 2] @ n_, -1, 1)))
    ax.plot(t, 1000 * height, ".", ms=3, color="C3", label="height about the plane (mm), 6-DoF fit")
    ax2 = ax.twinx()
    ax2.plot(t, tilt, ".", ms=3, color="C4", label="tilt (deg)")
    ax2.set_ylabel("tilt (deg)", color="C4")
    p = traj.planarity
    ax.set_ylabel("height (mm)", color="C3")
    ax.set_title(
        f"planarity: tilt rms {p['tilt_rms_deg']:.2f} deg, height rms {p['height_rms_mm']:.2f} mm, median chi2 "
        f"{p['median_chi2']:.1f} (limit {p['limit_median_chi2']:.1f}) -> {'planar' if p['supported'] else 'not planar'}",
        fontsize=9,
    )

    ax = axes[3]
    for k, tag_id in enumerate(det.tag_ids):
        seen = det.detected[:, k]
        used = meas.used[:, k]
        ax.plot(t[seen], np.full(seen.sum(), k), "|", color="0.6", ms=8)
        ax.plot(t[used], np.full(used.sum(), k), "|", color=f"C{k}", ms=8)
    ax.set_yticks(range(len(det.tag_ids)))
    ax.set_yticklabels([f"tag {i} ({c})" for i, c in zip(det.tag_ids, det.counts().values())])
    ax.set_ylim(-0.7, len(det.tag_ids) - 0.3)
    ax.set_title("tags found (grey) and used (colour) in each frame", fontsize=9)

    ax = axes[4]
    ax.plot(t, q["reprojection_rms_px"], "-", color="C0", lw=1, label="reprojection rms (px)")
    ax.plot(t, q["position_std_mm"], "-", color="C1", lw=1, label="smoothed position std (mm)")
    ax.plot(t, q["rotation_std_deg"] * 10, "-", color="C2", lw=1, label="smoothed rotation std (deg x10)")
    ax.set_xlabel("time (s)")
    ax.set_ylim(bottom=0)
    ax.legend(loc="best", fontsize=8)
    with atomic_path(out_path) as tmp:
        fig.savefig(tmp, dpi=80, format="png")
    plt.close(fig)
