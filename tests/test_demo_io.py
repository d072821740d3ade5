"""Demo files: round trip, robosuite's layout, clean errors on bad files, whole writes."""

from __future__ import annotations

import json

import h5py
import numpy as np
import pytest

from robosuite_push.demo.io import DEMO_GROUP, Demo, read_demo, write_demo
from robosuite_push.errors import InputError
from robosuite_push.env.factory import env_info
from tests.conftest import box_at


@pytest.fixture
def demo(scene) -> Demo:
    poses = np.tile(box_at(scene), (5, 1))
    poses[:, 1] += np.linspace(0, 0.05, 5)
    return Demo(env_info=env_info(scene, poses[0]), target_times=np.arange(5) / 20, target_poses=poses,
                states=np.zeros((5, 10)), actions=np.zeros((5, 6)), model_file="<mujoco/>",
                attrs={"kind": "target", "camera": {"fx": 1.0}}, datasets={"tag/detected": np.ones(7, bool)})


def test_round_trip_and_robosuite_layout(tmp_path, demo):
    path = write_demo(tmp_path / "d.hdf5", demo)
    back = read_demo(path)
    np.testing.assert_array_equal(back.target_poses, demo.target_poses)
    np.testing.assert_array_equal(back.datasets["tag/detected"], demo.datasets["tag/detected"])
    assert back.attrs["camera"] == {"fx": 1.0} and back.env_info == demo.env_info
    with h5py.File(path) as f:
        for key in ("date", "time", "repository_version", "env", "env_info"):
            assert key in f["data"].attrs
        assert json.loads(f["data"].attrs["env_info"])["env_name"] == "PushBox"
        assert f[DEMO_GROUP].attrs["model_file"] == "<mujoco/>"
        assert f[f"{DEMO_GROUP}/target/poses"].attrs["quat_order"] == "wxyz"
    assert [p.name for p in tmp_path.iterdir()] == ["d.hdf5"]  # no temporary left


def corrupt(path, how: str) -> None:
    with h5py.File(path, "a") as f:
        if how == "missing_group":
            del f[f"{DEMO_GROUP}/target"]
        elif how == "wrong_shape":
            del f[f"{DEMO_GROUP}/target/poses"]
            f[f"{DEMO_GROUP}/target/poses"] = np.zeros((5, 6))
        elif how == "nan":
            f[f"{DEMO_GROUP}/target/poses"][2, 0] = np.nan
        elif how == "non_unit":
            f[f"{DEMO_GROUP}/target/poses"][1, 3:] = [2, 0, 0, 0]
        elif how == "no_env_info":
            del f["data"].attrs["env_info"]


@pytest.mark.parametrize("how,message", [
    ("missing_group", "missing dataset 'data/demo_1/target/poses'"),
    ("wrong_shape", "(T, 7)"),
    ("nan", "NaN"),
    ("non_unit", "non-unit quaternions"),
    ("no_env_info", "env_info"),
])
def test_bad_demo_is_a_clean_error(tmp_path, demo, how, message):
    path = write_demo(tmp_path / "d.hdf5", demo)
    corrupt(path, how)
    with pytest.raises(InputError, match=None) as err:
        read_demo(path)
    assert message in str(err.value) and str(path) in str(err.value)


def test_not_hdf5_missing_and_truncated(tmp_path, demo):
    with pytest.raises(InputError, match="not found"):
        read_demo(tmp_path / "nope.hdf5")
    text = tmp_path / "t.hdf5"
    text.write_text("hello")
    with pytest.raises(InputError, match="not an hdf5"):
        read_demo(text)
    good = write_demo(tmp_path / "d.hdf5", demo)
    cut = tmp_path / "cut.hdf5"
    cut.write_bytes(good.read_bytes()[: good.stat().st_size // 2])
    with pytest.raises(InputError):
        read_demo(cut)


def test_failed_write_leaves_nothing(tmp_path, demo):
    demo.target_poses[0, 3:] = [0, 0, 0, 0]
    with pytest.raises(InputError):
        write_demo(tmp_path / "d.hdf5", demo)
    assert list(tmp_path.iterdir()) == []
    with pytest.raises(InputError, match="does not exist"):
        write_demo(tmp_path / "no" / "d.hdf5", demo)
