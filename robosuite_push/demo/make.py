"""Making demos: a target trajectory (from a video or given) becomes a playable PushBox demo.

A target demo plays back like any robosuite demo: its ``states`` move the box along the target
while the robot rests at its home pose, and its ``actions`` hold the end-effector there.
"""

from __future__ import annotations

from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np

from robosuite_push.config import SceneConfig
from robosuite_push.control.ik import hold_action
from robosuite_push.demo.io import Demo
from robosuite_push.demo.placement import Placement, check_reachable, place_on_table
from robosuite_push.env.factory import CONTROL_FREQ, env_info, make_env
from robosuite_push.imitation import dominant_push_axis


def demo_from_targets(
    scene: SceneConfig,
    times: np.ndarray,
    poses: np.ndarray,
    source: str,
    attrs: dict[str, Any] | None = None,
    datasets: dict[str, np.ndarray] | None = None,
) -> Demo:
    """A demo whose target is ``poses`` (T, 7) at ``times`` (T,), world frame.

    Raises:
        InputError: the box would leave the table or the Panda's reach (``source`` names it).
    """
    info = env_info(scene, poses[0])
    env = make_env(info)
    base_xy = np.array(env.sim.data.body_xpos[env.sim.model.body_name2id("robot0_base")][:2])
    check_reachable(poses, scene, dominant_push_axis(poses), base_xy, source)
    eef = np.array(env.sim.data.site_xpos[env.robots[0].eef_site_id["right"]])
    states = np.empty((len(poses), env.sim.get_state().flatten().size))
    for k, pose in enumerate(poses):
        env.set_box_pose(pose)
        env.sim.data.time = float(times[k])
        states[k] = env.sim.get_state().flatten()
    actions = np.tile(hold_action(eef), (len(poses), 1))
    return Demo(
        env_info=info,
        target_times=np.asarray(times, dtype=float),
        target_poses=np.asarray(poses, dtype=float),
        states=states,
        actions=actions,
        model_file=env.sim.model.get_xml(),
        attrs={"kind": "target", "control_freq": CONTROL_FREQ, **(attrs or {})},
        datasets=dict(datasets or {}),
    )


def demo_from_video(
    video: str | Path,
    camera_path: str | Path,
    scene: SceneConfig,
    placement: Placement = Placement(),
    max_gap_frames: int = 5,
) -> Demo:
    """The whole video → demo stage: detect the tag in every frame, turn the tag poses into the
    box's planar motion (report, eq. 1, with the tag→box-centre transform), resample it to the
    control frequency and place it on the table.

    Args:
        video: the video file.
        camera_path: the camera's intrinsics (project JSON, as ``shared/data/*/camera.json``).
        scene: the box (its size places the tag above the box centre) and the table.
        placement: where the path goes on the table.
        max_gap_frames: longest run of undetected frames that is interpolated.

    Raises:
        InputError: any problem with the video, the camera file or the trajectory.
    """
    from robosuite_push.vision import (
        detect_tag,
        interpolate_gaps,
        load_camera,
        relative_box_motion,
        resample,
        tag_to_box_transform,
    )

    camera = load_camera(camera_path)
    track = detect_tag(video, camera)
    complete = interpolate_gaps(track, max_gap_frames=max_gap_frames)
    motions = relative_box_motion(complete, tag_to_box_transform(np.asarray(scene.box_size)))
    times, relative = resample(track.times, motions, CONTROL_FREQ)
    from robosuite_push.vision import poses_to_matrices

    poses = place_on_table(poses_to_matrices(relative), scene, placement)
    attrs = {
        "kind": "video",
        "video_name": track.video_name,
        "video_sha256": track.video_sha256,
        "video_fps": float(track.fps),
        "video_frames": int(track.n_frames),
        "frames_detected": int(track.n_detected),
        "camera": camera.to_dict(),
        "tag_id": int(track.tag_id),
        "tag_size_m": float(track.tag_size_m),
        "placement": asdict(placement),
    }
    datasets = {
        "tag/camera_poses": track.camera_poses,
        "tag/detected": track.detected,
        "tag/reprojection_error_px": track.reprojection_error_px,
        "tag/times": track.times,
    }
    return demo_from_targets(scene, times, poses, source=str(video), attrs=attrs, datasets=datasets)
