"""The video → trajectory stage as one call, and what a demo records of it.

:func:`extract_trajectory` loads the camera (any supported format), decides the box layout
(:func:`resolve_layout`), finds every tag in every frame and extracts the box trajectory;
:func:`demo_record` turns a trajectory into the target motion on the table and the attributes and
datasets a video demo stores (:func:`robosuite_push.demo.make.demo_from_video` uses both).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from robosuite_push.config import SceneConfig
from robosuite_push.vision.camera import CameraIntrinsics, load_camera
from robosuite_push.vision.detect import detect_tags, track_from_detections
from robosuite_push.vision.layout import BoxLayout
from robosuite_push.vision.trajectory import BoxTrajectory, extract_box_trajectory, planar_motion, resample


def resolve_layout(scene: SceneConfig, camera: CameraIntrinsics, layout: BoxLayout | None = None) -> BoxLayout:
    """The box layout to look for: ``layout`` if given; else the scene's tags on its box — unless
    the camera file names a top tag that is not among them, in which case (the behaviour of a
    camera file with one tag) that single tag, centred on the top face, with the camera's tag size.
    """
    if layout is not None:
        return layout
    if camera.tag_id not in [t.tag_id for t in scene.tags]:
        return BoxLayout.single(camera.tag_id, camera.tag_size_m, scene.box_size)
    return BoxLayout.from_scene(scene)


def extract_trajectory(
    video: str | Path,
    camera_path: str | Path,
    scene: SceneConfig,
    layout: BoxLayout | None = None,
    motion: str = "auto",
    max_gap_frames: int = 5,
    tag_size_m: float | None = None,
    tag_id: int | None = None,
    fps: float | None = None,
    max_missing_fraction: float = 0.2,
) -> BoxTrajectory:
    """Video → box trajectory (arguments as :func:`robosuite_push.demo.make.demo_from_video`).

    The camera file may lack the tag size and id (OpenCV and ROS calibration files): then
    ``tag_size_m`` / ``tag_id``, else the layout's (or the scene's) first tag, supply them.

    Raises:
        InputError: any problem with the video, the camera file, the layout or the trajectory.
    """
    first = layout.tags[0] if layout is not None else (scene.tags[0] if scene.tags else None)
    camera = load_camera(
        camera_path, tag_size_m=tag_size_m, tag_id=tag_id, fps=fps,
        default_tag_size_m=None if first is None else first.size,
        default_tag_id=None if first is None else first.tag_id,
    )
    layout = resolve_layout(scene, camera, layout)
    detections = detect_tags(video, camera, layout)
    return extract_box_trajectory(detections, motion, max_gap_frames, max_missing_fraction)


def demo_record(traj: BoxTrajectory, rate_hz: float) -> tuple[np.ndarray, np.ndarray, dict, dict]:
    """What a video demo stores of a trajectory.

    Returns:
        ``(times, motions, attrs, datasets)``: the target times (T,) at ``rate_hz`` and the box's
        motion on the table relative to its start, (T, 4, 4) (:func:`~robosuite_push.vision.
        trajectory.planar_motion`, resampled); the attributes (video, camera, layout, extraction
        figures) and datasets (raw detections, fused and smoothed poses, quality) of the demo.
    """
    from robosuite_push.vision.trajectory import poses_to_matrices

    det = traj.detections
    camera, layout = det.camera, det.layout
    primary = camera.tag_id if camera.tag_id in layout.tag_ids else layout.tag_ids[0]
    track = track_from_detections(det, primary)
    times, relative = resample(traj.times, planar_motion(traj), rate_hz)
    q = traj.frame_quality()
    attrs = {
        "kind": "video",
        "video_name": det.video_name,
        "video_sha256": det.video_sha256,
        "video_fps": float(det.fps),
        "video_frames": int(det.n_frames),
        "frames_detected": int(track.n_detected),
        "frames_box_seen": int(det.detected.any(axis=1).sum()),
        "tag_frames": {str(t): n for t, n in det.counts().items()},
        "camera": camera.to_dict(),
        "tag_id": int(primary),
        "tag_size_m": float(layout.tag(primary).size),
        "layout": layout.to_dict(),
        "motion_mode": traj.mode,
        "planarity": traj.planarity,
        "smoother": traj.smoother,
        "rest_frames": int(traj.rest_frames),
        "detector_stats": {k: (float(v) if isinstance(v, float) else int(v)) for k, v in det.stats.items()},
    }
    datasets = {
        "tag/camera_poses": track.camera_poses,
        "tag/detected": track.detected,
        "tag/reprojection_error_px": track.reprojection_error_px,
        "tag/times": track.times,
        "tags/ids": np.asarray(det.tag_ids, dtype=np.int64),
        "tags/corners_px": det.corners,
        "tags/detected": det.detected,
        "tags/used": traj.measurements.used,
        "tags/edge_rms_px": det.edge_rms_px,
        "box/camera_poses": traj.camera_poses,
        "box/measured_camera_poses": traj.measured_poses,
        "box/motion": traj.motion,
        "box/position_std_m": traj.position_std_m,
        "box/rotation_std_rad": traj.rotation_std_rad,
        "box/outliers": traj.outliers,
        "box/tags_used": q["tags_used"],
        "box/reprojection_rms_px": q["reprojection_rms_px"],
    }
    return times, poses_to_matrices(relative), attrs, datasets
