"""Building PushBox envs the same way everywhere (search, execution, playback, tests).

Every env of a run is built from one kwargs dict (:func:`env_info`), which is also what the
demo file stores as ``env_info``: rebuilding from the file gives the same model, bit for bit,
because nothing goes through MJCF text (which is lossy, see DESIGN.md).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import robosuite
from robosuite.controllers import load_composite_controller_config

from robosuite_push.config import SceneConfig

#: The OSC configuration the project ships (absolute world-frame pose goals).
CONTROLLER_CONFIG_PATH = Path(__file__).resolve().parents[2] / "controllers" / "osc_push.json"


def controller_config(path: str | Path = CONTROLLER_CONFIG_PATH) -> dict[str, Any]:
    """robosuite composite-controller config loaded from ``path`` for the Panda."""
    return load_composite_controller_config(controller=str(path), robot="Panda")


#: Control frequency of every PushBox run, Hz. robosuite's own playback script passes 20.
CONTROL_FREQ = 20

#: Runtime flags of every env this project builds; not part of ``env_info`` because robosuite's
#: playback script passes them itself.
RUNTIME_KWARGS: dict[str, Any] = {
    "has_renderer": False,
    "has_offscreen_renderer": False,
    "ignore_done": True,
    "use_camera_obs": False,
    "reward_shaping": True,
    "control_freq": CONTROL_FREQ,
}


def env_info(scene: SceneConfig, box_init_pose: np.ndarray, **overrides: Any) -> dict[str, Any]:
    """The JSON-serialisable ``robosuite.make`` kwargs of a PushBox run (robosuite's ``env_info``).

    Args:
        scene: the nominal scene.
        box_init_pose: (7,) world pose ``[x, y, z, qw, qx, qy, qz]`` of the box at the start.
        overrides: any other ``PushBox`` argument (not the :data:`RUNTIME_KWARGS`).
    """
    info: dict[str, Any] = {
        "env_name": "PushBox",
        "robots": "Panda",
        "controller_configs": controller_config(),
        "scene": scene.to_dict(),
        "box_init_pose": [float(v) for v in box_init_pose],
    }
    info.update(overrides)
    return json.loads(json.dumps(info))


def make_env(info: dict[str, Any], **runtime: Any):
    """``robosuite.make(**info, **RUNTIME_KWARGS)``, reset and ready.

    An env without a renderer is built without the robot's visual meshes (``visual_meshes``
    of :class:`~robosuite_push.env.push_box.PushBox`: the same dynamics, ≈ 1 s sooner).

    Args:
        info: :func:`env_info` output (e.g. read back from a demo file).
        runtime: replaces any of :data:`RUNTIME_KWARGS` (e.g. ``has_offscreen_renderer=True``),
            or sets ``visual_meshes``.
    """
    runtime = {**RUNTIME_KWARGS, **runtime}
    runtime.setdefault("visual_meshes", bool(runtime["has_renderer"] or runtime["has_offscreen_renderer"]))
    env = robosuite.make(**info, **runtime)
    env.reset()
    return env


def unwrap(env):
    """The PushBox inside any stack of robosuite wrappers (robosuite envs lack ``unwrapped``)."""
    while hasattr(env, "env"):
        env = env.env
    return env
