"""Configuration dataclasses shared by the env, the video stage and the search.

Everything is in SI units (metres, kilograms, newtons, seconds, radians) unless a field's name
says otherwise (``*_deg``). Every dataclass round-trips through ``to_dict`` / ``from_dict`` so
it can be stored as JSON in an hdf5 attribute or passed as ``robosuite.make`` kwargs.
"""

from __future__ import annotations

import dataclasses
import json
import math
import numbers
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from robosuite_push.errors import InputError

#: Box faces by outward normal in the box frame.
FACES = ("+x", "-x", "+y", "-y", "+z", "-z")

#: Rotation from a face's (u, v, outward normal) frame to the box frame, by face.
FACE_FRAMES = {
    "+z": np.array([[1, 0, 0], [0, 1, 0], [0, 0, 1]], dtype=float),
    "-z": np.array([[1, 0, 0], [0, -1, 0], [0, 0, -1]], dtype=float),
    "+x": np.array([[0, 0, 1], [1, 0, 0], [0, 1, 0]], dtype=float),
    "-x": np.array([[0, 0, -1], [-1, 0, 0], [0, 1, 0]], dtype=float),
    "+y": np.array([[-1, 0, 0], [0, 0, 1], [0, 1, 0]], dtype=float),
    "-y": np.array([[1, 0, 0], [0, 0, -1], [0, 1, 0]], dtype=float),
}


def _is_number(value: Any) -> bool:
    """A finite real number (not a bool, not a string; an int too large for a float is not)."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Real):
        return False
    try:
        return math.isfinite(float(value))
    except OverflowError:
        return False


def _is_integer(value: Any) -> bool:
    return isinstance(value, (numbers.Integral)) and not isinstance(value, (bool, np.bool_))


def _check_vector(name: str, value: Any, n: int, low: float | None = None, high: float | None = None,
                  strict: bool = True, what: str | None = None) -> None:
    """Raise :class:`InputError` unless ``value`` is ``n`` finite numbers (each ``> low`` (or ``>=``
    unless ``strict``) and ``<= high``)."""
    ok = (isinstance(value, (tuple, list, np.ndarray)) and len(value) == n
          and all(_is_number(v) for v in value))
    if ok and low is not None:
        ok = all(v > low if strict else v >= low for v in value)
    if ok and high is not None:
        ok = all(v <= high for v in value)
    if not ok:
        shown = list(value) if isinstance(value, (tuple, np.ndarray)) else value
        raise InputError(f"{name} must be {what or f'{n} finite numbers'}, got {shown!r}")


@dataclass(frozen=True)
class TagPlacement:
    """One AprilTag printed on a face of the box.

    Attributes:
        tag_id: tag36h11 id.
        face: the face it is on, by outward normal in the box frame (one of :data:`FACES`).
        size: edge of the tag's black square, metres.
        offset: (2,) tag centre relative to the face centre, metres, in the face's (u, v) axes
            (the tag's own x and y axes when ``rotation_deg`` is 0).
        rotation_deg: in-plane rotation of the tag about the face normal, degrees.
    """

    tag_id: int = 0
    face: str = "+z"
    size: float = 0.08
    offset: tuple[float, float] = (0.0, 0.0)
    rotation_deg: float = 0.0

    def __post_init__(self) -> None:
        if not _is_integer(self.tag_id) or self.tag_id < 0:
            raise InputError(f"tag {self.tag_id!r}: tag_id must be a non-negative integer")
        if not isinstance(self.face, str) or self.face not in FACES:
            raise InputError(f"tag {self.tag_id}: unknown face {self.face!r} (one of {', '.join(FACES)})")
        if not _is_number(self.size) or not self.size > 0:
            raise InputError(f"tag {self.tag_id}: tag size must be a positive number, got {self.size!r}")
        _check_vector(f"tag {self.tag_id}: offset", self.offset, 2)
        if not _is_number(self.rotation_deg):
            raise InputError(f"tag {self.tag_id}: rotation_deg must be a finite number, got {self.rotation_deg!r}")


@dataclass(frozen=True)
class SceneConfig:
    """The physical scene: table and box. Nominal values; the execution env perturbs them.

    Attributes:
        box_size: (3,) full extents of the box along its x, y, z axes, metres.
        box_mass: kilograms.
        box_friction: (3,) MuJoCo friction of the box geom (sliding, torsional, rolling).
        table_friction: (3,) MuJoCo friction of the table top.
        table_full_size: (3,) table extents, metres.
        table_offset: (3,) world position of the table top's centre, metres.
        box_rgba: colour of the box's visual geom.
        tags: the tags printed on the box.
    """

    box_size: tuple[float, float, float] = (0.12, 0.12, 0.10)
    box_mass: float = 0.5
    box_friction: tuple[float, float, float] = (0.5, 0.005, 0.0001)
    table_friction: tuple[float, float, float] = (0.5, 0.005, 0.0001)
    table_full_size: tuple[float, float, float] = (1.0, 1.2, 0.05)
    table_offset: tuple[float, float, float] = (0.0, 0.0, 0.8)
    box_rgba: tuple[float, float, float, float] = (0.25, 0.7, 0.3, 1.0)
    tags: tuple[TagPlacement, ...] = (TagPlacement(),)

    def __post_init__(self) -> None:
        _check_vector("scene: box_size", self.box_size, 3, low=0.0, what="three positive lengths")
        if not _is_number(self.box_mass) or not self.box_mass > 0:
            raise InputError(f"scene: box_mass must be a positive number, got {self.box_mass!r}")
        for name in ("box_friction", "table_friction"):
            _check_vector(f"scene: {name}", getattr(self, name), 3, low=0.0, strict=False,
                          what="three non-negative numbers")
        _check_vector("scene: table_full_size", self.table_full_size, 3, low=0.0, what="three positive lengths")
        _check_vector("scene: table_offset", self.table_offset, 3)
        _check_vector("scene: box_rgba", self.box_rgba, 4, low=0.0, high=1.0, strict=False,
                      what="four numbers in [0, 1]")
        if not isinstance(self.tags, (tuple, list)) or not all(isinstance(t, TagPlacement) for t in self.tags):
            raise InputError(f"scene: tags must be a list of tag placements, got {self.tags!r}")
        object.__setattr__(self, "tags", tuple(self.tags))

    @property
    def table_top_z(self) -> float:
        """Height of the table's top surface in the world frame, metres."""
        return float(self.table_offset[2])

    def box_rest_z(self) -> float:
        """World z of the box centre when it rests on the table, metres."""
        return self.table_top_z + 0.5 * float(self.box_size[2])

    def to_dict(self) -> dict[str, Any]:
        return json.loads(json.dumps(dataclasses.asdict(self)))

    @classmethod
    def from_dict(cls, data: dict[str, Any], source: str = "scene") -> "SceneConfig":
        """From a scene file's JSON object; any problem raises :class:`InputError` starting with ``source``."""
        if not isinstance(data, Mapping):
            raise InputError(f"{source}: expected a JSON object, got {type(data).__name__}")
        known = {f.name for f in dataclasses.fields(cls)}
        unknown = set(data) - known
        if unknown:
            raise InputError(f"{source}: unknown scene field(s) {', '.join(map(repr, sorted(unknown)))}")
        tag_fields = {f.name for f in dataclasses.fields(TagPlacement)}
        kwargs: dict[str, Any] = {}
        try:
            for key, value in data.items():
                if key == "tags":
                    if not isinstance(value, list):
                        raise InputError(f"tags must be a list of tag placements, got {value!r}")
                    tags = []
                    for k, t in enumerate(value):
                        if not isinstance(t, Mapping):
                            raise InputError(f"tags[{k}]: expected an object, got {t!r}")
                        extra = set(t) - tag_fields
                        if extra:
                            raise InputError(f"tags[{k}]: unknown field(s) {', '.join(map(repr, sorted(extra)))}")
                        tags.append(TagPlacement(**_tuple_fields(t)))
                    kwargs[key] = tuple(tags)
                elif isinstance(value, list):
                    # numbers become floats; anything else is left for __post_init__ to refuse
                    kwargs[key] = tuple(float(v) if _is_number(v) else v for v in value)
                else:
                    kwargs[key] = value
            return cls(**kwargs)
        except InputError as err:
            message = " ".join(str(err).split())
            raise InputError(f"{source}: {message.removeprefix('scene: ')}") from None
        except (TypeError, ValueError, OverflowError) as err:
            raise InputError(f"{source}: invalid scene ({' '.join(str(err).split())})") from None

    @classmethod
    def load(cls, path: str | Path) -> "SceneConfig":
        """Read a scene JSON file (the fields of this class; any may be omitted)."""
        path = Path(path)
        if not path.is_file():
            raise InputError(f"{path}: scene file not found")
        try:
            data = json.loads(path.read_text())
        except (json.JSONDecodeError, UnicodeDecodeError, RecursionError) as err:
            raise InputError(f"{path}: not valid JSON ({err.__class__.__name__})") from None
        except OSError as err:
            raise InputError(f"{path}: cannot read ({err.strerror})") from None
        if not isinstance(data, dict):
            raise InputError(f"{path}: expected a JSON object")
        return cls.from_dict(data, source=str(path))


def _tuple_fields(data: Mapping[str, Any]) -> dict[str, Any]:
    return {k: tuple(v) if isinstance(v, list) else v for k, v in data.items()}


@dataclass(frozen=True)
class GapConfig:
    """The sim-to-real gap: how the execution env's dynamics differ from the search env's.

    Each listed quantity is multiplied by a factor drawn once per run, uniformly from
    ``[1 - ratio, 1 + ratio]`` (each friction coefficient of each geom independently),
    by robosuite's ``DynamicsModder``.

    Attributes:
        mass_ratio: relative perturbation of the box mass.
        friction_ratio: relative perturbation of the box's and the table's friction.
    """

    mass_ratio: float = 0.3
    friction_ratio: float = 0.3

    @classmethod
    def named(cls, name: str) -> "GapConfig | None":
        """``"default"`` (±30 %), ``"strong"`` (±50 %) or ``"none"`` (no gap, for debugging)."""
        presets = {"default": cls(), "strong": cls(0.5, 0.5), "none": None}
        if name not in presets:
            raise InputError(f"--gap: unknown gap {name!r} (one of {', '.join(presets)})")
        return presets[name]


def as_array(values: Any, shape: tuple[int, ...]) -> np.ndarray:
    """``values`` as a float64 array of exactly ``shape`` (raises ValueError otherwise)."""
    arr = np.asarray(values, dtype=np.float64)
    if arr.shape != shape:
        raise ValueError(f"expected shape {shape}, got {arr.shape}")
    return arr


