"""Checkpoint files: a tree of plain data in one HDF5 file, read back without running any code.

A *tree* is built from dicts with string keys, lists, tuples, ``None``, ``bool``, ``int``
(any size), ``float``, ``str``, numpy arrays of numbers or booleans (or holding only ``None``),
and numpy scalars. The file
holds the tree's structure as JSON (dataset ``tree``, UTF-8 bytes; numbers inline, exact; arrays
as references) and
the arrays' contents in one flat dataset per dtype (``arrays/<dtype>``), so a checkpoint of
thousands of small arrays is still a few datasets. Reading parses JSON and copies numbers out of
numeric datasets: no pickle, no object construction, nothing in the file can run code.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import h5py
import numpy as np

from robosuite_push.errors import InputError
from robosuite_push.outputs.files import atomic_path

#: Written into every checkpoint; a file without it is not one.
FORMAT = "robosuite_push checkpoint 1"
#: Array dtypes a checkpoint holds (numbers and booleans only).
_KINDS = "biuf"
#: Wall time between a run's checkpoint writes, seconds (``imitate``). A write costs 5 ms early
#: in a run and up to 70 ms late in an ``--identify`` one (its window's snapshots, its
#: optimizer's record): written after every push, they took 5 % of the default run's time and
#: 9 % of an ``--identify`` run's. A killed process loses at most this much progress; an
#: interrupted one (Ctrl-C, SIGTERM) or one that faults writes its last push at once.
CHECKPOINT_EVERY_S = 5.0


def _encode(node: Any, buffers: dict[str, list[np.ndarray]], sizes: dict[str, int]) -> Any:
    if node is None or isinstance(node, (bool, str)):
        return node
    if isinstance(node, (np.ndarray, np.generic)):
        array = np.asarray(node)
        if array.dtype.kind == "O" and isinstance(node, np.ndarray) and all(v is None for v in array.flat):
            return {"nones": list(array.shape)}  # robosuite's DeltaBuffer keeps np.array(None) for no torques
        if array.dtype.kind not in _KINDS:
            raise TypeError(f"checkpoint: arrays of dtype {array.dtype} are not plain data")
        key = array.dtype.str
        buffers.setdefault(key, []).append(np.ascontiguousarray(array).reshape(-1))
        offset = sizes.get(key, 0)
        sizes[key] = offset + array.size
        return {"array" if isinstance(node, np.ndarray) else "scalar": [key, offset, list(array.shape)]}
    if isinstance(node, int):
        return {"int": str(node)}  # exact at any size (a PCG64 state is 128 bits)
    if isinstance(node, float):
        return {"float": node.hex()}  # exact, NaN and infinities included
    if isinstance(node, dict):
        if not all(isinstance(k, str) for k in node):
            raise TypeError("checkpoint: dict keys must be strings")
        return {"dict": [[k, _encode(v, buffers, sizes)] for k, v in node.items()]}
    if isinstance(node, (list, tuple)):
        return {"list" if isinstance(node, list) else "tuple": [_encode(v, buffers, sizes) for v in node]}
    raise TypeError(f"checkpoint: {type(node).__name__} is not plain data")


def _decode(node: Any, arrays: dict[str, np.ndarray]) -> Any:
    if node is None or isinstance(node, (bool, str)):
        return node
    if not isinstance(node, dict) or len(node) != 1:
        raise ValueError("malformed node")
    (tag, value), = node.items()
    if tag == "int":
        return int(value)
    if tag == "float":
        return float.fromhex(value)
    if tag == "dict":
        return {str(k): _decode(v, arrays) for k, v in value}
    if tag == "list":
        return [_decode(v, arrays) for v in value]
    if tag == "tuple":
        return tuple(_decode(v, arrays) for v in value)
    if tag == "nones":
        return np.full(tuple(int(n) for n in value), None, dtype=object)
    if tag in ("array", "scalar"):
        key, offset, shape = value
        size = int(np.prod(shape, dtype=np.int64))
        flat = arrays[key]
        if offset < 0 or offset + size > flat.size:
            raise ValueError("array out of range")
        array = flat[offset: offset + size].reshape(shape).copy()
        return array if tag == "array" else array[()]
    raise ValueError(f"unknown node {tag!r}")


def write_checkpoint(path: str | Path, tree: Any) -> None:
    """Write ``tree`` (plain data, see the module docstring) to ``path``, atomically.

    Raises:
        TypeError: something in ``tree`` is not plain data.
    """
    buffers: dict[str, list[np.ndarray]] = {}
    structure = json.dumps(_encode(tree, buffers, {}), separators=(",", ":"))
    with atomic_path(path) as tmp, h5py.File(tmp, "w") as f:
        f.attrs["format"] = FORMAT
        f.create_dataset("tree", data=np.frombuffer(structure.encode(), dtype=np.uint8))
        group = f.create_group("arrays")
        for key, parts in buffers.items():
            group.create_dataset(key, data=np.concatenate(parts))


def read_checkpoint(path: str | Path) -> Any:
    """The tree :func:`write_checkpoint` wrote to ``path``.

    Raises:
        InputError: ``path`` is missing, not HDF5, not a checkpoint, or damaged.
    """
    path = Path(path)
    try:
        with h5py.File(path, "r") as f:
            if f.attrs.get("format") != FORMAT:
                raise InputError(f"{path}: not a robosuite_push checkpoint")
            arrays = {}
            for key, dataset in f["arrays"].items():
                if not isinstance(dataset, h5py.Dataset) or dataset.dtype.kind not in _KINDS or dataset.ndim != 1:
                    raise InputError(f"{path}: damaged checkpoint (dataset arrays/{key})")
                arrays[key] = dataset[()]
            tree = f["tree"]
            if not isinstance(tree, h5py.Dataset) or tree.dtype != np.uint8 or tree.ndim != 1:
                raise InputError(f"{path}: damaged checkpoint (dataset tree)")
            structure = json.loads(tree[()].tobytes().decode())
        return _decode(structure, arrays)
    except InputError:
        raise
    except (OSError, KeyError, ValueError, TypeError, RecursionError) as err:
        raise InputError(f"{path}: unreadable checkpoint ({err.__class__.__name__})") from None
