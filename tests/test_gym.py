"""PushBox behind robosuite's GymWrapper, as Gymnasium sees it (gymnasium's env checker)."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from robosuite.wrappers import GymWrapper

from robosuite_push.gym import PushBoxGymWrapper


@pytest.mark.parametrize("flatten", [True, False])
def test_check_env_passes(env, flatten):
    gym_env = PushBoxGymWrapper(env, flatten_obs=flatten)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the checker's advice (unbounded Box, action range), not errors
        check_env(gym_env)
    obs, info = gym_env.reset(seed=1)
    assert obs in gym_env.observation_space and info == {}
    obs, reward, terminated, truncated, info = gym_env.step(gym_env.action_space.sample())
    assert obs in gym_env.observation_space and isinstance(reward, float) and truncated is False
    assert gym_env.unwrapped is gym_env and gym_env.env is env


def test_observations_keep_robosuites_float64(env):
    gym_env = PushBoxGymWrapper(env)
    obs, _ = gym_env.reset()
    assert obs.dtype == np.float64 == gym_env.observation_space.dtype
    assert obs.shape == gym_env.observation_space.shape


def test_robosuites_own_wrapper_fails_the_checker(env):
    """Why robosuite_push.gym exists: if this starts to pass, the fix can go."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        with pytest.raises((AttributeError, AssertionError)):
            check_env(GymWrapper(env))
