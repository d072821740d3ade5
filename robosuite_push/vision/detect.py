"""Detect the box's top-face AprilTag in every frame of a video and estimate its pose.

Detector: OpenCV's ``cv2.aruco.ArucoDetector`` with ``DICT_APRILTAG_36h11`` and
``CORNER_REFINE_APRILTAG`` (AprilTag-style quad fitting; the most accurate of OpenCV's corner
methods against the AprilTag C library's reference poses). Pose: ``cv2.solvePnP`` with
``SOLVEPNP_IPPE_SQUARE``.

Speed: after the first detection, each frame is searched only in a window around the previous
frame's tag (with a margin of half the tag's size); the whole frame is searched again whenever the
tag is not found there. The window's origin is kept on the 8-pixel grid of the full image so the
AprilTag thresholding tiles (4 px) fall where they would on the full frame, so the corners are those
a full-frame search would give.

Tag frame (OpenCV's marker convention): origin at the centre of the black square, x to the right
and y up in the printed tag's image, z out of the printed face (toward whoever looks at it, i.e.
for a tag on the box's top face, up, away from the table). The AprilTag C library's frame differs by
a 180° turn about y: ``R_apriltag = R_opencv @ OPENCV_TO_APRILTAG``.
"""

from __future__ import annotations

import hashlib
import math
import os
import warnings
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
from scipy.spatial.transform import Rotation

from robosuite_push.errors import InputError
from robosuite_push.vision.camera import CameraIntrinsics

OPENCV_TO_APRILTAG = np.diag([-1.0, 1.0, -1.0])
"""Right-multiply an OpenCV-convention tag rotation by this to get the AprilTag library's."""

_ROI_GRID = 8  # window origin alignment, pixels (multiple of the AprilTag threshold tile, 4)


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


def make_detector() -> cv2.aruco.ArucoDetector:
    """The project's detector: tag36h11, AprilTag corner refinement, OpenCV defaults otherwise."""
    params = cv2.aruco.DetectorParameters()
    params.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_APRILTAG
    dictionary = cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_APRILTAG_36h11)
    return cv2.aruco.ArucoDetector(dictionary, params)


def tag_object_points(tag_size_m: float) -> np.ndarray:
    """(4, 3) corners of the black square in the tag frame, metres, in the order
    ``SOLVEPNP_IPPE_SQUARE`` and ``cv2.aruco`` use (top-left, top-right, bottom-right, bottom-left
    of the printed tag)."""
    h = tag_size_m / 2.0
    return np.array([[-h, h, 0.0], [h, h, 0.0], [h, -h, 0.0], [-h, -h, 0.0]], dtype=np.float64)


def file_sha256(path: str | Path) -> str:
    """Hex SHA-256 of a file's bytes."""
    with open(path, "rb") as fh:
        return hashlib.file_digest(fh, "sha256").hexdigest()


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
        return corners[hits[0]].reshape(4, 2)
    cands = np.stack([corners[k].reshape(4, 2) for k in hits])
    if prev_centre is not None:
        k = np.argmin(np.linalg.norm(cands.mean(axis=1) - prev_centre, axis=1))
    else:
        k = np.argmax([cv2.contourArea(c.astype(np.float32)) for c in cands])
    return cands[k]


class TagTracker:
    """Finds one tag's corners frame after frame, searching near the last detection first.

    Args:
        tag_id: the tag to find (others are ignored).

    ``find(gray)`` takes a (H, W) uint8 frame and returns the tag's (4, 2) corners in pixels
    (OpenCV's order) or None. A window around the previous frame's corners (with a margin of
    half the tag's size, its origin on the 8-pixel grid so AprilTag's thresholding tiles fall as
    on the whole frame) is searched first; the whole frame when that fails.
    """

    def __init__(self, tag_id: int) -> None:
        self.tag_id = int(tag_id)
        self.detector = make_detector()
        self.prev: np.ndarray | None = None

    def find(self, gray: np.ndarray) -> np.ndarray | None:
        prev, quad = self.prev, None
        h, w = gray.shape[:2]
        if prev is not None:
            lo, hi = prev.min(axis=0), prev.max(axis=0)
            margin = 0.5 * float((hi - lo).max()) + 8.0
            x0 = max(0, int((lo[0] - margin) // _ROI_GRID) * _ROI_GRID)
            y0 = max(0, int((lo[1] - margin) // _ROI_GRID) * _ROI_GRID)
            x1 = min(w, int(math.ceil(hi[0] + margin)))
            y1 = min(h, int(math.ceil(hi[1] + margin)))
            if x1 - x0 > 16 and y1 - y0 > 16:
                corners, ids, _ = self.detector.detectMarkers(gray[y0:y1, x0:x1])
                quad = _pick(corners, ids, self.tag_id, prev.mean(axis=0) - (x0, y0))
                if quad is not None:
                    quad = quad + np.array([x0, y0], dtype=quad.dtype)
        if quad is None:
            corners, ids, _ = self.detector.detectMarkers(gray)
            quad = _pick(corners, ids, self.tag_id, None if prev is None else prev.mean(axis=0))
        self.prev = quad
        return quad


def _open_video(path: Path) -> cv2.VideoCapture:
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


def detect_tag(
    video_path: str | Path, camera: CameraIntrinsics, tag_id: int | None = None
) -> TagTrack:
    """Detect tag ``tag_id`` (default ``camera.tag_id``) in every frame and estimate its pose.

    Other tag ids in view (e.g. on boxes in the background) are ignored. The frame rate is the
    camera file's ``fps`` if given, else the video's. Poses are ``T_c^{t_i}`` in metres, the tag
    frame in OpenCV's marker convention (see the module docstring).

    Raises:
        InputError: missing file, not a video / corrupt / no frames, frame size different from
            ``camera``'s image size, no frame rate, or the tag never detected.
    """
    path = Path(video_path)
    name = str(video_path)
    if tag_id is None:
        tag_id = camera.tag_id
    if not path.exists():
        raise InputError(f"{name}: file not found")
    if not path.is_file():
        raise InputError(f"{name}: not a file")
    try:
        sha = file_sha256(path)
    except OSError as exc:
        raise InputError(f"{name}: cannot read ({exc.strerror or exc})") from None

    cap = _open_video(path)
    try:
        if not cap.isOpened():
            raise InputError(f"{name}: cannot decode video (not a video file or corrupt)")
        fps = camera.fps
        video_fps = cap.get(cv2.CAP_PROP_FPS)
        video_fps = float(video_fps) if math.isfinite(video_fps) and video_fps > 0 else None
        if fps is None:
            fps = video_fps
        elif video_fps is not None and abs(video_fps - fps) > 0.01 * fps:
            warnings.warn(
                f"{name}: the video says {video_fps:g} frames/s, the camera file {fps:g}; "
                "using the camera file's",
                stacklevel=2,
            )
        if fps is None:
            raise InputError(f"{name}: no frame rate (neither the camera file nor the video gives one)")
        n_claimed = int(cap.get(cv2.CAP_PROP_FRAME_COUNT) or 0)

        ok, frame = cap.read()
        if not ok or frame is None:
            raise InputError(f"{name}: cannot decode video (no decodable frames)")
        h, w = frame.shape[:2]
        if (w, h) != (camera.width, camera.height):
            raise InputError(
                f"{name}: frame size {w}x{h} differs from the camera's image size "
                f"{camera.width}x{camera.height}"
            )

        tracker = TagTracker(tag_id)
        gray = np.empty((h, w), dtype=np.uint8)
        found: list[tuple[int, np.ndarray]] = []  # (frame index, (4, 2) corners)
        index = 0
        while ok:
            cv2.cvtColor(frame, cv2.COLOR_BGR2GRAY, dst=gray)
            quad = tracker.find(gray)
            if quad is not None:
                found.append((index, quad))
            index += 1
            ok, frame = cap.read(frame)
        n_frames = index
    finally:
        cap.release()

    if n_claimed > 0 and n_frames < n_claimed - 1:
        warnings.warn(
            f"{name}: decoded {n_frames} of the {n_claimed} frames the file claims "
            "(truncated or corrupt?)",
            stacklevel=2,
        )
    if not found:
        raise InputError(f"{name}: tag {tag_id} never detected")

    idx = np.array([i for i, _ in found], dtype=np.intp)
    image_pts = np.stack([q for _, q in found]).astype(np.float64)  # (n, 4, 2)
    obj = tag_object_points(camera.tag_size_m)
    K = camera.matrix
    dist = np.asarray(camera.distortion, dtype=np.float64)

    rvecs = np.empty((idx.size, 3))
    tvecs = np.empty((idx.size, 3))
    for k in range(idx.size):
        _, rvec, tvec = cv2.solvePnP(obj, image_pts[k], K, dist, flags=cv2.SOLVEPNP_IPPE_SQUARE)
        rvecs[k] = rvec.ravel()
        tvecs[k] = tvec.ravel()
    rot = Rotation.from_rotvec(rvecs).as_matrix()  # (n, 3, 3)

    # Reprojection error: transform the corners into the camera frame, project all at once.
    pts_cam = np.einsum("nij,kj->nki", rot, obj) + tvecs[:, None, :]  # (n, 4, 3)
    proj, _ = cv2.projectPoints(pts_cam.reshape(-1, 1, 3), np.zeros(3), np.zeros(3), K, dist)
    err = np.sqrt(np.mean(np.sum((proj.reshape(-1, 4, 2) - image_pts) ** 2, axis=2), axis=1))

    poses = np.full((n_frames, 4, 4), np.nan)
    poses[idx, :3, :3] = rot
    poses[idx, :3, 3] = tvecs
    poses[idx, 3] = (0.0, 0.0, 0.0, 1.0)
    detected = np.zeros(n_frames, dtype=bool)
    detected[idx] = True
    reproj = np.full(n_frames, np.nan)
    reproj[idx] = err

    return TagTrack(
        camera_poses=poses,
        detected=detected,
        reprojection_error_px=reproj,
        times=np.arange(n_frames, dtype=float) / fps,
        fps=float(fps),
        video_name=path.name,
        video_sha256=sha,
        tag_id=int(tag_id),
        tag_size_m=float(camera.tag_size_m),
    )
