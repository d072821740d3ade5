"""Camera intrinsics and the tag description that goes with a video.

Three kinds of camera file are read (:func:`load_camera`, which tells them by their content): the
project's JSON (below), an OpenCV calibration file (``cv2.FileStorage`` YAML or XML with
``camera_matrix``, ``distortion_coefficients``, ``image_width``, ``image_height``) and a ROS
``camera_info`` YAML (``camera_matrix``/``distortion_coefficients`` maps with ``data`` lists as the
``camera_calibration`` package writes them, or a ``sensor_msgs/CameraInfo`` message with ``K``,
``D``, ``width``, ``height``; ROS 2's lower-case ``k``, ``d`` too). The last two carry no tag size
or id: those come from the caller (command-line options or the box layout). Lens distortion
(OpenCV's model, ``plumb_bob`` / ``rational_polynomial`` in ROS) is removed from every frame
before detection.

The project's camera file is a JSON object, e.g.::

    {"image_width": 640, "image_height": 480,
     "fx": 615.59, "fy": 615.92, "cx": 326.10, "cy": 242.59,
     "distortion": [0, 0, 0, 0, 0], "fps": 30.0,
     "tag_family": "tag36h11", "tag_size_m": 0.08, "tag_id": 0}

Required: ``image_width``, ``image_height``, ``fx``, ``fy``, ``cx``, ``cy`` (pixels) and
``tag_size_m`` (metres, the edge of the tag's black square). Optional: ``distortion`` (OpenCV
order ``k1, k2, p1, p2[, k3[, k4, k5, k6[, s1..s4[, tx, ty]]]]``, 4/5/8/12/14 numbers, default
zeros), ``fps`` (frames per second, default: the video's own), ``tag_family`` (only ``tag36h11``)
and ``tag_id`` (the id of the tag on the box's top face, default 0). Unknown keys are ignored.
"""

from __future__ import annotations

import json
import math
import numbers
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from robosuite_push.errors import InputError

SUPPORTED_TAG_FAMILIES = ("tag36h11",)
"""Tag families the detector can read."""

_DISTORTION_LENGTHS = (4, 5, 8, 12, 14)


def _is_number(value: Any) -> bool:
    """A finite real number (not a bool; an integer too large for a float is not)."""
    if not isinstance(value, numbers.Real) or isinstance(value, (bool, np.bool_)):
        return False
    try:
        return math.isfinite(value)
    except OverflowError:
        return False


def _is_integer(value: Any) -> bool:
    return _is_number(value) and float(value).is_integer()


@dataclass(frozen=True, eq=True)
class CameraIntrinsics:
    """Pinhole intrinsics of the camera that filmed the push, and the tag to look for.

    Attributes:
        width, height: image size in pixels.
        fx, fy: focal lengths in pixels.
        cx, cy: principal point in pixels (OpenCV convention: pixel centres at integers).
        distortion: OpenCV distortion coefficients, (4,), (5,), (8,), (12,) or (14,) float array,
            read-only; zeros for an undistorted image.
        fps: frame rate of the video in frames per second, or ``None`` to use the video's own.
        tag_family: AprilTag family (only ``"tag36h11"``).
        tag_size_m: edge of the tag's black square in metres.
        tag_id: id of the tag on the box's top face.

    ``distortion``, ``fps``, ``tag_family``, ``tag_size_m`` and ``tag_id`` are keyword-only;
    invalid values raise :class:`InputError`.
    """

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float
    distortion: np.ndarray = field(default_factory=lambda: np.zeros(5), kw_only=True)
    fps: float | None = field(default=None, kw_only=True)
    tag_family: str = field(default="tag36h11", kw_only=True)
    tag_size_m: float = field(kw_only=True)
    tag_id: int = field(default=0, kw_only=True)

    def __post_init__(self) -> None:
        # Normalise types, then check, so a hand-built instance obeys the same rules as a file.
        values = {
            "image_width": self.width,
            "image_height": self.height,
            "fx": self.fx,
            "fy": self.fy,
            "cx": self.cx,
            "cy": self.cy,
            "distortion": list(np.asarray(self.distortion, dtype=float).ravel())
            if _is_array_like(self.distortion)
            else self.distortion,
            "fps": self.fps,
            "tag_family": self.tag_family,
            "tag_size_m": self.tag_size_m,
            "tag_id": self.tag_id,
        }
        clean = _validate(values, "CameraIntrinsics")
        for name, value in clean.items():
            object.__setattr__(self, name, value)

    @property
    def matrix(self) -> np.ndarray:
        """The (3, 3) camera matrix ``K`` in pixels (a new array each call)."""
        return np.array(
            [[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]], dtype=float
        )

    @property
    def image_size(self) -> tuple[int, int]:
        """``(width, height)`` in pixels."""
        return (self.width, self.height)

    def to_dict(self) -> dict[str, Any]:
        """The camera file's JSON object (plain Python types; ``fps`` omitted when ``None``).

        Suitable for ``json.dump`` and for hdf5 attributes; :meth:`from_dict` reads it back.
        """
        out: dict[str, Any] = {
            "image_width": self.width,
            "image_height": self.height,
            "fx": self.fx,
            "fy": self.fy,
            "cx": self.cx,
            "cy": self.cy,
            "distortion": [float(v) for v in self.distortion],
        }
        if self.fps is not None:
            out["fps"] = self.fps
        out.update(tag_family=self.tag_family, tag_size_m=self.tag_size_m, tag_id=self.tag_id)
        return out

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], source: str = "camera") -> "CameraIntrinsics":
        """Build from the camera file's JSON object; problems raise :class:`InputError`
        whose message starts with ``source`` (e.g. the file name)."""
        if not isinstance(data, Mapping):
            raise InputError(f"{source}: expected a JSON object, got {type(data).__name__}")
        clean = _validate(dict(data), source)
        return cls(
            width=clean["width"],
            height=clean["height"],
            fx=clean["fx"],
            fy=clean["fy"],
            cx=clean["cx"],
            cy=clean["cy"],
            distortion=clean["distortion"],
            fps=clean["fps"],
            tag_family=clean["tag_family"],
            tag_size_m=clean["tag_size_m"],
            tag_id=clean["tag_id"],
        )

    # ndarray fields break the generated __eq__/__hash__; compare by value instead.
    def __eq__(self, other: object) -> bool:
        if not isinstance(other, CameraIntrinsics):
            return NotImplemented
        return self._key() == other._key()

    def __hash__(self) -> int:
        return hash(self._key())

    def _key(self) -> tuple:
        return (
            self.width,
            self.height,
            self.fx,
            self.fy,
            self.cx,
            self.cy,
            tuple(float(v) for v in self.distortion),
            self.fps,
            self.tag_family,
            self.tag_size_m,
            self.tag_id,
        )


def _is_array_like(value: Any) -> bool:
    return isinstance(value, (list, tuple, np.ndarray))


def _validate(data: dict[str, Any], source: str) -> dict[str, Any]:
    """Check a camera-file object; return the dataclass field values. Raises InputError."""
    for key in ("fx", "fy", "cx", "cy", "image_width", "image_height", "tag_size_m"):
        if key not in data or data[key] is None:
            raise InputError(f"{source}: missing field '{key}'")
        if not _is_number(data[key]):
            raise InputError(f"{source}: field '{key}' must be a finite number, got {data[key]!r}")
    for key in ("image_width", "image_height"):
        if not _is_integer(data[key]) or data[key] <= 0:
            raise InputError(f"{source}: field '{key}' must be a positive integer, got {data[key]!r}")
    for key in ("fx", "fy", "tag_size_m"):
        if data[key] <= 0:
            raise InputError(f"{source}: field '{key}' must be > 0, got {data[key]!r}")

    distortion = data.get("distortion")
    if distortion is None:
        dist = np.zeros(5)
    else:
        if not _is_array_like(distortion):
            raise InputError(f"{source}: field 'distortion' must be a list of numbers")
        items = list(np.asarray(distortion, dtype=object).ravel())
        if not all(_is_number(v) for v in items):
            raise InputError(f"{source}: field 'distortion' must contain only finite numbers")
        if len(items) not in _DISTORTION_LENGTHS:
            raise InputError(
                f"{source}: field 'distortion' must have 4, 5, 8, 12 or 14 values, got {len(items)}"
            )
        dist = np.array(items, dtype=float)
    dist.setflags(write=False)

    fps = data.get("fps")
    if fps is not None:
        if not _is_number(fps) or fps <= 0:
            raise InputError(f"{source}: field 'fps' must be a number > 0, got {fps!r}")
        fps = float(fps)

    family = data.get("tag_family", "tag36h11")
    if family is None:
        family = "tag36h11"
    if not isinstance(family, str) or family not in SUPPORTED_TAG_FAMILIES:
        raise InputError(
            f"{source}: tag_family {family!r} not supported (only {', '.join(SUPPORTED_TAG_FAMILIES)})"
        )

    tag_id = data.get("tag_id", 0)
    if tag_id is None:
        tag_id = 0
    if not _is_integer(tag_id) or tag_id < 0:
        raise InputError(f"{source}: field 'tag_id' must be a non-negative integer, got {tag_id!r}")

    return {
        "width": int(data["image_width"]),
        "height": int(data["image_height"]),
        "fx": float(data["fx"]),
        "fy": float(data["fy"]),
        "cx": float(data["cx"]),
        "cy": float(data["cy"]),
        "distortion": dist,
        "fps": fps,
        "tag_family": family,
        "tag_size_m": float(data["tag_size_m"]),
        "tag_id": int(tag_id),
    }


def load_camera(
    path: str | Path,
    *,
    tag_size_m: float | None = None,
    tag_id: int | None = None,
    fps: float | None = None,
    default_tag_size_m: float | None = None,
    default_tag_id: int | None = None,
) -> CameraIntrinsics:
    """Read a camera file: the project's JSON (module docstring), an OpenCV calibration file
    (``cv2.FileStorage`` YAML or XML with ``camera_matrix`` and ``distortion_coefficients``, as
    OpenCV's calibration samples write) or a ROS ``camera_info`` YAML (the ``camera_calibration``
    package's file with ``camera_matrix: {rows, cols, data}``, or a ``sensor_msgs/CameraInfo``
    message with ``K``/``k``, ``D``/``d``, ``width``, ``height``). The format is told by the content.

    ``tag_size_m``, ``tag_id`` and ``fps`` override the file's values; ``default_tag_size_m`` and
    ``default_tag_id`` are used when the file has none (OpenCV and ROS files never do; the
    project's JSON must give ``tag_size_m`` itself, only its ``tag_id`` defaults). Every
    problem (missing file, unreadable, missing or invalid field, e.g. a non-positive focal length,
    a skewed camera matrix, a fisheye model) raises :class:`InputError` with a one-line message
    naming the file.
    """
    path = Path(path)
    name = str(path)
    if not path.exists():
        raise InputError(f"{name}: file not found")
    if not path.is_file():
        raise InputError(f"{name}: not a file")
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise InputError(f"{name}: cannot read ({exc.strerror or exc})") from None
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError:
        kind = "JSON" if path.suffix.lower() == ".json" else "camera"
        raise InputError(f"{name}: not a {kind} file (not UTF-8 text)") from None
    stripped = text.lstrip("\ufeff \t\r\n")
    is_json = path.suffix.lower() == ".json" or stripped.startswith(("{", "["))
    if not stripped and not is_json:
        raise InputError(f"{name}: empty file")
    if is_json:
        try:
            data = json.loads(text)
        except json.JSONDecodeError as exc:
            raise InputError(f"{name}: not valid JSON (line {exc.lineno}: {exc.msg})") from None
        except RecursionError:
            raise InputError(f"{name}: not valid JSON (nested too deeply)") from None
        if not isinstance(data, Mapping):
            raise InputError(f"{name}: expected a JSON object, got {type(data).__name__}")
        data = dict(data)
        defaults = {"tag_id": default_tag_id}  # the project's JSON must give its tag size itself
    else:
        data = _read_calibration(stripped, name)
        defaults = {"tag_size_m": default_tag_size_m, "tag_id": default_tag_id}
    for key, value in (("tag_size_m", tag_size_m), ("tag_id", tag_id)):
        if value is not None:
            data[key] = value
        elif data.get(key) is None and defaults.get(key) is not None:
            data[key] = defaults[key]
    if fps is not None:
        data["fps"] = fps
    if not is_json and data.get("tag_size_m") is None:
        raise InputError(f"{name}: no tag size (the file has none: give the tag size, e.g. --tag-size, or a layout)")
    return CameraIntrinsics.from_dict(data, source=name)


def _fs_values(node) -> list[float] | None:
    """Numbers of a FileStorage node: an ``opencv-matrix``, a ``{rows, cols, data}`` map or a list."""
    if node is None or node.empty():
        return None
    if node.isMap():
        if "dt" in node.keys():  # an opencv-matrix
            import cv2

            try:
                mat = node.mat()
            except cv2.error:
                return None
            return None if mat is None else [float(v) for v in np.asarray(mat, dtype=float).ravel()]
        data = node.getNode("data")
        return _fs_values(data) if not data.empty() else None
    if node.isSeq():
        out = []
        for i in range(node.size()):
            item = node.at(i)
            if not (item.isReal() or item.isInt()):
                return None
            out.append(float(item.real()))
        return out
    if node.isReal() or node.isInt():
        return [float(node.real())]
    return None


def _read_calibration(text: str, name: str) -> dict[str, Any]:
    """The camera fields of an OpenCV calibration file or a ROS camera_info YAML."""
    import cv2

    if text.startswith("<"):
        content = text
    else:
        lines = text.splitlines()
        if lines and lines[0].startswith("%YAML"):
            lines = lines[1:]
        # first YAML document only (``rostopic echo`` ends each message with ``---``)
        docs, cur = [], []
        for line in lines:
            if line.strip() in ("---", "...") or line.startswith("--- "):
                docs.append(cur)
                cur = []
            else:
                cur.append(line)
        docs.append(cur)
        body = next((d for d in docs if any(x.strip() and not x.lstrip().startswith("#") for x in d)), [])
        content = "%YAML:1.0\n---\n" + "\n".join(body) + "\n"
    level = cv2.getLogLevel()
    cv2.setLogLevel(0)
    try:
        fs = cv2.FileStorage(content, cv2.FILE_STORAGE_READ | cv2.FILE_STORAGE_MEMORY)
    except (cv2.error, SystemError) as exc:
        detail = str(exc.__cause__ or exc).strip().splitlines()[-1]
        detail = detail.split("in function", 1)[-1].strip(" '")
        raise InputError(f"{name}: not a camera file (neither JSON nor a readable OpenCV/ROS calibration "
                         f"YAML/XML: {detail})") from None
    finally:
        cv2.setLogLevel(level)
    try:
        return _read_storage(fs, name)
    except (cv2.error, SystemError):  # damaged content that FileStorage opened but cannot read
        raise InputError(f"{name}: not a readable calibration file (damaged OpenCV/ROS YAML or XML)") from None
    finally:
        fs.release()


def _read_storage(fs, name: str) -> dict[str, Any]:
    """The camera fields of an opened ``cv2.FileStorage``."""
    if not fs.isOpened():
        raise InputError(f"{name}: not a camera file (neither JSON nor an OpenCV/ROS calibration YAML/XML)")
    root = fs.root()
    keys = set(root.keys()) if root.isMap() else set()

    def node(*names):
        for n in names:
            if n in keys:
                return fs.getNode(n)
        return None

    k_node = node("camera_matrix", "cameraMatrix", "K", "k", "intrinsic_matrix")
    if k_node is None:
        raise InputError(f"{name}: no camera matrix (expected 'camera_matrix', or 'K' in a ROS camera_info)")
    k = _fs_values(k_node)
    if k is None or len(k) != 9 or not all(math.isfinite(v) for v in k):
        raise InputError(f"{name}: the camera matrix must be 3x3 numbers")
    k = np.array(k).reshape(3, 3)
    if abs(k[0, 1]) > 1e-9 * max(abs(k[0, 0]), 1.0):
        raise InputError(f"{name}: skewed camera matrix (K[0][1] = {k[0, 1]:g}) not supported")
    if not np.allclose(k[2], [0.0, 0.0, 1.0]) or k[1, 0] != 0:
        raise InputError(f"{name}: not a camera matrix (its last row must be 0 0 1)")
    model_node = node("distortion_model")
    model = model_node.string() if model_node is not None else ""
    if model and model not in ("plumb_bob", "rational_polynomial", "radtan", "none", ""):
        raise InputError(f"{name}: distortion model {model!r} not supported (plumb_bob, rational_polynomial)")
    d_node = node("distortion_coefficients", "distCoeffs", "dist_coeffs", "D", "d")
    dist = _fs_values(d_node) if d_node is not None else []
    if dist is None:
        raise InputError(f"{name}: the distortion coefficients must be a list of numbers")
    if len(dist) == 0:
        dist = [0.0] * 5
    w_node, h_node = node("image_width", "width"), node("image_height", "height")
    if w_node is None or h_node is None:
        raise InputError(f"{name}: missing the image size ('image_width'/'image_height' or 'width'/'height')")
    data: dict[str, Any] = {
        "image_width": w_node.real(),
        "image_height": h_node.real(),
        "fx": float(k[0, 0]),
        "fy": float(k[1, 1]),
        "cx": float(k[0, 2]),
        "cy": float(k[1, 2]),
        "distortion": dist,
    }
    for key in ("fps", "tag_size_m", "tag_id"):
        n = node(key)
        if n is not None and (n.isReal() or n.isInt()):
            data[key] = n.real()
    return data
