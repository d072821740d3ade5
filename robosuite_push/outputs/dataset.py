"""Many imitation results as one dataset for imitation learning, in robomimic's hdf5 layout.

What robomimic's ``SequenceDataset`` (``robomimic/utils/dataset.py``) and its env utilities read,
and so what :func:`export_dataset` writes, as ``robomimic/scripts/dataset_states_to_obs.py``
does::

    data                      attrs: total (transitions), env_args (JSON: env_name, env_version,
                                     type = 1 (robomimic's EnvType.ROBOSUITE_TYPE), env_kwargs)
    data/demo_0 ...           attrs: num_samples, model_file (the run's world, its drawn
                                     dynamics included: robomimic's reset_to({"model": ...})
                                     rebuilds it); only demo groups under data: robomimic sorts
                                     them by int(name[5:])
      actions   (N, 6)        the executed OSC actions
      states    (N, 1+nq+nv)  robosuite's flattened [time, qpos, qvel]; states[k] before actions[k]
      rewards   (N,)          r(s'), the env's reward after action k (shaped: 1 − tanh(10 d))
      dones     (N,)          1 at the last transition only (robomimic's done_mode 1: a tracking
                              task has no success state that ends it early)
      obs/<key>      (N, ...) the low-dimensional observables of the env at states[k]
                              (see :func:`low_dim_keys` for the three left out)
      next_obs/<key> (N, ...) the same at states[k + 1] (after the last action: stepped)
    mask/train, mask/valid    demo names as bytes (robomimic's filter keys), a seeded split

Observations are recomputed in the env, not copied: each stored state is set, the ghost target
put where it was while that action ran (:func:`~robosuite_push.demo.playback.target_at_action`;
the mocap pose is not part of robosuite's flattened state), ``sim.forward()``, and the env's
observables read, so ``obs`` is exactly what a policy in the env would see. Keys are robosuite's
(``robot0_eef_pos``, ``box_pos``, ``target_quat`` (x, y, z, w, like robosuite's own), ...) plus
robomimic's ``object`` (the concatenated ``object-state``). With images, ``<camera>_image``
(uint8, upright, as robomimic stores them; gzip-compressed).

Beyond robomimic's keys, each demo keeps what makes it reproducible: ``ghost_poses`` (N, 7) (the
target per step, wxyz), ``target/poses`` and ``target/times``, and attributes ``source_file``,
``approach_steps``, ``env_info``, ``execution_dynamics`` (each run's own drawn box mass and
frictions: robomimic's single ``env_kwargs`` cannot hold them), ``metrics`` and
``replay_error`` (the actions stepped from ``states[0]`` against the stored states). The drawn
dynamics are also in each demo's ``model_file`` (:mod:`robosuite_push.env.model_xml`).
"""

from __future__ import annotations

import datetime
import json
from pathlib import Path
from typing import Any, Iterable

import h5py
import numpy as np
import robosuite

from robosuite_push.demo.io import Demo, read_demo
from robosuite_push.env.model_xml import execution_model_xml
from robosuite_push.errors import InputError
from robosuite_push.outputs.files import atomic_path

#: robomimic's ``EnvType.ROBOSUITE_TYPE``.
ROBOMIMIC_ROBOSUITE_TYPE = 1


def low_dim_keys(obs: dict[str, Any]) -> list[str]:
    """The observation keys a dataset stores: every non-image observable that is a function of
    the stored state, robomimic's ``object`` instead of robosuite's concatenated ``object-state``.

    Left out: ``robot0_proprio-state`` (a concatenation of the others, as robomimic does),
    empty observables (the push rod has no joints: ``robot0_gripper_qpos`` has 0 values), and
    ``robot0_joint_acc``: ``qacc`` depends on the actuator controls, which robosuite's
    flattened state does not hold, so it cannot be recomputed from ``states``.
    """
    keys = [
        k for k, v in obs.items()
        if not k.endswith("-state") and not k.endswith("_image") and not k.endswith("joint_acc")
        and np.ndim(v) <= 1 and np.size(v) > 0
    ]
    return sorted(keys) + (["object"] if "object-state" in obs else [])


def observation(env, keys: Iterable[str], cameras: Iterable[str] = ()) -> dict[str, np.ndarray]:
    """The env's observations now (forcing every observable to update), by dataset key."""
    raw = env._get_observations(force_update=True)
    out = {k: np.array(raw["object-state"] if k == "object" else raw[k]) for k in keys}
    for cam in cameras:
        out[f"{cam}_image"] = np.ascontiguousarray(np.asarray(raw[f"{cam}_image"])[::-1])  # upright
    return out


def env_args(info: dict[str, Any], cameras: tuple[str, ...] = (), image_size: int = 84) -> dict[str, Any]:
    """robomimic's ``env_args``: how to build the env the dataset was recorded in.

    ``env_kwargs`` are the run's ``robosuite.make`` kwargs plus the runtime flags every env of
    the project uses (``import robosuite_push`` registers ``PushBox`` with robosuite first).
    """
    from robosuite_push.env.factory import RUNTIME_KWARGS

    kwargs = {k: v for k, v in info.items() if k != "env_name"}
    kwargs.update(RUNTIME_KWARGS)
    if cameras:
        kwargs.update(has_offscreen_renderer=True, use_camera_obs=True, camera_names=list(cameras),
                      camera_heights=image_size, camera_widths=image_size, camera_depths=False)
    return {
        "env_name": info["env_name"],
        "env_version": robosuite.__version__,
        "type": ROBOMIMIC_ROBOSUITE_TYPE,
        "env_kwargs": json.loads(json.dumps(kwargs)),
    }


def _runtime(cameras: tuple[str, ...], image_size: int) -> dict[str, Any]:
    if not cameras:
        return {}
    return dict(has_offscreen_renderer=True, use_camera_obs=True, camera_names=list(cameras),
                camera_heights=image_size, camera_widths=image_size, camera_depths=False)


def demo_transitions(demo: Demo, cameras: tuple[str, ...] = (), image_size: int = 84) -> dict[str, Any]:
    """Recompute one result's observations, rewards and dones in its own env.

    Returns:
        ``{"obs": {key: (N, ...)}, "next_obs": {...}, "rewards": (N,), "dones": (N,),
        "ghost_poses": (N, 7), "replay_error": float}``.
    """
    from robosuite_push.demo.playback import playback_env, replay_actions, target_at_action

    n = len(demo.actions)
    ghosts = np.array([target_at_action(demo, k) for k in range(n)]) if n else np.empty((0, 7))
    env = playback_env(demo)
    try:
        size = env.sim.get_state().flatten().size
        if demo.states.shape != (n, size) or n == 0:
            raise InputError(f"states {demo.states.shape} and actions {demo.actions.shape} do not fit the env "
                             f"({size} state values)")
        _check_cameras(env, cameras)
        # the state after the last action is not stored: replay the actions (exact, and a check)
        errors = replay_actions(demo, env)
        final_state = env.sim.get_state().flatten()
    finally:
        env.close()
    env = playback_env(demo, **_runtime(cameras, image_size)) if cameras else playback_env(demo)
    try:
        keys = low_dim_keys(env._get_observations(force_update=True))

        def place(state: np.ndarray, ghost: np.ndarray) -> None:
            env.sim.set_state_from_flattened(state)
            env.set_target(ghost)
            env.sim.forward()

        frames = []
        for k in range(n):
            place(demo.states[k], ghosts[k])
            frames.append(observation(env, keys, cameras))
        place(final_state, target_at_action(demo, n))
        last = observation(env, keys, cameras)
        rewards = np.empty(n)
        for k in range(n):  # r(s'): after action k, the ghost still where action k aimed
            place(demo.states[k + 1] if k + 1 < n else final_state, ghosts[k])
            rewards[k] = env.reward()
    finally:
        env.close()
    obs = {key: np.stack([f[key] for f in frames]) for key in frames[0]}
    next_obs = {key: np.concatenate([obs[key][1:], last[key][None]]) for key in obs}
    dones = np.zeros(n, dtype=np.int64)
    dones[-1] = 1
    return {
        "obs": obs,
        "next_obs": next_obs,
        "rewards": rewards,
        "dones": dones,
        "ghost_poses": ghosts,
        "replay_error": float(errors.max()) if len(errors) else 0.0,
    }


def _check_cameras(env, cameras: Iterable[str]) -> None:
    model = env.sim.model
    names = [model.camera_id2name(i) for i in range(model.ncam)]
    missing = [c for c in cameras if c not in names]
    if missing:
        raise InputError(f"--camera: no camera {missing[0]!r} in the model (one of {', '.join(names)})")


def split_masks(names: list[str], valid_ratio: float = 0.1, seed: int = 0) -> tuple[list[str], list[str]]:
    """A seeded train / valid split of demo names (at least one valid demo when there are two or
    more; robomimic's own splitter rounds 10 % of five demos down to none)."""
    n = len(names)
    n_valid = 0 if n < 2 else min(n - 1, max(1, int(round(valid_ratio * n))))
    order = np.random.default_rng(seed).permutation(n)
    valid = {names[i] for i in order[:n_valid]}
    return [m for m in names if m not in valid], [m for m in names if m in valid]


def _comparable(info: dict[str, Any]) -> str:
    return json.dumps({k: v for k, v in info.items() if k != "box_init_pose"}, sort_keys=True)


def export_dataset(
    results: list[str | Path],
    out_path: str | Path,
    cameras: tuple[str, ...] = (),
    image_size: int = 84,
    valid_ratio: float = 0.1,
    seed: int = 0,
    progress: bool = False,
) -> dict[str, Any]:
    """Merge imitation results into one robomimic-style dataset (see the module docstring).

    Args:
        results: result files (``imitate.py``'s ``result.hdf5``), in the order of ``demo_0 ...``.
        out_path: the dataset to write (whole or not at all).
        cameras: camera names to store images of (``("agentview",)``); none: low-dim only.
        image_size: height and width of the images, pixels.
        valid_ratio: share of demos in ``mask/valid``.
        seed: seeds the split.
        progress: show a progress bar.

    Returns:
        ``{"path", "demos", "total", "train", "valid", "max_replay_error"}``.

    Raises:
        InputError: no results, a file given twice, a file that is not an imitation result,
            results of different scenes or controllers, an unwritable output.
    """
    from tqdm import tqdm

    paths = [Path(p) for p in results]
    if not paths:
        raise InputError("no result files given")
    seen: set[Path] = set()
    for p in paths:
        if p.resolve() in seen:
            raise InputError(f"{p}: given twice")
        seen.add(p.resolve())
    out_path = Path(out_path)
    folder = out_path.parent if str(out_path.parent) else Path(".")
    if not folder.is_dir():
        raise InputError(f"{out_path}: folder {folder} does not exist")
    if out_path.is_dir():
        raise InputError(f"{out_path}: is a folder")
    if out_path.resolve() in seen:
        raise InputError(f"{out_path}: is one of the inputs")
    if not 0.0 <= valid_ratio < 1.0:
        raise InputError(f"--valid-ratio: must be in [0, 1), got {valid_ratio}")
    demos = []
    for p in paths:  # read and check everything before any work
        demo = read_demo(p)
        if demo.attrs.get("kind") != "imitation":
            raise InputError(f"{p}: a {demo.attrs.get('kind', 'target')} demo, not an imitation result")
        if demos and _comparable(demo.env_info) != _comparable(demos[0].env_info):
            raise InputError(f"{p}: its env (scene, controller) differs from {paths[0]}'s; one dataset holds one env")
        demos.append(demo)

    # before any work (and any progress bar): every result fits the env, the cameras exist
    from robosuite_push.demo.playback import playback_env

    env = playback_env(demos[0])
    try:
        size, action_dim = env.sim.get_state().flatten().size, env.action_dim
        for p, demo in zip(paths, demos):
            n = len(demo.actions)
            if n == 0 or demo.states.shape != (n, size) or demo.actions.shape != (n, action_dim):
                raise InputError(f"{p}: states {demo.states.shape} and actions {demo.actions.shape} do not fit "
                                 f"the env ((N, {size}) and (N, {action_dim}), N >= 1)")
        _check_cameras(env, cameras)
    finally:
        env.close()
    names = [f"demo_{i}" for i in range(len(demos))]
    train, valid = split_masks(names, valid_ratio, seed)
    total, worst = 0, 0.0
    with atomic_path(out_path) as tmp, h5py.File(tmp, "w") as f:
        data = f.create_group("data")
        for name, path, demo in tqdm(list(zip(names, paths, demos)), desc="export", unit="demo", disable=not progress):
            tr = demo_transitions(demo, cameras, image_size)
            grp = data.create_group(name)
            n = len(demo.actions)
            grp.attrs["num_samples"] = n
            # the run's own world, drawn dynamics included (also for results written before
            # model_file carried them): robomimic's reset_to({"model": ...}) replays it exactly
            grp.attrs["model_file"] = execution_model_xml(demo.env_info, demo.attrs.get("execution_dynamics"))
            grp.attrs["source_file"] = str(path)
            grp.attrs["approach_steps"] = int(demo.attrs.get("approach_steps", 0))
            grp.attrs["replay_error"] = tr["replay_error"]
            grp.attrs["env_info"] = json.dumps(demo.env_info)
            for key in ("execution_dynamics", "metrics", "search_config"):
                if key in demo.attrs:
                    grp.attrs[key] = json.dumps(demo.attrs[key])
            grp.create_dataset("actions", data=np.asarray(demo.actions, dtype=np.float64))
            grp.create_dataset("states", data=np.asarray(demo.states, dtype=np.float64))
            grp.create_dataset("rewards", data=tr["rewards"])
            grp.create_dataset("dones", data=tr["dones"])
            for prefix in ("obs", "next_obs"):
                for key, value in tr[prefix].items():
                    if key.endswith("_image"):
                        grp.create_dataset(f"{prefix}/{key}", data=value, compression="gzip", compression_opts=4,
                                           chunks=(1, *value.shape[1:]))
                    else:
                        grp.create_dataset(f"{prefix}/{key}", data=value)
            ghost = grp.create_dataset("ghost_poses", data=tr["ghost_poses"])
            ghost.attrs["quat_order"] = "wxyz"
            poses = grp.create_dataset("target/poses", data=np.asarray(demo.target_poses, dtype=np.float64))
            poses.attrs["quat_order"] = "wxyz"
            grp.create_dataset("target/times", data=np.asarray(demo.target_times, dtype=np.float64))
            total += n
            worst = max(worst, tr["replay_error"])
        now = datetime.datetime.now()
        data.attrs["total"] = total
        data.attrs["env_args"] = json.dumps(env_args(demos[0].env_info, tuple(cameras), image_size), indent=4)
        data.attrs["date"] = f"{now.month}-{now.day}-{now.year}"
        data.attrs["time"] = f"{now.hour}:{now.minute}:{now.second}"
        data.attrs["repository_version"] = robosuite.__version__
        data.attrs["env"] = demos[0].env_info["env_name"]
        data.attrs["quat_order_obs"] = "xyzw (robosuite's); ghost_poses and target/poses: wxyz"
        from robosuite_push import __version__

        data.attrs["robosuite_push_version"] = __version__
        f.create_dataset("mask/train", data=np.array(train, dtype="S"))
        f.create_dataset("mask/valid", data=np.array(valid, dtype="S"))
    return {"path": str(out_path), "demos": len(demos), "total": total, "train": train, "valid": valid,
            "max_replay_error": worst}
