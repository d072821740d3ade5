"""Online identification: the parameterization is exact, the fit finds the execution env's box."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from robosuite_push.config import GapConfig
from robosuite_push.control.ik import Push, face_frame, push_action
from robosuite_push.demo.io import read_demo
from robosuite_push.env.cloning import StateCloningWrapper
from robosuite_push.env.execution import make_execution_env, read_dynamics
from robosuite_push.env.factory import env_info, make_env, unwrap
from robosuite_push.imitation import ImitationConfig, imitate
from robosuite_push.search.evaluate import SerialEvaluator
from robosuite_push.search.identification import (IdentificationConfig, OnlineIdentifier, give_table_priority,
                                                  set_box_dynamics)
from robosuite_push.search.methods import PaperSearch
from tests.conftest import DEFAULT_DEMO, approach, box_at


def box_table_friction(env) -> list[float]:
    """The sliding friction of each box–table contact, as MuJoCo combined it (the box settled
    onto the table first)."""
    model, data = env.sim.model._model, env.sim.data._data
    for _ in range(20):
        mujoco.mj_step(model, data)
    pair = {env.box_geom_id, env.table_geom_id}
    return [float(data.contact[i].friction[0]) for i in range(data.ncon)
            if {data.contact[i].geom1, data.contact[i].geom2} == pair]


def test_with_priority_the_table_coefficient_is_the_contacts(env):
    set_box_dynamics(env, 0.5, 0.8, 0.3)
    before = box_table_friction(env)
    assert before and before == pytest.approx([0.8] * len(before))  # MuJoCo's maximum
    give_table_priority(env)
    after = box_table_friction(env)
    assert after and after == pytest.approx([0.3] * len(after))


@pytest.mark.parametrize("seed, larger", [(1, "box"), (2, "table")])
def test_true_values_predict_the_execution_env_exactly(scene, seed, larger):
    """Mass, the box's coefficient and the box–table contact's are all the search env needs,
    whichever of the box's and the table's coefficients is the larger."""
    info = env_info(scene, box_at(scene))
    execution, dynamics = make_execution_env(info, GapConfig(), seed)
    drawn = dynamics["drawn"]
    box_mu, table_mu = drawn["box_friction"][0], drawn["table_friction"][0]
    assert (box_mu > table_mu) == (larger == "box")
    exe = unwrap(execution)
    geometry, _, _ = approach(exe, scene, 1)
    evaluator = SerialEvaluator(StateCloningWrapper(make_env(info)), geometry, w_l=100.0)
    identifier = OnlineIdentifier(evaluator, read_dynamics(evaluator.env), IdentificationConfig(), seed=0)
    true = np.log(np.array([drawn["box_mass"], box_mu, drawn["contact_friction"]]) / identifier.nominal)
    start, nominal_off = exe.box_pose.copy(), 0.0
    for _ in range(10):
        snapshot = execution.snapshot()
        centre, normal, _ = face_frame(exe.box_pose, 1, scene.box_size)
        action = push_action(exe, Push(6.0, centre, normal), geometry)
        execution.step(action)
        identifier.apply(true)
        np.testing.assert_allclose(evaluator.predict(snapshot, action), exe.box_pose, rtol=0, atol=1e-9)
        identifier.apply(np.zeros(3))
        nominal = evaluator.predict(snapshot, action)
        nominal_off = max(nominal_off, float(np.linalg.norm(nominal[:2] - exe.box_pose[:2])))
    assert np.linalg.norm(exe.box_pose[:2] - start[:2]) > 0.005  # the box was pushed, not just touched
    assert nominal_off > 1e-5  # and the nominal model does not predict it


@pytest.fixture(scope="module")
def identified_run():
    """The default demo, the report's search at 25 candidates, identification on."""
    demo = read_demo(DEFAULT_DEMO)
    config = ImitationConfig(seed=0, workers=2, identification=IdentificationConfig())
    return imitate(demo.env_info, demo.target_poses, PaperSearch(samples=25), config, progress=False)


def test_identification_finds_the_box_and_predicts_better(identified_run):
    ident = identified_run.metrics["identification"]
    est, true = ident["estimated"], ident["true"]
    for key in ("box_mass", "contact_friction", "friction_force_n"):
        assert est[key] == pytest.approx(true[key], rel=0.01), key
    assert est["table_friction"] is None  # only the box–table contact's coefficient is seen
    second = ident["prediction_error_mm"]["second_half"]
    assert second * 3 <= ident["nominal_prediction_error_mm"]["second_half"]


def test_recorded_es_rebuilds_exactly_and_leaves_the_global_random_state_alone():
    """The identifier's optimizer, rebuilt from its plain-data record, asks what the original
    asks next; neither draws from (nor reseeds) numpy's global random state."""
    from robosuite_push.search.identification import RecordedES

    np.random.seed(123)
    before = np.random.get_state()[1].copy()
    es = RecordedES(np.zeros(3), 0.3, 8, seed=42, bound=1.0)
    for _ in range(5):
        zs = es.ask()
        es.tell(zs, [float(np.sum(np.square(z - 0.2))) for z in zs])
    again = RecordedES.from_state(es.state())
    np.testing.assert_array_equal(np.array(again.ask()), np.array(es.ask()))
    assert again.sigma == es.sigma
    np.testing.assert_array_equal(np.random.get_state()[1], before)
