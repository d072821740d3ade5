"""A result's model_file is the world it was executed in: robosuite's own playback sequence
(its scripts/playback_demonstrations_from_hdf5.py, headless) rebuilds the execution env's model
field for field, and replays the result by states exactly and by actions to the recorded states."""

from __future__ import annotations

import dataclasses
import json

import h5py
import mujoco
import numpy as np
import pytest
import robosuite

from robosuite_push.config import GapConfig
from robosuite_push.demo.io import read_demo, write_demo
from robosuite_push.env.execution import make_execution_env
from robosuite_push.env.factory import make_env, unwrap
from robosuite_push.env.model_xml import CONSTANTS_MASS_PREFIX, execution_model_xml, model_xml, without_visual_meshes
from robosuite_push.run import JobSettings, run_job
from tests.conftest import DEFAULT_DEMO

#: The issue's bounds for a replay of the actions (robosuite's flattened state lacks the
#: solver's warm start, so bit-exactness is not asked): the box's position (m), every state value.
BOX_TOLERANCE_M, STATE_TOLERANCE = 5e-5, 1e-4
#: The fields that hold the record of the constants' mass itself (a <custom><numeric>).
RECORD = frozenset({"name_numericadr", "names_map", "numeric_adr", "numeric_data", "numeric_size"})


def robosuite_playback_env(env_info: dict, model_file: str):
    """robosuite's playback_demonstrations_from_hdf5.py up to its loop, headless."""
    env = robosuite.make(**env_info, has_renderer=False, has_offscreen_renderer=False, ignore_done=True,
                         use_camera_obs=False, reward_shaping=True, control_freq=20)
    env.reset()
    xml = env.edit_model_xml(model_file)
    env.reset_from_xml_string(xml)
    env.sim.reset()
    return env


def numeric_fields(model: mujoco.MjModel) -> dict[str, np.ndarray]:
    out = {}
    for name in dir(model):
        if name.startswith("_"):
            continue
        value = getattr(model, name, None)
        if isinstance(value, np.ndarray) and value.dtype.kind in "biuf":
            out[name] = value
    return out


def differing_fields(a: mujoco.MjModel, b: mujoco.MjModel, ignore: frozenset[str] = frozenset()) -> list[str]:
    fa, fb = numeric_fields(a), numeric_fields(b)
    assert set(fa) == set(fb)
    return sorted(k for k in set(fa) - ignore
                  if fa[k].shape != fb[k].shape or not np.array_equal(fa[k], fb[k], equal_nan=True))


@pytest.fixture(scope="module")
def demo():
    return read_demo(DEFAULT_DEMO)


@pytest.mark.parametrize("seed, gap, tip", [(0, "default", None), (3, "strong", None), (1, "default", 0.2)])
def test_model_file_compiles_to_the_execution_env(demo, seed, gap, tip):
    """Every numeric field of the model robosuite's playback builds equals the execution env's
    (masses, frictions — a rod tip's too —, inertias and the constants MuJoCo derives from them)."""
    info = demo.env_info if tip is None else {**demo.env_info, "pusher_friction": tip}
    execution, dynamics = make_execution_env(info, GapConfig.named(gap), seed, visual_meshes=True)
    xml = execution_model_xml(info, dynamics)
    played = robosuite_playback_env(info, xml)
    exe = unwrap(execution)
    assert differing_fields(played.sim.model._model, exe.sim.model._model, ignore=RECORD) == []
    assert played.sim.model.body_mass[played.box_body_id] == dynamics["drawn"]["box_mass"]
    assert list(played.sim.model.geom_friction[played.table_geom_id]) == dynamics["drawn"]["table_friction"]
    if tip is not None:
        assert list(played.sim.model.geom_friction[played.rod_geom_id]) == dynamics["drawn"]["rod_friction"]
        assert dynamics["drawn"]["rod_friction"][0] != tip
    # without the recorded constants' mass, the model compiled with the drawn mass differs there
    bare = xml.replace(CONSTANTS_MASS_PREFIX, "unused:")
    assert "body_invweight0" in differing_fields(robosuite_playback_env(demo.env_info, bare).sim.model._model,
                                                 exe.sim.model._model, ignore=RECORD)


def test_model_file_read_from_the_execution_env_itself(demo):
    """The run's own execution env, dynamics drawn and stepped, gives the very MJCF a fresh
    nominal env gives (what run_job writes, without building a world for it)."""
    execution, dynamics = make_execution_env(demo.env_info, GapConfig.named("strong"), 2)
    exe = unwrap(execution)
    for _ in range(3):
        execution.step(np.concatenate([exe.sim.data.site_xpos[exe.robots[0].eef_site_id["right"]], [np.pi, 0, 0]]))
    assert execution_model_xml(demo.env_info, dynamics, env=exe) == execution_model_xml(demo.env_info, dynamics)


def test_nominal_model_xml_recompiles_bit_for_bit(demo):
    """The MJCF robosuite compiled (full precision, its compiler flags), compiled again."""
    nominal = unwrap(make_execution_env(demo.env_info, None, 0, visual_meshes=True)[0])
    played = robosuite_playback_env(demo.env_info, model_xml(nominal))
    assert differing_fields(played.sim.model._model, nominal.sim.model._model) == []


@pytest.fixture(scope="module")
def result_file(tmp_path_factory, demo):
    """A result of the first 60 targets of the default demo (6 candidates per step, seed 4)."""
    folder = tmp_path_factory.mktemp("model_xml")
    short = write_demo(folder / "short.hdf5", dataclasses.replace(
        demo, target_poses=demo.target_poses[:60], target_times=demo.target_times[:60], states=demo.states[:60],
        actions=demo.actions[:60]))
    run_job(short, JobSettings(samples=6, seed=4, workers=1), folder / "run")
    return folder / "run" / "result.hdf5"


def replay_errors(env, states: np.ndarray, actions: np.ndarray) -> tuple[float, float]:
    """robosuite's --use-actions loop: (max box position error (m), max state error) over the steps."""
    box = slice(1 + env.box_qpos_adr, 1 + env.box_qpos_adr + 3)
    env.sim.set_state_from_flattened(states[0])
    env.sim.forward()
    box_error = state_error = 0.0
    for j, action in enumerate(actions):
        env.step(action)
        if j < len(actions) - 1:
            state_playback = env.sim.get_state().flatten()
            box_error = max(box_error, float(np.linalg.norm(state_playback[box] - states[j + 1][box])))
            state_error = max(state_error, float(np.abs(state_playback - states[j + 1]).max()))
    return box_error, state_error


def test_robosuite_playback_replays_a_result(result_file):
    with h5py.File(result_file, "r") as f:  # what robosuite's script reads
        env_info = json.loads(f["data"].attrs["env_info"])
        model_file = f["data/demo_1"].attrs["model_file"]
        states = f["data/demo_1/states"][()]
        actions = np.array(f["data/demo_1/actions"][()])
    env = robosuite_playback_env(env_info, model_file)
    # by states: exactly
    for state in states:
        env.sim.set_state_from_flattened(state)
        env.sim.forward()
        np.testing.assert_array_equal(env.sim.get_state().flatten(), state)
        np.testing.assert_array_equal(env.box_pose, state[1 + env.box_qpos_adr: 1 + env.box_qpos_adr + 7])
    # by actions: within the bounds (measured: 0, the replay is exact)
    box_error, state_error = replay_errors(env, states, actions)
    assert box_error <= BOX_TOLERANCE_M and state_error <= STATE_TOLERANCE, (box_error, state_error)
    # the nominal world (what model_file held before) does not replay the run
    nominal = robosuite_playback_env(env_info, execution_model_xml(env_info, None))
    assert replay_errors(nominal, states, actions)[0] > BOX_TOLERANCE_M


#: Where a world without visual meshes may differ from the full one: the meshes, their BVHs,
#: the name and path tables, and the shapes and frames of the geoms that showed them (1 mm
#: spheres now); every geom field is checked equal on the other geoms.
MESH_FIELD_PREFIXES = ("mesh_", "bvh_", "name_", "names_map", "tex_pathadr", "geom_")


def test_a_world_without_visual_meshes_is_the_full_one_but_for_them(demo):
    """What an env without a renderer compiles: the same geoms by name and id, no visual mesh,
    every body, joint, dof, actuator and collision geom field equal to the full world's."""
    full, bare = make_env(demo.env_info, has_offscreen_renderer=True), make_env(demo.env_info)
    assert full.visual_meshes and not bare.visual_meshes
    a, b = full.sim.model._model, bare.sim.model._model
    assert a.ngeom == b.ngeom and full.sim.model.geom_names == bare.sim.model.geom_names
    shown = [g for g in range(a.ngeom) if a.geom_type[g] == mujoco.mjtGeom.mjGEOM_MESH
             and not (a.geom_contype[g] or a.geom_conaffinity[g])]
    assert len(shown) > 40 and b.nmesh < a.nmesh
    assert all(b.geom_type[g] == mujoco.mjtGeom.mjGEOM_SPHERE for g in shown)
    differ = differing_fields(a, b)
    assert "geom_type" in differ
    assert [f for f in differ if not f.startswith(MESH_FIELD_PREFIXES)] == []
    rest = np.setdiff1d(np.arange(a.ngeom), shown)
    fa, fb = numeric_fields(a), numeric_fields(b)
    assert [f for f in fa if f.startswith("geom_") and not np.array_equal(fa[f][rest], fb[f][rest])] == []
    # robosuite's MJCF of the world keeps them (a result's model_file is written from it)
    assert model_xml(bare) == model_xml(full) and without_visual_meshes(model_xml(bare)) != model_xml(bare)


def test_a_run_without_visual_meshes_replays_exactly_in_the_full_world(result_file):
    """The run's envs compiled no visual meshes; robosuite's playback compiles them, and its
    replay of the actions gives the recorded states to the last bit."""
    with h5py.File(result_file, "r") as f:
        env_info = json.loads(f["data"].attrs["env_info"])
        model_file = f["data/demo_1"].attrs["model_file"]
        states = f["data/demo_1/states"][()]
        actions = np.array(f["data/demo_1/actions"][()])
    env = robosuite_playback_env(env_info, model_file)
    assert env.sim.model.nmesh > make_env(env_info).sim.model.nmesh
    assert replay_errors(env, states, actions) == (0.0, 0.0)
