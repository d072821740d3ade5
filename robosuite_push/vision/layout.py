"""Where the tags are on the box: the box layout.

A layout is the box's size and the tags printed on its faces, each a
:class:`~robosuite_push.config.TagPlacement` (id, face, size, offset, in-plane rotation) — the
same description PushBox renders (:func:`robosuite_push.env.push_box.tag_pose_in_box`), so a
scene's ``tags`` list is a layout. A layout file is a JSON object with ``box_size`` (three
lengths, metres) and ``tags`` (a list of placements)::

    {"box_size": [0.25, 0.16, 0.14],
     "tags": [{"tag_id": 0, "face": "+z", "size": 0.08},
              {"tag_id": 2, "face": "-y", "size": 0.08, "offset": [0.01, 0.0]}]}

A scene file (:meth:`~robosuite_push.config.SceneConfig.load`) is also a layout file: its other
fields are ignored here. Optional: ``tag_thickness_m`` (default 0), how far each printed face
stands proud of the box face (a PushBox tag plate is 0.2 mm thick).

Frames: the box frame is the scene's (origin at the box centre, axes along its edges, z up for a
box resting on the table); a tag's frame is OpenCV's marker convention (origin at the centre of
the black square, x right and y up in the printed tag, z out of the face).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable, Mapping

import numpy as np
from scipy.spatial.transform import Rotation

from robosuite_push.config import FACE_FRAMES, FACES, SceneConfig, TagPlacement
from robosuite_push.errors import InputError

_LAYOUT_KEYS = {"box_size", "tags", "tag_thickness_m"}


def tag_object_points(tag_size_m: float) -> np.ndarray:
    """(4, 3) corners of the black square in the tag frame, metres, in the order
    ``SOLVEPNP_IPPE_SQUARE`` and ``cv2.aruco`` use (top-left, top-right, bottom-right, bottom-left
    of the printed tag)."""
    h = tag_size_m / 2.0
    return np.array([[-h, h, 0.0], [h, h, 0.0], [h, -h, 0.0], [-h, -h, 0.0]], dtype=np.float64)


@dataclass(frozen=True)
class BoxLayout:
    """The box and its tags.

    Attributes:
        box_size: (3,) full extents of the box along its x, y, z axes, metres.
        tags: the tags on the box (distinct ids).
        tag_thickness_m: height of each printed tag above its face, metres.

    Invalid layouts (no tags, repeated ids, a tag that does not fit on its face, a non-positive
    size) raise :class:`InputError`; an unknown face is refused by ``TagPlacement`` itself.
    """

    box_size: tuple[float, float, float]
    tags: tuple[TagPlacement, ...]
    tag_thickness_m: float = 0.0
    _poses: dict = field(default_factory=dict, init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        size = tuple(float(s) for s in self.box_size)
        if len(size) != 3 or not all(np.isfinite(size)) or min(size) <= 0:
            raise InputError(f"layout: box_size must be three positive lengths, got {list(self.box_size)}")
        object.__setattr__(self, "box_size", size)
        tags = tuple(self.tags)
        if not tags:
            raise InputError("layout: no tags")
        ids = [t.tag_id for t in tags]
        repeated = sorted({i for i in ids if ids.count(i) > 1})
        if repeated:
            raise InputError(f"layout: tag id {repeated[0]} appears more than once")
        if not (np.isfinite(self.tag_thickness_m) and 0 <= self.tag_thickness_m < 0.01):
            raise InputError(f"layout: tag_thickness_m must be in [0, 0.01) m, got {self.tag_thickness_m}")
        for tag in tags:
            if tag.face not in FACES:  # TagPlacement checks too; kept for hand-made objects
                raise InputError(f"layout: tag {tag.tag_id}: unknown face {tag.face!r} (one of {', '.join(FACES)})")
            _check_fits(tag, size)
        object.__setattr__(self, "tags", tags)

    @property
    def tag_ids(self) -> tuple[int, ...]:
        return tuple(t.tag_id for t in self.tags)

    def tag(self, tag_id: int) -> TagPlacement:
        for t in self.tags:
            if t.tag_id == tag_id:
                return t
        raise KeyError(tag_id)

    def tag_pose(self, tag_id: int) -> np.ndarray:
        """(4, 4) pose of tag ``tag_id``'s frame in the box frame, ``T_box^tag`` (metres)."""
        if tag_id not in self._poses:
            tag = self.tag(tag_id)
            frame = FACE_FRAMES[tag.face]
            half = 0.5 * np.asarray(self.box_size)
            normal = frame[:, 2]
            depth = float(np.abs(normal) @ half) + self.tag_thickness_m
            out = np.eye(4)
            out[:3, 3] = normal * depth + frame[:, 0] * tag.offset[0] + frame[:, 1] * tag.offset[1]
            out[:3, :3] = frame @ Rotation.from_euler("z", tag.rotation_deg, degrees=True).as_matrix()
            out.setflags(write=False)
            self._poses[tag_id] = out
        return self._poses[tag_id]

    def tag_corners(self, tag_id: int) -> np.ndarray:
        """(4, 3) corners of tag ``tag_id``'s black square in the box frame, metres (OpenCV's order)."""
        pose = self.tag_pose(tag_id)
        return tag_object_points(self.tag(tag_id).size) @ pose[:3, :3].T + pose[:3, 3]

    def box_corners(self) -> np.ndarray:
        """(8, 3) corners of the box in the box frame, metres (bit k of the index: sign of axis k)."""
        half = 0.5 * np.asarray(self.box_size)
        signs = np.array([[(i >> k) & 1 for k in range(3)] for i in range(8)]) * 2.0 - 1.0
        return signs * half

    def to_dict(self) -> dict[str, Any]:
        return {
            "box_size": list(self.box_size),
            "tags": [
                {"tag_id": t.tag_id, "face": t.face, "size": t.size, "offset": list(t.offset), "rotation_deg": t.rotation_deg}
                for t in self.tags
            ],
            "tag_thickness_m": self.tag_thickness_m,
        }

    @classmethod
    def from_scene(cls, scene: SceneConfig, tag_thickness_m: float = 0.0) -> "BoxLayout":
        """The layout of a scene's box (its size and tags)."""
        return cls(tuple(scene.box_size), tuple(scene.tags), tag_thickness_m)

    @classmethod
    def single(cls, tag_id: int, tag_size_m: float, box_size: Iterable[float]) -> "BoxLayout":
        """One tag centred on the top face of a box of ``box_size``."""
        return cls(tuple(box_size), (TagPlacement(tag_id=int(tag_id), face="+z", size=float(tag_size_m)),))

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], source: str = "layout", box_size=None) -> "BoxLayout":
        """From a layout file's object (or a scene file's); ``box_size`` is used when the file has none."""
        if not isinstance(data, Mapping):
            raise InputError(f"{source}: expected a JSON object")
        scene_keys = {f for f in SceneConfig.__dataclass_fields__}
        unknown = set(data) - _LAYOUT_KEYS - scene_keys
        if unknown:
            raise InputError(f"{source}: unknown layout field(s) {', '.join(_name(k) for k in sorted(map(str, unknown)))}")
        size = data.get("box_size", box_size)
        if size is None:
            raise InputError(f"{source}: missing field 'box_size'")
        tags_data = data.get("tags")
        if not isinstance(tags_data, list) or not tags_data:
            raise InputError(f"{source}: field 'tags' must be a non-empty list of tag placements")
        tags = []
        try:
            for k, t in enumerate(tags_data):
                if not isinstance(t, Mapping):
                    raise InputError(f"tags[{k}]: expected an object")
                extra = set(t) - set(TagPlacement.__dataclass_fields__)
                if extra:
                    raise InputError(f"tags[{k}]: unknown field(s) {', '.join(_name(x) for x in sorted(map(str, extra)))}")
                fields = {key: tuple(v) if isinstance(v, list) else v for key, v in t.items()}
                if "tag_id" in fields and (isinstance(fields["tag_id"], bool) or not isinstance(fields["tag_id"], int)
                                           or fields["tag_id"] < 0):
                    raise InputError(f"tags[{k}]: tag_id must be a non-negative integer, got {fields['tag_id']!r}")
                if "offset" in fields and (not isinstance(fields["offset"], tuple) or len(fields["offset"]) != 2):
                    raise InputError(f"tags[{k}]: offset must be two numbers")
                tags.append(TagPlacement(**fields))
            if isinstance(size, (int, float)) or not hasattr(size, "__len__"):
                raise InputError(f"box_size must be three positive lengths, got {size!r}")
            return cls(tuple(float(s) for s in size), tuple(tags), float(data.get("tag_thickness_m", 0.0)))
        except InputError as err:
            msg = str(err)
            msg = msg[len("layout: "):] if msg.startswith("layout: ") else msg
            raise InputError(f"{source}: {msg}") from None
        except (TypeError, ValueError, OverflowError) as err:
            raise InputError(f"{source}: invalid layout ({_one_line(err)})") from None


def _name(key: str) -> str:
    """A field name for a one-line message (``repr`` if it holds anything but plain characters)."""
    return key if key.isprintable() and key.strip() == key and key else repr(key)


def _one_line(err: BaseException) -> str:
    return " ".join(str(err).split())[:200]


def _check_fits(tag: TagPlacement, box_size: tuple[float, float, float]) -> None:
    """The tag's black square must lie within its face."""
    frame = FACE_FRAMES[tag.face]
    half = 0.5 * np.asarray(box_size)
    u_half = float(np.abs(frame[:, 0]) @ half)
    v_half = float(np.abs(frame[:, 1]) @ half)
    corners = tag_object_points(tag.size)[:, :2] @ Rotation.from_euler("z", tag.rotation_deg, degrees=True).as_matrix()[:2, :2].T
    corners = corners + np.asarray(tag.offset, dtype=float)
    if np.any(np.abs(corners[:, 0]) > u_half + 1e-9) or np.any(np.abs(corners[:, 1]) > v_half + 1e-9):
        raise InputError(
            f"layout: tag {tag.tag_id} ({tag.size:g} m, offset {list(tag.offset)}) does not fit on face "
            f"{tag.face} ({2 * u_half:g} x {2 * v_half:g} m)"
        )


def load_layout(path: str | Path, box_size=None) -> BoxLayout:
    """Read a layout file (or a scene file); problems raise :class:`InputError` naming the file."""
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: layout file not found")
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (json.JSONDecodeError, UnicodeDecodeError, RecursionError) as err:
        raise InputError(f"{path}: not valid JSON ({err.__class__.__name__})") from None
    except OSError as err:
        raise InputError(f"{path}: cannot read ({err.strerror or err})") from None
    return BoxLayout.from_dict(data, source=str(path), box_size=box_size)
