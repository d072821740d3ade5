"""The project's own demo: a video rendered from PushBox, with its ground truth.

A Panda pushes a tagged box in PushBox under *hidden* dynamics (a box mass and frictions the demo
does not declare), a camera across the table from the robot films it, and the video goes through
the same video → demo stage as a real one (:func:`~robosuite_push.demo.make.demo_from_video`).
Because the scene is simulated, the true box poses at every video frame are known, so the
extraction can be measured, and the imitation does not get the true dynamics for free: the demo
declares the *nominal* scene.

The steps (each a function here, composed by :func:`make_synthetic_demo`):

1. :func:`make_render_env`: PushBox with the hidden scene, an extra camera
   (:func:`camera_pose`, :func:`look_at_quat`), an offscreen renderer and the ghost box hidden.
2. :func:`simulate_push`: the rod approaches the box as in :mod:`robosuite_push.imitation`
   (up, across, down behind the pushed face), then pushes with IK(f, n)
   (:func:`~robosuite_push.control.ik.push_action`) with a person-like force profile
   (:func:`force_profile`: rest, smooth ramp up, cruise, smooth ramp down, a slight tremor),
   about 1.5 mm off the face centre so the box turns a few degrees (≈ 4° over 0.45 m). The peak force is
   calibrated so the box travels :attr:`PushProfile.distance_m`. The full ``qpos`` is recorded at
   every control step (20 Hz); time 0 is the first push step, the box at rest.
3. :func:`interpolate_qpos`: the recording at the video's frame times (30 fps): linear for
   positions and joint angles, slerp for the box's quaternion. The interpolated box pose *is*
   the ground truth, since it is what is rendered.
4. :func:`render_frames` and :func:`write_video`: each frame's ``qpos``, ``sim.forward()``,
   render, MPEG-4 part 2 (``cv2.VideoWriter``, ``mp4v``); every few frames a segmentation render
   checks that nothing hides the top tag (:func:`tag_visible_fraction`). Optionally a tag is hidden
   on purpose for a stretch of frames (:attr:`SyntheticConfig.occlusions`: its plate sunk into the
   box) and every frame blurred and made noisy (:func:`degrade`), to test the extraction.
5. :func:`camera_intrinsics`: the camera file, from the MuJoCo camera's vertical field of view.

Conventions (DESIGN.md): SI units (degrees only in ``*_deg`` fields), world frame = robosuite's,
quaternions ``(w, x, y, z)``, poses ``[x, y, z, qw, qx, qy, qz]``, times in seconds.

Why the box used to look brown in renders: the ghost (target) box, a translucent red mocap box,
sits exactly on the box at reset (its initial pose is the box's start pose) and tints it; the
video hides it (alpha 0).
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any, Callable, Iterable, Iterator

import cv2
import numpy as np
from scipy.spatial.transform import Rotation, Slerp

from robosuite_push.config import SceneConfig, TagPlacement
from robosuite_push.control.approach import approach_waypoints
from robosuite_push.control.ik import Push, PushGeometry, face_frame, hold_action, pre_contact, push_action
from robosuite_push.control.ride import FACE_ANGLE
from robosuite_push.demo.io import Demo, write_demo
from robosuite_push.demo.placement import Placement
from robosuite_push.errors import InputError

#: The box of the synthetic demo: extents (m); a 0.08 m tag (id 0) centred on the top face and a
#: 0.07 m tag (id 1) on the side that faces the camera (the box's −y face).
BOX_SIZE = (0.20, 0.14, 0.12)
BOX_TAGS = (TagPlacement(tag_id=0, face="+z", size=0.08), TagPlacement(tag_id=1, face="-y", size=0.07))

#: Thickness of PushBox's tag plates (the printed face stands this far proud of the box face), m.
TAG_PLATE_THICKNESS = 2e-4

#: What the demo declares (and the imitation's search env uses): 0.5 kg, friction 0.5.
NOMINAL_SCENE = SceneConfig(box_size=BOX_SIZE, box_mass=0.5, tags=BOX_TAGS)

#: What the video was really rendered with: heavier box, less friction. Hidden from the imitation.
HIDDEN_SCENE = replace(
    NOMINAL_SCENE,
    box_mass=0.62,
    box_friction=(0.42, 0.005, 0.0001),
    table_friction=(0.45, 0.005, 0.0001),
)


# --------------------------------------------------------------------------- configuration


@dataclass(frozen=True)
class PushProfile:
    """The person-like push of the video.

    The force magnitude is ``f(t) = f_peak · s(t) · (1 + tremor(t))`` (see :func:`force_profile`):
    zero for ``rest_s``, a raised-cosine ramp up over ``ramp_up_s``, ``cruise_s`` at the peak, a
    raised-cosine ramp down over ``ramp_down_s``, then zero (the box slides to rest).

    Attributes:
        rest_s: seconds at the start with the rod waiting where the approach left it (its standoff
            behind the face); the box rests.
        ramp_up_s, cruise_s, ramp_down_s: seconds.
        distance_m: path length the peak force is calibrated to (distance from the box's start to
            its end position), metres.
        f_peak: peak force, newtons; ``None``: calibrated to ``distance_m``.
        contact_offset_m: contact point's offset from the pushed face's centre along the face's
            tangent (see :func:`~robosuite_push.control.ik.face_frame`), metres; makes the box turn.
        tremor: relative amplitude of a slow force fluctuation (three sines, 0.3–1.5 Hz, seeded).
        push_axis: signed box axis the push drives the box along (``+1`` = +x, see ``face_frame``).
    """

    rest_s: float = 0.3
    ramp_up_s: float = 1.2
    cruise_s: float = 2.8
    ramp_down_s: float = 1.5
    distance_m: float = 0.45
    f_peak: float | None = None
    contact_offset_m: float = 0.0015
    tremor: float = 0.05
    push_axis: int = 1


@dataclass(frozen=True)
class CameraSetup:
    """The camera that films the push: a pinhole looking at the path's midpoint.

    Attributes:
        name: MuJoCo camera name.
        distance_m: from the camera to the look-at point (middle of the planned path, at the box's
            top face), metres.
        elevation_deg: angle of the line of sight below the horizontal, degrees.
        azimuth_deg: direction from the look-at point to the camera, degrees from world +x
            (0: across the table from the robot, which stands at −x).
        fovy_deg: vertical field of view, degrees (MuJoCo's ``fovy``).
        width, height: image size, pixels.
        fps: video frame rate, frames per second.
    """

    name: str = "synthetic_cam"
    distance_m: float = 0.70
    elevation_deg: float = 50.0
    azimuth_deg: float = 8.0
    fovy_deg: float = 45.0
    width: int = 640
    height: int = 480
    fps: float = 30.0


@dataclass(frozen=True)
class SyntheticConfig:
    """Everything that makes a synthetic demo.

    Attributes:
        hidden_scene: the scene the video is rendered in (the true dynamics).
        nominal_scene: the scene the demo declares (what the imitation believes).
        start_xy: (2,) planned start of the box centre, world frame, metres.
        heading_deg: world direction of the push, degrees from +x (the box is turned so that its
            ``push_axis`` points this way).
        profile: the push.
        camera: the camera.
        n_frames: video frames (at ``camera.fps``), from the first push step.
        seed: seeds the start-yaw and contact-offset jitter, the tremor's phases and the image noise.
        yaw_jitter_deg: half-width of the uniform jitter of the box's start yaw, degrees.
        offset_jitter_m: half-width of the uniform jitter of the contact offset, metres.
        placement: where :func:`demo_from_video` puts the path on the robot's table.
        occlusions: ``(tag_id, first_frame, last_frame)`` ranges (inclusive) in which that tag is
            hidden (its plate sunk into the box: the face shows the box's colour there).
        blur_sigma_px: Gaussian blur of every rendered frame (standard deviation, pixels; 0: none).
        noise_std: additive Gaussian image noise (standard deviation, grey levels; 0: none).
        motion: the extraction's motion model (``"auto"``, ``"planar"`` or ``"full"``).
    """

    hidden_scene: SceneConfig = HIDDEN_SCENE
    nominal_scene: SceneConfig = NOMINAL_SCENE
    start_xy: tuple[float, float] = (-0.15, -0.225)
    heading_deg: float = 90.0
    profile: PushProfile = field(default_factory=PushProfile)
    camera: CameraSetup = field(default_factory=CameraSetup)
    n_frames: int = 200
    seed: int = 0
    yaw_jitter_deg: float = 2.0
    offset_jitter_m: float = 0.0005
    placement: Placement = field(default_factory=Placement)
    occlusions: tuple[tuple[int, int, int], ...] = ()
    blur_sigma_px: float = 0.0
    noise_std: float = 0.0
    motion: str = "auto"

    def __post_init__(self) -> None:
        if self.n_frames < 2:
            raise InputError(f"synthetic demo: n_frames must be at least 2, got {self.n_frames}")
        if abs(self.profile.push_axis) not in (1, 2):
            raise InputError(f"synthetic demo: push_axis must be ±1 or ±2, got {self.profile.push_axis}")


# --------------------------------------------------------------------------- pure functions


def _raised_cosine(x: np.ndarray) -> np.ndarray:
    """0 for x ≤ 0, 1 for x ≥ 1, ``(1 − cos πx) / 2`` between (C¹-smooth)."""
    x = np.clip(x, 0.0, 1.0)
    return 0.5 - 0.5 * np.cos(np.pi * x)


def tremor_parameters(rng: np.random.Generator) -> dict[str, list[float]]:
    """Frequencies (Hz), relative amplitudes and phases (rad) of the three tremor sines."""
    return {
        "freq_hz": [float(v) for v in rng.uniform([0.3, 0.6, 1.0], [0.6, 1.0, 1.5])],
        "amplitude": [0.6, 0.3, 0.1],
        "phase_rad": [float(v) for v in rng.uniform(0.0, 2 * np.pi, 3)],
    }


def force_profile(
    t: np.ndarray | float, profile: PushProfile, f_peak: float, tremor: dict[str, list[float]] | None = None
) -> np.ndarray:
    """Push force magnitude at times ``t`` (seconds from the first push step), newtons.

    ``f_peak · s(t) · (1 + profile.tremor · Σ a_k sin(2π f_k t + φ_k))``, ``s`` the smooth
    trapezoid of :class:`PushProfile`; never negative.
    """
    t = np.asarray(t, dtype=float)
    up = _raised_cosine((t - profile.rest_s) / profile.ramp_up_s)
    t_down = profile.rest_s + profile.ramp_up_s + profile.cruise_s
    down = 1.0 - _raised_cosine((t - t_down) / profile.ramp_down_s)
    wobble = np.zeros_like(t)
    if tremor is not None and profile.tremor:
        for f, a, p in zip(tremor["freq_hz"], tremor["amplitude"], tremor["phase_rad"]):
            wobble = wobble + a * np.sin(2 * np.pi * f * t + p)
    return np.maximum(0.0, f_peak * up * down * (1.0 + profile.tremor * wobble))


def look_at_quat(position: np.ndarray, target: np.ndarray) -> np.ndarray:
    """(4,) ``(w, x, y, z)`` world orientation of a MuJoCo camera at ``position`` looking at
    ``target`` (both (3,) metres, world frame), its image upright (camera x horizontal).

    A MuJoCo camera looks along its −z axis, with y up in the image and x to the right.
    """
    forward = np.asarray(target, dtype=float) - np.asarray(position, dtype=float)
    forward /= np.linalg.norm(forward)
    z = -forward
    x = np.cross([0.0, 0.0, 1.0], z)
    if np.linalg.norm(x) < 1e-9:
        raise ValueError("look_at_quat: the camera looks straight up or down; the image's up is undefined")
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    q = Rotation.from_matrix(np.column_stack([x, y, z])).as_quat()
    return np.roll(q, 1)


def planned_path_midpoint(config: SyntheticConfig) -> np.ndarray:
    """(3,) world point midway along the planned path, at the box's top face, metres."""
    heading = np.deg2rad(config.heading_deg)
    mid = np.asarray(config.start_xy, dtype=float) + 0.5 * config.profile.distance_m * np.array(
        [np.cos(heading), np.sin(heading)]
    )
    return np.array([mid[0], mid[1], config.hidden_scene.table_top_z + float(config.hidden_scene.box_size[2])])


def camera_pose(config: SyntheticConfig) -> tuple[np.ndarray, np.ndarray]:
    """World position (3,) metres and orientation (4,) ``(w, x, y, z)`` of the video's camera."""
    cam = config.camera
    target = planned_path_midpoint(config)
    el, az = np.deg2rad(cam.elevation_deg), np.deg2rad(cam.azimuth_deg)
    position = target + cam.distance_m * np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])
    return position, look_at_quat(position, target)


def camera_to_world_opencv(position: np.ndarray, quat_wxyz: np.ndarray) -> np.ndarray:
    """(4, 4) pose of the camera's *OpenCV* frame (x right, y down, z forward) in the world.

    The MuJoCo camera frame (x right, y up, looking along −z) turned by 180° about x.
    """
    out = np.eye(4)
    out[:3, :3] = Rotation.from_quat(np.roll(quat_wxyz, -1)).as_matrix() @ np.diag([1.0, -1.0, -1.0])
    out[:3, 3] = position
    return out


def camera_intrinsics(camera: CameraSetup, tag_size_m: float, tag_id: int = 0):
    """The camera file of a MuJoCo camera: square pixels, ``fy = (H/2) / tan(fovy/2)``,
    ``fx = fy``, principal point at the image centre in OpenCV's pixel-centre convention
    (``cx = W/2 − 0.5``, ``cy = H/2 − 0.5``), zero distortion.

    Returns:
        :class:`~robosuite_push.vision.camera.CameraIntrinsics`.
    """
    from robosuite_push.vision.camera import CameraIntrinsics

    fy = 0.5 * camera.height / math.tan(0.5 * math.radians(camera.fovy_deg))
    return CameraIntrinsics(
        camera.width,
        camera.height,
        fy,
        fy,
        0.5 * camera.width - 0.5,
        0.5 * camera.height - 0.5,
        distortion=np.zeros(5),
        fps=float(camera.fps),
        tag_family="tag36h11",
        tag_size_m=float(tag_size_m),
        tag_id=int(tag_id),
    )


def start_pose(config: SyntheticConfig, yaw_jitter_rad: float = 0.0) -> np.ndarray:
    """(7,) start pose of the box (world frame), its ``push_axis`` along ``heading_deg`` turned by
    ``yaw_jitter_rad``, resting on the table."""
    yaw = np.deg2rad(config.heading_deg) - FACE_ANGLE[config.profile.push_axis] + yaw_jitter_rad
    quat = np.roll(Rotation.from_euler("z", yaw).as_quat(), 1)
    return np.array([*config.start_xy, config.hidden_scene.box_rest_z(), *quat])


def interpolate_qpos(
    times: np.ndarray, qpos: np.ndarray, query_times: np.ndarray, quat_addrs: Iterable[int] = ()
) -> np.ndarray:
    """``qpos`` (K, nq) sampled at ``times`` (K,) seconds, at ``query_times`` (F,) seconds.

    Every coordinate is interpolated linearly (positions, joint angles), except the unit
    quaternions ``qpos[:, a:a+4]`` ``(w, x, y, z)`` for each ``a`` in ``quat_addrs`` (free joints'
    orientations), which are slerped. ``query_times`` must lie within ``[times[0], times[-1]]``.
    """
    times = np.asarray(times, dtype=float)
    qpos = np.asarray(qpos, dtype=float)
    query = np.asarray(query_times, dtype=float)
    if query.min() < times[0] - 1e-12 or query.max() > times[-1] + 1e-12:
        raise ValueError("interpolate_qpos: query times outside the recorded span")
    query = np.clip(query, times[0], times[-1])
    out = np.column_stack([np.interp(query, times, qpos[:, j]) for j in range(qpos.shape[1])])
    for a in quat_addrs:
        slerp = Slerp(times, Rotation.from_quat(qpos[:, [a + 1, a + 2, a + 3, a]]))
        q = np.roll(slerp(query).as_quat(), 1, axis=1)
        q *= np.where(q[:, :1] < 0, -1.0, 1.0)
        out[:, a : a + 4] = q
    return out


def relative_truth(box_poses: np.ndarray) -> np.ndarray:
    """(F, 4, 4) true motion relative to the first pose, ``B_0⁻¹ B_i``, in the box's initial frame,
    from world box poses (F, 7); what :func:`~robosuite_push.vision.relative_box_motion` estimates."""
    from robosuite_push.vision import invert_transforms, poses_to_matrices

    b = poses_to_matrices(box_poses)
    return invert_transforms(b[0]) @ b


def motion_errors(estimated: np.ndarray, truth: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per-frame errors of estimated relative motions (F, 4, 4) against the true ones (F, 4, 4).

    Returns:
        position: (F,) ‖t_est − t_true‖, metres; yaw: (F,) |yaw_est − yaw_true| about the motions'
        z axis, radians.
    """
    est, tru = np.asarray(estimated, dtype=float), np.asarray(truth, dtype=float)
    position = np.linalg.norm(est[:, :3, 3] - tru[:, :3, 3], axis=1)
    yaw_e = np.arctan2(est[:, 1, 0], est[:, 0, 0])
    yaw_t = np.arctan2(tru[:, 1, 0], tru[:, 0, 0])
    yaw = np.abs((yaw_e - yaw_t + np.pi) % (2 * np.pi) - np.pi)
    return position, yaw


def error_summary(position: np.ndarray, yaw: np.ndarray) -> dict[str, float]:
    """Mean and max of :func:`motion_errors`, in millimetres and degrees (for people)."""
    return {
        "mean_position_error_mm": float(1000 * np.mean(position)),
        "max_position_error_mm": float(1000 * np.max(position)),
        "mean_yaw_error_deg": float(np.degrees(np.mean(yaw))),
        "max_yaw_error_deg": float(np.degrees(np.max(yaw))),
    }


def synthetic_layout(config: SyntheticConfig):
    """The box layout the synthetic video shows: the hidden scene's tags on its box, the tag
    plates' thickness included (the printed faces stand 0.2 mm proud of the box)."""
    from robosuite_push.vision.layout import BoxLayout

    return BoxLayout.from_scene(config.hidden_scene, tag_thickness_m=TAG_PLATE_THICKNESS)


def camera_box_poses(box_poses: np.ndarray, t_world_cam: np.ndarray) -> np.ndarray:
    """(F, 4, 4) box poses in the camera's OpenCV frame from world poses (F, 7)."""
    from robosuite_push.vision import invert_transforms, poses_to_matrices

    return invert_transforms(t_world_cam) @ poses_to_matrices(box_poses)


def camera_frame_errors(estimated: np.ndarray, truth_world: np.ndarray, t_world_cam: np.ndarray) -> dict[str, float]:
    """Errors of estimated camera-frame box poses (F, 4, 4) against the truth (world poses (F, 7)
    seen from a camera at ``t_world_cam``): box-centre distance (mm) and rotation angle (deg),
    mean and max."""
    truth = camera_box_poses(truth_world, t_world_cam)
    pos = np.linalg.norm(estimated[:, :3, 3] - truth[:, :3, 3], axis=1)
    rel = np.einsum("fji,fjk->fik", estimated[:, :3, :3], truth[:, :3, :3])
    ang = np.arccos(np.clip(0.5 * (np.trace(rel, axis1=1, axis2=2) - 1.0), -1.0, 1.0))
    return {
        "camera_mean_position_error_mm": float(1000 * pos.mean()),
        "camera_max_position_error_mm": float(1000 * pos.max()),
        "camera_mean_rotation_error_deg": float(np.degrees(ang.mean())),
        "camera_max_rotation_error_deg": float(np.degrees(ang.max())),
    }


# --------------------------------------------------------------------------- simulation


@dataclass
class PushRecording:
    """What :func:`simulate_push` recorded, one row per control step from the first push step.

    Attributes:
        times: (K,) seconds from the first push step (``k / control_freq``).
        qpos: (K, nq) full MuJoCo ``qpos`` before push step ``k`` (row K−1: after the last step).
        box_poses: (K, 7) box pose, world frame (the box's slice of ``qpos``).
        forces: (K−1,) commanded push force of each step, newtons.
        f_peak: the peak force used, newtons.
        contact_offset_m: the contact offset used (with its jitter), metres.
        start_pose: (7,) the box's start pose, world frame.
        approach_steps: control steps of the approach before time 0.
        calibration: ``(f_peak, distance_m)`` of every calibration run.
        tremor: the tremor's sines (:func:`tremor_parameters`).
    """

    times: np.ndarray
    qpos: np.ndarray
    box_poses: np.ndarray
    forces: np.ndarray
    f_peak: float
    contact_offset_m: float
    start_pose: np.ndarray
    approach_steps: int
    calibration: list[tuple[float, float]]
    tremor: dict[str, list[float]]

    @property
    def distance_m(self) -> float:
        """Distance from the box's start to its end position, metres."""
        return float(np.linalg.norm(self.box_poses[-1, :2] - self.box_poses[0, :2]))


def make_render_env(config: SyntheticConfig, box_init_pose: np.ndarray):
    """PushBox with the hidden scene, the video's camera, an offscreen renderer; ghost box hidden."""
    from robosuite_push.env.factory import env_info, make_env

    position, quat = camera_pose(config)
    cameras = {config.camera.name: {"pos": position.tolist(), "quat": quat.tolist(), "fovy": config.camera.fovy_deg}}
    env = make_env(env_info(config.hidden_scene, box_init_pose, extra_cameras=cameras), has_offscreen_renderer=True)
    ghost = env.sim.model.geom_name2id("ghost_vis")
    env.sim.model.geom_rgba[ghost, 3] = 0.0
    return env


def simulate_push(env, config: SyntheticConfig, rng: np.random.Generator) -> PushRecording:
    """Approach, then push for the video's duration; calibrate ``f_peak`` if not given.

    ``env`` comes from :func:`make_render_env` (freshly reset, the box at its start pose). Draws
    from ``rng``: the contact-offset jitter, then the tremor's parameters (the start-yaw jitter is
    drawn by the caller, before the env is built).
    """
    from robosuite_push.env.cloning import restore_snapshot, take_snapshot
    from robosuite_push.env.factory import CONTROL_FREQ

    scene, profile = config.hidden_scene, config.profile
    geometry = PushGeometry(box_size=scene.box_size, table_z=scene.table_top_z)
    offset = profile.contact_offset_m + rng.uniform(-config.offset_jitter_m, config.offset_jitter_m)
    tremor = tremor_parameters(rng)
    start = env.box_pose

    # Approach, as imitation.py does: up, across above the box, down behind the pushed face.
    behind = pre_contact(start, profile.push_axis, geometry)
    eef = np.array(env.sim.data.site_xpos[env.robots[0].eef_site_id["right"]])
    waypoints = approach_waypoints(eef, behind, geometry, CONTROL_FREQ)
    for goal in waypoints:
        env.step(hold_action(goal))
    snapshot = take_snapshot(env)

    steps = int(math.ceil((config.n_frames - 1) / config.camera.fps * CONTROL_FREQ - 1e-9))
    times = np.arange(steps + 1) / CONTROL_FREQ

    def run(f_peak: float) -> tuple[np.ndarray, np.ndarray]:
        restore_snapshot(env, snapshot)
        forces = force_profile(times[:-1], profile, f_peak, tremor)
        qpos = [np.array(env.sim.data.qpos)]
        for t, f in zip(times[:-1], forces):
            if t < profile.rest_s:  # the rod waits behind the face (pushing at f = 0 would tap it)
                action = hold_action(behind)
            else:
                c, n, tangent = face_frame(env.box_pose, profile.push_axis, scene.box_size)
                action = push_action(env, Push(float(f), c + offset * tangent, n), geometry)
            env.step(action)
            qpos.append(np.array(env.sim.data.qpos))
        return np.array(qpos), forces

    adr = env.box_qpos_adr
    calibration: list[tuple[float, float]] = []
    if profile.f_peak is not None:
        f_peak = float(profile.f_peak)
        qpos, forces = run(f_peak)
    else:
        # First guesses: a few times the sliding friction (MuJoCo takes the larger coefficient).
        mu = max(scene.box_friction[0], scene.table_friction[0])
        friction_n = mu * scene.box_mass * 9.81
        f_peak, qpos, forces = _calibrate(
            run, adr, profile.distance_m, calibration, guesses=(2.5 * friction_n, 3.2 * friction_n)
        )
    return PushRecording(
        times=times,
        qpos=qpos,
        box_poses=qpos[:, adr : adr + 7].copy(),
        forces=forces,
        f_peak=f_peak,
        contact_offset_m=float(offset),
        start_pose=start,
        approach_steps=len(waypoints),
        calibration=calibration,
        tremor=tremor,
    )


def _calibrate(
    run,
    adr: int,
    distance: float,
    log: list[tuple[float, float]],
    guesses: tuple[float, float] = (8.0, 10.0),
    tol: float = 0.005,
    max_runs: int = 10,
):
    """Secant search for the peak force (newtons) whose push travels ``distance`` metres (within
    ``tol``), kept inside the bracket of forces known to fall short / overshoot once there is one
    (the travel is only roughly monotonic: contact chatter makes it jitter by millimetres).

    ``run(f_peak)`` simulates the push and returns ``(qpos, forces)``; every run is appended to
    ``log`` as ``(f_peak, travel)``. Returns ``(f_peak, qpos, forces)`` of the run closest to
    ``distance``.
    """

    def travelled(qpos: np.ndarray) -> float:
        return float(np.linalg.norm(qpos[-1, adr : adr + 2] - qpos[0, adr : adr + 2]))

    best: tuple[float, np.ndarray, np.ndarray, float] | None = None
    short, over = (0.0, 0.0), None  # largest force known to fall short, smallest known to overshoot
    previous: tuple[float, float] | None = None
    f = float(guesses[0])
    for k in range(max_runs):
        qpos, forces = run(f)
        d = travelled(qpos)
        log.append((f, d))
        if best is None or abs(d - distance) < abs(best[3] - distance):
            best = (f, qpos, forces, d)
        if abs(d - distance) <= tol:
            break
        if d < distance:
            short = max(short, (f, d))
        elif over is None or f < over[0]:
            over = (f, d)
        if previous is None:
            f_next = float(guesses[1])
        else:
            slope = (d - previous[1]) / (f - previous[0]) if f != previous[0] else 0.0
            f_next = f + (distance - d) / slope if slope > 1e-6 else 1.5 * f
            if over is not None and not short[0] < f_next < over[0]:
                f_next = 0.5 * (short[0] + over[0])
        previous = (f, d)
        f = float(np.clip(f_next, 0.1, 200.0))
    assert best is not None
    return float(best[0]), best[1], best[2]


# --------------------------------------------------------------------------- rendering


def frame_times(config: SyntheticConfig) -> np.ndarray:
    """(F,) video frame times, seconds from the first push step (``j / fps``)."""
    return np.arange(config.n_frames) / float(config.camera.fps)


def hidden_tags(config: SyntheticConfig, frame: int) -> set[int]:
    """Ids of the tags hidden in ``frame`` (:attr:`SyntheticConfig.occlusions`)."""
    return {t for t, a, b in config.occlusions if a <= frame <= b}


def render_frames(
    env,
    qpos_frames: np.ndarray,
    camera: CameraSetup,
    visibility: list[tuple[int, float]] | None = None,
    every: int = 1,
    hidden: "Callable[[int], set[int]] | None" = None,
) -> Iterator[np.ndarray]:
    """Render each row of ``qpos_frames`` (F, nq) from ``camera``: (H, W, 3) RGB uint8, upright.

    Only positions are set (velocities zeroed): rendering needs ``sim.forward()`` only. If
    ``visibility`` is a list, ``(frame index, tag_visible_fraction)`` of the first tag is appended
    to it for every ``every``-th frame and the last one (each costs one more, segmentation,
    render), except in frames where that tag is hidden on purpose. ``hidden(j)``: ids of the tags
    to hide in frame ``j`` (their plates are sunk into the box for that frame).
    """
    sim = env.sim
    scene = env.scene
    plates = {t.tag_id: sim.model.geom_name2id(f"{env.box.name}_tag{t.tag_id}_vis") for t in scene.tags}
    plate_pos = {t: np.array(sim.model.geom_pos[g]) for t, g in plates.items()}
    inward = {}
    for t in scene.tags:
        from robosuite_push.env.push_box import tag_pose_in_box

        _, rot = tag_pose_in_box(t, np.asarray(scene.box_size, dtype=float))
        inward[t.tag_id] = -rot[:, 2] * 0.01  # 1 cm into the box
    if visibility is not None:
        tag = scene.tags[0]
        tag_geom = plates[tag.tag_id]
        cam_id = sim.model.camera_name2id(camera.name)
        t_world_cam = camera_to_world_opencv(sim.model.cam_pos[cam_id], sim.model.cam_quat[cam_id])
        k = camera_intrinsics(camera, tag.size, tag.tag_id).matrix
    last = len(qpos_frames) - 1
    try:
        for j, q in enumerate(qpos_frames):
            gone = hidden(j) if hidden is not None else set()
            for t, g in plates.items():
                sim.model.geom_pos[g] = plate_pos[t] + (inward[t] if t in gone else 0.0)
            sim.data.qpos[:] = q
            sim.data.qvel[:] = 0.0
            sim.forward()
            check = visibility is not None and (j % every == 0 or j == last) and scene.tags[0].tag_id not in gone
            if check:
                seg = sim.render(width=camera.width, height=camera.height, camera_name=camera.name, segmentation=True)[::-1]
                corners = tag_corners_world(np.array(sim.data.qpos[env.box_qpos_adr : env.box_qpos_adr + 7]), scene)
                visibility.append((j, tag_visible_fraction(seg, tag_geom, project_points(corners, t_world_cam, k))))
            yield sim.render(width=camera.width, height=camera.height, camera_name=camera.name)[::-1]
    finally:
        for t, g in plates.items():
            sim.model.geom_pos[g] = plate_pos[t]


def degrade(frames: Iterable[np.ndarray], blur_sigma_px: float, noise_std: float, rng: np.random.Generator) -> Iterator[np.ndarray]:
    """Frames blurred (Gaussian, ``blur_sigma_px``) and with additive Gaussian noise
    (``noise_std`` grey levels, from ``rng``), clipped to uint8; unchanged when both are 0."""
    for frame in frames:
        if blur_sigma_px > 0:
            frame = cv2.GaussianBlur(frame, (0, 0), blur_sigma_px)
        if noise_std > 0:
            noisy = frame.astype(np.float32) + rng.normal(0.0, noise_std, frame.shape).astype(np.float32)
            frame = np.clip(np.rint(noisy), 0, 255).astype(np.uint8)
        yield frame


def tag_corners_world(box_pose: np.ndarray, scene: SceneConfig, shrink: float = 0.9) -> np.ndarray:
    """(4, 3) world corners of the first tag's printed square (black square and white quiet zone,
    the tag texture's full extent) on ``box_pose`` (7,), scaled about its centre by ``shrink``
    (so that pixels on its rim, where the segmentation is ambiguous, are left out), metres."""
    from robosuite_push.env.assets import TAG_MARGIN_RATIO
    from robosuite_push.env.push_box import tag_pose_in_box

    tag = scene.tags[0]
    pos, rot = tag_pose_in_box(tag, np.asarray(scene.box_size, dtype=float))
    h = 0.5 * tag.size * TAG_MARGIN_RATIO * shrink
    local = pos + np.array([[-h, h, 0.0], [h, h, 0.0], [h, -h, 0.0], [-h, -h, 0.0]]) @ rot.T
    box = Rotation.from_quat(np.roll(box_pose[3:7], -1))
    return box.apply(local) + box_pose[:3]


def project_points(points_world: np.ndarray, t_world_cam: np.ndarray, k: np.ndarray) -> np.ndarray:
    """(N, 2) pixel coordinates (OpenCV convention) of world points (N, 3), for a camera whose
    OpenCV frame has pose ``t_world_cam`` (4, 4) and intrinsics ``k`` (3, 3)."""
    r, t = t_world_cam[:3, :3], t_world_cam[:3, 3]
    pc = (np.asarray(points_world, dtype=float) - t) @ r
    uv = pc @ np.asarray(k).T
    return uv[:, :2] / uv[:, 2:3]


def tag_visible_fraction(segmentation: np.ndarray, tag_geom: int, corners_px: np.ndarray) -> float:
    """Fraction of the pixels inside the tag's projected outline (``corners_px`` (4, 2)) that show
    the tag's geom, from an upright segmentation image (H, W, 2) ``[objtype, objid]``.

    1.0: nothing hides the tag; 0.0: it is covered, or entirely outside the image.
    """
    h, w = segmentation.shape[:2]
    mask = np.zeros((h, w), dtype=np.uint8)
    cv2.fillConvexPoly(mask, np.round(corners_px * 16).astype(np.int32), 1, lineType=cv2.LINE_8, shift=4)
    inside = int(mask.sum())
    # Pixels of the outline that fall outside the image count as hidden.
    area = 0.5 * abs(float(np.cross(corners_px[2] - corners_px[0], corners_px[3] - corners_px[1])))
    if inside == 0 or area <= 0:
        return 0.0
    is_tag = (segmentation[..., 0] == int(mujoco_geom_type())) & (segmentation[..., 1] == tag_geom)
    return float(np.count_nonzero(is_tag & mask.astype(bool))) / max(area, inside)


def mujoco_geom_type() -> int:
    """MuJoCo's object type of geoms (``mjOBJ_GEOM``), as the segmentation reports it."""
    import mujoco

    return int(mujoco.mjtObj.mjOBJ_GEOM)


def write_video(path: str | Path, frames: Iterable[np.ndarray], fps: float, size: tuple[int, int]) -> int:
    """Write RGB frames (H, W, 3) uint8 to an MPEG-4 part 2 file (``cv2.VideoWriter``, ``mp4v``).

    Args:
        size: ``(width, height)`` pixels. Returns the number of frames written.
    """
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), float(fps), tuple(size))
    if not writer.isOpened():
        raise InputError(f"{path}: cannot open a video writer (mp4v)")
    n = 0
    try:
        for frame in frames:
            writer.write(np.ascontiguousarray(frame[..., ::-1]))
            n += 1
    finally:
        writer.release()
    return n


# --------------------------------------------------------------------------- the whole thing


@dataclass
class SyntheticResult:
    """What :func:`make_synthetic_demo` made.

    Attributes:
        demo: the demo (as written).
        paths: ``{"demo", "video", "camera"}`` file paths.
        recording: the simulated push.
        truth_times: (F,) frame times, seconds; truth_poses: (F, 7) true box poses, world frame.
        frame_errors: :func:`error_summary` of the extracted per-frame motion vs the truth.
        target_errors: the same for the demo's placed 20 Hz targets vs the placed truth.
        timings_s: seconds per stage.
        trajectory: the extraction (:class:`~robosuite_push.vision.trajectory.BoxTrajectory`).
    """

    demo: Demo
    paths: dict[str, Path]
    recording: PushRecording
    truth_times: np.ndarray
    truth_poses: np.ndarray
    frame_errors: dict[str, float]
    target_errors: dict[str, float]
    timings_s: dict[str, float]
    trajectory: Any = None


def output_paths(demo_path: str | Path) -> dict[str, Path]:
    """The files beside ``demo_path`` (``D.hdf5`` → ``D.mp4``, ``D_camera.json``)."""
    demo_path = Path(demo_path)
    return {
        "demo": demo_path,
        "video": demo_path.with_suffix(".mp4"),
        "camera": demo_path.with_name(demo_path.stem + "_camera.json"),
    }


#: Smallest visible fraction of the tag (:func:`tag_visible_fraction`) a synthetic video accepts.
MIN_TAG_VISIBLE = 0.99


def make_synthetic_demo(
    demo_path: str | Path,
    config: SyntheticConfig = SyntheticConfig(),
    overwrite: bool = False,
    visibility_every: int = 5,
) -> SyntheticResult:
    """Render the synthetic push and turn it into a demo with its ground truth.

    Writes ``demo_path`` (hdf5), the video and the camera file beside it (:func:`output_paths`).
    The demo is :func:`~robosuite_push.demo.make.demo_from_video` of the video with the
    *nominal* scene (the tags found through :func:`synthetic_layout`, which knows PushBox's plate
    thickness), plus datasets ``truth/box_poses`` (F, 7) (world frame of the rendering scene),
    ``truth/camera_box_poses`` (F, 4, 4) (the same in the camera's OpenCV frame) and
    ``truth/times`` (F,), and the attribute ``synthetic`` (hidden dynamics, push, camera, seed,
    occlusions and image degradation, extraction errors: of the motion relative to the start and
    of the box pose in the camera frame).

    Every ``visibility_every``-th frame (and the last) is checked by a segmentation render: nothing
    may hide the tag (:data:`MIN_TAG_VISIBLE`).

    Raises:
        InputError: an output exists and not ``overwrite``; the folder is missing; the tag is
            hidden or leaves the image in a checked frame; the path cannot be placed on the robot's
            table.
    """
    from robosuite_push.outputs.files import atomic_path

    from robosuite_push.demo.make import demo_from_video
    from robosuite_push.vision.extract import extract_trajectory

    paths = output_paths(demo_path)
    if paths["demo"].suffix.lower() not in (".hdf5", ".h5"):
        raise InputError(f"{paths['demo']}: the demo file must end in .hdf5 (the video and camera file go beside it)")
    folders = [str(p) for p in paths.values() if p.is_dir()]
    if folders:
        raise InputError(f"{', '.join(folders)}: is a folder, not a file")
    if not paths["demo"].parent.is_dir():
        raise InputError(f"{paths['demo']}: folder {paths['demo'].parent} does not exist")
    existing = [str(p) for p in paths.values() if p.exists()]
    if existing and not overwrite:
        raise InputError(f"{', '.join(existing)}: exists (use --force to overwrite)")

    timings: dict[str, float] = {}
    clock = time.perf_counter()

    def lap(name: str) -> None:
        nonlocal clock
        now = time.perf_counter()
        timings[name] = now - clock
        clock = now

    rng = np.random.default_rng(config.seed)
    yaw_jitter = float(rng.uniform(-1.0, 1.0) * np.deg2rad(config.yaw_jitter_deg))
    env = make_render_env(config, start_pose(config, yaw_jitter))
    try:
        lap("build_env")
        recording = simulate_push(env, config, rng)
        lap("simulate")

        times = frame_times(config)
        qpos_frames = interpolate_qpos(recording.times, recording.qpos, times, [env.box_qpos_adr + 3])
        truth = qpos_frames[:, env.box_qpos_adr : env.box_qpos_adr + 7].copy()
        cam = config.camera
        visibility: list[tuple[int, float]] = []
        with atomic_path(paths["video"]) as tmp:
            frames = render_frames(env, qpos_frames, cam, visibility, every=visibility_every,
                                   hidden=lambda j: hidden_tags(config, j))
            frames = degrade(frames, config.blur_sigma_px, config.noise_std, np.random.default_rng([config.seed, 7]))
            n = write_video(tmp, frames, cam.fps, (cam.width, cam.height))
            worst = min(visibility, key=lambda v: v[1]) if visibility else (-1, 1.0)
            if worst[1] < MIN_TAG_VISIBLE:
                raise InputError(
                    f"{paths['video']}: the tag is hidden or out of view in frame {worst[0]} "
                    f"({100 * worst[1]:.1f}% visible); move the camera"
                )
    finally:
        env.close()
    lap("render")

    tag = config.hidden_scene.tags[0]
    intrinsics = camera_intrinsics(cam, tag.size, tag.tag_id)
    with atomic_path(paths["camera"]) as tmp:
        tmp.write_text(json.dumps(intrinsics.to_dict(), indent=2) + "\n")
    layout = synthetic_layout(config)
    traj = extract_trajectory(paths["video"], paths["camera"], config.nominal_scene, layout=layout, motion=config.motion)
    demo = demo_from_video(paths["video"], paths["camera"], config.nominal_scene, config.placement, trajectory=traj)
    lap("video_to_demo")

    # Extraction accuracy against the truth: the motion relative to the start, and the box pose in
    # the camera frame.
    position, quat = camera_pose(config)
    t_world_cam = camera_to_world_opencv(position, quat)
    frame_errors = error_summary(*motion_errors(traj.motion, relative_truth(truth)))
    frame_errors.update(camera_frame_errors(traj.camera_poses, truth, t_world_cam))
    # The placed targets against the truth placed the same way: P_0* · B_0⁻¹ B(t) at the target times.
    from robosuite_push.vision import poses_to_matrices

    truth_targets = interpolate_qpos(recording.times, recording.box_poses, demo.target_times, [3])
    placed_truth = poses_to_matrices(demo.target_poses[0]) @ relative_truth(truth_targets)
    target_errors = error_summary(*motion_errors(poses_to_matrices(demo.target_poses), placed_truth))

    demo.attrs["synthetic"] = {
        "seed": config.seed,
        "hidden_scene": config.hidden_scene.to_dict(),
        "hidden_box_mass_kg": config.hidden_scene.box_mass,
        "hidden_box_friction": list(config.hidden_scene.box_friction),
        "hidden_table_friction": list(config.hidden_scene.table_friction),
        "nominal_scene": config.nominal_scene.to_dict(),
        "push": {
            **asdict(config.profile),
            "f_peak_used_n": recording.f_peak,
            "contact_offset_used_m": recording.contact_offset_m,
            "start_pose": recording.start_pose.tolist(),
            "start_yaw_jitter_rad": yaw_jitter,
            "distance_travelled_m": recording.distance_m,
            "approach_steps": recording.approach_steps,
            "calibration_runs": [list(c) for c in recording.calibration],
            "tremor": recording.tremor,
        },
        "camera": {
            **asdict(cam),
            "pos": position.tolist(),
            "quat_wxyz": quat.tolist(),
            "T_world_camera_opencv": camera_to_world_opencv(position, quat).tolist(),
        },
        "frames_rendered": n,
        "occlusions": [list(o) for o in config.occlusions],
        "blur_sigma_px": config.blur_sigma_px,
        "noise_std": config.noise_std,
        "tag_plate_thickness_m": TAG_PLATE_THICKNESS,
        "tag_visible_fraction_min": worst[1],
        "tag_visibility_checked_frames": len(visibility),
        "extraction_error_frames": frame_errors,
        "extraction_error_targets": target_errors,
    }
    demo.datasets["truth/box_poses"] = truth
    demo.datasets["truth/camera_box_poses"] = camera_box_poses(truth, t_world_cam)
    demo.datasets["truth/times"] = times
    demo.datasets["truth/control_box_poses"] = recording.box_poses
    demo.datasets["truth/control_times"] = recording.times
    demo.datasets["truth/push_forces"] = recording.forces
    write_demo(paths["demo"], demo)
    lap("write")
    return SyntheticResult(demo, paths, recording, times, truth, frame_errors, target_errors, timings, traj)
