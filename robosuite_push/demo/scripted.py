"""Pushes a person makes, scripted: box motions the simulator never generated, as test data.

Every curve a search is tuned on must not come from the simulator that runs the search: a
PushBox-made path is feasible for the robot by construction. Here a push is written down the
way a person makes one — where the box goes, how fast, how it turns — and nothing simulates
it: the box is *placed* along the path frame by frame, rendered with its tags from a camera
across the table, the frames degraded like a camera's (blur, sensor noise, compression), and
the video taken through the same video → demo stage as a real one
(:func:`~robosuite_push.demo.make.demo_from_video`). The true motion is known exactly, so the
extraction is measured too.

A push (:class:`ScriptedPush`) is three things:

- the **path** of the box's centre: :class:`Arc` pieces, each of a length and a change of
  heading (a straight piece turns 0°; radius = length / turn), with the box's own turn along
  each piece (by default the path's: the box turns with its path; a person may also let it turn
  less, or the other way);
- the **timing**: :class:`Move` pieces, each covering a distance in a time with a smooth
  (minimum-jerk) or an abrupt (fast ramps, constant speed) profile, starting and ending at rest
  (a move of no distance is a rest: before the start, or a stop on the way);
- the **face offset**: the angle between the box's +x axis and the direction of travel at the
  start (0: the pushed face square to the motion).

A hand is not a machine: while the box moves, a slight tremor (a millimetre or two along and
across the path, a few tenths of a degree of yaw; smooth, seeded sines) rides on the motion,
scaled by the speed, so a resting box is exactly still.

Frames and units: the script's own plane frame (start at the origin, initial heading +x), metres,
seconds, radians inside (``*_deg`` fields in degrees). Poses ``[x, y, z, qw, qx, qy, qz]``.
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from robosuite_push.config import SceneConfig, TagPlacement
from robosuite_push.demo.io import Demo, write_demo
from robosuite_push.demo.placement import Placement
from robosuite_push.errors import InputError

#: A box like the real one of ``../shared/data/real_straight`` (0.25 × 0.16 × 0.14 m, a 0.08 m
#: tag on top), with tags on two sides too, and a smaller one.
REAL_BOX = SceneConfig(box_size=(0.25, 0.16, 0.14), tags=(
    TagPlacement(0, "+z", 0.08), TagPlacement(2, "-y", 0.08), TagPlacement(4, "+x", 0.08)))
SMALL_BOX = SceneConfig(box_size=(0.18, 0.12, 0.10), tags=(
    TagPlacement(0, "+z", 0.07), TagPlacement(2, "-y", 0.06), TagPlacement(4, "+x", 0.06)))
BOXES = {"real": REAL_BOX, "small": SMALL_BOX}

#: Thickness of PushBox's tag plates (the printed face stands this far proud of the box), m.
TAG_PLATE_THICKNESS = 2e-4

#: Length of the fast ramps of an abrupt move, s.
ABRUPT_RAMP_S = 0.12


# --------------------------------------------------------------------------- the script


@dataclass(frozen=True)
class Arc:
    """A piece of the path: ``length_m`` metres along which the heading turns by ``turn_deg``
    (counter-clockwise positive; 0: straight) and the box's yaw by ``box_turn_deg`` (``None``:
    by ``turn_deg``, the box turning with its path)."""

    length_m: float
    turn_deg: float = 0.0
    box_turn_deg: float | None = None

    @property
    def box_turn(self) -> float:
        """The box's turn along the piece, radians."""
        return math.radians(self.turn_deg if self.box_turn_deg is None else self.box_turn_deg)


@dataclass(frozen=True)
class Move:
    """A piece of the timing: ``distance_m`` along the path in ``duration_s``, from rest to rest;
    ``profile`` ``"smooth"`` (minimum jerk) or ``"abrupt"`` (ramps of :data:`ABRUPT_RAMP_S`,
    constant speed between). ``distance_m`` 0: a rest."""

    duration_s: float
    distance_m: float = 0.0
    profile: str = "smooth"

    def __post_init__(self) -> None:
        if self.profile not in ("smooth", "abrupt"):
            raise ValueError(f"Move: profile must be 'smooth' or 'abrupt', got {self.profile!r}")
        if not (self.duration_s > 0 and self.distance_m >= 0):
            raise ValueError(f"Move: duration > 0 and distance ≥ 0, got {self.duration_s}, {self.distance_m}")


@dataclass(frozen=True)
class Tremor:
    """The hand's slight unsteadiness while the box moves (zero at rest).

    Attributes:
        along_m: amplitude along the path, metres.
        lateral_m: amplitude across the path, metres.
        yaw_deg: amplitude of the box's yaw, degrees.
    """

    along_m: float = 0.001
    lateral_m: float = 0.0015
    yaw_deg: float = 0.3


@dataclass(frozen=True)
class ScriptedCamera:
    """A static camera looking at the middle of the path's bounding box, at the box's top.

    Attributes:
        azimuth_deg: direction from the look-at point to the camera, degrees from the script's +x.
        elevation_deg: of the line of sight below the horizontal, degrees.
        distance_m: from the look-at point, metres.
        fovy_deg: vertical field of view (42.6°: the real footage's camera, fy ≈ 616 px).
        width, height: pixels. fps: frames per second.
        blur_sigma_px: Gaussian blur of every frame, pixels.
        noise_std: additive Gaussian sensor noise, grey levels.
        quality: H.264 quality of the video file (imageio-ffmpeg's 0–10).
    """

    azimuth_deg: float = -90.0
    elevation_deg: float = 55.0
    distance_m: float = 0.9
    fovy_deg: float = 42.6
    width: int = 640
    height: int = 480
    fps: float = 30.0
    blur_sigma_px: float = 0.7
    noise_std: float = 3.0
    quality: float = 6.0


@dataclass(frozen=True)
class ScriptedPush:
    """One scripted push (see the module docstring).

    Attributes:
        name: file stem of the demo.
        description: what the push is, for people (stored in the demo's attributes).
        box: ``"real"`` or ``"small"`` (:data:`BOXES`).
        arcs: the path.
        moves: the timing; their distances add up to the path's length.
        face_offset_deg: the box's +x axis against the direction of travel at the start, degrees.
        tremor: the hand's unsteadiness.
        camera: the camera and its noise.
        seed: seeds the tremor's phases and the image noise.
        tail_s: seconds of rest filmed after the last move.
    """

    name: str
    description: str
    box: str
    arcs: tuple[Arc, ...]
    moves: tuple[Move, ...]
    face_offset_deg: float = 0.0
    tremor: Tremor = field(default_factory=Tremor)
    camera: ScriptedCamera = field(default_factory=ScriptedCamera)
    seed: int = 0
    tail_s: float = 0.3

    def __post_init__(self) -> None:
        if self.box not in BOXES:
            raise ValueError(f"ScriptedPush {self.name}: box must be one of {', '.join(BOXES)}, got {self.box!r}")
        length = sum(a.length_m for a in self.arcs)
        moved = sum(m.distance_m for m in self.moves)
        if not math.isclose(length, moved, rel_tol=1e-9, abs_tol=1e-9):
            raise ValueError(f"ScriptedPush {self.name}: the moves cover {moved} m of a {length} m path")

    @property
    def scene(self) -> SceneConfig:
        return BOXES[self.box]

    @property
    def duration_s(self) -> float:
        return sum(m.duration_s for m in self.moves) + self.tail_s

    def to_dict(self) -> dict[str, Any]:
        return json.loads(json.dumps(asdict(self)))


# --------------------------------------------------------------------------- pure functions


def _profile(tau: np.ndarray, profile: str, duration_s: float) -> np.ndarray:
    """Fraction of a move's distance covered at normalised time ``tau`` (clipped to [0, 1]):
    minimum jerk, or for ``"abrupt"`` a constant speed reached and left by raised-cosine ramps
    of :data:`ABRUPT_RAMP_S`."""
    tau = np.clip(tau, 0.0, 1.0)
    if profile == "smooth":
        return tau**3 * (10 - 15 * tau + 6 * tau**2)
    r = min(ABRUPT_RAMP_S / duration_s, 0.49)
    # the speed ramps as (1 − cos(π t / r)) / 2: its integral over the ramp is r / 2
    ramp = lambda t: 0.5 * t - (r / (2 * np.pi)) * np.sin(np.pi * t / r)  # noqa: E731
    up = ramp(np.minimum(tau, r))
    cruise = np.clip(tau - r, 0.0, 1 - 2 * r)
    down = 0.5 * r - ramp(r - np.clip(tau - (1 - r), 0.0, r))
    return (up + cruise + down) / (1 - r)


def travelled(moves: tuple[Move, ...], times: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Arc length travelled (N,) metres, and the speed envelope (N,) (speed over the move's
    mean speed, 0 at rest), at ``times`` (N,) seconds from the start of the first move."""
    times = np.asarray(times, dtype=float)
    s, envelope, start, done = np.zeros_like(times), np.zeros_like(times), 0.0, 0.0
    for move in moves:
        tau = (times - start) / move.duration_s
        inside = (tau >= 0) & (tau <= 1)
        s = np.where(tau > 1, done + move.distance_m, np.where(inside, done + move.distance_m
                                                                 * _profile(tau, move.profile, move.duration_s), s))
        if move.distance_m > 0:
            eps = 1e-4
            ds = (_profile(tau + eps, move.profile, move.duration_s) - _profile(tau - eps, move.profile,
                                                                                 move.duration_s)) / (2 * eps)
            envelope = np.where(inside, ds, envelope)
        start, done = start + move.duration_s, done + move.distance_m
    return s, envelope


def path_at(arcs: tuple[Arc, ...], s: np.ndarray, face_offset: float) -> tuple[np.ndarray, np.ndarray]:
    """The box at arc lengths ``s`` (N,) metres along the path, in the script's frame (start at
    the origin heading +x): ``[x, y, yaw]`` (N, 3), yaw the box's, and the path's heading (N,),
    radians; ``face_offset`` the box's yaw against the path at the start, radians."""
    s = np.asarray(s, dtype=float)
    x, y = np.zeros_like(s), np.zeros_like(s)
    heading, box_yaw = np.zeros_like(s), np.full_like(s, face_offset)
    x0 = y0 = h0 = 0.0
    b0 = face_offset
    start = 0.0
    for arc in arcs:
        u = np.clip(s - start, 0.0, arc.length_m)
        here = (s >= start) & ((s <= start + arc.length_m) | (arc is arcs[-1]))
        turn = math.radians(arc.turn_deg)
        k = turn / arc.length_m  # curvature
        if abs(turn) < 1e-12:
            xs, ys = x0 + u * math.cos(h0), y0 + u * math.sin(h0)
        else:
            xs = x0 + (np.sin(h0 + k * u) - math.sin(h0)) / k
            ys = y0 - (np.cos(h0 + k * u) - math.cos(h0)) / k
        x, y = np.where(here, xs, x), np.where(here, ys, y)
        heading = np.where(here, h0 + k * u, heading)
        box_yaw = np.where(here, b0 + arc.box_turn * u / arc.length_m, box_yaw)
        if abs(turn) < 1e-12:
            x0, y0 = x0 + arc.length_m * math.cos(h0), y0 + arc.length_m * math.sin(h0)
        else:
            x0, y0 = x0 + (math.sin(h0 + turn) - math.sin(h0)) / k, y0 - (math.cos(h0 + turn) - math.cos(h0)) / k
        h0, b0, start = h0 + turn, b0 + arc.box_turn, start + arc.length_m
    return np.column_stack([x, y, box_yaw]), heading


def tremor_at(times: np.ndarray, envelope: np.ndarray, tremor: Tremor, rng: np.random.Generator) -> np.ndarray:
    """(N, 3) ``[along m, across m, yaw rad]`` wobble at ``times`` (N,) seconds: per channel a
    sum of three sines of 0.4–2 Hz with seeded phases, times the speed envelope (N,)."""
    out = np.zeros((len(times), 3))
    for c, amplitude in enumerate((tremor.along_m, tremor.lateral_m, math.radians(tremor.yaw_deg))):
        freqs, phases = rng.uniform(0.4, 2.0, 3), rng.uniform(0.0, 2 * np.pi, 3)
        wave = sum(w * np.sin(2 * np.pi * f * times + p) for w, f, p in zip((0.6, 0.3, 0.1), freqs, phases))
        out[:, c] = amplitude * wave
    return out * np.clip(envelope, 0.0, None)[:, None]


def script_poses(push: ScriptedPush, times: np.ndarray) -> np.ndarray:
    """(N, 3) ``[x, y, yaw]`` of the box at ``times`` (N,) seconds from the first move's start,
    script frame, tremor included (a pure function of the push and the times)."""
    s, envelope = travelled(push.moves, times)
    wobble = tremor_at(np.asarray(times, dtype=float), envelope, push.tremor, np.random.default_rng([push.seed, 1]))
    s = np.clip(s + wobble[:, 0], 0.0, sum(a.length_m for a in push.arcs))
    xyyaw, heading = path_at(push.arcs, s, math.radians(push.face_offset_deg))
    xyyaw[:, 0] -= np.sin(heading) * wobble[:, 1]
    xyyaw[:, 1] += np.cos(heading) * wobble[:, 1]
    xyyaw[:, 2] += wobble[:, 2]
    return xyyaw


# --------------------------------------------------------------------------- video and demo


def frame_times(push: ScriptedPush) -> np.ndarray:
    """(F,) the video's frame times, seconds from its first frame (the first move's start)."""
    return np.arange(int(math.floor(push.duration_s * push.camera.fps + 1e-9)) + 1) / push.camera.fps


def world_poses(push: ScriptedPush, times: np.ndarray) -> np.ndarray:
    """(N, 7) box poses at ``times`` in the rendering world: the path's bounding box centred on
    the table, the box resting on it."""
    scene = push.scene
    full = script_poses(push, frame_times(push))
    centre = 0.5 * (full[:, :2].min(0) + full[:, :2].max(0))
    xyyaw = script_poses(push, times)
    out = np.zeros((len(xyyaw), 7))
    out[:, :2] = xyyaw[:, :2] - centre + np.asarray(scene.table_offset[:2])
    out[:, 2] = scene.box_rest_z()
    out[:, 3], out[:, 6] = np.cos(0.5 * xyyaw[:, 2]), np.sin(0.5 * xyyaw[:, 2])
    return out


def _camera_setup(push: ScriptedPush):
    from robosuite_push.demo.synthetic import CameraSetup

    c = push.camera
    return CameraSetup(name="scripted_cam", distance_m=c.distance_m, elevation_deg=c.elevation_deg,
                       azimuth_deg=c.azimuth_deg, fovy_deg=c.fovy_deg, width=c.width, height=c.height, fps=c.fps)


def camera_pose(push: ScriptedPush) -> tuple[np.ndarray, np.ndarray]:
    """World position (3,) m and orientation ``(w, x, y, z)`` (4,) of the camera, looking at the
    table's centre (the path's middle) at the box's top."""
    from robosuite_push.demo.synthetic import look_at_quat

    c, scene = push.camera, push.scene
    target = np.array([*scene.table_offset[:2], scene.table_top_z + float(scene.box_size[2])])
    el, az = math.radians(c.elevation_deg), math.radians(c.azimuth_deg)
    position = target + c.distance_m * np.array([math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), math.sin(el)])
    return position, look_at_quat(position, target)


def make_render_env(push: ScriptedPush):
    """PushBox with the push's box and camera, an offscreen renderer, the ghost hidden and the
    robot sunk under the floor (a person pushes this box, not the Panda)."""
    from robosuite_push.env.factory import env_info, make_env

    position, quat = camera_pose(push)
    cameras = {"scripted_cam": {"pos": position.tolist(), "quat": quat.tolist(), "fovy": push.camera.fovy_deg}}
    env = make_env(env_info(push.scene, world_poses(push, np.zeros(1))[0], extra_cameras=cameras),
                   has_offscreen_renderer=True)
    model = env.sim.model
    model.geom_rgba[model.geom_name2id("ghost_vis"), 3] = 0.0
    model.body_pos[model.body_name2id("robot0_base"), 2] -= 5.0
    env.sim.forward()
    return env


@dataclass
class ScriptedResult:
    """What :func:`make_scripted_demo` made: the demo (as written), its files, the extraction's
    errors against the truth (:func:`~robosuite_push.demo.synthetic.error_summary`, of the placed
    20 Hz targets) and seconds per stage."""

    demo: Demo
    paths: dict[str, Path]
    target_errors: dict[str, float]
    timings_s: dict[str, float]


#: Smallest visible fraction of the top tag a scripted video accepts in a checked frame.
MIN_TAG_VISIBLE = 0.99


def make_scripted_demo(demo_path: str | Path, push: ScriptedPush, overwrite: bool = False,
                       visibility_every: int = 10, placement: Placement = Placement()) -> ScriptedResult:
    """Render ``push`` to a tagged video, take it through the video → demo stage, write the demo.

    Writes ``demo_path`` (hdf5), the video (``.mp4``, H.264) and the camera file
    (``_camera.json``) beside it. The demo is :func:`~robosuite_push.demo.make.demo_from_video` of
    the video, plus ``truth/times`` (F,) and ``truth/box_poses`` (F, 7) (the rendered poses, world
    frame of the rendering), ``truth/targets`` (T, 7) (the true motion placed like the demo's
    targets, at their times), and the attributes ``description`` and ``scripted`` (the push, the
    camera, the extraction's errors).

    Raises:
        InputError: an output exists and not ``overwrite``, a folder is missing, or the top tag is
            hidden in a checked frame.
    """
    from robosuite_push.demo.make import demo_from_video
    from robosuite_push.demo.synthetic import (camera_intrinsics, degrade, error_summary, motion_errors, output_paths,
                                               relative_truth, render_frames)
    from robosuite_push.outputs.files import atomic_path
    from robosuite_push.outputs.video import Mp4Writer
    from robosuite_push.vision import poses_to_matrices
    from robosuite_push.vision.layout import BoxLayout

    paths = output_paths(demo_path)
    if not paths["demo"].parent.is_dir():
        raise InputError(f"{paths['demo']}: folder {paths['demo'].parent} does not exist")
    existing = [str(p) for p in paths.values() if p.exists()]
    if existing and not overwrite:
        raise InputError(f"{', '.join(existing)}: exists (use --force to overwrite)")
    timings: dict[str, float] = {}
    clock = time.perf_counter()

    times = frame_times(push)
    truth = world_poses(push, times)
    env = make_render_env(push)
    setup = _camera_setup(push)
    visibility: list[tuple[int, float]] = []
    try:
        qpos = np.tile(np.array(env.sim.data.qpos), (len(times), 1))
        qpos[:, env.box_qpos_adr : env.box_qpos_adr + 7] = truth
        with Mp4Writer(paths["video"], fps=push.camera.fps, quality=push.camera.quality) as video:
            frames = render_frames(env, qpos, setup, visibility, every=visibility_every)
            for frame in degrade(frames, push.camera.blur_sigma_px, push.camera.noise_std,
                                 np.random.default_rng([push.seed, 2])):
                video.write(frame)
            worst = min(visibility, key=lambda v: v[1])
            if worst[1] < MIN_TAG_VISIBLE:
                raise InputError(f"{paths['video']}: the top tag is hidden or out of view in frame {worst[0]} "
                                 f"({100 * worst[1]:.1f}% visible); move the camera")
    finally:
        env.close()
    timings["render"] = time.perf_counter() - clock

    scene = push.scene
    tag = scene.tags[0]
    with atomic_path(paths["camera"]) as tmp:
        tmp.write_text(json.dumps(camera_intrinsics(setup, tag.size, tag.tag_id).to_dict(), indent=2) + "\n")
    layout = BoxLayout.from_scene(scene, tag_thickness_m=TAG_PLATE_THICKNESS)
    demo = demo_from_video(paths["video"], paths["camera"], scene, placement, layout=layout)
    timings["video_to_demo"] = time.perf_counter() - clock - timings["render"]

    at_targets = world_poses(push, demo.target_times)
    placed = poses_to_matrices(demo.target_poses[0]) @ relative_truth(at_targets)
    errors = error_summary(*motion_errors(poses_to_matrices(demo.target_poses), placed))
    placed_truth = np.zeros_like(demo.target_poses)
    placed_truth[:, :3] = placed[:, :3, 3]
    from scipy.spatial.transform import Rotation

    placed_truth[:, 3:] = np.roll(Rotation.from_matrix(placed[:, :3, :3]).as_quat(), 1, axis=1)
    placed_truth[:, 3:] *= np.where(placed_truth[:, 3:4] < 0, -1.0, 1.0)
    demo.attrs["description"] = push.description
    demo.attrs["scripted"] = {
        "push": push.to_dict(),
        "camera_pos": camera_pose(push)[0].tolist(),
        "camera_quat_wxyz": camera_pose(push)[1].tolist(),
        "frames_rendered": int(len(times)),
        "tag_visible_fraction_min": float(worst[1]),
        "extraction_error_targets": errors,
    }
    demo.datasets["truth/times"] = times
    demo.datasets["truth/box_poses"] = truth
    demo.datasets["truth/targets"] = placed_truth
    write_demo(paths["demo"], demo)
    timings["write"] = time.perf_counter() - clock - timings["render"] - timings["video_to_demo"]
    return ScriptedResult(demo, paths, errors, timings)


# --------------------------------------------------------------------------- the shipped set

_R = math.radians


def _arc(radius_m: float, turn_deg: float, box_turn_deg: float | None = None) -> Arc:
    """An arc of ``radius_m`` turning ``turn_deg`` (counter-clockwise positive)."""
    return Arc(radius_m * abs(_R(turn_deg)), turn_deg, box_turn_deg)


def _length(*arcs: Arc) -> float:
    return sum(a.length_m for a in arcs)


def _push(name: str, description: str, box: str, arcs: tuple[Arc, ...], rest_s: float, duration_s: float,
          profile: str = "smooth", azimuth_deg: float = -90.0, seed: int = 0, **kwargs: Any) -> ScriptedPush:
    """A push that rests ``rest_s``, then covers its whole path in one move of ``duration_s``."""
    moves = ((Move(rest_s),) if rest_s > 0 else ()) + (Move(duration_s, _length(*arcs), profile),)
    return ScriptedPush(name, description, box, arcs, moves, camera=ScriptedCamera(azimuth_deg=azimuth_deg),
                        seed=seed, **kwargs)


#: The scripted pushes of ``demos/human/`` (``scripts/make_human_demos.py`` renders them).
HUMAN_PUSHES: tuple[ScriptedPush, ...] = (
    _push("rest_arc30_r05", "Rests 1.5 s, then a smooth 30° left turn at 0.5 m radius (31 cm), the box turning "
          "with its path; the real box, about 7 cm/s.", "real", (Arc(0.05), _arc(0.5, 30)), 1.5, 4.5, seed=1),
    _push("abrupt_arc60_r03", "Rests 0.5 s, then an abrupt start into a 60° right turn at 0.3 m radius, the box "
          "turning with its path; the small box, about 10 cm/s.", "small", (Arc(0.04), _arc(0.3, -60)), 0.5, 3.5,
          profile="abrupt", azimuth_deg=-60.0, seed=2),
    _push("arc90_r02", "Rests 1 s, then a smooth 90° left turn at 0.2 m radius, the box turning with its path; "
          "the small box, about 5 cm/s.", "small", (Arc(0.03), _arc(0.2, 90), Arc(0.03)), 1.0, 7.0,
          azimuth_deg=-120.0, seed=3),
    _push("s_bend30", "An S-bend of ±30° without stopping: 30° right, 60° left, 30° right at 0.22 m radius, the "
          "box turning with its path; the real box, about 8 cm/s.", "real",
          (_arc(0.22, -30), _arc(0.22, 60), _arc(0.22, -30)), 0.8, 6.0, seed=4),
    ScriptedPush("stop_and_go", "Straight 15 cm, a 1.2 s stop, then 16 cm more turning 30° right at 0.3 m "
                 "radius; smooth starts; the real box, about 6 cm/s.", "real", (Arc(0.15), _arc(0.3, -30)),
                 (Move(0.8), Move(2.5, 0.15), Move(1.2), Move(2.6, _arc(0.3, -30).length_m)),
                 camera=ScriptedCamera(azimuth_deg=-70.0), seed=5),
    _push("drift_left_turn_right", "The centre drifts left (its path turns 12° left over 28 cm) while the box "
          "turns 15° right, the pushed face 13° off the motion at the start and 14° the other way at the end; the "
          "real box, about 7 cm/s.", "real", (Arc(0.28, 12, -15),), 1.0, 4.0, face_offset_deg=13.0,
          azimuth_deg=-110.0, seed=6),
    _push("face15_arc45_r04", "The pushed face 15° off the motion throughout a smooth 45° left turn at 0.4 m "
          "radius; the real box, about 7 cm/s.", "real", (_arc(0.4, 45),), 1.0, 4.5, face_offset_deg=15.0,
          seed=7),
    _push("face30_fast_arc30_r06", "The pushed face 30° off the motion; an abrupt start and about 14 cm/s along a "
          "30° right turn at 0.6 m radius; the small box.", "small", (Arc(0.05), _arc(0.6, -30)), 0.4, 2.6,
          profile="abrupt", face_offset_deg=-30.0, azimuth_deg=-80.0, seed=8),
    _push("slow_turn_less", "Slow, about 3 cm/s: a 45° left turn at 0.25 m radius in which the box turns only "
          "30°; the small box.", "small", (_arc(0.25, 45, 30),), 0.8, 6.5, azimuth_deg=-100.0, seed=9),
    _push("like_real_curve", "Like a real curved push by a person: rests 2.2 s, then slides 26 cm while it and "
          "its path turn 42° left, the pushed face 16° off the direction of travel; the real box, about 6.5 cm/s.",
          "real", (Arc(0.26, 42),), 2.2, 4.0, face_offset_deg=16.0, seed=10),
)


# --------------------------------------------------------------------------- held-out draws


#: The class :func:`random_push` draws from (metres, degrees, m/s, seconds): inside the ranges
#: of :data:`HUMAN_PUSHES`, without their extremes (a face 30° off, a 90° turn at 0.2 m, 3 and
#: 14 cm/s), so a draw is a push like theirs that nothing was tuned on.
RANDOM_RANGES = {
    "rest_s": (0.0, 2.0),
    "lead_m": (0.0, 0.06),
    "radius_m": (0.25, 0.6),
    "turn_deg": (20.0, 60.0),
    "box_turn_fraction": (0.7, 1.0),
    "face_offset_deg": (-15.0, 15.0),
    "speed_m_s": (0.04, 0.09),
    "azimuth_deg": (-130.0, -50.0),
    "max_length_m": 0.35,
}


def random_push(seed: int) -> ScriptedPush:
    """A push drawn from within the class of :data:`HUMAN_PUSHES` (:data:`RANDOM_RANGES`), for held-out
    checks: a rest, an optional straight lead-in, then one turn or an S of two (the second
    turning back by up to as much), the box turning with its path or up to 30 % less, the
    pushed face up to 15° off the motion, 4–9 cm/s, smooth (3 in 4) or abrupt, the real box for
    an odd seed and the small one for an even, a camera from anywhere across the table. The
    same ``seed`` gives the same push (``random_SEED``)."""
    r, rng = RANDOM_RANGES, np.random.default_rng([seed, 7])
    u = lambda key: float(rng.uniform(*r[key]))  # noqa: E731
    arcs = [Arc(round(u("lead_m"), 3))] if rng.random() < 0.5 else []
    sign = float(rng.choice((-1.0, 1.0)))
    pieces = [sign * u("turn_deg")]
    if rng.random() < 0.3:  # an S: turns back by up to as much
        pieces.append(-pieces[0] * float(rng.uniform(0.5, 1.0)))
    for turn in pieces:
        arcs.append(_arc(u("radius_m"), round(turn, 1), round(turn * u("box_turn_fraction"), 1)))
    length = _length(*arcs)
    if length > r["max_length_m"]:  # shrink the path (its turns kept): it must fit the camera's view
        arcs = [Arc(a.length_m * r["max_length_m"] / length, a.turn_deg, a.box_turn_deg) for a in arcs]
        length = r["max_length_m"]
    box = "real" if seed % 2 else "small"
    rest, speed = round(u("rest_s"), 1), u("speed_m_s")
    profile = "abrupt" if rng.random() < 0.25 else "smooth"
    face, azimuth = round(u("face_offset_deg"), 1), round(u("azimuth_deg"), 1)
    turns = " then ".join(f"{abs(t):.0f}° {'left' if t > 0 else 'right'}" for t in pieces)
    description = (f"Drawn by random_push({seed}): rests {rest:.1f} s, then {100 * length:.0f} cm turning {turns}, "
                   f"the pushed face {abs(face):.0f}° off the motion; the {box} box, about "
                   f"{100 * speed:.0f} cm/s, {profile}.")
    return _push(f"random_{seed}", description, box, tuple(arcs), rest,
                 round(length / speed, 2), profile=profile, azimuth_deg=azimuth, face_offset_deg=face, seed=seed)


def mirrored(push: ScriptedPush) -> ScriptedPush:
    """The mirror image of ``push`` across its starting line: every turn of the path and of the
    box, and the face's offset, the other way (``NAME_mirror``; timing, box, camera and noise
    unchanged). A held-out check of the robot's handedness: the arm is not mirror-symmetric, the
    motion asked of the box is."""
    arcs = tuple(replace(a, turn_deg=-a.turn_deg,
                         box_turn_deg=None if a.box_turn_deg is None else -a.box_turn_deg)
                 for a in push.arcs)
    return replace(push, name=f"{push.name}_mirror", arcs=arcs, face_offset_deg=-push.face_offset_deg,
                   description=f"The mirror image (left and right swapped) of: {push.description}")


def with_box(push: ScriptedPush, box: str) -> ScriptedPush:
    """``push`` with the box ``box`` (a key of :data:`BOXES`) instead of its own (``NAME_BOX``; the
    path, timing, camera and noise unchanged): the box's part in a push's difficulty apart from
    its path's."""
    return replace(push, name=f"{push.name}_{box}", box=box,
                   description=f"With the {box} box: {push.description}")
