"""Search methods: the ask/tell interface, the parameterisation and the cost terms they carry."""

from __future__ import annotations

import numpy as np
import pytest

from robosuite_push.cli import METHOD_NAMES, SAMPLES_HELP
from robosuite_push.control.ik import face_frame
from robosuite_push.imitation import target_velocities
from robosuite_push.search.mpc import RideMPC
from robosuite_push.search.methods import (DEFAULT_SAMPLES, CEMSearch, CMASearch, ConstantPush, PaperSearch,
                                           PushParameterization, PushPlanner, StepContext, make_method)


@pytest.fixture
def ctx():
    pose = np.array([-0.15, -0.1, 0.07, 1.0, 0.0, 0.0, 0.0])
    centre, normal, tangent = face_frame(pose, 2, (0.2, 0.14, 0.14))
    return StepContext(0, pose, pose, pose, 0.0, centre, normal, tangent, 0.1)


@pytest.mark.parametrize("name", ["paper", "cem", "cma"])
def test_force_cost_is_a_penalty_per_newton(name, ctx):
    method = make_method(name, 12, force_cost=1e-5)
    method.begin(ctx, np.random.default_rng(0))
    pushes = method.ask()
    plain = make_method(name, 12)
    plain.begin(ctx, np.random.default_rng(0))
    for push, same in zip(pushes, plain.ask()):
        assert push.f == same.f
        assert push.penalty - same.penalty == pytest.approx(1e-5 * push.f, abs=1e-15)


def test_make_method_defaults():
    assert PaperSearch().samples == 30  # the report's N
    assert make_method("paper").samples == 32 == DEFAULT_SAMPLES["paper"]  # imitate.py's
    assert make_method("paper", 12).samples == 12
    assert isinstance(make_method("plan"), PushPlanner) and make_method("plan").samples == DEFAULT_SAMPLES["plan"]
    assert make_method("plan", 42).samples == 42  # 10 offsets at 4 depths, and 2 slants
    assert isinstance(make_method("mpc"), RideMPC) and make_method("mpc").samples == DEFAULT_SAMPLES["mpc"] == 32
    assert (make_method("mpc", 6).per_round, make_method("mpc", 6).elites) == (3, 3)
    assert (make_method("mpc", 1).iterations, make_method("mpc", 1).elites) == (1, 1)
    assert isinstance(make_method("cem", 20), CEMSearch) and isinstance(make_method("cma"), CMASearch)
    assert isinstance(make_method("baseline", 50), ConstantPush)
    assert make_method("paper").force_cost == 0.0


def test_push_angle_stays_inside_the_pushers_friction_cone():
    assert make_method("cma").params.max_angle == 0.3
    assert make_method("cma", pusher_friction=0.5).params.max_angle == 0.3  # the cone is wider (0.46)
    assert make_method("cem", pusher_friction=0.1).params.max_angle == pytest.approx(np.arctan(0.1))


def test_parameterization_maps_the_unit_box(ctx):
    params = PushParameterization()
    low, high = params.to_push(np.array([-1.0, 0.0, 0.0]), ctx), params.to_push(np.array([1.0, 1.0, 1.0]), ctx)
    assert low.f == params.f_min and high.f == params.f_max
    np.testing.assert_allclose(low.contact, ctx.face_centre)
    assert np.degrees(np.arccos(high.direction @ ctx.normal)) == pytest.approx(np.degrees(params.max_angle))
    assert low.penalty == 0.0 and high.penalty == pytest.approx(2 * params.regularization)


@pytest.mark.parametrize("ahead", [False, True])
def test_paper_search_samples_eq_4_to_6(ctx, ahead):
    """Forces uniform in [f_min, f_max] (eq. 4); contacts uniform in a square about the face
    centre shifted by ``I · w_p · e`` along the normal (eq. 6), ``I = −1`` if the box is ahead
    of its target along the push (eq. 5); every push along the face normal; one batch."""
    error = 0.01
    target = ctx.box_pose.copy()
    target[:3] += (-1.0 if ahead else 1.0) * error * ctx.normal  # the box ahead of (behind) its target
    step = StepContext(0, ctx.box_pose, target, target, error, ctx.face_centre, ctx.normal, ctx.tangent, 0.1)
    method = PaperSearch(samples=400, f_min=2.0, f_max=12.0, half_width=0.01, w_p=1.0)
    method.begin(step, np.random.default_rng(1))
    pushes = method.ask()
    assert len(pushes) == 400 and method.ask() == []
    forces = np.array([p.f for p in pushes])
    assert forces.min() >= 2.0 and forces.max() <= 12.0 and forces.std() == pytest.approx(10 / np.sqrt(12), rel=0.1)
    offsets = np.array([p.contact - ctx.face_centre for p in pushes])
    along, across = offsets @ ctx.normal, offsets @ ctx.tangent
    centre = (-1.0 if ahead else 1.0) * error
    assert np.abs(along - centre).max() <= 0.01 and np.abs(across).max() <= 0.01
    assert along.mean() == pytest.approx(centre, abs=1e-3) and abs(across.mean()) < 1e-3
    assert all(p.direction is None and np.array_equal(p.normal, ctx.normal) for p in pushes)


def test_target_velocities_are_central_differences():
    t = np.arange(6) * 0.05
    poses = np.zeros((6, 7))
    poses[:, 3] = 1.0
    poses[:, 1] = 0.1 * t + 0.5 * t**2  # y: v = 0.1 + t
    v = target_velocities(poses, 0.05)
    assert v.shape == (6, 3)
    np.testing.assert_allclose(v[1:-1, 1], 0.1 + t[1:-1], atol=1e-12)
    np.testing.assert_allclose(v[:, [0, 2]], 0.0)


def test_the_method_names_of_the_scripts_are_the_methods():
    """``--method`` accepts ``auto`` and exactly the methods make_method builds."""
    from robosuite_push.search.methods import METHODS

    assert set(METHOD_NAMES) == {"auto", *METHODS} and len(METHOD_NAMES) == len(METHODS) + 1


def test_the_samples_help_of_the_scripts_gives_each_methods_own():
    """``--samples``' help (kept in cli, so ``--help`` imports no robosuite) names every searching
    method's :data:`DEFAULT_SAMPLES`."""
    import re

    from robosuite_push.search.methods import DEFAULT_SAMPLES

    said = {}
    for names, n in re.findall(r"([a-z/]+) (\d+)", SAMPLES_HELP):
        said.update({name: int(n) for name in names.split("/")})
    assert said == {k: v for k, v in DEFAULT_SAMPLES.items() if k != "baseline"}
