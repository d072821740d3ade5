"""JobSettings: what a job's options make of the run's configuration."""

from __future__ import annotations

import dataclasses
import math

import pytest

from robosuite_push.control.faces import FaceSwitching
from robosuite_push.errors import InputError
from robosuite_push.run import JobSettings
from robosuite_push.search.methods import make_method
from robosuite_push.search.mpc import RideMPC


def test_the_face_switch_looks_ahead_by_the_method():
    """1 step with mpc (what auto, the default, takes), 3 with the others, unless given."""
    assert JobSettings().imitation_config("mpc").face_switching == FaceSwitching.looking(1) == FaceSwitching()
    for method in ("paper", "cem", "cma", "plan"):
        assert JobSettings().imitation_config(method).face_switching == FaceSwitching.looking(3)
    for method in ("mpc", "paper"):
        assert JobSettings(switch_lookahead=2).imitation_config(method).face_switching == FaceSwitching.looking(2)
    assert JobSettings(switch_faces=False).imitation_config("mpc").face_switching is None


def test_the_keep_angle_reaches_the_face_switch():
    """``--switch-keep-angle DEG`` sets the angle for every method, whatever it looks ahead."""
    assert FaceSwitching().keep_angle != math.radians(55)  # not the default, so the option shows
    for method, steps in (("mpc", 1), ("paper", 3)):
        switching = JobSettings(switch_keep_angle=55).imitation_config(method).face_switching
        assert switching == dataclasses.replace(FaceSwitching.looking(steps), keep_angle=math.radians(55))
    assert JobSettings().imitation_config("mpc").face_switching.keep_angle == FaceSwitching().keep_angle
    assert JobSettings(switch_keep_angle=55, switch_faces=False).imitation_config("mpc").face_switching is None


def test_the_place_gain_reaches_the_face_switch():
    """``--switch-place-gain G`` sets where a re-contact lands for every method; 0 is the centre."""
    assert FaceSwitching().place_gain != 0.0
    for method, steps in (("mpc", 1), ("paper", 3)):
        switching = JobSettings(switch_place_gain=0.0).imitation_config(method).face_switching
        assert switching == dataclasses.replace(FaceSwitching.looking(steps), place_gain=0.0)
    assert JobSettings().imitation_config("mpc").face_switching.place_gain == FaceSwitching().place_gain


def test_the_way_round_reaches_the_face_switch():
    """``--no-switch-round`` takes every re-contact over the box, for every method (stop 40's way)."""
    assert FaceSwitching().go_round
    for method, steps in (("mpc", 1), ("paper", 3)):
        switching = JobSettings(switch_round=False).imitation_config(method).face_switching
        assert switching == dataclasses.replace(FaceSwitching.looking(steps), go_round=False)
        assert JobSettings(switch_round=True).imitation_config(method).face_switching == FaceSwitching.looking(steps)
    assert JobSettings().imitation_config("mpc").face_switching.go_round


def test_the_switch_at_end_reaches_the_face_switch():
    """``--switch-at-end`` lets the face change to any face, far out too, once the path has come to its final rest,
    for every method (stop 41's way)."""
    assert not FaceSwitching().at_end
    for method, steps in (("mpc", 1), ("paper", 3)):
        switching = JobSettings(switch_at_end=True).imitation_config(method).face_switching
        assert switching == dataclasses.replace(FaceSwitching.looking(steps), at_end=True)
        assert JobSettings(switch_at_end=False).imitation_config(method).face_switching == FaceSwitching.looking(steps)
    assert not JobSettings().imitation_config("mpc").face_switching.at_end


def test_the_end_radius_reaches_the_face_switch():
    """``--switch-end-radius MM`` sets where the path's end starts, in metres on the rule, for every method."""
    assert FaceSwitching().end_radius == 0.01
    for method, steps in (("mpc", 1), ("paper", 3)):
        switching = JobSettings(switch_end_radius=0).imitation_config(method).face_switching
        assert switching == dataclasses.replace(FaceSwitching.looking(steps), end_radius=0.0)
        assert JobSettings(switch_end_radius=25).imitation_config(method).face_switching.end_radius == 0.025
    for mm in (-1.0, float("nan"), float("inf")):
        with pytest.raises(InputError, match="--switch-end-radius: must be a number ≥ 0"):
            JobSettings(switch_end_radius=mm)


@pytest.mark.parametrize("gain", [-0.1, 1.01, float("nan")])
def test_a_place_gain_outside_0_1_is_refused(gain):
    with pytest.raises(InputError, match=r"--switch-place-gain: must be in \[0, 1\]"):
        JobSettings(switch_place_gain=gain)


@pytest.mark.parametrize("degrees", [45, 30, 180, float("nan")])
def test_a_keep_angle_that_could_switch_straight_back_is_refused(degrees):
    """At or below 45° the best face of a box can be outside it: a switch could lead straight back."""
    with pytest.raises(InputError, match="--switch-keep-angle: must be above 45 and below 180 degrees"):
        JobSettings(switch_keep_angle=degrees)


@pytest.mark.parametrize("steps", [0, -1])
def test_a_look_ahead_below_one_step_is_refused(steps):
    with pytest.raises(InputError, match="--switch-lookahead"):
        JobSettings(switch_lookahead=steps)


@pytest.mark.parametrize("option", ["switch_lookahead", "mpc_horizon", "horizon", "workers"])
def test_a_step_count_below_one_is_refused_by_name(option):
    with pytest.raises(InputError, match=f"--{option.replace('_', '-')}: must be at least 1, got 0"):
        JobSettings(**{option: 0})


def test_the_mpc_horizon_reaches_the_planner_only():
    """``--mpc-horizon 10`` is the planner of d96dc1a; the other methods have no such setting."""
    assert make_method("auto", mpc_horizon=10) == RideMPC(horizon=10)
    assert make_method("mpc", 16, mpc_horizon=5) == RideMPC(samples=16, horizon=5)
    assert make_method("mpc").horizon == RideMPC().horizon == 3
    assert make_method("paper", mpc_horizon=5) == make_method("paper")


def test_the_mpc_decay_reaches_the_planner_only():
    """``--mpc-decay`` sets how fast ``mpc``'s aims close the box's error; nothing else has one."""
    assert make_method("auto", mpc_decay=0.5) == RideMPC(decay=0.5)
    assert make_method("mpc", 16, mpc_horizon=5, mpc_decay=0.0) == RideMPC(samples=16, horizon=5, decay=0.0)
    assert make_method("paper", mpc_decay=0.5) == make_method("paper")
    assert JobSettings(mpc_decay=0.5).search()[0].decay == 0.5


def test_the_mpc_backoff_reaches_the_planner_only():
    """``--no-mpc-backoff`` plans the push before a face switch as a ride the switch cuts short."""
    assert RideMPC().plan_backoff
    assert make_method("auto", mpc_backoff=False) == RideMPC(plan_backoff=False)
    assert make_method("mpc", 16, mpc_backoff=True) == RideMPC(samples=16)
    assert make_method("paper", mpc_backoff=False) == make_method("paper")
    assert JobSettings(mpc_backoff=False).search()[0].plan_backoff is False


def test_the_mpc_contact_weight_reaches_the_planner_only():
    """``--mpc-contact-weight 0`` plans without the contact's cost (the planner until stop 40)."""
    assert RideMPC().w_contact == 0.3
    assert make_method("auto", mpc_contact=0.0) == RideMPC(w_contact=0.0)
    assert make_method("mpc", 16, mpc_contact=1.0) == RideMPC(samples=16, w_contact=1.0)
    assert make_method("paper", mpc_contact=0.0) == make_method("paper")
    assert JobSettings(mpc_contact=0.0).search()[0].w_contact == 0.0


@pytest.mark.parametrize("weight", [-0.1, float("nan"), float("inf")])
def test_a_contact_weight_that_is_not_a_finite_number_at_least_zero_is_refused(weight):
    with pytest.raises(InputError, match="--mpc-contact-weight: must be a number ≥ 0"):
        JobSettings(mpc_contact=weight)


@pytest.mark.parametrize("decay", [1.0, -0.1, float("nan")])
def test_a_decay_outside_zero_to_one_is_refused(decay):
    """An aim that keeps all of the error (1) or more would never close on the path."""
    with pytest.raises(InputError, match=r"--mpc-decay: must be in \[0, 1\)"):
        JobSettings(mpc_decay=decay)


def test_the_scripts_help_gives_the_default_lookahead():
    """``--switch-lookahead``'s help (kept in cli, so ``--help`` imports no robosuite) says the defaults."""
    from robosuite_push.cli import LOOKAHEAD_HELP
    from robosuite_push.run import OTHER_SWITCH_LOOKAHEAD, SWITCH_LOOKAHEAD

    assert LOOKAHEAD_HELP.endswith(f"({SWITCH_LOOKAHEAD['mpc']} with mpc, {OTHER_SWITCH_LOOKAHEAD} with the others)")
    assert SWITCH_LOOKAHEAD == {"mpc": 1}  # the help names mpc alone
