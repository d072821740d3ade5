"""Videos of a run, rendered headless: the pushed box in green, the ghost target in red.

:func:`render_run_video` renders an executed run (an imitation result, or a target demo) the way
the report's Fig. 3 shows it, optionally side by side with the source video at the same time.
:class:`RunRenderer` renders single frames of a PushBox env with those colours;
:class:`Mp4Writer` writes frames to an MP4 that common players (browsers, QuickTime, VLC) play:
H.264, yuv420p, through ``imageio-ffmpeg`` (the project's ``video`` extra), whole or not at all.

Why a green box looked brown: the ghost is a translucent box of exactly the box's size, and the
target is where the box should be, so whenever the run goes well (and always at the start, and
all through a target demo) the red ghost coincides with the green box. MuJoCo draws translucent
geoms after the opaque ones, without writing depth and twice (front to back, then back to
front), and coincident faces pass the depth test: so the red (alpha 0.35) is blended over every
face of the box, twice, and (33, 93, 40) becomes (83, 51, 28), brown. The same happens to any
face of the box that a ghost slightly off target covers. It is neither the lighting, a material
(the box's visual geom has none) nor the box's dark-red collision geom: robosuite's offscreen
context hides geom group 0 (``vopt.geomgroup[0] = 0``), and even with group 0 shown the visual
geom, drawn later, wins. The fix (:class:`RunRenderer`): MuJoCo renders the scene without the
ghost, the box coloured by its geom rgba for that render only; the ghost is then laid over the
image by ray casting against MuJoCo's depth buffer, behind the robot and table where they are
in front, and never over the pushed box. Red then shows only where the ghost is not covered by
the box: the error.
"""

from __future__ import annotations

import hashlib
import warnings
from contextlib import contextmanager
from pathlib import Path
from typing import Any, Iterator

import numpy as np
from scipy.spatial.transform import Rotation

from robosuite_push.demo.io import Demo
from robosuite_push.demo.synthetic import look_at_quat
from robosuite_push.errors import InputError
from robosuite_push.outputs.files import atomic_path

#: Name of the oblique camera :func:`view_camera` frames on a demo's path (the default view).
VIEW_CAMERA = "push_view"

#: Render-only colours (RGBA): the pushed box and the ghost target.
BOX_RGBA = (0.1, 0.75, 0.15, 1.0)
GHOST_RGBA = (0.95, 0.1, 0.1, 0.5)



# ---------------------------------------------------------------------------------- the camera


def view_camera(
    demo: Demo,
    elevation_deg: float = 50.0,
    azimuth_deg: float = -25.0,
    fovy_deg: float = 45.0,
    aspect: float = 4 / 3,
) -> dict[str, Any]:
    """An oblique camera that frames the demo's whole target path and the box, seen from the
    front of the table (the robot behind the box), for ``PushBox(extra_cameras={VIEW_CAMERA: ...})``.

    Args:
        demo: gives the target path and (through ``env_info``) the box size.
        elevation_deg: angle of the line of sight above the table, degrees.
        azimuth_deg: direction the camera stands in, seen from the path's centre, degrees from
            the world's +x axis (the side of the table opposite the robot).
        fovy_deg: vertical field of view, degrees.
        aspect: width / height of the images it will render.

    Returns:
        ``{"pos": (3,), "quat": (4,) wxyz, "fovy": degrees}``, JSON-able.
    """
    xy = np.asarray(demo.target_poses, dtype=float)[:, :2]
    z = float(np.mean(demo.target_poses[:, 2]))
    box_size = np.asarray(demo.env_info.get("scene", {}).get("box_size", (0.12, 0.12, 0.1)), dtype=float)
    centre = np.array([*(xy.min(0) + xy.max(0)) / 2, z])
    radius = 0.5 * float(np.linalg.norm(xy.max(0) - xy.min(0))) + 0.5 * float(np.linalg.norm(box_size)) + 0.05
    half_fov = np.deg2rad(fovy_deg) / 2
    distance = 0.85 * radius / np.tan(min(half_fov, np.arctan(np.tan(half_fov) * aspect)))
    el, az = np.deg2rad(elevation_deg), np.deg2rad(azimuth_deg)
    pos = centre + distance * np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])
    return {
        "pos": [float(v) for v in pos],
        "quat": [float(v) for v in look_at_quat(pos, centre)],
        "fovy": float(fovy_deg),
    }


def render_env_kwargs(demo: Demo, camera: str, width: int, height: int) -> dict[str, Any]:
    """Runtime kwargs of an env that renders ``demo`` from ``camera`` (adds :data:`VIEW_CAMERA`)."""
    kwargs: dict[str, Any] = {"has_offscreen_renderer": True}
    if camera == VIEW_CAMERA:
        cameras = dict(demo.env_info.get("extra_cameras") or {})
        cameras[VIEW_CAMERA] = view_camera(demo, aspect=width / height)
        kwargs["extra_cameras"] = cameras
    return kwargs


# ---------------------------------------------------------------------------------- frames


def _raycast_box(origin: np.ndarray, dirs: np.ndarray, pos: np.ndarray, rot: np.ndarray, half: np.ndarray):
    """Ray–box intersection (slab method) for rays ``origin + t · dirs`` (N, 3).

    Returns:
        t: (N,) the entry distance in units of ``dirs`` (inf where missed),
        normal: (N, 3) world normal of the entered face.
    """
    o = rot.T @ (origin - pos)
    d = dirs @ rot
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = 1.0 / d
        t1, t2 = (-half - o) * inv, (half - o) * inv
    near, far = np.minimum(t1, t2), np.maximum(t1, t2)
    near = np.where(np.isnan(near), -np.inf, near)
    far = np.where(np.isnan(far), np.inf, far)
    t_near, t_far = near.max(axis=1), far.min(axis=1)
    hit = (t_far >= np.maximum(t_near, 0.0)) & (t_near > 0)
    axis = near.argmax(axis=1)
    local = np.zeros_like(d)
    rows = np.arange(len(d))
    local[rows, axis] = -np.sign(d[rows, axis])
    return np.where(hit, t_near, np.inf), local @ rot.T


class RunRenderer:
    """Renders frames of a PushBox env (upright RGB uint8): the box green, the ghost red on top.

    MuJoCo draws the scene with the box in green (its visual geom's rgba, changed for the
    render call only and restored) and without the ghost (alpha 0 for the render). The ghost is
    then laid over the image, translucent and shaded by face: each pixel's camera ray is cast
    against the ghost box and compared with MuJoCo's depth buffer, so the robot and the table
    in front of it hide it, while the pushed box is always drawn over it (pixels whose ray hits
    the box at the depth buffer's depth). So the box stays green wherever the ghost is, and
    red shows only where the ghost is not covered by the box: the error. (A translucent MuJoCo
    ghost blends over the box wherever the two overlap, which turned the box brown; see the
    module docstring.)

    Software rendering speed: the render context's reflection pass is switched off (it doubles
    the time; it only draws the floor's faint mirror image) and, unless ``antialias``, so is
    multisampling; geom group 0 (collision geoms) is hidden. These settings stay on the env's
    render context.

    Args:
        env: a PushBox env built with ``has_offscreen_renderer=True``.
        camera: a camera of the model (``frontview``, ``agentview``, :data:`VIEW_CAMERA`, ...).
        width, height: pixels.
        box_rgba, ghost_rgba: the colours.
        antialias: keep MuJoCo's 4× multisampling (about 1.7× slower in software).

    Raises:
        InputError: the env has no offscreen renderer, no such camera, or a tiny size.
    """

    def __init__(self, env, camera: str, width: int, height: int, box_rgba=BOX_RGBA, ghost_rgba=GHOST_RGBA,
                 antialias: bool = False) -> None:
        import mujoco

        from robosuite_push.env.factory import unwrap

        self.env = unwrap(env)
        sim = self.env.sim
        model = sim.model
        cameras = [model.camera_id2name(i) for i in range(model.ncam)]
        if camera not in cameras:
            known = cameras + ([VIEW_CAMERA] if VIEW_CAMERA not in cameras else [])
            raise InputError(f"--camera: no camera {camera!r} in the model (one of {', '.join(known)})")
        context = sim._render_context_offscreen
        if context is None:
            raise InputError("the env has no offscreen renderer (build it with has_offscreen_renderer=True)")
        if width < 16 or height < 16:
            raise InputError(f"frame size must be at least 16 x 16 pixels, got {width} x {height}")
        context.vopt.geomgroup[0] = 0
        context.scn.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = 0
        if not antialias and model.vis.quality.offsamples:
            # multisampling is fixed when the MuJoCo render context is made: remake it, in the
            # same GL context, as robosuite does when the buffer grows
            model.vis.quality.offsamples = 0
            context.gl_ctx.make_current()
            context.con.free()
            context._set_mujoco_context_and_buffers()
        self.camera, self.width, self.height = camera, int(width), int(height)
        self.camera_id = model.camera_name2id(camera)
        box_body = self.env.box_body_id
        # the box's plain visual geoms (group 1, no material: not the textured tag plates)
        self.box_geoms = [
            g for g in range(model.ngeom)
            if model.geom_bodyid[g] == box_body and model.geom_group[g] == 1 and model.geom_matid[g] < 0
        ]
        self.ghost_geom = model.geom_name2id("ghost_vis")
        self.box_half = np.asarray(self.env.scene.box_size, dtype=float) / 2
        self.box_rgba = np.asarray(box_rgba, dtype=np.float32)
        self.ghost_rgb = np.asarray(ghost_rgba[:3], dtype=float) * 255
        self.ghost_alpha = float(ghost_rgba[3])
        # camera rays through pixel centres, camera frame (x right, y up, looking along -z),
        # scaled so that t along a ray is the depth along the camera's axis
        f = 0.5 * self.height / np.tan(np.deg2rad(model.cam_fovy[self.camera_id]) / 2)
        u = (np.arange(self.width) + 0.5 - self.width / 2) / f
        v = -(np.arange(self.height) + 0.5 - self.height / 2) / f
        uu, vv = np.meshgrid(u, v)
        self._rays = np.stack([uu, vv, -np.ones_like(uu)], axis=-1)
        extent = model.stat.extent
        self._near, self._far = model.vis.map.znear * extent, model.vis.map.zfar * extent

    @contextmanager
    def _render_colours(self) -> Iterator[None]:
        model = self.env.sim.model
        geoms = [*self.box_geoms, self.ghost_geom]
        saved = model.geom_rgba[geoms].copy()
        model.geom_rgba[self.box_geoms] = self.box_rgba
        model.geom_rgba[self.ghost_geom, 3] = 0.0
        try:
            yield
        finally:
            model.geom_rgba[geoms] = saved

    def _pixel_box(self, pos: np.ndarray, rot: np.ndarray, half: np.ndarray, cam_pos, cam_rot):
        """Pixel rectangle (rows, cols slices) that the box can cover, or None."""
        corners = pos + (np.array(np.meshgrid([-1, 1], [-1, 1], [-1, 1])).reshape(3, -1).T * half) @ rot.T
        local = (corners - cam_pos) @ cam_rot
        if np.any(local[:, 2] > -1e-6):  # a corner at or behind the camera: use the whole image
            return slice(0, self.height), slice(0, self.width)
        f = 0.5 * self.height / np.tan(np.deg2rad(self.env.sim.model.cam_fovy[self.camera_id]) / 2)
        cols = self.width / 2 + f * local[:, 0] / -local[:, 2]
        rows = self.height / 2 - f * local[:, 1] / -local[:, 2]
        r0, r1 = int(np.clip(np.floor(rows.min()) - 1, 0, self.height)), int(np.clip(np.ceil(rows.max()) + 1, 0, self.height))
        c0, c1 = int(np.clip(np.floor(cols.min()) - 1, 0, self.width)), int(np.clip(np.ceil(cols.max()) + 1, 0, self.width))
        if r0 >= r1 or c0 >= c1:
            return None
        return slice(r0, r1), slice(c0, c1)

    def _camera_depth(self, depth: np.ndarray) -> np.ndarray:
        """Window depth in [0, 1] → depth along the camera's axis, metres.

        MuJoCo maps depth the classic OpenGL way (near 0, far 1), or reversed (near 1, far 0)
        where the GL has ``ARB_clip_control`` (MuJoCo 3, as ``mujoco.Renderer`` undoes). With
        the near plane at a few millimetres, every point of this scene lies beyond a hundred
        near-plane distances, i.e. above 0.99 classically and below 0.01 reversed: the median
        tells the two apart.
        """
        near, far = self._near, self._far
        d = depth.astype(np.float64)
        if np.median(d) > 0.5:
            return near / (1.0 - d * (1.0 - near / far))
        c = -(far + near) / (far - near)
        k = -2 * far * near / (far - near)
        return (-0.5 * k) / (d + (-0.5 * c - 0.5))

    def render(self) -> np.ndarray:
        """(H, W, 3) uint8 RGB, upright, of the env's current state."""
        sim = self.env.sim
        with self._render_colours():
            image, depth = sim.render(self.width, self.height, camera_name=self.camera, depth=True)
        image = np.array(image[::-1], dtype=np.uint8)
        z_scene = self._camera_depth(depth[::-1])
        cam_pos = np.array(sim.data.cam_xpos[self.camera_id])
        cam_rot = np.array(sim.data.cam_xmat[self.camera_id]).reshape(3, 3)
        ghost = self.env.target_pose
        ghost_rot = Rotation.from_quat(np.roll(ghost[3:], -1)).as_matrix()
        area = self._pixel_box(ghost[:3], ghost_rot, self.box_half, cam_pos, cam_rot)
        if area is None:
            return image
        rays = self._rays[area].reshape(-1, 3) @ cam_rot.T
        z = z_scene[area].reshape(-1)
        t_ghost, normal = _raycast_box(cam_pos, rays, ghost[:3], ghost_rot, self.box_half)
        box = self.env.box_pose
        box_rot = Rotation.from_quat(np.roll(box[3:], -1)).as_matrix()
        t_box, _ = _raycast_box(cam_pos, rays, box[:3], box_rot, self.box_half)
        tol = 2e-3 + 2e-3 * z
        on_box = np.abs(t_box - z) < tol  # the pushed box is what the pixel shows: keep it
        show = np.isfinite(t_ghost) & (t_ghost < z + tol) & ~on_box
        if not np.any(show):
            return image
        facing = np.abs(np.einsum("ij,ij->i", normal, rays)) / np.linalg.norm(rays, axis=1)
        shade = (0.55 + 0.45 * facing)[:, None]
        patch = image[area].reshape(-1, 3).astype(np.float64)
        a = self.ghost_alpha
        patch[show] = (1 - a) * patch[show] + a * np.clip(self.ghost_rgb * shade[show], 0, 255)
        # outline the visible part of the ghost in solid red
        mask = show.reshape(image[area].shape[:2])
        inner = mask.copy()
        inner[1:, :] &= mask[:-1, :]
        inner[:-1, :] &= mask[1:, :]
        inner[:, 1:] &= mask[:, :-1]
        inner[:, :-1] &= mask[:, 1:]
        patch[(mask & ~inner).reshape(-1)] = 0.8 * self.ghost_rgb
        image[area] = np.round(patch).reshape(image[area].shape).astype(np.uint8)
        return image


# ---------------------------------------------------------------------------------- MP4 files


class Mp4Writer:
    """Write RGB frames to ``path`` as an MP4, atomically (a temporary file renamed on success).

    H.264 (libx264, yuv420p, ``+faststart``) through ``imageio-ffmpeg``, which plays in browsers,
    QuickTime, VLC and Windows' player. Without ``imageio-ffmpeg`` (the ``video`` extra) it falls
    back to OpenCV's MPEG-4 Part 2 (``mp4v``), which VLC and ffmpeg-based players play but
    browsers and QuickTime do not, and warns. Frames must all have the size of the first; an
    odd width or height is padded by one black pixel (yuv420p needs even sizes).

    >>> with Mp4Writer("run.mp4", fps=20) as video:
    ...     video.write(frame)

    Raises:
        InputError: not an ``.mp4`` path, or its folder does not exist.
    """

    def __init__(self, path: str | Path, fps: float = 20.0, quality: float = 7.0) -> None:
        self.path = Path(path)
        if self.path.suffix.lower() != ".mp4":
            raise InputError(f"{self.path}: the video must be an .mp4 file")
        folder = self.path.parent if str(self.path.parent) else Path(".")
        if not folder.is_dir():
            raise InputError(f"{self.path}: folder {folder} does not exist")
        if self.path.is_dir():
            raise InputError(f"{self.path}: is a folder")
        self.fps, self.quality = float(fps), float(quality)
        self.frames = 0
        self.codec = ""
        self._size: tuple[int, int] | None = None
        self._sink = None
        self._padded: tuple[int, int] | None = None
        self._atomic = None

    def __enter__(self) -> "Mp4Writer":
        self._atomic = atomic_path(self.path)
        self._tmp = self._atomic.__enter__()
        return self

    def __exit__(self, exc_type, exc, tb) -> bool:
        try:
            self._close_sink()
            if exc_type is None and self.frames == 0:
                raise InputError(f"{self.path}: no frames to write")
        except BaseException as err:
            self._atomic.__exit__(type(err), err, err.__traceback__)  # deletes the temporary file
            raise
        return bool(self._atomic.__exit__(exc_type, exc, tb))

    @property
    def size(self) -> tuple[int, int]:
        """(width, height) of the frames written (padded to even numbers); (0, 0) before any."""
        return self._padded or (0, 0)

    def _open(self, width: int, height: int) -> None:
        self._size = (width, height)
        padded = (width + width % 2, height + height % 2)
        try:
            import imageio_ffmpeg
        except ImportError:
            imageio_ffmpeg = None
        if imageio_ffmpeg is not None:
            self.codec = "h264"
            self._sink = imageio_ffmpeg.write_frames(
                str(self._tmp), padded, fps=self.fps, codec="libx264", pix_fmt_in="rgb24",
                pix_fmt_out="yuv420p", quality=self.quality, macro_block_size=2,
                ffmpeg_log_level="error", output_params=["-movflags", "+faststart"],
            )
            self._sink.send(None)
        else:
            import cv2

            warnings.warn("imageio-ffmpeg is not installed (pip install robosuite_push[video]): writing "
                          "MPEG-4 Part 2 (mp4v), which browsers and QuickTime do not play", stacklevel=3)
            self.codec = "mp4v"
            self._sink = cv2.VideoWriter(str(self._tmp), cv2.VideoWriter_fourcc(*"mp4v"), self.fps, padded)
            if not self._sink.isOpened():
                raise InputError(f"{self.path}: OpenCV cannot write an MP4 here")
        self._padded = padded

    def write(self, frame: np.ndarray) -> None:
        """Append one (H, W, 3) uint8 RGB frame."""
        frame = np.asarray(frame)
        if frame.ndim != 3 or frame.shape[2] != 3 or frame.dtype != np.uint8:
            raise ValueError(f"expected an (H, W, 3) uint8 RGB frame, got {frame.shape} {frame.dtype}")
        height, width = frame.shape[:2]
        if self._sink is None:
            self._open(width, height)
        elif (width, height) != self._size:
            raise ValueError(f"frame size {width} x {height} differs from the first frame's {self._size}")
        if self._padded != (width, height):
            frame = np.pad(frame, ((0, self._padded[1] - height), (0, self._padded[0] - width), (0, 0)))
        if self.codec == "h264":
            self._sink.send(np.ascontiguousarray(frame))
        else:
            self._sink.write(np.ascontiguousarray(frame[..., ::-1]))
        self.frames += 1

    def _close_sink(self) -> None:
        sink, self._sink = self._sink, None
        if sink is None:
            return
        if self.codec == "h264":
            sink.close()
        else:
            sink.release()


# ---------------------------------------------------------------------------------- source video


class SourceVideo:
    """Frames of the demo's source video by time (read forwards, as the run's time only grows).

    Raises:
        InputError: the file is missing or OpenCV cannot decode it.
    """

    def __init__(self, path: str | Path, fps: float | None = None, expected_sha256: str | None = None) -> None:
        import cv2

        self.path = Path(path)
        if not self.path.is_file():
            raise InputError(f"{self.path}: source video not found")
        if expected_sha256:
            digest = hashlib.sha256(self.path.read_bytes()).hexdigest()
            if digest != expected_sha256:
                warnings.warn(f"{self.path}: not the video the demo was made from (sha256 differs)", stacklevel=3)
        self._capture = cv2.VideoCapture(str(self.path))
        if not self._capture.isOpened():
            raise InputError(f"{self.path}: cannot decode the video")
        self.fps = float(fps or self._capture.get(cv2.CAP_PROP_FPS) or 30.0)
        self._index = -1
        self._frame: np.ndarray | None = None

    def frame_at(self, t: float) -> tuple[np.ndarray, int]:
        """(H, W, 3) uint8 RGB frame shown at ``t`` seconds from the first frame, and its index
        (the last frame once the video has ended)."""
        wanted = max(0, int(round(t * self.fps)))
        while self._index < wanted:
            ok, bgr = self._capture.read()
            if not ok:
                break
            self._frame, self._index = bgr[..., ::-1], self._index + 1
        if self._frame is None:
            raise InputError(f"{self.path}: the video has no frames")
        return self._frame, self._index

    def close(self) -> None:
        self._capture.release()


def _caption(image: np.ndarray, text: str) -> np.ndarray:
    import cv2

    image = np.ascontiguousarray(image)
    scale = max(image.shape[0] / 480.0, 0.4) * 0.6
    org = (int(10 * scale / 0.6), int(28 * scale / 0.6))
    cv2.putText(image, text, org, cv2.FONT_HERSHEY_SIMPLEX, scale, (0, 0, 0), 3, cv2.LINE_AA)
    cv2.putText(image, text, org, cv2.FONT_HERSHEY_SIMPLEX, scale, (255, 255, 255), 1, cv2.LINE_AA)
    return image


def _fit_height(image: np.ndarray, height: int) -> np.ndarray:
    import cv2

    if image.shape[0] == height:
        return image
    width = max(2, int(round(image.shape[1] * height / image.shape[0])))
    return cv2.resize(image, (width, height), interpolation=cv2.INTER_AREA)


# ---------------------------------------------------------------------------------- the run's video


def run_frames(demo: Demo) -> list[tuple[int, int]]:
    """What each frame of a run's video shows: ``(state, target)`` per frame.

    Frame ``j`` shows ``states[j]``, and an imitation result has one frame more, ``state ==
    len(states)``: the state after the last action. The ghost is at ``target_poses[i]``, the
    target at the same time: ``i`` pushes were done before state ``j`` (the start during the
    approach; during a re-contact, the target the box waits at). A target demo has one frame
    per state, the ghost on the box.
    """
    from robosuite_push.demo.playback import push_action_index

    last = len(demo.target_poses) - 1
    count = len(demo.states) + (1 if demo.attrs.get("kind") == "imitation" and len(demo.actions) else 0)
    done = np.searchsorted(push_action_index(demo), np.arange(count), side="left")
    return [(j, min(int(i), last)) for j, i in enumerate(done)]


def render_run_video(
    demo: Demo,
    out_path: str | Path,
    camera: str = VIEW_CAMERA,
    source_video: Path | str | None = None,
    width: int = 640,
    height: int = 480,
    fps: float | None = None,
    captions: bool = True,
    progress: bool = False,
) -> dict[str, Any]:
    """Render an executed run to an MP4: the pushed box green, the ghost target red (translucent).

    The env is rebuilt from the demo (its ``env_info``, and the execution dynamics an imitation
    result records) with an offscreen renderer; each frame sets a recorded state, so the video
    shows exactly what was recorded. The last frame of an imitation result is the state after the
    last action, which is not among ``states``: the actions are replayed to it. With ``source_video`` each frame is shown beside the
    source video's frame at the same time (its first frame during the approach), scaled to
    ``height``.

    Args:
        demo: an imitation result (``kind == "imitation"``) or a target demo.
        out_path: the ``.mp4`` to write (whole or not at all).
        camera: a camera of the model, or :data:`VIEW_CAMERA`: an oblique view framed on the path.
        source_video: the video the demo came from (``demo.attrs["source_demo"]["video_name"]``
            names it; the caller knows where it is).
        width, height: of the simulation view, pixels.
        fps: frames per second; default: the demo's control frequency (real time).
        captions: write the time and the position error on the frames.
        progress: show a progress bar.

    Returns:
        ``{"path", "frames", "width", "height", "fps", "codec", "seconds"}`` (of the file written;
        ``seconds``: wall time spent).

    Raises:
        InputError: bad camera, size, output path or source video.
    """
    import time

    from tqdm import tqdm

    from robosuite_push.demo.playback import playback_env, push_action_index, replay_actions
    from robosuite_push.env.factory import CONTROL_FREQ

    start = time.perf_counter()
    out_path = Path(out_path)
    writer = Mp4Writer(out_path, fps=fps or float(demo.attrs.get("control_freq", CONTROL_FREQ)))
    source_attrs = demo.attrs.get("source_demo", demo.attrs)
    source_attrs = source_attrs if isinstance(source_attrs, dict) else {}
    video = None
    if source_video is not None:
        video = SourceVideo(source_video, fps=source_attrs.get("video_fps"),
                            expected_sha256=source_attrs.get("video_sha256"))
    env = playback_env(demo, **render_env_kwargs(demo, camera, width, height))
    try:
        _check_states(demo, env)
        renderer = RunRenderer(env, camera, width, height)
        frames = run_frames(demo)
        states = demo.states
        if len(frames) > len(states):
            # the state after the last action is not stored: replay the actions to it (exactly;
            # one step from the last stored state would not be, the controller's state is missing)
            replay_actions(demo, env)
            states = np.concatenate([states, env.sim.get_state().flatten()[None]])
        approach = int(demo.attrs.get("approach_steps", 0))
        pushes = set(push_action_index(demo).tolist())
        with writer:
            for state, target in tqdm(frames, desc="render", unit="frame", disable=not progress):
                env.sim.set_state_from_flattened(states[state])
                env.set_target(demo.target_poses[target])
                env.sim.forward()
                image = renderer.render()
                t = float(demo.target_times[target] - demo.target_times[0])
                imitation = demo.attrs.get("kind") == "imitation"
                in_approach = imitation and state < approach
                in_recontact = imitation and approach <= state < len(demo.actions) and state not in pushes
                if captions:
                    error_cm = 100 * np.linalg.norm(env.box_pose[:3] - demo.target_poses[target, :3])
                    label = ("approach" if in_approach else "re-contact" if in_recontact
                             else f"t = {t:5.2f} s   error {error_cm:4.1f} cm")
                    image = _caption(image, f"sim  {label}")
                if video is not None:
                    source, index = video.frame_at(0.0 if in_approach else t)
                    source = _fit_height(source, height)
                    if captions:
                        source = _caption(source, f"video  t = {index / video.fps:5.2f} s")
                    image = np.concatenate([image, source], axis=1)
                writer.write(image)
    finally:
        if video is not None:
            video.close()
        env.close()
    return {
        "path": str(out_path),
        "frames": writer.frames,
        "width": writer.size[0],
        "height": writer.size[1],
        "fps": writer.fps,
        "codec": writer.codec,
        "seconds": time.perf_counter() - start,
    }


def _check_states(demo: Demo, env) -> None:
    size = env.sim.get_state().flatten().size
    if demo.states.ndim != 2 or demo.states.shape[1] != size or len(demo.states) == 0:
        raise InputError(f"the demo's states have shape {demo.states.shape}, its env's state has {size} values")
