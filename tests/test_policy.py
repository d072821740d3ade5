"""VideoImitationPolicy in a user's own loop: the README's example runs as printed, the policy
driven by hand makes exactly imitate()'s run (one decision path), and it refuses what it cannot use."""

from __future__ import annotations

import contextlib
import dataclasses
import io
import re

import numpy as np
import pytest

from robosuite_push.control.approach import ApproachSettings, backoff_step, staging_point
from robosuite_push.control.ik import face_frame
from robosuite_push.control.rest import RestGate, final_approach, final_rest
from robosuite_push.demo.io import read_demo
from robosuite_push.env.execution import make_execution_env
from robosuite_push.env.factory import make_env
from robosuite_push.imitation import ImitationConfig, imitate
from robosuite_push.policy import VideoImitationPolicy
from robosuite_push.run import JobSettings
from robosuite_push.search.identification import IdentificationConfig
from robosuite_push.search.methods import PaperSearch
from tests.conftest import DEFAULT_DEMO, ROOT


def readme_example() -> str:
    """The Python block between the README's ``<!-- policy example -->`` markers."""
    text = (ROOT / "README.md").read_text()
    block = re.search(r"<!-- policy example -->\s*```python\n(.*?)```\s*<!-- end policy example -->", text, re.S)
    assert block, "README.md: no policy example between the markers"
    return block.group(1)


def test_the_readme_example_runs(monkeypatch):
    code = readme_example()
    assert len(code.strip().splitlines()) <= 15
    monkeypatch.chdir(ROOT)
    namespace: dict = {}
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        exec(compile(code, "README.md (policy example)", "exec"), namespace)
    env, policy = namespace["env"], namespace["policy"]
    assert policy.done and "cm from the last target" in out.getvalue()
    assert env.target_distance() < 0.01  # the box, 20 % heavier than the search thinks, within 1 cm


@pytest.mark.parametrize("demo, method, steps", [("arc90.hdf5", "auto", 1), ("default.hdf5", "auto", 1),
                                                 ("default.hdf5", "paper", 3)])
def test_from_settings_looks_ahead_by_the_method_auto_takes(demo, method, steps):
    """``auto`` resolved first: the ride-sequence planner, on a turn and on the straight default
    demo, switches looking 1 step ahead, ``paper`` 3 (``robosuite_push.run.SWITCH_LOOKAHEAD``)."""
    policy = VideoImitationPolicy.from_settings(ROOT / "demos" / demo, JobSettings(method=method))
    try:
        assert policy.method.name == ("mpc" if method == "auto" else method)
        assert policy.config.face_switching.lookahead == steps
    finally:
        policy.close()


def test_the_rod_is_expected_to_leave_the_face_where_the_path_turns_away_from_it():
    """The L-turn goes up (world +y, face 1's push), rests, then sideways (+x, face −2's). On
    face 1 the pushes the rod is expected to leave the face after — the switching rule, with the
    box on its target, would change face for the next — are on the second leg; on face −2, on
    the first. The rod then backs off a step as the re-contact's back-off leg does. With no face
    switching it never leaves."""
    policy = VideoImitationPolicy.from_settings(ROOT / "demos" / "l_turn.hdf5")
    try:
        xy = policy.target_poses[:, :2]
        sideways = int(np.flatnonzero(np.abs(xy[:, 0] - xy[0, 0]) > 1e-3)[0])  # the second leg is under way
        for face, leg in ((1, range(sideways - 2, policy.steps)), (-2, range(sideways))):
            policy.push_axis = face
            leaving = [i for i in range(policy.steps) if policy._leave_step(i) is not None]
            assert leaving and set(leaving) <= set(leg), face
            assert {policy._leave_step(i) for i in leaving} == {backoff_step(policy._geometry, 20.0)}
        policy.config = dataclasses.replace(policy.config, face_switching=None)
        assert all(policy._leave_step(i) is None for i in range(policy.steps))
    finally:
        policy.close()


def test_at_the_path_s_end_the_face_changes_only_within_reach():
    """``arc90_r02`` ends at rest. There a box 4 mm past its target wants the opposite face: the
    rod goes there while that face's staging point is within ``far_reach`` of the robot's base,
    as on the way; with the base moved out of reach it keeps its face from the path's last
    centimetre on (``end_radius``), before the final rest, and the rule's ``at_end`` (stop 41's
    rule), a step before that centimetre, or an ``end_radius`` of 0 there changes face anyway."""
    policy = VideoImitationPolicy.from_settings(ROOT / "demos" / "human" / "arc90_r02.hdf5")
    try:
        last, end = policy.steps - 1, policy._end
        assert end == final_approach(policy.target_poses, 0.01) < final_rest(policy.target_poses, RestGate()) < last
        target = policy.target_poses[-1]
        policy.push_axis = face = 1
        box = target.copy()
        box[:2] += 0.004 * face_frame(target, face, policy._box_size)[1][:2]  # past it along the push
        reach = np.linalg.norm(staging_point(box, -face, policy._geometry)[:2] - policy._base_xy)
        assert reach <= ApproachSettings().far_reach
        assert policy._choose_face(last, box) == -face
        direction = (box[:2] - policy._base_xy) / np.linalg.norm(box[:2] - policy._base_xy)
        policy._base_xy = policy._base_xy - 0.4 * direction  # the robot 0.4 m further off
        assert policy._choose_face(last, box) == face and policy._choose_face(end, box) == face
        assert policy._choose_face(end - 1, box) == -face
        rule = policy.config.face_switching
        policy.config = dataclasses.replace(policy.config, face_switching=dataclasses.replace(rule, end_radius=0.0))
        policy._end = policy._path_end()
        assert policy._choose_face(end, box) == -face and policy._choose_face(last, box) == face
        policy.config = dataclasses.replace(policy.config, face_switching=dataclasses.replace(rule, at_end=True))
        assert policy._choose_face(last, box) == -face
    finally:
        policy.close()


@pytest.mark.parametrize("identification", [None, IdentificationConfig(window=4, every=4, generations=2)],
                         ids=["search", "search-and-identification"])
def test_a_plain_loop_makes_imitates_run(identification):
    demo = read_demo(DEFAULT_DEMO)
    info, targets = demo.env_info, demo.target_poses[:25]
    config = ImitationConfig(seed=2, w_v=0.05, identification=identification)
    reference = imitate(info, targets, PaperSearch(samples=6), config, progress=False)

    env, _ = make_execution_env(info, config.gap, config.seed)  # the user's env: the "real" world
    policy = VideoImitationPolicy(targets, PaperSearch(samples=6), config, env_info=info)
    policy.reset(env)
    states, actions, kinds = [], [], []
    obs = None
    while not policy.done:
        action = policy.act(obs)
        states.append(env.sim.get_state().flatten())
        actions.append(action)
        kinds.append(policy.last.kind)
        obs, reward, done, _ = env.step(action)
    policy.close()
    np.testing.assert_array_equal(np.array(actions), reference.actions)
    np.testing.assert_array_equal(np.array(states), reference.states)
    assert kinds.count("approach") == reference.approach_steps and kinds.count("push") == len(targets) - 1
    with pytest.raises(RuntimeError, match="done"):
        policy.act(obs)


def test_what_the_policy_refuses():
    demo = read_demo(DEFAULT_DEMO)
    policy = VideoImitationPolicy(demo, PaperSearch(samples=2))
    with pytest.raises(RuntimeError, match="reset"):
        policy.act()
    with pytest.raises(ValueError, match="control_freq"):
        policy.reset(make_env(demo.env_info, control_freq=10))
    policy.reset(make_env(demo.env_info))
    with pytest.raises(RuntimeError, match="one episode"):
        policy.reset(make_env(demo.env_info))
    with pytest.raises(ValueError, match="env_info"):
        VideoImitationPolicy(demo.target_poses, PaperSearch(samples=2))


@pytest.mark.parametrize("yaw", [0.0, 0.7])
def test_steering_turns_towards_the_path_across_its_heading(yaw):
    """The offset that steers is the one across the path's motion, whatever way the box faces:
    a box pushed along its own y axis (the real straight push) is steered by a sideways offset,
    not by lagging behind."""
    from robosuite_push.metrics import yaw_errors
    from robosuite_push.policy import steer_targets

    target = np.array([[0.0, 0.0, 0.8, np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2)]])
    along_y = np.array([0.0, 0.05, 0.0])  # m/s
    gain = 2.0

    right_of_path = np.array([0.005, 0.0, 0.8, 1.0, 0.0, 0.0, 0.0])  # 5 mm to +x: the path is on its left
    turned = steer_targets(right_of_path, target, along_y, gain)
    assert yaw_errors(turned, target)[0] == pytest.approx(np.arctan(gain * 0.005), abs=1e-12)
    assert np.array_equal(turned[0, :3], target[0, :3])

    left_of_path = right_of_path * np.array([-1, 1, 1, 1, 1, 1, 1])
    turned = steer_targets(left_of_path, target, along_y, gain)
    assert yaw_errors(turned, target)[0] == pytest.approx(-np.arctan(gain * 0.005), abs=1e-12)

    behind = np.array([0.0, -0.005, 0.8, 1.0, 0.0, 0.0, 0.0])  # lagging 5 mm along the path
    assert yaw_errors(steer_targets(behind, target, along_y, gain), target)[0] == pytest.approx(0.0, abs=1e-12)

    assert steer_targets(right_of_path, target, np.zeros(3), gain) is target  # a resting target has no heading
    assert steer_targets(right_of_path, target, along_y, 0.0) is target
