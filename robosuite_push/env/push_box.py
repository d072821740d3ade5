"""PushBox: a Panda pushes a tagged box across a table towards a moving target pose.

The box's size, mass and friction come from a :class:`~robosuite_push.config.SceneConfig`;
its start pose from the demo. A visual-only "ghost" box (a mocap body: no collision, no mass)
shows the target pose and is moved with :meth:`PushBox.set_target`. Defining the class
registers it with robosuite, so ``robosuite.make("PushBox", robots="Panda", ...)`` works.
"""

from __future__ import annotations

import contextlib
import threading
from typing import Any, Iterator

import mujoco
import numpy as np
from robosuite.environments.manipulation.manipulation_env import ManipulationEnv
from robosuite.models.arenas import TableArena
from robosuite.models.objects import BoxObject
from robosuite.models.robots import RobotModel
from robosuite.models.tasks import ManipulationTask
from robosuite.utils.mjcf_utils import CustomMaterial, array_to_string, new_body, new_geom
from robosuite.utils.observables import Observable, sensor
from robosuite.utils.transform_utils import convert_quat
from scipy.spatial.transform import Rotation

from robosuite_push.config import FACE_FRAMES, SceneConfig, TagPlacement
from robosuite_push.env import pusher  # noqa: F401  (registers the PushRod gripper)
from robosuite_push.env.assets import TAG_MARGIN_RATIO, tag_texture_path
from robosuite_push.env.model_xml import apply_constants_mass, without_visual_meshes

#: Thickness of a tag's visual plate, metres (it sits on the face, visual only).
_TAG_THICKNESS = 2e-4

def tag_pose_in_box(tag: TagPlacement, box_size: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Pose of a tag's centre in the box frame.

    The tag frame has z along the face's outward normal and x, y in the face plane, rotated by
    ``tag.rotation_deg`` about z.

    Returns:
        pos: (3,) metres, on the face's surface.
        rot: (3, 3) rotation matrix, tag frame → box frame.
    """
    frame = FACE_FRAMES[tag.face]
    half = 0.5 * np.asarray(box_size, dtype=float)
    normal = frame[:, 2]
    depth = float(np.abs(normal) @ half)
    pos = normal * depth + frame[:, 0] * tag.offset[0] + frame[:, 1] * tag.offset[1]
    rot = frame @ Rotation.from_euler("z", tag.rotation_deg, degrees=True).as_matrix()
    return pos, rot


class TaggedBox(BoxObject):
    """A robosuite box with AprilTag plates on its faces (visual geoms, no mass).

    Args:
        name: object name (robosuite prefixes every element with ``name + "_"``).
        scene: gives size, mass (through the density), friction, colour and tags.
    """

    def __init__(self, name: str, scene: SceneConfig) -> None:
        self._tags = tuple(scene.tags)
        self._box_size = np.asarray(scene.box_size, dtype=float)
        volume = float(np.prod(self._box_size))
        super().__init__(
            name=name,
            size=list(0.5 * self._box_size),
            rgba=list(scene.box_rgba),
            density=scene.box_mass / volume,
            friction=list(scene.box_friction),
        )
        for tag in self._tags:
            self.append_material(
                CustomMaterial(
                    texture=str(tag_texture_path(tag.tag_id)),
                    tex_name=f"tag{tag.tag_id}_tex",
                    mat_name=f"tag{tag.tag_id}_mat",
                    tex_attrib={"type": "2d"},
                    mat_attrib={"texrepeat": "1 1", "texuniform": "false", "specular": "0.1", "shininess": "0.1"},
                )
            )

    def _get_object_subtree(self):
        body = self._get_object_subtree_(ob_type="box")
        for tag in self._tags:
            pos, rot = tag_pose_in_box(tag, self._box_size)
            half = 0.5 * tag.size * TAG_MARGIN_RATIO
            quat_wxyz = np.roll(Rotation.from_matrix(rot).as_quat(), 1)
            body.append(
                new_geom(
                    name=f"tag{tag.tag_id}_vis",
                    type="box",
                    size=[half, half, 0.5 * _TAG_THICKNESS],
                    pos=pos + rot[:, 2] * 0.5 * _TAG_THICKNESS,
                    quat=quat_wxyz,
                    material=f"tag{tag.tag_id}_mat",
                    **self.get_visual_attrib_template(),
                )
            )
        return body


class PushBox(ManipulationEnv):
    """A single arm pushes a box so that it follows a target pose (the ghost box).

    Args:
        robots: robot(s) for the task, as in every robosuite env (one arm; ``"Panda"``).
        scene: the physical scene, a :class:`SceneConfig` or its ``to_dict()``.
        box_init_pose: (7,) start pose of the box in the world frame,
            ``[x, y, z, qw, qx, qy, qz]``; default: centre of the table, axis-aligned.
        target_pose: (7,) initial pose of the ghost box; default ``box_init_pose``.
        success_pos_tol: distance to the target under which the task is solved, metres.
        success_yaw_tol_deg: yaw difference to the target under which it is solved, degrees.
        initialization_noise: robosuite's joint noise; ``None`` (default) for a repeatable reset.
        gripper_types: the pusher (default: :class:`~robosuite_push.env.pusher.PushRod`).
        pusher_friction: sliding friction coefficient of the rod against the box, e.g. 0.1 for a
            PTFE-tipped rod. ``None`` (default): MuJoCo's rule for two geoms, the larger of the
            two coefficients — the box's own (0.5 nominal, and perturbed with it by the gap).
            A number gives the rod's geom contact priority, so that this coefficient is used
            whatever the box's; the gap then perturbs it as it does the box's
            (:mod:`robosuite_push.env.execution`).
        visual_meshes: compile the robot's visual meshes. ``False`` for a world that is never
            rendered (the search and execution envs): its MuJoCo model leaves them out and builds
            ≈ 1 s sooner, and steps exactly as the full one; ``env.model`` (the MJCF a result's
            ``model_file`` is written from) keeps them. Not part of ``env_info``.
        push_contacts_only: collide only what a push touches — the rod, the box and the table
            (the search envs' model). The arm's links, its mount and the floor then generate no
            contacts and cost no collision tests (a third of ``mj_step``'s time); where none of
            them touches anything, as in a push, the world steps bit for bit as the full one.
            The execution env keeps every contact. Not part of ``env_info``.
        reward_shaping: dense reward ``1 - tanh(10 · distance)`` instead of the sparse success.
        Every other argument is robosuite's ``ManipulationEnv``'s, with the same defaults as
        ``Lift`` except ``use_camera_obs=False``.
    """

    def __init__(
        self,
        robots,
        scene: SceneConfig | dict[str, Any] | None = None,
        box_init_pose=None,
        target_pose=None,
        success_pos_tol: float = 0.01,
        success_yaw_tol_deg: float = 5.0,
        env_configuration="default",
        controller_configs=None,
        gripper_types="PushRod",
        base_types="default",
        initialization_noise=None,
        use_camera_obs=False,
        use_object_obs=True,
        reward_scale=1.0,
        reward_shaping=True,
        has_renderer=False,
        has_offscreen_renderer=False,
        render_camera="frontview",
        render_collision_mesh=False,
        render_visual_mesh=True,
        render_gpu_device_id=-1,
        control_freq=20,
        lite_physics=True,
        horizon=100000,
        ignore_done=True,
        hard_reset=False,
        camera_names="agentview",
        camera_heights=256,
        camera_widths=256,
        camera_depths=False,
        camera_segmentations=None,
        renderer="mjviewer",
        renderer_config=None,
        seed=None,
        extra_cameras: dict[str, dict[str, Any]] | None = None,
        pusher_friction: float | None = None,
        visual_meshes: bool = True,
        push_contacts_only: bool = False,
    ):
        # scene: table and box
        if scene is None:
            scene = SceneConfig()
        elif isinstance(scene, dict):
            scene = SceneConfig.from_dict(scene)
        self.scene = scene
        self.table_full_size = np.asarray(scene.table_full_size, dtype=float)
        self.table_offset = np.asarray(scene.table_offset, dtype=float)
        self.table_friction = np.asarray(scene.table_friction, dtype=float)

        # start and target poses
        default_pose = np.array([*self.table_offset[:2], scene.box_rest_z(), 1.0, 0.0, 0.0, 0.0])
        self.box_init_pose = default_pose if box_init_pose is None else np.asarray(box_init_pose, dtype=float)
        self._initial_target = self.box_init_pose if target_pose is None else np.asarray(target_pose, dtype=float)
        self.success_pos_tol = success_pos_tol
        self.success_yaw_tol = np.deg2rad(success_yaw_tol_deg)

        # reward configuration
        self.reward_scale = reward_scale
        self.reward_shaping = reward_shaping

        # whether to use ground-truth object states
        self.use_object_obs = use_object_obs

        # named cameras to add to the arena: {name: {"pos": (3,), "quat": (4,) wxyz, "fovy": deg}}
        self.extra_cameras = dict(extra_cameras or {})

        # the rod's friction against the box (None: MuJoCo's max rule)
        if pusher_friction is not None and (isinstance(pusher_friction, bool) or not (
                isinstance(pusher_friction, (int, float)) and 0.0 <= pusher_friction < float("inf"))):
            raise ValueError(f"pusher_friction must be a number ≥ 0 or None, got {pusher_friction!r}")
        self.pusher_friction = pusher_friction
        self.visual_meshes = bool(visual_meshes)
        self.push_contacts_only = bool(push_contacts_only)

        super().__init__(
            robots=robots,
            env_configuration=env_configuration,
            controller_configs=controller_configs,
            base_types=base_types,
            gripper_types=gripper_types,
            initialization_noise=initialization_noise,
            use_camera_obs=use_camera_obs,
            has_renderer=has_renderer,
            has_offscreen_renderer=has_offscreen_renderer,
            render_camera=render_camera,
            render_collision_mesh=render_collision_mesh,
            render_visual_mesh=render_visual_mesh,
            render_gpu_device_id=render_gpu_device_id,
            control_freq=control_freq,
            lite_physics=lite_physics,
            horizon=horizon,
            ignore_done=ignore_done,
            hard_reset=hard_reset,
            camera_names=camera_names,
            camera_heights=camera_heights,
            camera_widths=camera_widths,
            camera_depths=camera_depths,
            camera_segmentations=camera_segmentations,
            renderer=renderer,
            renderer_config=renderer_config,
            seed=seed,
        )

    # ------------------------------------------------------------------ reward and success

    def reward(self, action=None) -> float:
        """Sparse: 1 when :meth:`_check_success`; shaped: ``1 - tanh(10 · d)``, d the distance
        from the box to the target in metres. Scaled by ``reward_scale``."""
        if self.reward_shaping:
            reward = 1.0 - np.tanh(10.0 * self.target_distance())
        else:
            reward = float(self._check_success())
        return float(reward * self.reward_scale)

    def target_distance(self) -> float:
        """Distance from the box centre to the target's, metres."""
        return float(np.linalg.norm(self.box_pose[:3] - self.target_pose[:3]))

    def _check_success(self) -> bool:
        """The box is within ``success_pos_tol`` and ``success_yaw_tol_deg`` of the target."""
        pose, target = self.box_pose, self.target_pose
        return bool(
            np.linalg.norm(pose[:3] - target[:3]) < self.success_pos_tol
            and abs(yaw_difference(pose[3:], target[3:])) < self.success_yaw_tol
        )

    # ------------------------------------------------------------------ model

    def _load_robots(self):
        """robosuite's; without visual meshes, the model robosuite compiles of each robot alone
        (kept in ``robot_model.mujoco_model``, read nowhere in robosuite) leaves them out too."""
        if self.visual_meshes:
            return super()._load_robots()
        with _robot_models_compiled_without_visual_meshes():
            super()._load_robots()

    def _load_model(self):
        """Table arena, the robot behind the table's edge, the tagged box and the ghost box."""
        super()._load_model()
        if not self.visual_meshes and without_visual_meshes not in self._xml_processors:
            self.set_xml_processor(without_visual_meshes)

        xpos = self.robots[0].robot_model.base_xpos_offset["table"](self.table_full_size[0])
        self.robots[0].robot_model.set_base_xpos(xpos)
        if self.pusher_friction is not None:
            self._set_pusher_friction(self.pusher_friction)

        mujoco_arena = TableArena(
            table_full_size=self.table_full_size,
            table_friction=self.table_friction,
            table_offset=self.table_offset,
        )
        mujoco_arena.set_origin([0, 0, 0])
        for name, cam in self.extra_cameras.items():
            attribs = {"fovy": str(cam["fovy"])} if "fovy" in cam else None
            mujoco_arena.set_camera(name, pos=cam["pos"], quat=cam["quat"], camera_attribs=attribs)

        # The ghost: a mocap body, visual only (no collision, no mass), moved by set_target.
        half = array_to_string(0.5 * np.asarray(self.scene.box_size))
        ghost = new_body(name="ghost", pos=self._initial_target[:3], quat=self._initial_target[3:], mocap=True)
        ghost.append(
            new_geom(
                name="ghost_vis", type="box", size=half, rgba=[0.9, 0.15, 0.15, 0.35],
                contype=0, conaffinity=0, group=1,
            )
        )
        mujoco_arena.worldbody.append(ghost)

        self.box = TaggedBox(name="box", scene=self.scene)
        self.model = ManipulationTask(
            mujoco_arena=mujoco_arena,
            mujoco_robots=[robot.robot_model for robot in self.robots],
            mujoco_objects=self.box,
        )

    def _set_pusher_friction(self, mu: float) -> None:
        """Give the rod's collision geom sliding friction ``mu`` and contact priority 1: of two
        geoms in contact MuJoCo takes the friction of the one with the higher priority (and the
        maximum only when they are equal), so the rod–box contact slides with ``mu``."""
        geoms = [g for g in self.robots[0].robot_model.worldbody.iter("geom")
                 if g.get("name", "").endswith("rod_collision")]
        if not geoms:
            raise ValueError("pusher_friction: the gripper has no rod_collision geom (not a PushRod)")
        for geom in geoms:
            torsional, rolling = geom.get("friction", "1 0.005 0.0001").split()[1:]
            geom.set("friction", f"{mu} {torsional} {rolling}")
            geom.set("priority", "1")

    def _initialize_sim(self, xml_string=None):
        """robosuite's, then the mass-dependent constants at the masses the MJCF records, if it
        records any: a result's ``model_file`` then compiles to the execution env's model (see
        :mod:`robosuite_push.env.model_xml`; ``reset_from_xml_string`` comes through here)."""
        super()._initialize_sim(xml_string=xml_string)
        if apply_constants_mass(self.sim.model._model, self.sim.data._data):
            self.sim.forward()
        if self.push_contacts_only:
            _collide_only(self.sim.model._model, self._push_geoms())

    def _push_geoms(self) -> list[int]:
        """Ids of the geoms a push touches: the rod's, the box's (those of its body) and the table's."""
        model = self.sim.model._model
        box_body = model.body(self.box.root_body).id
        return [g for g in range(model.ngeom)
                if model.geom(g).name.endswith("rod_collision") or model.geom(g).name == "table_collision"
                or model.geom_bodyid[g] == box_body]

    def _setup_references(self):
        """Indices of the box body, its free joint and the ghost's mocap slot."""
        super()._setup_references()
        model = self.sim.model
        self.box_body_id = model.body_name2id(self.box.root_body)
        self.box_geom_id = model.geom_name2id(self.box.name + "_g0")
        self.table_geom_id = model.geom_name2id("table_collision")
        #: the rod's collision geom (its tip, when ``pusher_friction`` gives it one); -1 for a gripper without one
        rod = self.robots[0].gripper["right"].naming_prefix + "rod_collision"
        self.rod_geom_id = model.geom_name2id(rod) if rod in model.geom_names else -1
        joint_id = model.joint_name2id(self.box.joints[0])
        self.box_qpos_adr = int(model.jnt_qposadr[joint_id])
        self.box_qvel_adr = int(model.jnt_dofadr[joint_id])
        self.ghost_mocap_id = int(model.body_mocapid[model.body_name2id("ghost")])

    def _setup_observables(self):
        """Box pose, target pose and box-to-target vector, besides robosuite's robot observables.

        Quaternions in observations are (x, y, z, w), as robosuite's own (``robot0_eef_quat``).
        """
        observables = super()._setup_observables()
        if not self.use_object_obs:
            return observables
        modality = "object"

        @sensor(modality=modality)
        def box_pos(obs_cache):
            return np.array(self.sim.data.body_xpos[self.box_body_id])

        @sensor(modality=modality)
        def box_quat(obs_cache):
            return convert_quat(np.array(self.sim.data.body_xquat[self.box_body_id]), to="xyzw")

        @sensor(modality=modality)
        def target_pos(obs_cache):
            return np.array(self.sim.data.mocap_pos[self.ghost_mocap_id])

        @sensor(modality=modality)
        def target_quat(obs_cache):
            return convert_quat(np.array(self.sim.data.mocap_quat[self.ghost_mocap_id]), to="xyzw")

        @sensor(modality=modality)
        def box_to_target_pos(obs_cache):
            return np.array(self.sim.data.mocap_pos[self.ghost_mocap_id] - self.sim.data.body_xpos[self.box_body_id])

        sensors = [box_pos, box_quat, target_pos, target_quat, box_to_target_pos]
        for s in sensors:
            observables[s.__name__] = Observable(name=s.__name__, sensor=s, sampling_rate=self.control_freq)
        return observables

    def _reset_internal(self):
        """Box at ``box_init_pose`` at rest, ghost at the initial target."""
        super()._reset_internal()
        if not self.deterministic_reset:
            data = self.sim.data
            data.qpos[self.box_qpos_adr : self.box_qpos_adr + 7] = self.box_init_pose
            data.qvel[self.box_qvel_adr : self.box_qvel_adr + 6] = 0.0
            data.mocap_pos[self.ghost_mocap_id] = self._initial_target[:3]
            data.mocap_quat[self.ghost_mocap_id] = self._initial_target[3:]

    def visualize(self, vis_settings):
        """robosuite's visualisation, with the gripper site coloured by distance to the box."""
        super().visualize(vis_settings=vis_settings)
        if vis_settings["grippers"]:
            self._visualize_gripper_to_target(gripper=self.robots[0].gripper, target=self.box)

    # ------------------------------------------------------------------ task-specific API

    @property
    def box_pose(self) -> np.ndarray:
        """(7,) box pose in the world frame, ``[x, y, z, qw, qx, qy, qz]`` (a copy)."""
        return np.array(self.sim.data.qpos[self.box_qpos_adr : self.box_qpos_adr + 7])

    @property
    def target_pose(self) -> np.ndarray:
        """(7,) ghost (target) pose in the world frame, ``[x, y, z, qw, qx, qy, qz]``."""
        data = self.sim.data
        return np.concatenate([data.mocap_pos[self.ghost_mocap_id], data.mocap_quat[self.ghost_mocap_id]])

    def set_target(self, pose) -> None:
        """Move the ghost box to ``pose`` (7,) ``[x, y, z, qw, qx, qy, qz]``, world frame.

        The mocap pose is part of MuJoCo's state, so snapshots and recorded demos keep it.
        """
        self.sim.data.mocap_pos[self.ghost_mocap_id] = pose[:3]
        self.sim.data.mocap_quat[self.ghost_mocap_id] = pose[3:]

    def set_box_pose(self, pose) -> None:
        """Place the box at ``pose`` (7,) at rest, and recompute derived quantities."""
        self.sim.data.qpos[self.box_qpos_adr : self.box_qpos_adr + 7] = pose
        self.sim.data.qvel[self.box_qvel_adr : self.box_qvel_adr + 6] = 0.0
        self.sim.forward()


_ROBOT_MODEL_LOCK = threading.Lock()


@contextlib.contextmanager
def _robot_models_compiled_without_visual_meshes() -> Iterator[None]:
    """Within: robosuite's ``RobotModel.set_mujoco_model()`` compiles the robot without its
    visual meshes. robosuite's ``Robot.load_model`` offers no other way in, so the class's method
    is replaced while a PushBox loads its robots, under a lock the PushBoxes share."""
    original = RobotModel.set_mujoco_model

    def set_mujoco_model(robot_model, mujoco_model=None):
        if mujoco_model is None:
            mujoco_model = mujoco.MjModel.from_xml_string(without_visual_meshes(robot_model.get_xml()))
        original(robot_model, mujoco_model)

    with _ROBOT_MODEL_LOCK:
        RobotModel.set_mujoco_model = set_mujoco_model
        try:
            yield
        finally:
            RobotModel.set_mujoco_model = original


def _collide_only(model: mujoco.MjModel, geoms: list[int]) -> None:
    """Take every geom of ``model`` but ``geoms`` out of collision (contype = conaffinity = 0)."""
    others = np.setdiff1d(np.arange(model.ngeom), geoms)
    model.geom_contype[others] = 0
    model.geom_conaffinity[others] = 0


def yaw_difference(quat_a, quat_b) -> float:
    """Signed yaw of ``a`` relative to ``b`` about the world z axis, radians in (-π, π].

    Quaternions are ``(w, x, y, z)``.
    """
    yaw_a = Rotation.from_quat(np.roll(quat_a, -1)).as_euler("ZYX")[0]
    yaw_b = Rotation.from_quat(np.roll(quat_b, -1)).as_euler("ZYX")[0]
    return float((yaw_a - yaw_b + np.pi) % (2 * np.pi) - np.pi)
