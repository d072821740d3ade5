"""Find the box's AprilTags in every frame of a video, with sub-pixel corners.

Pipeline per frame (:class:`MultiTagTracker`):

1. *Track.* A tag seen in the last frame is looked for where its corners are predicted (constant
   velocity in the image): its four edges are fitted there directly (:func:`~robosuite_push.
   vision.corners.refine_quad`) and its code is read through the fitted corners and checked
   against the expected id and orientation (:func:`~robosuite_push.vision.corners.read_code`).
   No thresholding or contour search of the frame at all: a tracked tag costs ≈ 0.1 ms.
2. *Predict from the box.* With a box layout and the camera, a tag of the box not yet found is
   predicted from the box pose the found tags give; where it should face the camera, it is fitted
   there the same way (so a side tag turning into view is picked up without a search).
3. *Search windows.* A tag lost by tracking (or predicted but not confirmed) is searched for with
   OpenCV's ArUco detector (``DICT_APRILTAG_36h11``) in a window around its predicted place; its
   corners are then fitted as above. A tag that keeps failing there is retried every few frames.
4. *Search the frame.* When no tag of the box is found any other way, the whole frame is searched.

Tags whose ids are not in the layout (other boxes, the background) are never reported. Several
candidates with one id: the one nearest where the tag was, else the largest.

Tag frame (OpenCV's marker convention): origin at the centre of the black square, x to the right
and y up in the printed tag's image, z out of the printed face. The AprilTag C library's frame
differs by a 180° turn about y: ``R_apriltag = R_opencv @ OPENCV_TO_APRILTAG``.

Coordinates of corners: undistorted pixels in OpenCV's convention (pixel centres at integers);
frames with lens distortion are undistorted before anything else (:class:`Undistorter`).
"""

from __future__ import annotations

import hashlib
import math
import os
import time
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Iterator, Sequence

import cv2
import numpy as np

from robosuite_push.errors import InputError
from robosuite_push.vision.camera import CameraIntrinsics
from robosuite_push.vision.corners import CodeBook, EdgeFit, Undistorter, read_code, refine_quad
from robosuite_push.vision.layout import BoxLayout, tag_object_points

__all__ = [
    "OPENCV_TO_APRILTAG",
    "TagHit",
    "TagDetections",
    "TagTrack",
    "MultiTagTracker",
    "TagTracker",
    "detect_tags",
    "detect_tag",
    "consistent_choice",
    "consistent_candidates",
    "track_from_detections",
    "tag_pose_candidates",
    "file_sha256",
    "make_detector",
    "tag_object_points",
    "open_video",
    "read_frames",
]

OPENCV_TO_APRILTAG = np.diag([-1.0, 1.0, -1.0])
"""Right-multiply an OpenCV-convention tag rotation by this to get the AprilTag library's."""

_ROI_GRID = 8  # window origin alignment, pixels
#: Largest Hamming distance to the expected code, and largest number of wrong border/quiet-zone
#: cells, for a fitted quad to count as the tag.
MAX_CODE_BITS = 3
MAX_FRAME_CELLS = 6


def make_detector() -> cv2.aruco.ArucoDetector:
    """The detector that finds tags when they are not tracked: OpenCV's ArUco detector for
    tag36h11 with its default (contour) quads; the corners are refined from the edges afterwards
    (:func:`~robosuite_push.vision.corners.refine_quad`), so no corner refinement here."""
    params = cv2.aruco.DetectorParameters()
    params.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_NONE
    dictionary = cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_APRILTAG_36h11)
    return cv2.aruco.ArucoDetector(dictionary, params)


def file_sha256(path: str | Path) -> str:
    """Hex SHA-256 of a file's bytes."""
    with open(path, "rb") as fh:
        return hashlib.file_digest(fh, "sha256").hexdigest()


@dataclass(frozen=True)
class TagHit:
    """One tag found in one frame.

    Attributes:
        corners: (4, 2) corners of the black square, undistorted pixels, OpenCV's order.
        fit: the edge fit (quality figures).
        code_errors: wrong data bits plus wrong border / quiet-zone cells when read through the
            corners (0 for a clean view).
        how: ``"track"``, ``"predict"``, ``"window"`` or ``"frame"`` (see the module docstring).
    """

    corners: np.ndarray
    fit: EdgeFit
    code_errors: int
    how: str


def _pick(corners, ids, tag_id: int, prev_centre: np.ndarray | None) -> np.ndarray | None:
    """The (4, 2) corners of ``tag_id`` among one detectMarkers result, or None.

    Several candidates with the same id: the one nearest the previous frame's tag, else the largest.
    """
    if ids is None:
        return None
    hits = np.flatnonzero(ids.ravel() == tag_id)
    if hits.size == 0:
        return None
    if hits.size == 1:
        return corners[hits[0]].reshape(4, 2).astype(np.float64)
    cands = np.stack([corners[k].reshape(4, 2) for k in hits]).astype(np.float64)
    if prev_centre is not None:
        k = np.argmin(np.linalg.norm(cands.mean(axis=1) - prev_centre, axis=1))
    else:
        k = np.argmax([cv2.contourArea(c.astype(np.float32)) for c in cands])
    return cands[k]


def _window(quads: Sequence[np.ndarray], shape: tuple[int, int]) -> tuple[int, int, int, int] | None:
    """Search window (x0, y0, x1, y1) around quads: margin half a tag plus 8 px, origin on the
    8-pixel grid; None if it is empty."""
    pts = np.concatenate([np.asarray(q).reshape(-1, 2) for q in quads])
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    side = max(float(np.max(np.linalg.norm(np.roll(q, -1, axis=0) - q, axis=1))) for q in quads)
    margin = 0.5 * side + 8.0
    h, w = shape
    x0 = max(0, int((lo[0] - margin) // _ROI_GRID) * _ROI_GRID)
    y0 = max(0, int((lo[1] - margin) // _ROI_GRID) * _ROI_GRID)
    x1 = min(w, int(math.ceil(hi[0] + margin)))
    y1 = min(h, int(math.ceil(hi[1] + margin)))
    if x1 - x0 <= 16 or y1 - y0 <= 16:
        return None
    return x0, y0, x1, y1


class MultiTagTracker:
    """Finds a set of tags frame after frame (module docstring: track, predict, search).

    Args:
        tag_ids: the tags to report (others are ignored).
        camera: the camera (its distortion is removed from every frame; with ``layout``, tags are
            predicted from the box pose). ``None``: frames taken as undistorted, no prediction.
        layout: where the tags are on the box (enables step 2); ``None``: tags tracked on their own.
        retry_every: frames between window searches for a tag that was predicted but not found.

    ``find_all(gray)`` takes a (H, W) uint8 frame (raw, as decoded) and returns ``{tag_id: TagHit}``.
    """

    def __init__(
        self,
        tag_ids: Sequence[int],
        camera: CameraIntrinsics | None = None,
        layout: BoxLayout | None = None,
        retry_every: int = 5,
    ) -> None:
        self.tag_ids = tuple(int(t) for t in tag_ids)
        self.camera = camera
        self.layout = layout
        self.retry_every = int(retry_every)
        self.detector = make_detector()
        self.codes = CodeBook()
        self.undistorter = (
            Undistorter(camera.matrix, camera.distortion, camera.image_size) if camera is not None else None
        )
        self._K = camera.matrix if camera is not None else None
        self.reset()

    def reset(self) -> None:
        """Forget the tracks (e.g. before another video)."""
        self.frame_index = -1
        self.history: dict[int, list[np.ndarray]] = {}  # tag id -> last corners (up to 2), frame-consecutive
        self.next_try: dict[int, int] = {}
        self.last_pose: np.ndarray | None = None
        self.stats = {"track": 0, "predict": 0, "window": 0, "frame": 0, "window_searches": 0, "frame_searches": 0}

    # ---------------------------------------------------------------- helpers

    def _check(self, img: np.ndarray, quad: np.ndarray, tag_id: int, how: str, radius=None) -> TagHit | None:
        fit = refine_quad(img, quad, radius=radius)
        if fit is None:
            return None
        code = read_code(img, fit.corners)
        if code is None:
            return None
        bits, frame_errors = code
        wrong = self.codes.distance(bits, tag_id)
        if wrong > MAX_CODE_BITS or frame_errors > MAX_FRAME_CELLS:
            return None
        return TagHit(fit.corners, fit, wrong + frame_errors, how)

    def _predicted(self, tag_id: int) -> np.ndarray | None:
        hist = self.history.get(tag_id)
        if not hist:
            return None
        if len(hist) == 1:
            return hist[-1]
        return 2.0 * hist[-1] - hist[-2]

    def _box_pose(self, hits: dict[int, TagHit]) -> np.ndarray | None:
        """Rough box pose in the camera frame from the best-seen hit (for prediction only)."""
        if self.layout is None or self._K is None or not hits:
            return None
        best = max(hits, key=lambda t: hits[t].fit.side_px / (0.05 + hits[t].fit.edge_rms_px))
        cands = tag_pose_candidates(hits[best].corners, self.layout.tag(best).size, self._K)
        tag_in_box = self.layout.tag_pose(best)
        poses = [c @ _inv(tag_in_box) for c, _ in cands]
        if self.last_pose is not None and len(poses) > 1:
            angles = [_angle(p[:3, :3], self.last_pose[:3, :3]) for p in poses]
            return poses[int(np.argmin(angles))]
        return poses[0]

    def _project_tag(self, pose: np.ndarray, tag_id: int, shape) -> np.ndarray | None:
        """Predicted corners of a layout tag for box pose ``pose``, or None if it cannot be seen
        well (facing away / more than 80° off the line of sight, too small, off the image)."""
        t_ct = pose @ self.layout.tag_pose(tag_id)
        centre, normal = t_ct[:3, 3], t_ct[:3, 2]
        if centre[2] <= 0 or -normal @ centre / np.linalg.norm(centre) < math.cos(math.radians(80.0)):
            return None
        pts = self.layout.tag_corners(tag_id) @ pose[:3, :3].T + pose[:3, 3]
        if np.any(pts[:, 2] <= 1e-3):
            return None
        uv = pts @ self._K.T
        quad = uv[:, :2] / uv[:, 2:3]
        side = float(np.min(np.linalg.norm(np.roll(quad, -1, axis=0) - quad, axis=1)))
        h, w = shape
        margin = 0.25 * side + 2
        if side < 8.0 or quad[:, 0].min() < margin or quad[:, 1].min() < margin or \
                quad[:, 0].max() > w - 1 - margin or quad[:, 1].max() > h - 1 - margin:
            return None
        return quad

    def _search(self, img: np.ndarray, window, wanted: dict[int, np.ndarray | None], how: str) -> dict[int, TagHit]:
        """detectMarkers in ``window`` (or the whole frame if None); fit the wanted ids found.
        ``wanted``: id -> where it was expected (or None)."""
        if window is None:
            corners, ids, _ = self.detector.detectMarkers(img)
            offset = np.zeros(2)
            self.stats["frame_searches"] += 1
        else:
            x0, y0, x1, y1 = window
            corners, ids, _ = self.detector.detectMarkers(img[y0:y1, x0:x1])
            offset = np.array([x0, y0], dtype=np.float64)
            self.stats["window_searches"] += 1
        out: dict[int, TagHit] = {}
        if ids is None:
            return out
        for tag_id, expected in wanted.items():
            prev = None if expected is None else expected.mean(axis=0) - offset
            quad = _pick(corners, ids, tag_id, prev)
            if quad is None:
                continue
            hit = self._check(img, quad + offset, tag_id, how)
            if hit is not None:
                out[tag_id] = hit
        return out

    # ---------------------------------------------------------------- per frame

    def find_all(self, gray: np.ndarray) -> dict[int, TagHit]:
        self.frame_index += 1
        img = self.undistorter.frame(gray) if self.undistorter is not None else gray
        shape = img.shape[:2]
        hits: dict[int, TagHit] = {}
        lost: dict[int, np.ndarray] = {}

        # 1. track
        for tag_id in self.tag_ids:
            pred = self._predicted(tag_id)
            if pred is None:
                continue
            hit = self._check(img, pred, tag_id, "track")
            if hit is None and len(self.history[tag_id]) > 1:  # a sudden stop: try where it was
                hit = self._check(img, self.history[tag_id][-1], tag_id, "track")
            if hit is not None:
                hits[tag_id] = hit
            else:
                lost[tag_id] = pred

        # 2. predict from the box
        pose = self._box_pose(hits)
        expected: dict[int, np.ndarray] = {}
        if pose is not None:
            for tag_id in self.tag_ids:
                if tag_id in hits or tag_id in lost:
                    continue
                quad = self._project_tag(pose, tag_id, shape)
                if quad is None:
                    continue
                hit = self._check(img, quad, tag_id, "predict", radius=max(2.0, 0.1 * float(
                    np.mean(np.linalg.norm(np.roll(quad, -1, axis=0) - quad, axis=1)))))
                if hit is not None:
                    hits[tag_id] = hit
                elif self.next_try.get(tag_id, -1) <= self.frame_index:
                    expected[tag_id] = quad

        # 3. search windows around lost and expected tags (one window if they overlap)
        todo = {**lost, **expected}
        if todo and hits:
            groups: list[list[int]] = []
            for tag_id in todo:
                win = _window([todo[tag_id]], shape)
                if win is None:
                    continue
                for g in groups:
                    gw = _window([todo[t] for t in g], shape)
                    if gw is not None and not (win[2] <= gw[0] or gw[2] <= win[0] or win[3] <= gw[1] or gw[3] <= win[1]):
                        g.append(tag_id)
                        break
                else:
                    groups.append([tag_id])
            for g in groups:
                found = self._search(img, _window([todo[t] for t in g], shape), {t: todo[t] for t in g}, "window")
                hits.update(found)
                for t in g:
                    if t not in found:
                        self.next_try[t] = self.frame_index + self.retry_every

        # 4. nothing of the box found: search the whole frame
        if not hits:
            prev = {t: (self.history[t][-1] if self.history.get(t) else None) for t in self.tag_ids}
            if lost:  # a lost tag may still be near: its window first
                win = _window(list(lost.values()), shape)
                if win is not None:
                    hits.update(self._search(img, win, {t: prev[t] for t in self.tag_ids}, "window"))
            if not hits:
                hits.update(self._search(img, None, prev, "frame"))

        # bookkeeping
        for tag_id in self.tag_ids:
            if tag_id in hits:
                hist = self.history.get(tag_id)  # seen in the last frame: keep it for the velocity
                self.history[tag_id] = ([hist[-1]] if hist else []) + [hits[tag_id].corners]
                self.stats[hits[tag_id].how] += 1
            else:
                self.history.pop(tag_id, None)
        if hits:
            self.last_pose = self._box_pose(hits) if self.layout is not None and self._K is not None else None
        return hits


class TagTracker:
    """Finds one tag's corners frame after frame (a :class:`MultiTagTracker` of one tag).

    Args:
        tag_id: the tag to find (others are ignored).

    ``find(gray)`` takes a (H, W) uint8 frame and returns the tag's (4, 2) corners in pixels
    (OpenCV's order, refined from the edges) or None.
    """

    def __init__(self, tag_id: int, camera: CameraIntrinsics | None = None) -> None:
        self.tag_id = int(tag_id)
        self._tracker = MultiTagTracker([self.tag_id], camera)

    @property
    def stats(self) -> dict:
        return self._tracker.stats

    def find(self, gray: np.ndarray) -> np.ndarray | None:
        hit = self._tracker.find_all(gray).get(self.tag_id)
        return None if hit is None else hit.corners


# --------------------------------------------------------------------------- poses


def _inv(m: np.ndarray) -> np.ndarray:
    out = np.eye(4)
    out[:3, :3] = m[:3, :3].T
    out[:3, 3] = -m[:3, :3].T @ m[:3, 3]
    return out


def _angle(r1: np.ndarray, r2: np.ndarray) -> float:
    """Angle of the rotation between two rotation matrices, radians."""
    c = 0.5 * (np.trace(r1.T @ r2) - 1.0)
    return float(np.arccos(np.clip(c, -1.0, 1.0)))


def tag_pose_candidates(corners: np.ndarray, tag_size_m: float, matrix: np.ndarray) -> list[tuple[np.ndarray, float]]:
    """Both poses of a square tag that fit its corners (IPPE: ``cv2.solvePnPGeneric`` with
    ``SOLVEPNP_IPPE_SQUARE``), best first: ``[(T_c^t (4, 4), rms reprojection error px), ...]``.

    ``corners`` (4, 2): undistorted pixels, OpenCV's order; ``matrix``: the camera matrix.
    """
    obj = tag_object_points(tag_size_m)
    n, rvecs, tvecs, errs = cv2.solvePnPGeneric(
        obj, np.asarray(corners, dtype=np.float64).reshape(4, 1, 2), matrix, None, flags=cv2.SOLVEPNP_IPPE_SQUARE
    )
    out = []
    for k in range(n):
        m = np.eye(4)
        m[:3, :3] = cv2.Rodrigues(rvecs[k])[0]
        m[:3, 3] = tvecs[k].ravel()
        out.append((m, float(np.asarray(errs).ravel()[k])))
    out.sort(key=lambda c: c[1])
    return out


# --------------------------------------------------------------------------- videos


def open_video(path: Path) -> cv2.VideoCapture:
    """``cv2.VideoCapture`` of a file (FFmpeg backend), with FFmpeg's own complaints silenced."""
    # A file that is not a video makes FFmpeg and OpenCV print their own complaints to stderr;
    # we report it in one line ourselves, so keep theirs quiet while opening.
    os.environ.setdefault("OPENCV_FFMPEG_LOGLEVEL", "-8")  # AV_LOG_QUIET, read when FFmpeg starts
    level = cv2.getLogLevel()
    cv2.setLogLevel(2)  # errors only
    try:
        if cv2.videoio_registry.hasBackend(cv2.CAP_FFMPEG):
            return cv2.VideoCapture(str(path), cv2.CAP_FFMPEG)
        return cv2.VideoCapture(str(path))  # pragma: no cover - OpenCV builds without FFmpeg
    finally:
        cv2.setLogLevel(level)


@dataclass
class VideoInfo:
    """What :func:`read_frames` found out about a video before decoding it."""

    name: str
    sha256: str
    fps: float
    size: tuple[int, int]
    claimed_frames: int
    frames_decoded: int = 0


#: File name endings of the frames of an image-sequence clip (a folder of images).
IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff", ".pgm", ".ppm")


def _check_video_path(video_path: str | Path) -> tuple[Path, str]:
    path = Path(video_path)
    name = str(video_path)
    if not path.exists():
        raise InputError(f"{name}: file not found")
    if path.is_dir():
        return path, name
    if not path.is_file():
        raise InputError(f"{name}: not a file")
    if path.stat().st_size == 0:
        raise InputError(f"{name}: empty file (not a video)")
    return path, name


def _natural_key(p: Path):
    import re

    return [int(t) if t.isdigit() else t for t in re.split(r"(\d+)", p.name)]


def _read_image_sequence(path: Path, name: str, camera: CameraIntrinsics | None, color: bool):
    """A folder of images as a clip (frames in natural name order); it has no frame rate of its own."""
    files = sorted((p for p in path.iterdir() if p.is_file() and p.suffix.lower() in IMAGE_SUFFIXES), key=_natural_key)
    if not files:
        raise InputError(f"{name}: a folder without image frames ({', '.join(IMAGE_SUFFIXES)}), not a video")
    fps = camera.fps if camera is not None else None
    if fps is None:
        raise InputError(
            f"{name}: no frame rate (an image sequence has none; add 'fps' to the camera file or pass --fps)"
        )
    digest = hashlib.sha256()
    for f in files:
        digest.update(f.name.encode())
        digest.update(file_sha256(f).encode())
    first = cv2.imread(str(files[0]), cv2.IMREAD_COLOR)
    if first is None:
        raise InputError(f"{files[0]}: cannot read the image")
    h, w = first.shape[:2]
    if camera is not None and (w, h) != (camera.width, camera.height):
        raise InputError(f"{name}: frame size {w}x{h} differs from the camera's image size {camera.width}x{camera.height}")
    info = VideoInfo(path.name, digest.hexdigest(), float(fps), (w, h), len(files))

    def frames() -> Iterator[np.ndarray]:
        for f in files:
            img = cv2.imread(str(f), cv2.IMREAD_COLOR)
            if img is None or img.shape[:2] != (h, w):
                raise InputError(f"{f}: cannot read the image, or its size differs from the first frame's")
            info.frames_decoded += 1
            yield img if color else cv2.cvtColor(img, cv2.COLOR_BGR2GRAY)

    return info, frames()


def read_frames(
    video_path: str | Path, camera: CameraIntrinsics | None = None, color: bool = False
) -> tuple[VideoInfo, Iterator[np.ndarray]]:
    """Open a video and check it; return its info and an iterator over its frames.

    A video file (anything OpenCV's FFmpeg backend decodes) or a folder of images (an image
    sequence, frames in natural name order, :data:`IMAGE_SUFFIXES`). Frames are (H, W) uint8
    grayscale (``color=False``) or (H, W, 3) BGR. The frame rate is the camera's ``fps`` if given
    (a warning if the video disagrees), else the video's; an image sequence has none of its own.

    Raises:
        InputError: missing or empty file, not a video / corrupt / no frames, no frame rate,
            frame size different from ``camera``'s.
    """
    path, name = _check_video_path(video_path)
    if path.is_dir():
        return _read_image_sequence(path, name, camera, color)
    try:
        sha = file_sha256(path)
    except OSError as exc:
        raise InputError(f"{name}: cannot read ({exc.strerror or exc})") from None
    cap = open_video(path)
    if not cap.isOpened():
        cap.release()
        raise InputError(f"{name}: cannot decode video (not a video file or corrupt)")
    fps = camera.fps if camera is not None else None
    video_fps = cap.get(cv2.CAP_PROP_FPS)
    video_fps = float(video_fps) if math.isfinite(video_fps) and 0 < video_fps < 1000 else None
    if fps is None:
        fps = video_fps
    elif video_fps is not None and abs(video_fps - fps) > 0.01 * fps:
        warnings.warn(
            f"{name}: the video says {video_fps:g} frames/s, the camera file {fps:g}; using the camera file's",
            stacklevel=3,
        )
    if fps is None:
        cap.release()
        raise InputError(
            f"{name}: no frame rate (neither the video nor the camera file gives one; add 'fps' to the "
            "camera file or pass --fps)"
        )
    n_claimed = int(cap.get(cv2.CAP_PROP_FRAME_COUNT) or 0)
    ok, frame = cap.read()
    if not ok or frame is None:
        cap.release()
        raise InputError(f"{name}: cannot decode video (no decodable frames)")
    h, w = frame.shape[:2]
    if camera is not None and (w, h) != (camera.width, camera.height):
        cap.release()
        raise InputError(
            f"{name}: frame size {w}x{h} differs from the camera's image size {camera.width}x{camera.height}"
        )
    info = VideoInfo(path.name, sha, float(fps), (w, h), n_claimed)

    def frames() -> Iterator[np.ndarray]:
        nonlocal frame, ok
        gray = None
        try:
            while ok:
                if color:
                    yield frame
                else:
                    if gray is None:
                        gray = np.empty((h, w), dtype=np.uint8)
                    cv2.cvtColor(frame, cv2.COLOR_BGR2GRAY, dst=gray)
                    yield gray
                info.frames_decoded += 1
                ok, frame = cap.read(frame if not color else None)
        finally:
            cap.release()
        if n_claimed > 0 and info.frames_decoded < n_claimed - 1:
            warnings.warn(
                f"{name}: decoded {info.frames_decoded} of the {n_claimed} frames the file claims "
                "(truncated or corrupt?)",
                stacklevel=2,
            )

    return info, frames()


@dataclass
class TagDetections:
    """Every tag of a layout in every frame of a video (the raw measurements).

    Attributes:
        tag_ids: (T,) the ids, in the layout's order.
        corners: (F, T, 4, 2) corners of each tag's black square, undistorted pixels (OpenCV's
            convention and corner order), NaN where the tag was not found.
        detected: (F, T) bool.
        edge_rms_px, contrast, side_px: (F, T) the edge fits' figures (:class:`~robosuite_push.
            vision.corners.EdgeFit`), NaN where not found.
        code_errors: (F, T) wrong cells when reading the code (-1 where not found).
        times: (F,) seconds from the first frame (``i / fps``); fps: frames per second.
        video_name, video_sha256: the video's file name and checksum.
        camera: the intrinsics the detection used.
        layout: the box layout (its tags are the ids looked for).
        stats: how tags were found (``track``/``predict``/``window``/``frame`` counts, searches)
            and timings in seconds (``decode_s``, ``detect_s``).
    """

    tag_ids: tuple[int, ...]
    corners: np.ndarray
    detected: np.ndarray
    edge_rms_px: np.ndarray
    contrast: np.ndarray
    side_px: np.ndarray
    code_errors: np.ndarray
    times: np.ndarray
    fps: float
    video_name: str
    video_sha256: str
    camera: CameraIntrinsics
    layout: BoxLayout
    stats: dict = field(default_factory=dict)

    @property
    def n_frames(self) -> int:
        return int(self.detected.shape[0])

    def index(self, tag_id: int) -> int:
        return self.tag_ids.index(int(tag_id))

    def counts(self) -> dict[int, int]:
        """Frames each tag was found in."""
        return {t: int(self.detected[:, k].sum()) for k, t in enumerate(self.tag_ids)}


def detect_tags(
    video_path: str | Path,
    camera: CameraIntrinsics,
    layout: BoxLayout,
    progress: Callable[[int], None] | None = None,
) -> TagDetections:
    """Find every tag of ``layout`` in every frame of the video (:class:`MultiTagTracker`).

    Raises:
        InputError: a problem with the video (:func:`read_frames`), or none of the layout's tags
            found in any frame.
    """
    info, frames = read_frames(video_path, camera)
    tracker = MultiTagTracker(layout.tag_ids, camera, layout)
    n_tags = len(layout.tag_ids)
    rows: list[dict[int, TagHit]] = []
    t_detect = 0.0
    start = time.perf_counter()
    for gray in frames:
        t0 = time.perf_counter()
        rows.append(tracker.find_all(gray))
        t_detect += time.perf_counter() - t0
        if progress is not None:
            progress(len(rows))
    total = time.perf_counter() - start
    n = len(rows)
    corners = np.full((n, n_tags, 4, 2), np.nan)
    detected = np.zeros((n, n_tags), dtype=bool)
    rms = np.full((n, n_tags), np.nan)
    contrast = np.full((n, n_tags), np.nan)
    side = np.full((n, n_tags), np.nan)
    code = np.full((n, n_tags), -1, dtype=np.int64)
    for i, row in enumerate(rows):
        for k, tag_id in enumerate(layout.tag_ids):
            hit = row.get(tag_id)
            if hit is None:
                continue
            corners[i, k] = hit.corners
            detected[i, k] = True
            rms[i, k] = hit.fit.edge_rms_px
            contrast[i, k] = hit.fit.contrast
            side[i, k] = hit.fit.side_px
            code[i, k] = hit.code_errors
    if not detected.any():
        ids = ", ".join(str(t) for t in layout.tag_ids)
        raise InputError(f"{video_path}: tag{'s' if n_tags > 1 else ''} {ids} never detected")
    stats = dict(tracker.stats)
    stats.update(detect_s=t_detect, decode_s=max(total - t_detect, 0.0))
    return TagDetections(
        tag_ids=tuple(layout.tag_ids), corners=corners, detected=detected, edge_rms_px=rms, contrast=contrast,
        side_px=side, code_errors=code, times=np.arange(n, dtype=float) / info.fps, fps=info.fps,
        video_name=info.name, video_sha256=info.sha256, camera=camera, layout=layout, stats=stats,
    )


# --------------------------------------------------------------------------- one tag


@dataclass
class TagTrack:
    """One tag's poses over a video.

    Attributes:
        camera_poses: (F, 4, 4) pose of the tag in the camera frame, ``T_c^{t_i}`` (OpenCV camera
            frame: x right, y down, z forward; tag frame: OpenCV's marker convention, see module
            docstring), translation in metres; all NaN in frames where the tag was not detected.
        detected: (F,) bool, whether the tag was detected in each frame.
        reprojection_error_px: (F,) RMS distance in pixels between the four detected corners and
            the corners reprojected from the pose; NaN where not detected.
        times: (F,) seconds from the first frame (``i / fps``).
        fps: frame rate in frames per second.
        video_name: the video's file name (no directory).
        video_sha256: hex SHA-256 of the video file.
        tag_id: the tag's id.
        tag_size_m: edge of the tag's black square in metres.
    """

    camera_poses: np.ndarray
    detected: np.ndarray
    reprojection_error_px: np.ndarray
    times: np.ndarray
    fps: float
    video_name: str
    video_sha256: str
    tag_id: int
    tag_size_m: float

    def __post_init__(self) -> None:
        self.camera_poses = np.asarray(self.camera_poses, dtype=float)
        self.detected = np.asarray(self.detected, dtype=bool)
        self.reprojection_error_px = np.asarray(self.reprojection_error_px, dtype=float)
        self.times = np.asarray(self.times, dtype=float)
        n = self.detected.shape[0] if self.detected.ndim == 1 else -1
        if (
            n < 0
            or self.camera_poses.shape != (n, 4, 4)
            or self.reprojection_error_px.shape != (n,)
            or self.times.shape != (n,)
        ):
            raise ValueError(
                "TagTrack: inconsistent shapes: camera_poses "
                f"{self.camera_poses.shape}, detected {self.detected.shape}, "
                f"reprojection_error_px {self.reprojection_error_px.shape}, times {self.times.shape}"
            )

    @property
    def n_frames(self) -> int:
        """Number of frames F."""
        return int(self.detected.shape[0])

    @property
    def n_detected(self) -> int:
        """Number of frames in which the tag was detected."""
        return int(np.count_nonzero(self.detected))


def consistent_choice(
    rotations: list[list[np.ndarray]], costs: list[list[float]], turn_per_frame_rad: float = np.radians(3.0)
) -> list[int]:
    """The most consistent sequence of candidate poses (Viterbi).

    ``rotations[i]``: the (3, 3) rotations of frame i's candidates (an empty list for a frame with
    none); ``costs[i]``: their misfits (χ²: sums of squared normalised residuals). The chosen
    sequence minimises the misfits plus ``(turn / (turn_per_frame_rad · frames apart))²`` for every
    turn between consecutive chosen poses: a square tag's mirror solution, tens of degrees away,
    is only taken when its corners fit much better, while a whole run of frames in which both fit
    alike follows the run's better-fitting side overall. Returns the chosen index per frame (0 for
    frames without candidates).
    """
    frames = [i for i, r in enumerate(rotations) if r]
    choice = [0] * len(rotations)
    if not frames:
        return choice
    acc = np.asarray(costs[frames[0]], dtype=float)
    back: list[np.ndarray] = []
    for prev, cur in zip(frames[:-1], frames[1:]):
        gap = max(cur - prev, 1)
        trans = np.array(
            [[(_angle(a, b) / (turn_per_frame_rad * gap)) ** 2 for a in rotations[prev]] for b in rotations[cur]]
        )  # (n_cur, n_prev)
        total = trans + acc[None, :]
        back.append(np.argmin(total, axis=1))
        acc = total.min(axis=1) + np.asarray(costs[cur], dtype=float)
    k = int(np.argmin(acc))
    choice[frames[-1]] = k
    for idx in range(len(frames) - 2, -1, -1):
        k = int(back[idx][k])
        choice[frames[idx]] = k
    return choice


def consistent_candidates(cands: list[list[tuple[np.ndarray, float]]], sigma_px: float = 0.1) -> list[int]:
    """For each frame's IPPE candidates ``[(T_c^t, rms px), ...]``, the index of the one in the most
    consistent sequence (:func:`consistent_choice`, misfits from the RMS errors over ``sigma_px``)."""
    rots = [[c[0][:3, :3] for c in cs] for cs in cands]
    costs = [[8.0 * (c[1] / sigma_px) ** 2 for c in cs] for cs in cands]
    return consistent_choice(rots, costs)


def track_from_detections(det: TagDetections, tag_id: int) -> TagTrack:
    """The poses of one tag from the detections: IPPE per frame, the solutions forming the most
    consistent sequence (:func:`consistent_candidates`)."""
    k = det.index(tag_id)
    size = det.layout.tag(tag_id).size
    K = det.camera.matrix
    idx = np.flatnonzero(det.detected[:, k])
    cands = [tag_pose_candidates(det.corners[i, k], size, K) for i in idx]
    choice = consistent_candidates(cands)
    poses = np.full((det.n_frames, 4, 4), np.nan)
    err = np.full(det.n_frames, np.nan)
    for i, c, j in zip(idx, cands, choice):
        poses[i] = c[j][0]
        err[i] = c[j][1]
    return TagTrack(
        camera_poses=poses, detected=det.detected[:, k].copy(), reprojection_error_px=err, times=det.times.copy(),
        fps=det.fps, video_name=det.video_name, video_sha256=det.video_sha256, tag_id=int(tag_id), tag_size_m=float(size),
    )


def detect_tag(
    video_path: str | Path, camera: CameraIntrinsics, tag_id: int | None = None
) -> TagTrack:
    """Detect tag ``tag_id`` (default ``camera.tag_id``) in every frame and estimate its pose.

    Other tag ids in view (e.g. on boxes in the background) are ignored. The frame rate is the
    camera file's ``fps`` if given, else the video's. Poses are ``T_c^{t_i}`` in metres, the tag
    frame in OpenCV's marker convention (see the module docstring); of IPPE's two solutions, the
    one consistent with the neighbouring frames.

    Raises:
        InputError: missing file, not a video / corrupt / no frames, frame size different from
            ``camera``'s image size, no frame rate, or the tag never detected.
    """
    if tag_id is None:
        tag_id = camera.tag_id
    layout = BoxLayout.single(int(tag_id), camera.tag_size_m, (3 * camera.tag_size_m,) * 3)
    det = detect_tags(video_path, camera, layout)
    return track_from_detections(det, int(tag_id))
