"""Reading and writing demo files: robosuite's hdf5 demo layout plus the target trajectory.

Layout (a superset of what robosuite's ``collect_human_demonstrations.py`` writes)::

    data                      attrs: date, time, repository_version, env, env_info (JSON),
                                     robosuite_push_version
    data/demo_1               attrs: model_file (MJCF), num_samples, plus free-form metadata
      states    (K, 1+nq+nv)  [time, qpos, qvel]; states[k] is the state before actions[k]
      actions   (K, A)        OSC actions (absolute world-frame pose goals)
      target/poses (T, 7)     target box poses [x, y, z, qw, qx, qy, qz], world frame, m
      target/times (T,)       seconds from the first frame
      tag/camera_poses (F, 4, 4)   video demos: tag pose in the camera frame (OpenCV), NaN if unseen
      tag/detected (F,)            video demos: bool per frame
      tag/reprojection_error_px (F,)
      ...                     any further datasets (results: push/f, achieved/poses, ...)

Every dataset with a quaternion says its order in an attribute ``quat_order``. Files are
written to a temporary name in the same folder and renamed when complete.
"""

from __future__ import annotations

import datetime
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import h5py
import numpy as np
import robosuite

from robosuite_push import __version__
from robosuite_push.errors import InputError
from robosuite_push.outputs.files import atomic_path

DEMO_GROUP = "data/demo_1"


@dataclass
class Demo:
    """One demo: what to imitate, and optionally what was done.

    Attributes:
        env_info: ``robosuite.make`` kwargs (with ``env_name``), see
            :func:`robosuite_push.env.factory.env_info`.
        target_times: (T,) seconds from the first frame.
        target_poses: (T, 7) target box poses ``[x, y, z, qw, qx, qy, qz]``, world frame, metres.
        states: (K, 1+nq+nv) robosuite flattened states ``[time, qpos, qvel]``.
        actions: (K, A) actions; ``states[k]`` is the state before ``actions[k]``.
        model_file: the env's MJCF XML (for robosuite-style playback).
        attrs: metadata stored as attributes of ``data/demo_1`` (JSON-able values).
        datasets: further datasets under ``data/demo_1``, by relative path (``"tag/detected"``).
    """

    env_info: dict[str, Any]
    target_times: np.ndarray
    target_poses: np.ndarray
    states: np.ndarray
    actions: np.ndarray
    model_file: str
    attrs: dict[str, Any] = field(default_factory=dict)
    datasets: dict[str, np.ndarray] = field(default_factory=dict)

    @property
    def duration(self) -> float:
        """Length of the target trajectory, seconds."""
        return float(self.target_times[-1] - self.target_times[0])


def _validate_poses(poses: np.ndarray, name: str, source: str) -> None:
    if poses.ndim != 2 or poses.shape[1] != 7 or len(poses) < 2:
        raise InputError(f"{source}: {name} must have shape (T, 7) with T >= 2, got {poses.shape}")
    if not np.all(np.isfinite(poses)):
        raise InputError(f"{source}: {name} contains NaN or infinite values")
    with np.errstate(over="ignore"):  # a huge component makes the norm inf: non-unit
        norms = np.linalg.norm(poses[:, 3:], axis=1)
    if np.any(np.abs(norms - 1.0) > 1e-3):
        raise InputError(f"{source}: {name} has non-unit quaternions (row {int(np.argmax(np.abs(norms - 1)))})")


def _validate_env_info(info: dict[str, Any], source: str) -> None:
    """What ``robosuite.make(**env_info)`` needs of a PushBox demo's ``env_info`` (raises InputError)."""
    import inspect

    from robosuite_push.config import SceneConfig
    from robosuite_push.env.factory import RUNTIME_KWARGS
    from robosuite_push.env.push_box import PushBox

    known = set(inspect.signature(PushBox.__init__).parameters) - {"self"} - set(RUNTIME_KWARGS)
    unknown = sorted(set(info) - known - {"env_name"})
    if unknown:
        raise InputError(f"{source}: env_info has unknown key(s) {', '.join(map(repr, unknown))}")
    robots = info.get("robots")
    if not (isinstance(robots, str)
            or (isinstance(robots, list) and robots and all(isinstance(r, str) for r in robots))):
        raise InputError(f"{source}: env_info 'robots' must be a robot name, got {robots!r}")
    if not isinstance(info.get("controller_configs", {}), dict):
        raise InputError(f"{source}: env_info 'controller_configs' must be an object")
    if info.get("extra_cameras") is not None and not isinstance(info["extra_cameras"], dict):
        raise InputError(f"{source}: env_info 'extra_cameras' must be an object")
    mu = info.get("pusher_friction")
    if mu is not None and not (isinstance(mu, (int, float)) and not isinstance(mu, bool) and 0.0 <= mu < float("inf")):
        raise InputError(f"{source}: env_info 'pusher_friction' must be a number ≥ 0, got {mu!r}")
    if "scene" not in info:
        raise InputError(f"{source}: env_info has no 'scene'")
    SceneConfig.from_dict(info["scene"], source=f"{source}: env_info scene")
    for key in ("box_init_pose", "target_pose"):
        if info.get(key) is None:
            continue
        value = info[key]
        if not (isinstance(value, list) and len(value) == 7
                and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value)):
            raise InputError(f"{source}: env_info '{key}' must be 7 numbers [x, y, z, qw, qx, qy, qz], got {value!r}")
        _validate_poses(np.asarray([value, value], dtype=float), f"env_info '{key}'", source)


def write_demo(path: str | Path, demo: Demo, overwrite: bool = True) -> Path:
    """Write ``demo`` to ``path`` whole or not at all (temporary file in the same folder, renamed).

    Raises:
        InputError: the folder does not exist or is not writable, or the file exists and
            ``overwrite`` is false.
    """
    path = Path(path)
    folder = path.parent if str(path.parent) else Path(".")
    if not folder.is_dir():
        raise InputError(f"{path}: folder {folder} does not exist")
    if path.is_dir():
        raise InputError(f"{path}: is a folder")
    if path.exists() and not overwrite:
        raise InputError(f"{path}: exists (use --force to overwrite)")
    _validate_poses(np.asarray(demo.target_poses, dtype=float), "target/poses", str(path))
    with atomic_path(path) as tmp:
        with h5py.File(tmp, "w") as f:
            data = f.create_group("data")
            now = datetime.datetime.now()
            data.attrs["date"] = f"{now.month}-{now.day}-{now.year}"
            data.attrs["time"] = f"{now.hour}:{now.minute}:{now.second}"
            data.attrs["repository_version"] = robosuite.__version__
            data.attrs["env"] = demo.env_info["env_name"]
            data.attrs["env_info"] = json.dumps(demo.env_info)
            data.attrs["robosuite_push_version"] = __version__
            grp = f.create_group(DEMO_GROUP)
            grp.attrs["model_file"] = demo.model_file
            grp.attrs["num_samples"] = int(len(demo.actions))
            for key, value in demo.attrs.items():
                grp.attrs[key] = json.dumps(value) if isinstance(value, (dict, list)) else value
            grp.create_dataset("states", data=np.asarray(demo.states, dtype=np.float64))
            grp.create_dataset("actions", data=np.asarray(demo.actions, dtype=np.float64))
            poses = grp.create_dataset("target/poses", data=np.asarray(demo.target_poses, dtype=np.float64))
            poses.attrs["quat_order"] = "wxyz"
            poses.attrs["frame"] = "world"
            poses.attrs["units"] = "m"
            grp.create_dataset("target/times", data=np.asarray(demo.target_times, dtype=np.float64)).attrs[
                "units"
            ] = "s"
            for key, value in demo.datasets.items():
                dset = grp.create_dataset(key, data=np.asarray(value))
                if key.endswith("poses") and dset.ndim == 2 and dset.shape[1] == 7:
                    dset.attrs["quat_order"] = "wxyz"
    return path


def read_demo(path: str | Path) -> Demo:
    """Read a demo file written by :func:`write_demo` (or a robosuite demo with a target).

    Raises:
        InputError: missing file, not hdf5 (or damaged), missing group or dataset, wrong shapes or
            dtypes, NaN or infinite values, bad poses, an ``env_info`` PushBox cannot be built from
            (unknown keys, an invalid scene, a bad ``box_init_pose`` or ``pusher_friction``).
    """
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: demo file not found")
    try:
        f = h5py.File(path, "r")
    except (OSError, RuntimeError):
        raise InputError(f"{path}: not an hdf5 file (or truncated)") from None
    try:
        with f:
            return _read(f, str(path))
    except InputError:
        raise
    # what h5py and numpy raise on a damaged file (h5py: RuntimeError for many HDF5 library errors)
    except (KeyError, OSError, RuntimeError, ValueError, TypeError, IndexError, OverflowError, RecursionError) as err:
        text = " ".join(str(err).split())
        raise InputError(f"{path}: unreadable demo ({err.__class__.__name__}: {text})") from None


def _read(f: h5py.File, source: str) -> Demo:
    if "data" not in f:
        raise InputError(f"{source}: missing group 'data'")
    if DEMO_GROUP not in f:
        raise InputError(f"{source}: missing group '{DEMO_GROUP}'")
    if "env_info" not in f["data"].attrs:
        raise InputError(f"{source}: 'data' has no attribute 'env_info'")
    env_info = json.loads(f["data"].attrs["env_info"])
    if not isinstance(env_info, dict) or env_info.get("env_name") != "PushBox":
        raise InputError(f"{source}: env_info is not a PushBox env")
    _validate_env_info(env_info, source)
    grp = f[DEMO_GROUP]
    for key in ("target/poses", "target/times", "states", "actions"):
        if key not in grp or not isinstance(grp[key], h5py.Dataset):
            raise InputError(f"{source}: missing dataset '{DEMO_GROUP}/{key}'")
    for key in ("target/poses", "target/times", "states", "actions"):
        dtype = grp[key].dtype
        if dtype.kind not in "biuf":
            raise InputError(f"{source}: {key} must hold real numbers, got dtype {dtype}")
    poses = np.asarray(grp["target/poses"][()], dtype=float)
    times = np.asarray(grp["target/times"][()], dtype=float)
    _validate_poses(poses, "target/poses", source)
    if times.shape != (len(poses),):
        raise InputError(f"{source}: target/times must have shape ({len(poses)},), got {times.shape}")
    if not np.all(np.isfinite(times)) or np.any(np.diff(times) <= 0):
        raise InputError(f"{source}: target/times must be finite and increasing")
    states = np.asarray(grp["states"][()], dtype=float)
    actions = np.asarray(grp["actions"][()], dtype=float)
    if states.ndim != 2 or actions.ndim != 2 or (len(actions) and len(states) != len(actions)):
        raise InputError(f"{source}: states {states.shape} and actions {actions.shape} do not match")
    for name, values in (("states", states), ("actions", actions)):
        if not np.all(np.isfinite(values)):
            raise InputError(f"{source}: {name} contains NaN or infinite values")
    if "model_file" not in grp.attrs:
        raise InputError(f"{source}: '{DEMO_GROUP}' has no attribute 'model_file'")
    attrs = {}
    for key, value in grp.attrs.items():
        if key in ("model_file", "num_samples"):
            continue
        if isinstance(value, str) and value[:1] in "[{":
            try:
                value = json.loads(value)
            except (json.JSONDecodeError, RecursionError):
                pass
        attrs[key] = value.item() if isinstance(value, np.generic) else value
    datasets: dict[str, np.ndarray] = {}

    def collect(name: str, obj: Any) -> None:
        if isinstance(obj, h5py.Dataset) and name not in ("states", "actions", "target/poses", "target/times"):
            datasets[name] = obj[()]

    grp.visititems(collect)
    return Demo(
        env_info=env_info,
        target_times=times,
        target_poses=poses,
        states=states,
        actions=actions,
        model_file=str(grp.attrs["model_file"]),
        attrs=attrs,
        datasets=datasets,
    )
