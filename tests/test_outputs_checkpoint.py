"""Checkpoint files: plain data round-trips exactly (types, every bit of every number), anything
else is refused, and reading a file someone hands you runs no code from it."""

from __future__ import annotations

import pickle

import h5py
import numpy as np
import pytest

from robosuite_push.errors import InputError
from robosuite_push.outputs.checkpoint import read_checkpoint, write_checkpoint


def same(a, b) -> bool:
    """Equal values of the same types, arrays bit for bit (NaN included)."""
    if type(a) is not type(b):
        return False
    if isinstance(a, np.ndarray):
        if a.dtype == object:
            return b.dtype == object and a.shape == b.shape and all(x is None and y is None for x, y in zip(a.flat, b.flat))
        return a.dtype == b.dtype and a.shape == b.shape and a.tobytes() == b.tobytes()
    if isinstance(a, np.generic):
        return a.dtype == b.dtype and a.tobytes() == b.tobytes()
    if isinstance(a, float):
        return a.hex() == b.hex()
    if isinstance(a, dict):
        return list(a) == list(b) and all(same(a[k], b[k]) for k in a)
    if isinstance(a, (list, tuple)):
        return len(a) == len(b) and all(same(x, y) for x, y in zip(a, b))
    return a == b


def test_plain_data_round_trips_exactly(tmp_path):
    rng = np.random.default_rng(0)
    tree = {
        "ints": [0, -3, 2**127 + 5], "floats": (0.1, -0.0, float("nan"), float("inf"), 1e-320),
        "flags": [True, False, None], "text": "fünf", "empty": {}, "nested": {"a": [[], ()]},
        "arrays": [rng.standard_normal((3, 4)), np.arange(5), np.zeros(0), np.array(2.5), np.array([True, False]),
                   np.array([1, 2], dtype=np.uint32), np.full(2, np.nan), np.array(None)],
        "scalars": [np.float64(1.5), np.bool_(True), np.int64(7)],
        "rng": np.random.default_rng(3).bit_generator.state,
    }
    path = tmp_path / "c.h5"
    write_checkpoint(path, tree)
    assert same(read_checkpoint(path), tree)


@pytest.mark.parametrize("bad", [object(), np.array(["a"], dtype=object), {1: "x"}, {"f": lambda: 0}])
def test_what_is_not_plain_data_is_refused(tmp_path, bad):
    with pytest.raises(TypeError):
        write_checkpoint(tmp_path / "c.h5", {"x": bad})
    assert list(tmp_path.iterdir()) == []  # nothing half-written


class _Payload:
    target = None

    def __reduce__(self):
        import os

        return os.mkdir, (str(_Payload.target),)


def test_reading_runs_no_code_from_the_file(tmp_path):
    """A pickle that would make a folder if unpickled, under the checkpoint's name, and HDF5
    files that are not checkpoints: each is one InputError, and nothing ran."""
    _Payload.target = tmp_path / "ran"
    path = tmp_path / "checkpoint.h5"
    path.write_bytes(pickle.dumps(_Payload()))
    with pytest.raises(InputError, match="checkpoint.h5: unreadable checkpoint"):
        read_checkpoint(path)
    with h5py.File(path, "w") as f:
        f["x"] = 1
    with pytest.raises(InputError, match="not a robosuite_push checkpoint"):
        read_checkpoint(path)
    write_checkpoint(path, {"a": np.arange(3)})
    with h5py.File(path, "r+") as f:
        del f["tree"]
        f["tree"] = np.frombuffer(b'{"pickle": "cos\\nsystem"}', dtype=np.uint8)
    with pytest.raises(InputError, match="unreadable checkpoint"):
        read_checkpoint(path)
    assert not _Payload.target.exists()
