"""Shared fixtures: real robosuite envs (no mocks), the shared test data's location."""

from __future__ import annotations

import os
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402
import pytest  # noqa: E402

import robosuite_push  # noqa: E402,F401  (registers PushBox)
from robosuite_push.config import SceneConfig  # noqa: E402
from robosuite_push.env.factory import env_info, make_env  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
SHARED = ROOT.parent / "shared"
REAL = SHARED / "data" / "real_straight"
DEFAULT_DEMO = ROOT / "demos" / "default.hdf5"


def box_at(scene: SceneConfig, x: float = -0.15, y: float = -0.1, yaw: float = 0.0) -> np.ndarray:
    """(7,) pose of the box resting on the table at (x, y) with the given yaw (radians)."""
    return np.array([x, y, scene.box_rest_z(), np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2)])


@pytest.fixture(scope="session")
def scene() -> SceneConfig:
    return SceneConfig()


@pytest.fixture
def env(scene):
    """A fresh PushBox env, box at (-0.15, -0.1)."""
    return make_env(env_info(scene, box_at(scene)))
