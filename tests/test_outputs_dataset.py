"""Dataset export: robomimic's layout (every key its SequenceDataset reads), masks naming existing
demos, and observations that the env recomputes from the stored states exactly."""

from __future__ import annotations

import json
import sys

import h5py
import numpy as np
import pytest
import robosuite
# robomimic's file_utils imports torchvision, whose import crashes the process (SIGSEGV) once an EGL
# context is current (torchvision 0.29.1, Mesa EGL; measured): import it while collecting, before
# any test renders.
import robomimic.utils.file_utils  # noqa: F401

from robosuite_push.demo.io import write_demo
from robosuite_push.env.execution import apply_dynamics
from robosuite_push.errors import InputError
from robosuite_push.outputs.dataset import ROBOMIMIC_ROBOSUITE_TYPE, export_dataset, split_masks
from tests.test_outputs_playback import assert_clean_error, run_script, short_result, short_target

SEEDS = (0, 1, 2)


@pytest.fixture(scope="module")
def results(tmp_path_factory):
    folder = tmp_path_factory.mktemp("results")
    return [write_demo(folder / f"result_s{s}.hdf5", short_result(s)) for s in SEEDS]


@pytest.fixture(scope="module")
def dataset(results, tmp_path_factory):
    path = tmp_path_factory.mktemp("dataset") / "dataset.hdf5"
    summary = export_dataset(results, path, valid_ratio=0.34, seed=0)
    assert summary["demos"] == len(SEEDS) and summary["max_replay_error"] <= 1e-6
    return path


def env_from_env_args(f: h5py.File, demo_group: h5py.Group):
    """What robomimic does with env_args (robosuite.make(env_name, **env_kwargs)), plus the run's
    own execution dynamics, which env_kwargs cannot hold."""
    meta = json.loads(f["data"].attrs["env_args"])
    env = robosuite.make(meta["env_name"], **meta["env_kwargs"])
    env.reset()
    apply_dynamics(env, json.loads(demo_group.attrs["execution_dynamics"])["drawn"])
    return env


def test_every_key_robomimic_sequence_dataset_reads(dataset):
    with h5py.File(dataset, "r") as f:
        # env metadata (FileUtils.get_env_metadata_from_dataset)
        meta = json.loads(f["data"].attrs["env_args"])
        assert meta["type"] == ROBOMIMIC_ROBOSUITE_TYPE == 1
        assert meta["env_name"] == "PushBox" and meta["env_version"] == robosuite.__version__
        assert isinstance(meta["env_kwargs"], dict) and "controller_configs" in meta["env_kwargs"]
        # load_demo_info: demo names under data, sorted by int(name[5:]); filter keys
        demos = list(f["data"].keys())
        order = [demos[i] for i in np.argsort([int(d[5:]) for d in demos])]
        assert order == [f"demo_{i}" for i in range(len(SEEDS))]
        masks = {k: [e.decode("utf-8") for e in np.array(f[f"mask/{k}"][:])] for k in ("train", "valid")}
        assert set(masks["train"]) | set(masks["valid"]) == set(demos)
        assert not set(masks["train"]) & set(masks["valid"]) and masks["valid"]
        total = 0
        first_obs_keys = None
        for ep in order:
            grp = f[f"data/{ep}"]
            n = int(grp.attrs["num_samples"])
            total += n
            assert "model_file" in grp.attrs and grp.attrs["model_file"].startswith("<mujoco")
            # dataset_keys (actions, rewards, dones), cast to float32 by robomimic
            assert grp["actions"].shape == (n, 6)
            assert grp["rewards"].shape == (n,) and grp["dones"].shape == (n,)
            assert grp["dones"][-1] == 1 and grp["dones"][:-1].sum() == 0
            assert grp["states"].shape[0] == n
            # obs/<key> and next_obs/<key> (load_next_obs), the same keys in every demo
            keys = sorted(grp["obs"].keys())
            assert keys == sorted(grp["next_obs"].keys())
            first_obs_keys = first_obs_keys or keys
            assert keys == first_obs_keys
            for key in keys:
                assert grp[f"obs/{key}"].shape[0] == n and grp[f"next_obs/{key}"].shape[0] == n
                assert grp[f"obs/{key}"].shape[1:] == grp[f"next_obs/{key}"].shape[1:]
                assert np.all(np.isfinite(grp[f"obs/{key}"][()].astype(np.float32)))
        for key in ("robot0_eef_pos", "robot0_eef_quat", "robot0_joint_pos", "box_pos", "box_quat",
                    "target_pos", "target_quat", "box_to_target_pos", "object"):
            assert key in first_obs_keys
        assert not any(k.endswith("_image") for k in first_obs_keys)
        assert f["data"].attrs["total"] == total


def test_observations_recomputed_from_stored_states_equal_stored(dataset):
    from robosuite_push.demo.playback import target_at_action
    from robosuite_push.demo.io import Demo

    with h5py.File(dataset, "r") as f:
        for ep in f["data"]:
            grp = f[f"data/{ep}"]
            env = env_from_env_args(f, grp)
            states, actions = grp["states"][()], grp["actions"][()]
            obs = {k: grp[f"obs/{k}"][()] for k in grp["obs"]}
            next_obs = {k: grp[f"next_obs/{k}"][()] for k in grp["next_obs"]}
            # the ghost per step: where the target was while action k ran
            stub = Demo(env_info={}, target_times=grp["target/times"][()], target_poses=grp["target/poses"][()],
                        states=states, actions=actions, model_file="",
                        attrs={"approach_steps": int(grp.attrs["approach_steps"])})
            ghosts = np.array([target_at_action(stub, k) for k in range(len(actions))])
            np.testing.assert_array_equal(grp["ghost_poses"][()], ghosts)

            def read(k_obs: dict, k: int) -> None:
                raw = env._get_observations(force_update=True)
                for key, stored in k_obs.items():
                    value = raw["object-state"] if key == "object" else raw[key]
                    np.testing.assert_allclose(np.asarray(value), stored[k], rtol=0, atol=1e-12, err_msg=f"{ep} {key} {k}")

            for k in range(len(states)):
                env.sim.set_state_from_flattened(states[k])
                env.set_target(ghosts[k])
                env.sim.forward()
                read(obs, k)
                if k:
                    for key in obs:
                        np.testing.assert_array_equal(next_obs[key][k - 1], obs[key][k])
            # the last next_obs: after stepping the actions from the first state (an exact replay)
            env.sim.set_state_from_flattened(states[0])
            env.sim.forward()
            for k, action in enumerate(actions):
                env.set_target(ghosts[k])
                env.step(action)
                if k + 1 < len(states):
                    assert np.abs(env.sim.get_state().flatten() - states[k + 1]).max() <= 1e-6
            # robosuite's step leaves body positions one substep stale (mj_step integrates after its
            # kinematics); the dataset holds the observations *of the state*: recompute them
            env.sim.forward()
            read(next_obs, len(actions) - 1)
            # rewards: r(s') against the target that action aimed at
            env.sim.set_state_from_flattened(states[-1])
            env.set_target(ghosts[-2])
            env.sim.forward()
            assert abs(env.reward() - grp["rewards"][-2]) < 1e-12
            env.close()


def test_images_are_the_env_camera_upright(results, tmp_path):
    path = tmp_path / "images.hdf5"
    export_dataset(results[:1], path, cameras=("agentview",), image_size=32)
    with h5py.File(path, "r") as f:
        grp = f["data/demo_0"]
        n = int(grp.attrs["num_samples"])
        images = grp["obs/agentview_image"]
        assert images.shape == (n, 32, 32, 3) and images.dtype == np.uint8
        assert grp["next_obs/agentview_image"].shape == (n, 32, 32, 3)
        meta = json.loads(f["data"].attrs["env_args"])["env_kwargs"]
        assert meta["camera_names"] == ["agentview"] and meta["use_camera_obs"] is True
        env = env_from_env_args(f, grp)
        k = n // 2
        env.sim.set_state_from_flattened(grp["states"][k])
        env.set_target(grp["ghost_poses"][k])
        env.sim.forward()
        raw = env._get_observations(force_update=True)["agentview_image"]
        np.testing.assert_array_equal(raw[::-1], images[k])
        env.close()


def test_split_masks():
    names = [f"demo_{i}" for i in range(5)]
    train, valid = split_masks(names, 0.1, seed=3)
    assert len(valid) == 1 and sorted(train + valid) == sorted(names)
    assert split_masks(names, 0.1, seed=3) == (train, valid)
    assert split_masks(names[:1]) == (names[:1], [])
    assert len(split_masks([f"demo_{i}" for i in range(20)], 0.1)[1]) == 2


def test_bad_inputs(results, tmp_path):
    target = write_demo(tmp_path / "target.hdf5", short_target())
    with pytest.raises(InputError, match="not an imitation result"):
        export_dataset([results[0], target], tmp_path / "d.hdf5")
    with pytest.raises(InputError, match="given twice"):
        export_dataset([results[0], results[0]], tmp_path / "d.hdf5")
    with pytest.raises(InputError, match="no result files"):
        export_dataset([], tmp_path / "d.hdf5")
    assert not (tmp_path / "d.hdf5").exists()
    out = tmp_path / "d2.hdf5"
    assert_clean_error(run_script("export_dataset.py", results[0], target, "--out", out), "target.hdf5",
                       "not an imitation result")
    assert_clean_error(run_script("export_dataset.py", results[0], "--out", out, "--images", "--camera", "nope"),
                       "--camera", "nope")
    assert_clean_error(run_script("export_dataset.py", results[0], "--out", tmp_path / "no" / "d.hdf5"),
                       "does not exist")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["target.hdf5"]


def test_script_writes_the_dataset(results, tmp_path):
    out = tmp_path / "d.hdf5"
    proc = run_script("export_dataset.py", *results, "--out", out, "--no-progress")
    assert proc.returncode == 0, proc.stderr
    assert f"{len(SEEDS)} demos" in proc.stdout and "max replay error 0" in proc.stdout
    with h5py.File(out, "r") as f:
        assert len(f["data"]) == len(SEEDS)
    assert_clean_error(run_script("export_dataset.py", *results, "--out", out), "exists", "--force")


# ------------------------------------------------------------------ robomimic 0.3.0 as the judge

@pytest.fixture(scope="module")
def image_dataset(results, tmp_path_factory):
    path = tmp_path_factory.mktemp("images") / "images.hdf5"
    export_dataset(results[:2], path, cameras=("agentview",), image_size=32, valid_ratio=0.5)
    return path


def robomimic_sequence_dataset(path, low_dim: list[str], rgb: list[str] = (), seq_length: int = 10):
    import robomimic.utils.obs_utils as ObsUtils
    from robomimic.utils.dataset import SequenceDataset

    ObsUtils.initialize_obs_utils_with_obs_specs({"obs": {"low_dim": list(low_dim), "rgb": list(rgb)}})
    return SequenceDataset(hdf5_path=str(path), obs_keys=tuple(low_dim) + tuple(rgb),
                           dataset_keys=("actions", "rewards", "dones"), seq_length=seq_length,
                           pad_seq_length=True, load_next_obs=True, filter_by_attribute="train")


def test_robomimic_sequence_dataset_loads_the_low_dim_keys(dataset):
    with h5py.File(dataset, "r") as f:
        keys = sorted(f["data/demo_0/obs"].keys())
        train = [m.decode() for m in f["mask/train"][()]]
        first = sorted(train, key=lambda m: int(m[5:]))[0]
        stored = {k: f[f"data/{first}/obs/{k}"][()] for k in keys}
        stored_next = {k: f[f"data/{first}/next_obs/{k}"][()] for k in keys}
        actions = f[f"data/{first}/actions"][()]
        n_train = sum(int(f[f"data/{m}"].attrs["num_samples"]) for m in train)
    assert len(keys) == 13
    ds = robomimic_sequence_dataset(dataset, keys)
    assert len(ds) == n_train  # one sequence per transition of the train split
    item = ds[0]  # the first demo's first 10 transitions
    for key in keys:
        np.testing.assert_allclose(item["obs"][key], stored[key][:10], rtol=1e-6, err_msg=key)
        np.testing.assert_allclose(item["next_obs"][key], stored_next[key][:10], rtol=1e-6, err_msg=key)
    np.testing.assert_allclose(item["actions"], actions[:10], rtol=1e-6)
    assert item["rewards"].shape == (10,) and item["dones"].shape == (10,)


def test_robomimic_sequence_dataset_loads_the_image_keys(image_dataset):
    with h5py.File(image_dataset, "r") as f:
        train = sorted((m.decode() for m in f["mask/train"][()]), key=lambda m: int(m[5:]))
        images = f[f"data/{train[0]}/obs/agentview_image"][()]
    import robomimic.utils.obs_utils as ObsUtils

    ds = robomimic_sequence_dataset(image_dataset, ["box_pos"], ["agentview_image"], seq_length=4)
    item = ds[0]
    np.testing.assert_array_equal(item["obs"]["agentview_image"], images[:4])
    assert images[:4].std() > 0  # a picture, not a blank
    # what training feeds the network: robomimic's rgb processing, HWC uint8 -> CHW float in [0, 1]
    processed = ObsUtils.process_obs_dict(item["obs"])["agentview_image"]
    assert processed.shape == (4, 3, 32, 32)
    np.testing.assert_allclose(processed, images[:4].transpose(0, 3, 1, 2) / 255.0, atol=1e-6)


def test_robomimic_reads_the_env_metadata(dataset, image_dataset):
    import robomimic.utils.env_utils as EnvUtils
    import robomimic.utils.file_utils as FileUtils

    for path in (dataset, image_dataset):
        meta = FileUtils.get_env_metadata_from_dataset(dataset_path=str(path))
        with h5py.File(path, "r") as f:
            assert meta == json.loads(f["data"].attrs["env_args"])
        assert EnvUtils.is_robosuite_env(meta) and meta["env_name"] == "PushBox"
    assert FileUtils.get_env_metadata_from_dataset(str(image_dataset))["env_kwargs"]["camera_names"] == ["agentview"]


@pytest.fixture
def robomimic_env_utils(monkeypatch):
    """robomimic's EnvUtils, able to build its robosuite wrapper under robosuite 1.5.

    robomimic 0.3.0's ``envs/env_robosuite.py`` starts with ``import mujoco_py``: the old binding,
    which robosuite dropped in 1.4 and which cannot be installed here (it compiles against MuJoCo
    2.1's binaries, fetched apart from any registry). The file's one use of it is
    ``rollout_exceptions`` (``mujoco_py.builder.MujocoException``), which playback never reaches. A
    stand-in module for that name, whose exception is the real binding's ``mujoco.FatalError``,
    lets robomimic's own code run unchanged; robosuite and MuJoCo are the real ones."""
    import types

    import mujoco

    stand_in = types.ModuleType("mujoco_py")
    stand_in.builder = types.SimpleNamespace(MujocoException=mujoco.FatalError)
    monkeypatch.setitem(sys.modules, "mujoco_py", stand_in)
    monkeypatch.delitem(sys.modules, "robomimic.envs.env_robosuite", raising=False)
    import robomimic.utils.env_utils as EnvUtils

    return EnvUtils


def test_robomimic_playback_replays_every_demo(dataset, robomimic_env_utils, capsys):
    """robomimic's scripts/playback_dataset.py: env from env_args, reset_to({"states", "model"}),
    the actions; by states and by actions, and its own playback function reports no divergence."""
    import robomimic.utils.file_utils as FileUtils
    import robomimic.utils.obs_utils as ObsUtils
    from robomimic.scripts.playback_dataset import playback_trajectory_with_env

    ObsUtils.initialize_obs_utils_with_obs_specs({"obs": {"low_dim": ["robot0_eef_pos"], "rgb": []}})
    env_meta = FileUtils.get_env_metadata_from_dataset(dataset_path=str(dataset))
    env = robomimic_env_utils.create_env_from_metadata(env_meta=env_meta, render=False, render_offscreen=False)
    assert robomimic_env_utils.is_robosuite_env(env_meta)
    with h5py.File(dataset, "r") as f:
        demos = sorted(f["data"].keys(), key=lambda d: int(d[5:]))
        for ep in demos:
            states, actions = f[f"data/{ep}/states"][()], f[f"data/{ep}/actions"][()]
            drawn = json.loads(f[f"data/{ep}"].attrs["execution_dynamics"])["drawn"]
            initial_state = dict(states=states[0], model=f[f"data/{ep}"].attrs["model_file"])
            # by states
            env.reset()
            env.reset_to(initial_state)
            assert env.env.sim.model.body_mass[env.env.box_body_id] == drawn["box_mass"]  # this run's world
            for state in states:
                env.reset_to({"states": state})
                np.testing.assert_array_equal(env.get_state()["states"], state)
            # by actions
            env.reset()
            env.reset_to(initial_state)
            box = slice(1 + env.env.box_qpos_adr, 1 + env.env.box_qpos_adr + 3)
            for i, action in enumerate(actions):
                env.step(action)
                if i < len(actions) - 1:
                    played = env.get_state()["states"]
                    assert np.linalg.norm(played[box] - states[i + 1][box]) <= 5e-5, (ep, i)
                    assert np.abs(played - states[i + 1]).max() <= 1e-4, (ep, i)
            capsys.readouterr()
            playback_trajectory_with_env(env=env, initial_state=initial_state, states=states, actions=actions)
            assert "diverged" not in capsys.readouterr().out, ep
