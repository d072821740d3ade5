"""Fuzzing the parsers of user files: every corrupted file either loads, and then is valid, or
raises :class:`InputError` — never another exception.

Parsers: the demo reader (:func:`robosuite_push.demo.io.read_demo`), the camera file
(:func:`robosuite_push.vision.camera.load_camera`), the scene file
(:meth:`robosuite_push.config.SceneConfig.load`) and the box layout file
(:func:`robosuite_push.vision.layout.load_layout`). Each starts from the valid files the project
ships and corrupts them at random: bytes (truncation at a random offset, flipped bytes, inserted
bytes), JSON (keys deleted, values replaced by random JSON of random types, keys added, the
whole document replaced), hdf5 (datasets replaced by random shapes, dtypes and values with NaN
and inf, deleted, turned into groups; groups deleted; attributes deleted or replaced; the
``env_info`` JSON corrupted like a JSON file). Each corrupted file is written to a fresh
temporary folder.
"""

from __future__ import annotations

import json
import math
import os
import shutil
import tempfile
from pathlib import Path

import cv2
import h5py
import numpy as np
import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from robosuite_push.config import FACES, SceneConfig
from robosuite_push.demo.io import read_demo
from robosuite_push.errors import InputError
from robosuite_push.vision.camera import CameraIntrinsics, load_camera
from tests.conftest import REAL, ROOT

#: 200 examples per parser, the same ones every run (so CI is repeatable). To explore further:
#: FUZZ_EXAMPLES=5000 FUZZ_RANDOM=1 pytest tests/test_fuzz.py
EXAMPLES = settings(max_examples=int(os.environ.get("FUZZ_EXAMPLES", 200)), deadline=None,
                    derandomize=not os.environ.get("FUZZ_RANDOM"), database=None,
                    suppress_health_check=[HealthCheck.too_slow], print_blob=True)

DEMOS = [ROOT / "demos" / "default.hdf5", ROOT / "demos" / "s_curve.hdf5"]
CAMERAS = [ROOT / "demos" / "default_camera.json"]
CAMERAS += [REAL / "camera.json"] if (REAL / "camera.json").exists() else []
SCENES = [ROOT / "demos" / "scenes" / "real_straight.json"]
SCENE_DICTS = [json.loads(p.read_text()) for p in SCENES] + [SceneConfig().to_dict()]


# ------------------------------------------------------------------------------- strategies

def json_value_strategy(huge: bool = True):
    """Random JSON values of random types, numbers most often (most fields are numbers): NaN, inf,
    -0.0, tiny floats and, with ``huge``, integers no float holds (400 digits)."""
    numbers = st.one_of(
        st.integers() if huge else st.integers(-(2**63), 2**63),
        st.integers(min_value=-(10**400), max_value=10**400) if huge else st.integers(-(10**300), 10**300),
        st.floats(allow_nan=True, allow_infinity=True),
        st.sampled_from([0, -1, 1, 0.0, -0.0, 1e-300, 1e308, float("nan"), float("inf")]),
    )
    scalars = st.one_of(st.none(), st.booleans(), numbers, st.text(max_size=8))
    return st.one_of(
        numbers,
        scalars,
        st.lists(numbers, max_size=6),
        st.recursive(
            scalars,
            lambda children: st.one_of(st.lists(children, max_size=5),
                                       st.dictionaries(st.text(max_size=6), children, max_size=4)),
            max_leaves=8,
        ),
    )


json_values = json_value_strategy()
#: Without integers beyond a float's range: for parsers with a known OverflowError (see the end).
float_range_values = json_value_strategy(huge=False)


def json_paths(doc, prefix=()):
    """Every (path, value) in a JSON document; a path is a tuple of keys and indices."""
    yield prefix, doc
    if isinstance(doc, dict):
        for k, v in doc.items():
            yield from json_paths(v, prefix + (k,))
    elif isinstance(doc, list):
        for i, v in enumerate(doc):
            yield from json_paths(v, prefix + (i,))


def corrupt_json(data: st.DataObject, doc, values=json_values):
    """1-4 random edits of a JSON document (a deep copy): delete, replace, add, scale a number,
    replace it all; new values drawn from ``values``."""
    doc = json.loads(json.dumps(doc))
    for _ in range(data.draw(st.integers(1, 4), label="edits")):
        paths = [p for p, _ in json_paths(doc)]
        path = data.draw(st.sampled_from(paths), label="path")
        op = data.draw(st.sampled_from(["delete", "delete", "replace", "replace", "replace", "scale", "scale",
                                        "add", "add", "root"]), label="op")
        if op == "root" or not path:
            doc = data.draw(values, label="document")
            continue
        parent = doc
        for key in path[:-1]:
            parent = parent[key]
        last = path[-1]
        if op == "delete":
            del parent[last]
        elif op == "replace":
            parent[last] = data.draw(values, label="value")
        elif op == "scale":  # a plausible typo: a number off by a sign, a factor or an exponent
            if isinstance(parent[last], (int, float)) and not isinstance(parent[last], bool):
                factor = data.draw(st.sampled_from([-1, 0, 0.5, 2, 10, 1e-6, 1e6, 1e300]), label="factor")
                try:
                    parent[last] = parent[last] * factor
                except OverflowError:  # a huge int times a float
                    parent[last] = math.inf if parent[last] > 0 else -math.inf
        else:
            target = parent[last]
            if isinstance(target, dict):
                target[data.draw(st.text(max_size=6), label="key")] = data.draw(values, label="value")
            elif isinstance(target, list):
                target.append(data.draw(values, label="value"))
            else:
                parent[last] = data.draw(values, label="value")
    return doc


def corrupt_bytes(data: st.DataObject, raw: bytes) -> bytes:
    """Truncate at a random offset, flip random bytes, or insert random bytes."""
    op = data.draw(st.sampled_from(["truncate", "flip", "insert"]), label="byte op")
    if op == "truncate":
        return raw[: data.draw(st.integers(0, max(len(raw) - 1, 0)), label="length")]
    out = bytearray(raw)
    for _ in range(data.draw(st.integers(1, 16), label="count")):
        at = data.draw(st.integers(0, len(out) - 1), label="offset")
        if op == "flip":
            out[at] ^= data.draw(st.integers(1, 255), label="xor")
        else:
            out[at:at] = data.draw(st.binary(min_size=1, max_size=8), label="bytes")
    return bytes(out)


def write_json_variant(data: st.DataObject, folder: Path, source: Path | None, doc,
                       values=json_values) -> Path:
    """A corrupted copy of a JSON file in ``folder``: byte-level or JSON-level corruption."""
    path = folder / "file.json"
    if source is not None and data.draw(st.sampled_from([True, False, False]), label="bytes?"):
        path.write_bytes(corrupt_bytes(data, source.read_bytes()))
    else:
        path.write_text(json.dumps(corrupt_json(data, doc, values)))
    return path


def outcome(err: InputError, path) -> str:
    """The kind of an error message, for hypothesis' statistics (the message without the file
    name and the values)."""
    text = str(err).replace(str(path), "").lstrip(": ")
    return " ".join(text.split()[:4])


def finite(*values) -> bool:
    return all(math.isfinite(float(v)) for v in values)


# ------------------------------------------------------------------------------- the demo reader

DTYPES = ["f8", "f4", "i8", "i1", "u1", "?", "c16", "S4", "vlen-str", "compound"]


def random_array(data: st.DataObject, original: np.ndarray) -> np.ndarray:
    """An array of a random shape, dtype and values (NaN, inf, huge, zeros, the original's)."""
    shape_kind = data.draw(st.sampled_from(["same", "drop-col", "add-col", "rows", "flat", "scalar", "random"]),
                           label="shape")
    shape = original.shape
    if shape_kind == "drop-col" and len(shape) >= 2:
        shape = (*shape[:-1], max(shape[-1] - 1, 0))
    elif shape_kind == "add-col" and len(shape) >= 1:
        shape = (*shape[:-1], shape[-1] + 1)
    elif shape_kind == "rows" and len(shape) >= 1:
        shape = (data.draw(st.integers(0, 3), label="rows"), *shape[1:])
    elif shape_kind == "flat":
        shape = (int(np.prod(shape)),)
    elif shape_kind == "scalar":
        shape = ()
    elif shape_kind == "random":
        shape = tuple(data.draw(st.lists(st.integers(0, 6), max_size=3), label="dims"))
    seed = data.draw(st.integers(0, 2**32 - 1), label="seed")
    rng = np.random.default_rng(seed)
    values = data.draw(st.sampled_from(["original", "normal", "nan", "inf", "huge", "zeros"]), label="values")
    n = int(np.prod(shape))
    flat = np.asarray(original, dtype=float).ravel() if original.dtype.kind in "biuf" else np.zeros(0)
    if values == "original" and flat.size:
        arr = np.resize(flat, n)
    elif values == "zeros":
        arr = np.zeros(n)
    else:
        arr = rng.normal(size=n)
        if values in ("nan", "inf") and n:
            arr[rng.integers(0, n, size=max(1, n // 10))] = np.nan if values == "nan" else np.inf
        elif values == "huge":
            arr = arr * 1e300
    arr = arr.reshape(shape)
    dtype = data.draw(st.sampled_from(DTYPES), label="dtype")
    with np.errstate(all="ignore"):
        if dtype == "S4":
            return arr.astype("S4")
        if dtype == "vlen-str":
            return np.array([str(v) for v in arr.ravel()], dtype=h5py.string_dtype()).reshape(shape)
        if dtype == "compound":
            out = np.zeros(shape, dtype=[("a", "f8"), ("b", "i4")])
            out["a"] = arr
            return out
        if dtype in ("i8", "i1", "u1", "?"):
            return np.nan_to_num(arr, posinf=0, neginf=0).astype(dtype)
        return arr.astype(dtype)


def attr_value(data: st.DataObject):
    kind = data.draw(st.sampled_from(["json", "int", "float", "text", "bytes", "array", "bool"]), label="attr kind")
    if kind == "json":
        return json.dumps(data.draw(json_values, label="json"))
    if kind == "int":
        return data.draw(st.integers(-(2**63), 2**63 - 1), label="int")
    if kind == "float":
        return data.draw(st.floats(allow_nan=True, allow_infinity=True), label="float")
    if kind == "text":
        return data.draw(st.text(max_size=20).filter(lambda s: "\x00" not in s), label="text")
    if kind == "bytes":
        return np.void(data.draw(st.binary(min_size=1, max_size=20), label="bytes"))
    if kind == "array":
        return np.arange(data.draw(st.integers(0, 5), label="n"), dtype=float)
    return data.draw(st.booleans(), label="bool")


def corrupt_hdf5(data: st.DataObject, path: Path) -> None:
    """1-4 structural edits of the hdf5 file at ``path``, in place."""
    with h5py.File(path, "a") as f:
        for _ in range(data.draw(st.integers(1, 4), label="edits")):
            datasets, groups, holders = [], [], []
            f.visititems(lambda n, o: (datasets if isinstance(o, h5py.Dataset) else groups).append(n))
            holders = [n for n in ["/"] + groups + datasets if len(f[n].attrs)]
            op = data.draw(st.sampled_from(["replace", "delete", "to-group", "delete-group", "del-attr",
                                            "set-attr", "env-info"]), label="op")
            if op in ("replace", "delete", "to-group") and datasets:
                name = data.draw(st.sampled_from(sorted(datasets)), label="dataset")
                original = f[name][()]
                del f[name]
                if op == "replace":
                    f.create_dataset(name, data=random_array(data, np.asarray(original)))
                elif op == "to-group":
                    f.create_group(name)
            elif op == "delete-group" and groups:
                name = data.draw(st.sampled_from(sorted(groups)), label="group")
                if name in f:
                    del f[name]
            elif op == "del-attr" and holders:
                obj = f[data.draw(st.sampled_from(holders), label="holder")]
                del obj.attrs[data.draw(st.sampled_from(sorted(obj.attrs)), label="attr")]
            elif op == "set-attr" and holders:
                obj = f[data.draw(st.sampled_from(holders), label="holder")]
                key = data.draw(st.sampled_from(sorted(obj.attrs) + ["new"]), label="attr")
                obj.attrs[key] = attr_value(data)
            elif op == "env-info" and "data" in f and "env_info" in f["data"].attrs:
                try:
                    info = json.loads(f["data"].attrs["env_info"])
                except (TypeError, ValueError):
                    info = {}
                f["data"].attrs["env_info"] = json.dumps(corrupt_json(data, info))


def check_demo(demo) -> None:
    """What every reader of a demo relies on."""
    poses, times = demo.target_poses, demo.target_times
    assert poses.dtype == np.float64 and poses.ndim == 2 and poses.shape[1] == 7 and len(poses) >= 2
    assert np.all(np.isfinite(poses))
    assert np.allclose(np.linalg.norm(poses[:, 3:], axis=1), 1.0, atol=1e-3)
    assert times.shape == (len(poses),) and np.all(np.diff(times) > 0)
    assert demo.states.ndim == 2 and demo.actions.ndim == 2
    assert np.all(np.isfinite(demo.states)) and np.all(np.isfinite(demo.actions))
    assert isinstance(demo.env_info, dict) and demo.env_info["env_name"] == "PushBox"
    SceneConfig.from_dict(demo.env_info["scene"])  # the env and the search build this scene
    if demo.env_info.get("box_init_pose") is not None:  # optional: PushBox's default is the table's centre
        init = np.asarray(demo.env_info["box_init_pose"], dtype=float)
        assert init.shape == (7,) and np.all(np.isfinite(init))
    assert isinstance(demo.model_file, str)
    assert demo.duration > 0


@EXAMPLES
@given(data=st.data())
def test_fuzz_read_demo(data):
    source = data.draw(st.sampled_from(DEMOS), label="demo")
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "demo.hdf5"
        if data.draw(st.sampled_from(["bytes", "hdf5", "hdf5"]), label="level") == "bytes":
            path.write_bytes(corrupt_bytes(data, source.read_bytes()))
        else:
            shutil.copyfile(source, path)
            corrupt_hdf5(data, path)
        try:
            demo = read_demo(path)
        except InputError as err:
            assert str(path) in str(err) and "\n" not in str(err)
            event(f"InputError: {outcome(err, path)}")
            return
        event("loaded")
        check_demo(demo)


def test_read_demo_valid_files_load():
    for path in DEMOS:
        check_demo(read_demo(path))


# ------------------------------------------------------------------------------- the camera file


def check_camera(camera: CameraIntrinsics) -> None:
    assert isinstance(camera.width, int) and isinstance(camera.height, int) and camera.width > 0 and camera.height > 0
    assert finite(camera.fx, camera.fy, camera.cx, camera.cy, camera.tag_size_m)
    assert camera.fx > 0 and camera.fy > 0 and camera.tag_size_m > 0
    assert len(camera.distortion) in (4, 5, 8, 12, 14) and np.all(np.isfinite(camera.distortion))
    assert camera.fps is None or (finite(camera.fps) and camera.fps > 0)
    assert isinstance(camera.tag_id, int) and camera.tag_id >= 0
    assert CameraIntrinsics.from_dict(camera.to_dict()) == camera




def inject_huge(data: st.DataObject, doc):
    """``doc`` with one of its numbers (drawn at random) replaced by an integer no float holds."""
    numeric = [p for p, v in json_paths(doc) if p and isinstance(v, (int, float)) and not isinstance(v, bool)]
    if not numeric:
        return doc
    path = data.draw(st.sampled_from(numeric), label="huge at")
    parent = doc
    for key in path[:-1]:
        parent = parent[key]
    parent[path[-1]] = data.draw(st.sampled_from([1, -1]), label="sign") * data.draw(
        st.integers(10**309, 10**400), label="huge")
    return doc


def fuzz_camera_json(data, huge: bool) -> None:
    source = data.draw(st.sampled_from(CAMERAS), label="camera")
    doc = corrupt_json(data, json.loads(source.read_text()), float_range_values)
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "camera.json"
        if huge:
            path.write_text(json.dumps(inject_huge(data, doc)))
        elif data.draw(st.sampled_from([True, False, False]), label="bytes?"):
            path.write_bytes(corrupt_bytes(data, source.read_bytes()))
        else:
            path.write_text(json.dumps(doc))
        try:
            camera = load_camera(path)
        except InputError as err:
            assert str(path) in str(err) and "\n" not in str(err)
            event(f"InputError: {outcome(err, path)}")
            return
        event("loaded")
        check_camera(camera)


@EXAMPLES
@given(data=st.data())
def test_fuzz_load_camera(data):
    """Numbers within a float's range (huge integers: the next test)."""
    fuzz_camera_json(data, huge=False)


@EXAMPLES
@given(data=st.data())
def test_fuzz_load_camera_huge_numbers(data):
    """As above, and one number of each file an integer no float holds."""
    fuzz_camera_json(data, huge=True)


ROS_CAMERA_INFO = """image_width: 640
image_height: 480
camera_name: cam
camera_matrix:
  rows: 3
  cols: 3
  data: [579.41, 0.0, 319.5, 0.0, 579.41, 239.5, 0.0, 0.0, 1.0]
distortion_model: plumb_bob
distortion_coefficients:
  rows: 1
  cols: 5
  data: [0.0, 0.0, 0.0, 0.0, 0.0]
"""

#: What a corrupted number in a calibration file may read as.
NUMBER_TEXT = ["nan", ".nan", "inf", "-.inf", "1e999", "-0", "0", "-579.4", "abc", "", "[1, 2]", "{a: 1}",
               "9" * 400, "0x10", "1_000", "true", "~", "'5'"]


@pytest.fixture(scope="module")
def calibration_files(tmp_path_factory) -> dict[str, bytes]:
    """Valid OpenCV (YAML, XML) and ROS camera_info calibration files of the default camera."""
    import inspect

    if "default_tag_size_m" not in inspect.signature(load_camera).parameters:
        pytest.skip("load_camera reads no OpenCV/ROS calibration files (yet)")
    c = json.loads(CAMERAS[0].read_text())
    folder = tmp_path_factory.mktemp("calibration")
    out = {"ros.yaml": ROS_CAMERA_INFO.encode()}
    for ext in ("yaml", "xml"):
        path = folder / f"opencv.{ext}"
        fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_WRITE)
        fs.write("image_width", c["image_width"])
        fs.write("image_height", c["image_height"])
        fs.write("camera_matrix", np.array([[c["fx"], 0, c["cx"]], [0, c["fy"], c["cy"]], [0, 0, 1]], dtype=float))
        fs.write("distortion_coefficients", np.zeros((1, 5)))
        fs.release()
        out[path.name] = path.read_bytes()
    for name, raw in out.items():  # they are valid
        (folder / name).write_bytes(raw)
        check_camera(load_camera(folder / name, default_tag_size_m=0.08))
    return out


def corrupt_lines(data: st.DataObject, text: str, texts: list[str] = NUMBER_TEXT) -> str:
    """1-3 line edits: delete or duplicate a line, or replace one of its numbers by one of ``texts``."""
    import re

    lines = text.splitlines()
    for _ in range(data.draw(st.integers(1, 3), label="edits")):
        if not lines:
            break
        k = data.draw(st.integers(0, len(lines) - 1), label="line")
        op = data.draw(st.sampled_from(["delete", "duplicate", "number", "number"]), label="line op")
        if op == "delete":
            del lines[k]
        elif op == "duplicate":
            lines.insert(k, lines[k])
        else:
            found = list(re.finditer(r"-?\d+(\.\d*)?(e[-+]?\d+)?", lines[k]))
            if found:
                m = data.draw(st.sampled_from(found), label="number")
                new = data.draw(st.sampled_from(texts), label="text")
                lines[k] = lines[k][: m.start()] + new + lines[k][m.end():]
    return "\n".join(lines) + "\n"




def huge_number(data: st.DataObject, text: str) -> str:
    """``text`` with one of its numbers (drawn at random) replaced by 400 digits."""
    import re

    found = list(re.finditer(r"\d+(\.\d*)?(e[-+]?\d+)?", text))
    if not found:
        return text
    m = data.draw(st.sampled_from(found), label="huge at")
    return text[: m.start()] + "9" * 400 + text[m.end():]


def fuzz_calibration(data, calibration_files, huge: bool) -> None:
    name = data.draw(st.sampled_from(sorted(calibration_files)), label="file")
    raw = calibration_files[name]
    texts = [t for t in NUMBER_TEXT if len(t) < 300]
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / name
        if huge:
            path.write_text(huge_number(data, corrupt_lines(data, raw.decode(), texts)))
        elif data.draw(st.booleans(), label="bytes?"):
            path.write_bytes(corrupt_bytes(data, raw))
        else:
            path.write_text(corrupt_lines(data, raw.decode(), texts))
        try:
            camera = load_camera(path, default_tag_size_m=0.08)
        except InputError as err:
            assert str(path) in str(err) and "\n" not in str(err)
            event(f"InputError: {outcome(err, path)}")
            return
        event("loaded")
        check_camera(camera)


@EXAMPLES
@given(data=st.data())
def test_fuzz_load_camera_calibration(data, calibration_files):
    """The OpenCV / ROS calibration files load_camera reads too (through cv2.FileStorage);
    numbers of at most 300 digits (longer ones: the next test)."""
    fuzz_calibration(data, calibration_files, huge=False)


@EXAMPLES
@given(data=st.data())
def test_fuzz_load_camera_calibration_huge_numbers(data, calibration_files):
    """As above, and numbers replaced by 400 digits."""
    fuzz_calibration(data, calibration_files, huge=True)


# ------------------------------------------------------------------------------- the scene file


def check_scene(scene: SceneConfig) -> None:
    def vector(value, n):
        assert len(value) == n and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value)
        assert finite(*value)

    vector(scene.box_size, 3)
    assert min(scene.box_size) > 0
    assert isinstance(scene.box_mass, (int, float)) and not isinstance(scene.box_mass, bool)
    assert finite(scene.box_mass) and scene.box_mass > 0
    for name in ("box_friction", "table_friction"):
        vector(getattr(scene, name), 3)
        assert min(getattr(scene, name)) >= 0
    vector(scene.table_full_size, 3)
    assert min(scene.table_full_size) > 0
    vector(scene.table_offset, 3)
    vector(scene.box_rgba, 4)
    assert all(0 <= c <= 1 for c in scene.box_rgba)
    assert isinstance(scene.tags, tuple)
    for tag in scene.tags:
        assert isinstance(tag.tag_id, int) and not isinstance(tag.tag_id, bool) and tag.tag_id >= 0
        assert tag.face in FACES
        assert finite(tag.size) and tag.size > 0
        vector(tag.offset, 2)
        assert finite(tag.rotation_deg)
    assert SceneConfig.from_dict(scene.to_dict()) == scene


@EXAMPLES
@given(data=st.data())
def test_fuzz_scene_load(data):
    index = data.draw(st.integers(0, len(SCENE_DICTS) - 1), label="scene")
    source = SCENES[index] if index < len(SCENES) else None
    with tempfile.TemporaryDirectory() as folder:
        path = write_json_variant(data, Path(folder), source, SCENE_DICTS[index])
        try:
            scene = SceneConfig.load(path)
        except InputError as err:
            assert str(path) in str(err) and "\n" not in str(err)
            event(f"InputError: {outcome(err, path)}")
            return
        event("loaded")
        check_scene(scene)


@EXAMPLES
@given(data=st.data())
def test_fuzz_scene_from_dict(data):
    """``from_dict`` on its own, as PushBox calls it on a demo's ``env_info["scene"]``."""
    doc = corrupt_json(data, data.draw(st.sampled_from(SCENE_DICTS), label="scene"))
    try:
        scene = SceneConfig.from_dict(doc, source="env_info scene")
    except InputError as err:
        assert str(err).startswith("env_info scene") and "\n" not in str(err)
        return
    check_scene(scene)


# ------------------------------------------------------------------------------- the layout file



def fuzz_layout(data, huge: bool) -> None:
    layout = pytest.importorskip("robosuite_push.vision.layout", reason="robosuite_push/vision/layout.py not there yet")
    index = data.draw(st.integers(0, len(SCENE_DICTS) - 1), label="scene")
    source = SCENES[index] if index < len(SCENES) else None
    doc = corrupt_json(data, SCENE_DICTS[index], float_range_values)
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "layout.json"
        if huge:
            path.write_text(json.dumps(inject_huge(data, doc)))
        elif source is not None and data.draw(st.sampled_from([True, False, False]), label="bytes?"):
            path.write_bytes(corrupt_bytes(data, source.read_bytes()))
        else:
            path.write_text(json.dumps(doc))
        try:
            box = layout.load_layout(path)
        except InputError as err:
            assert str(path) in str(err) and "\n" not in str(err)
            event(f"InputError: {outcome(err, path)}")
            return
        event("loaded")
        assert len(box.box_size) == 3 and finite(*box.box_size) and min(box.box_size) > 0
        assert box.tags and all(t.face in FACES and finite(t.size) and t.size > 0 for t in box.tags)


@EXAMPLES
@given(data=st.data())
def test_fuzz_load_layout(data):
    """Numbers within a float's range (huge integers: the next test)."""
    fuzz_layout(data, huge=False)


@EXAMPLES
@given(data=st.data())
def test_fuzz_load_layout_huge_numbers(data):
    """As above, and one number of each file an integer no float holds."""
    fuzz_layout(data, huge=True)


# ------------------------------------------------------------------------------- what the fuzzing found
# Each bug the fuzzing found, as a plain test, so it stays checked whatever the examples above draw
# (the camera and layout ones were fixed in vision/camera.py and vision/layout.py by their owner).

HUGE = 10**400  # json.loads reads 400 digits as a Python int, which no float holds
DEEP = "[" * 100_000 + "]" * 100_000  # json.loads: RecursionError


def _write(folder: Path, doc) -> Path:
    path = folder / "file.json"
    path.write_text(doc if isinstance(doc, str) else json.dumps(doc))
    return path


def _raises_input_error(load, path: Path) -> None:
    with pytest.raises(InputError) as info:
        load(path)
    assert str(path) in str(info.value) and "\n" not in str(info.value)


@pytest.mark.parametrize("doc", [
    pytest.param({**SCENE_DICTS[0], "box_size": [HUGE, 0.1, 0.1]}, id="huge-int"),
    pytest.param({**SCENE_DICTS[0], "tags": [{"tag_id": 0, "size": HUGE}]}, id="huge-tag-size"),
    pytest.param({**SCENE_DICTS[0], "box_size": "abc"}, id="box-size-text"),
    pytest.param({**SCENE_DICTS[0], "box_size": [0.1, 0.1, float("inf")]}, id="box-size-inf"),
    pytest.param({**SCENE_DICTS[0], "box_rgba": "red"}, id="rgba-text"),
    pytest.param({**SCENE_DICTS[0], "tags": [3]}, id="tag-not-object"),
    pytest.param({**SCENE_DICTS[0], "tags": {"tag_id": 0}}, id="tags-not-list"),
    pytest.param({**SCENE_DICTS[0], "tags": [{"tag_id": "zero"}]}, id="tag-id-text"),
    pytest.param({**SCENE_DICTS[0], "tags": [{"tag_id": 0, "offset": [0.0]}]}, id="tag-offset-short"),
    pytest.param({**SCENE_DICTS[0], "a\nb": 1}, id="unknown-key-newline"),
    pytest.param(DEEP, id="deep-json"),
])
def test_scene_found(tmp_path, doc):
    _raises_input_error(SceneConfig.load, _write(tmp_path, doc))


def test_scene_from_dict_not_an_object():
    with pytest.raises(InputError, match="^env_info scene: expected a JSON object"):
        SceneConfig.from_dict([1, 2], source="env_info scene")


@pytest.mark.parametrize("key", ["fx", "cx", "image_width", "tag_size_m", "fps", "tag_id"])
def test_camera_huge_int(tmp_path, key):
    doc = {**json.loads(CAMERAS[0].read_text()), key: HUGE}
    _raises_input_error(load_camera, _write(tmp_path, doc))


def test_camera_deep_json(tmp_path):
    _raises_input_error(load_camera, _write(tmp_path, DEEP))


def _load_layout(path):
    from robosuite_push.vision.layout import load_layout

    return load_layout(path)


def test_layout_huge_int(tmp_path):
    pytest.importorskip("robosuite_push.vision.layout")
    _raises_input_error(_load_layout, _write(tmp_path, {**SCENE_DICTS[0], "box_size": [HUGE, 0.1, 0.1]}))


def test_layout_deep_json(tmp_path):
    pytest.importorskip("robosuite_push.vision.layout")
    _raises_input_error(_load_layout, _write(tmp_path, DEEP))


def test_layout_unknown_key_one_line(tmp_path):
    pytest.importorskip("robosuite_push.vision.layout")
    _raises_input_error(_load_layout, _write(tmp_path, {**SCENE_DICTS[0], "a\nb": 1}))


def test_demo_found(tmp_path):
    """Damage the fuzzing found in the demo reader, each now an InputError naming the file."""
    def edited(name, edit):
        path = tmp_path / name
        shutil.copyfile(DEMOS[0], path)
        with h5py.File(path, "a") as f:
            edit(f)
        return path

    def set_info(**changes):
        def edit(f):
            info = json.loads(f["data"].attrs["env_info"])
            info.update(changes)
            f["data"].attrs["env_info"] = json.dumps(info)
        return edit

    def replace(key, value):
        def edit(f):
            del f[f"data/demo_1/{key}"]
            f[f"data/demo_1/{key}"] = value
        return edit

    cases = {
        "complex.hdf5": replace("target/poses", read_demo(DEMOS[0]).target_poses.astype(complex)),
        "text_poses.hdf5": replace("target/poses", np.array([b"abc"] * 4)),
        "nan_states.hdf5": replace("states", np.full((3, 28), np.nan)),
        "no_scene.hdf5": set_info(scene=None),
        "bad_scene.hdf5": set_info(scene={"box_size": [0.1, -0.1, 0.1]}),
        "scene_list.hdf5": set_info(scene=[1, 2]),
        "init_pose.hdf5": set_info(box_init_pose=[0.0, 0.0]),
        "init_pose_nan.hdf5": set_info(box_init_pose=[0, 0, 0.9, float("nan"), 0, 0, 0]),
        "robots.hdf5": set_info(robots=3),
        "unknown_kwarg.hdf5": set_info(has_renderer=True),
        "controller.hdf5": set_info(controller_configs="OSC"),
    }
    for name, edit in cases.items():
        _raises_input_error(read_demo, edited(name, edit))
    # a byte flipped in an hdf5 object header: h5py raises RuntimeError
    path = tmp_path / "flipped.hdf5"
    raw = bytearray(DEMOS[0].read_bytes())
    raw[7184] ^= 2
    path.write_bytes(bytes(raw))
    _raises_input_error(read_demo, path)


def test_camera_calibration_huge_number(tmp_path, calibration_files):
    text = calibration_files["opencv.xml"].decode().replace("<image_width>640", "<image_width>" + "9" * 400, 1)
    path = tmp_path / "camera.xml"
    path.write_text(text)
    with pytest.raises(InputError):
        load_camera(path, default_tag_size_m=0.08)
