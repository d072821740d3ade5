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
from robosuite_push.control.faces import dominant_push_axis
from robosuite_push.demo.placement import Placement, RobotStart, check_clear_start, check_reachable, place_on_table
from robosuite_push.env.factory import CONTROL_FREQ, env_info, make_env
from robosuite_push.env.model_xml import model_xml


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
        InputError: the box would leave the table or the Panda's reach, or start where the
            robot's start pose would touch it (``source`` names it).
    """
    info = env_info(scene, poses[0])
    env = make_env(info)
    robot = RobotStart.of_env(env)
    check_reachable(poses, scene, dominant_push_axis(poses), np.array(robot.base_xy), source)
    check_clear_start(poses[0], scene, robot, source)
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
        model_file=model_xml(env),
        attrs={"kind": "target", "control_freq": CONTROL_FREQ, **(attrs or {})},
        datasets=dict(datasets or {}),
    )


def demo_from_video(
    video: str | Path,
    camera_path: str | Path,
    scene: SceneConfig,
    placement: Placement = Placement(),
    max_gap_frames: int = 5,
    layout=None,
    motion: str = "auto",
    tag_size_m: float | None = None,
    tag_id: int | None = None,
    fps: float | None = None,
    max_missing_fraction: float = 0.2,
    trajectory=None,
) -> Demo:
    """The whole video → demo stage: find every tag of the box in every frame, fuse them into one
    box pose per frame, smooth the clip (report, eq. 1, with each tag's transform to the box
    centre), resample the box's motion on the table to the control frequency and place it.

    Args:
        video: the video file.
        camera_path: the camera's intrinsics: the project's JSON, an OpenCV calibration file or a
            ROS ``camera_info`` YAML (:func:`~robosuite_push.vision.camera.load_camera`).
        scene: the box and the table (its ``tags`` are the layout unless ``layout`` is given).
        placement: where the path goes on the table.
        max_gap_frames: longest run of frames without any of the box's tags that is bridged.
        layout: where the tags are on the box (:class:`~robosuite_push.vision.layout.BoxLayout`);
            default: :func:`~robosuite_push.vision.extract.resolve_layout`.
        motion: ``"auto"``, ``"planar"`` or ``"full"`` (:func:`~robosuite_push.vision.trajectory.
            extract_box_trajectory`); the targets are always the motion on the table.
        tag_size_m, tag_id, fps: override (or, for camera files without them, supply) the camera
            file's values.
        max_missing_fraction: largest fraction of frames without any of the box's tags.
        trajectory: an already extracted :class:`~robosuite_push.vision.trajectory.BoxTrajectory`
            of this video (then the video is not read again and the other extraction arguments
            are unused).

    Raises:
        InputError: any problem with the video, the camera file, the layout or the trajectory.
    """
    from robosuite_push.vision.extract import demo_record, extract_trajectory

    if trajectory is None:
        trajectory = extract_trajectory(video, camera_path, scene, layout=layout, motion=motion,
                                        max_gap_frames=max_gap_frames, tag_size_m=tag_size_m, tag_id=tag_id,
                                        fps=fps, max_missing_fraction=max_missing_fraction)
    times, motions, attrs, datasets = demo_record(trajectory, CONTROL_FREQ)
    poses = place_on_table(motions, scene, placement, source=str(video))
    attrs["placement"] = asdict(placement)
    return demo_from_targets(scene, times, poses, source=str(video), attrs=attrs, datasets=datasets)
