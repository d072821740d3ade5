"""Configuration dataclasses shared by the env, the video stage and the search.

Everything is in SI units (metres, kilograms, newtons, seconds, radians) unless a field's name
says otherwise (``*_deg``). Every dataclass round-trips through ``to_dict`` / ``from_dict`` so
it can be stored as JSON in an hdf5 attribute or passed as ``robosuite.make`` kwargs.
"""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from robosuite_push.errors import InputError

#: Box faces by outward normal in the box frame.
FACES = ("+x", "-x", "+y", "-y", "+z", "-z")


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
        if self.face not in FACES:
            raise InputError(f"tag {self.tag_id}: unknown face {self.face!r} (one of {', '.join(FACES)})")
        if not self.size > 0:
            raise InputError(f"tag {self.tag_id}: tag size must be positive, got {self.size}")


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
        if len(self.box_size) != 3 or not all(float(s) > 0 for s in self.box_size):
            raise InputError(f"scene: box_size must be three positive lengths, got {list(self.box_size)}")
        if not self.box_mass > 0:
            raise InputError(f"scene: box_mass must be positive, got {self.box_mass}")
        for name in ("box_friction", "table_friction"):
            value = getattr(self, name)
            if len(value) != 3 or not all(float(v) >= 0 for v in value):
                raise InputError(f"scene: {name} must be three non-negative numbers, got {list(value)}")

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
        known = {f.name for f in dataclasses.fields(cls)}
        unknown = set(data) - known
        if unknown:
            raise InputError(f"{source}: unknown scene field(s) {', '.join(sorted(unknown))}")
        kwargs: dict[str, Any] = {}
        try:
            for key, value in data.items():
                if key == "tags":
                    kwargs[key] = tuple(TagPlacement(**_tuple_fields(t)) for t in value)
                elif isinstance(value, list):
                    kwargs[key] = tuple(float(v) for v in value)
                else:
                    kwargs[key] = value
            return cls(**kwargs)
        except InputError as err:
            raise InputError(f"{source}: {err}") from None
        except (TypeError, ValueError) as err:
            raise InputError(f"{source}: invalid scene ({err})") from None

    @classmethod
    def load(cls, path: str | Path) -> "SceneConfig":
        """Read a scene JSON file (the fields of this class; any may be omitted)."""
        path = Path(path)
        if not path.is_file():
            raise InputError(f"{path}: scene file not found")
        try:
            data = json.loads(path.read_text())
        except (json.JSONDecodeError, UnicodeDecodeError) as err:
            raise InputError(f"{path}: not valid JSON ({err.__class__.__name__})") from None
        if not isinstance(data, dict):
            raise InputError(f"{path}: expected a JSON object")
        return cls.from_dict(data, source=str(path))


def _tuple_fields(data: dict[str, Any]) -> dict[str, Any]:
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


