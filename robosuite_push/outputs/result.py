"""A run's result as a demo file: replayable states and actions plus what the search chose."""

from __future__ import annotations

import platform
from importlib import metadata
from typing import Any

import numpy as np

from robosuite_push.demo.io import Demo
from robosuite_push.imitation import ImitationResult


def versions() -> dict[str, str]:
    """Versions of Python and the packages a result depends on."""
    out = {"python": platform.python_version()}
    for name in ("robosuite", "mujoco", "numpy", "scipy", "opencv-python-headless", "h5py"):
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = "not installed"
    from robosuite_push import __version__

    out["robosuite_push"] = __version__
    return out


def result_demo(demo: Demo, result: ImitationResult, search_config: dict[str, Any],
                model_file: str | None = None) -> Demo:
    """The executed run as a robosuite-style demo (see :mod:`robosuite_push.demo.io`).

    ``states``/``actions`` cover the approach, the pushes and any re-contacts; the per-push
    datasets have one row per push, push ``i`` being action ``push/action_index[i]``.
    ``model_file``: by default the MJCF of the execution env's world, drawn dynamics included
    (:func:`~robosuite_push.env.model_xml.execution_model_xml`), which robosuite's and
    robomimic's playback replay exactly.
    """
    if model_file is None:
        from robosuite_push.env.model_xml import execution_model_xml

        model_file = execution_model_xml(demo.env_info, result.execution_dynamics)
    return Demo(
        env_info=demo.env_info,
        target_times=demo.target_times,
        target_poses=demo.target_poses,
        states=result.states,
        actions=result.actions,
        model_file=model_file,
        attrs={
            "kind": "imitation",
            "approach_steps": result.approach_steps,
            "execution_dynamics": result.execution_dynamics,
            "search_config": search_config,
            "metrics": result.metrics,
            "versions": versions(),
            "source_demo": demo.attrs,
        },
        datasets={
            "push/f": result.forces,
            "push/contact": result.contacts,
            "push/normal": result.normals,
            "push/direction": result.directions,
            "push/action_index": result.action_index,
            "push/face_axis": result.push_axes,
            **({} if result.held is None else {"push/held": result.held}),
            "predicted/poses": result.predicted,
            "push/cost": result.costs,
            "achieved/poses": result.achieved,
            "errors/position_m": np.linalg.norm(result.achieved[:, :3] - result.targets[:, :3], axis=1),
        },
    )
