"""PushBox as a Gymnasium env: robosuite's ``GymWrapper`` with the three fixes it needs to pass
``gymnasium.utils.env_checker.check_env``.

robosuite 1.5.2's ``GymWrapper`` fails the checker, whatever the task (robosuite issue #329):

1. ``metadata = None`` (class attribute): the checker's first line, ``env.metadata.get(...)``,
   raises ``AttributeError``. Gymnasium wants a dict with ``render_modes``.
2. The flattened observation space is ``Box(-inf, inf)`` without a dtype, which Gymnasium makes
   ``float32``, while the observations are robosuite's ``float64``: ``np.can_cast(float64,
   float32)`` is false, so no observation lies in its own space ("The first element returned by
   ``env.reset()`` is not within the observation space"). Here the space takes the
   observations' dtype (no precision is thrown away; the dict-observation branch of robosuite's
   wrapper already does this).
3. ``unwrapped`` is robosuite's (the ``MujocoEnv`` inside, which is not a ``gymnasium.Env`` and
   has no ``_np_random``), and ``reset(seed)`` seeds only the global ``np.random``; the checker
   reads ``env.unwrapped._np_random`` after a seeded reset. Here ``unwrapped`` is the wrapper
   itself (the bottom-most ``gymnasium.Env``, which is what the name means in Gymnasium) and
   ``reset`` also calls ``gymnasium.Env.reset(seed=seed)``, which seeds ``np_random``. The
   robosuite env stays reachable as ``.env``.

Nothing else changes: same keys, same flattening, same step and reward. ``check_env`` still
*warns* that the action space is not normalised to [-1, 1] (the project's OSC takes absolute
world-frame goals in [-2, 2] m) and that it cannot test render modes without a registered spec.
"""

from __future__ import annotations

import gymnasium
import numpy as np
from gymnasium import spaces
from robosuite.wrappers import GymWrapper


class PushBoxGymWrapper(GymWrapper):
    """``GymWrapper`` that passes ``check_env`` (see the module docstring for what it fixes).

    Args:
        env: a robosuite env (e.g. ``make_env(info)``, a PushBox).
        keys: observation keys to concatenate (default: robosuite's, ``object-state`` and
            ``robot0_proprio-state``).
        flatten_obs: one flat vector (default) or a dict of the keys.
    """

    metadata = {"render_modes": []}

    def __init__(self, env, keys=None, flatten_obs: bool = True):
        super().__init__(env, keys=keys, flatten_obs=flatten_obs)
        if self.flatten_obs:
            sample = self._flatten_obs(self.env._get_observations(force_update=True))
            self.observation_space = spaces.Box(-np.inf, np.inf, shape=sample.shape, dtype=sample.dtype)

    @property
    def unwrapped(self):
        """This wrapper: the innermost ``gymnasium.Env`` (the robosuite env is ``self.env``)."""
        return self

    def reset(self, seed=None, options=None):
        """robosuite's reset (which seeds the global ``np.random`` with ``seed``), plus
        Gymnasium's seeding of ``self.np_random``."""
        gymnasium.Env.reset(self, seed=seed)
        return super().reset(seed=seed, options=options)
