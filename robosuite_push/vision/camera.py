"""Camera intrinsics and the tag description that goes with a video.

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
    return (
        isinstance(value, numbers.Real)
        and not isinstance(value, (bool, np.bool_))
        and math.isfinite(value)
    )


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


def load_camera(path: str | Path) -> CameraIntrinsics:
    """Read the project's camera JSON file (format in this module's docstring).

    Every problem (missing file, not JSON, not an object, missing or invalid field) raises
    :class:`InputError` with a one-line message naming the file.
    """
    path = Path(path)
    name = str(path)
    if not path.exists():
        raise InputError(f"{name}: file not found")
    if not path.is_file():
        raise InputError(f"{name}: not a file")
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError:
        raise InputError(f"{name}: not a JSON file (not UTF-8 text)") from None
    except OSError as exc:
        raise InputError(f"{name}: cannot read ({exc.strerror or exc})") from None
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise InputError(f"{name}: not valid JSON (line {exc.lineno}: {exc.msg})") from None
    return CameraIntrinsics.from_dict(data, source=name)
