"""JobSettings: what a job's options make of the run's configuration."""

from __future__ import annotations

import pytest

from robosuite_push.control.faces import FaceSwitching
from robosuite_push.errors import InputError
from robosuite_push.run import JobSettings


def test_the_face_switch_looks_ahead_by_the_method():
    """1 step with mpc (what auto, the default, takes), 3 with the others, unless given."""
    assert JobSettings().imitation_config("mpc").face_switching == FaceSwitching.looking(1) == FaceSwitching()
    for method in ("paper", "cem", "cma", "plan"):
        assert JobSettings().imitation_config(method).face_switching == FaceSwitching.looking(3)
    for method in ("mpc", "paper"):
        assert JobSettings(switch_lookahead=2).imitation_config(method).face_switching == FaceSwitching.looking(2)
    assert JobSettings(switch_faces=False).imitation_config("mpc").face_switching is None


@pytest.mark.parametrize("steps", [0, -1])
def test_a_look_ahead_below_one_step_is_refused(steps):
    with pytest.raises(InputError, match="--switch-lookahead"):
        JobSettings(switch_lookahead=steps)
