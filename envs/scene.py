"""The simulated work cell: iiwa 14 + gripper on a pedestal, a table, a depth camera, one object.

The scene is composed with ``MjSpec``: a base spec (robot, table, floor, lights, camera) is built
once; :meth:`Scene.set_object` swaps the one object body in it and recompiles, which replaces
``scene.model`` and ``scene.data`` (callers must re-read them after a swap). The tabletop is the
plane z = ``table_top_z``; the robot base stands on a pedestal level with it at the world origin.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import mujoco
import numpy as np

from openad_gym.control.gripper import Gripper
from openad_gym.control.ik import IKConfig, IKController
from openad_gym.control.robot import (
    ARM_ACTUATORS,
    GRIPPER_ACTUATOR,
    GRIPPER_GEOMS,
    HOME_Q,
    MAX_OPENING,
    PAD_GEOMS,
    TCP_SITE,
    arm_dof_adr,
    arm_qpos_adr,
    compile_spec,
    name_ids,
    robot_spec,
)
from openad_gym.objects.base import ObjectInstance
from openad_gym.objects.mjcf import add_object
from openad_gym.transforms import look_at_quat, tool_yaw, yaw_quat

ROBOT_BASE_XY = np.zeros(2)
"""World (x, y) of the iiwa's base: a horizontal grasp's approaches are judged from it."""

OBJECT_BODY = "object"
OBJECT_JOINT = "object/free"  # add_object's freejoint name; geoms are "object/<part name>"
TABLE_GEOM = "table_top"
CAMERA_NAME = "depth_camera"
CAMERA_BODY = "camera_body"
WORLD_CONTYPE, WORLD_CONAFFINITY = 1, 3  # touches the robot (contype 2) and other world geoms


@dataclass
class SceneConfig:
    """Layout and simulation settings of the work cell (metres, seconds, degrees)."""

    timestep: float = 0.002
    n_substeps: int = 25  # 25 x 2 ms = 20 Hz control
    table_top_z: float = 0.0
    table_center: tuple[float, float] = (0.7, 0.0)
    table_half_size: tuple[float, float] = (0.42, 0.6)  # x, y half extents of the top
    table_thickness: float = 0.04
    floor_depth: float = 0.75  # floor this far below the tabletop
    camera_pos: tuple[float, float, float] = (1.15, 0.0, 0.5)
    camera_target: tuple[float, float, float] = (0.62, 0.0, 0.04)
    camera_fovy: float = 58.0  # RealSense D435 depth: 87 x 58 degrees
    camera_resolution: tuple[int, int] = (96, 72)  # width, height
    shadows: bool = False  # shadows cost ~35 ms a frame on a CPU renderer
    home_q: tuple[float, ...] = tuple(HOME_Q)
    object_condim: int = 4  # contact dimension of object geoms (4: torsional friction for grasps)
    integrator: str = "implicitfast"
    sleep: bool = True  # let resting objects sleep (MuJoCo islands); contact with the robot wakes them

    def __post_init__(self) -> None:
        if self.timestep <= 0 or self.n_substeps < 1:
            raise ValueError(f"SceneConfig: timestep {self.timestep} and n_substeps {self.n_substeps} must be positive")
        if len(self.home_q) != 7:
            raise ValueError(f"SceneConfig: home_q must have 7 entries, got {len(self.home_q)}")
        w, h = self.camera_resolution
        if w < 1 or h < 1:
            raise ValueError(f"SceneConfig: camera_resolution must be positive, got {self.camera_resolution}")
        if not 1.0 < self.camera_fovy < 179.0:
            raise ValueError(f"SceneConfig: camera_fovy must be in (1, 179) degrees, got {self.camera_fovy}")

    @property
    def control_dt(self) -> float:
        """Seconds of simulated time per control step."""
        return self.timestep * self.n_substeps


def add_table(spec: mujoco.MjSpec, cfg: SceneConfig, visual: bool = True) -> None:
    """Add the tabletop (a collision box whose top face is z = table_top_z); legs and pedestal if ``visual``."""
    hx, hy = cfg.table_half_size
    cx, cy = cfg.table_center
    t = cfg.table_thickness
    world = spec.worldbody
    world.add_geom(
        name=TABLE_GEOM, type=mujoco.mjtGeom.mjGEOM_BOX, size=[hx, hy, t / 2],
        pos=[cx, cy, cfg.table_top_z - t / 2], rgba=[0.72, 0.6, 0.45, 1], friction=[0.8, 0.005, 0.0001],
        contype=WORLD_CONTYPE, conaffinity=WORLD_CONAFFINITY,
    )
    if not visual:
        return
    leg_h = (cfg.floor_depth - t) / 2
    for sx in (-1, 1):
        for sy in (-1, 1):
            world.add_geom(
                type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.025, 0.025, leg_h],
                pos=[cx + sx * (hx - 0.04), cy + sy * (hy - 0.04), cfg.table_top_z - t - leg_h],
                rgba=[0.5, 0.4, 0.3, 1], contype=0, conaffinity=0,
            )
    world.add_geom(
        name="pedestal", type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.13, 0.13, cfg.floor_depth / 2],
        pos=[0, 0, cfg.table_top_z - cfg.floor_depth / 2], rgba=[0.35, 0.35, 0.38, 1],
        contype=WORLD_CONTYPE, conaffinity=WORLD_CONAFFINITY,
    )


def _place_robot(spec: mujoco.MjSpec, cfg: SceneConfig) -> None:
    spec.body("base").pos = [0.0, 0.0, cfg.table_top_z]


def ik_spec(cfg: SceneConfig) -> mujoco.MjSpec:
    """The kinematic model the IK controller works on: arm, welded-open gripper and the tabletop."""
    spec = robot_spec(finger_joints=False, fixed_opening=MAX_OPENING)
    _place_robot(spec, cfg)
    add_table(spec, cfg, visual=False)
    return spec


class Scene:
    """Robot + gripper + table + depth camera + one object, simulated with MuJoCo.

    Attributes read by the env and perception layers: ``model``, ``data``, ``tcp_site_id``,
    ``pad_geom_ids``, ``gripper_geom_ids``, ``table_geom_id``, ``object_body_id``,
    ``object_geom_ids``, ``camera_name``, ``gripper`` (a :class:`Gripper` bound to the model),
    ``arm_qpos_adr`` / ``arm_dof_adr`` and ``object_qpos_adr``. ``last_rebuild_ms`` is the cost of
    the latest :meth:`set_object`.
    """

    def __init__(self, config: SceneConfig | None = None, obj: ObjectInstance | None = None,
                 pos: tuple[float, ...] = (0.62, 0.0), yaw: float = 0.0) -> None:
        self.config = config or SceneConfig()
        self.camera_name = CAMERA_NAME
        self._empty_spec = self._base_spec()  # the scene without an object; each object gets a copy
        self._spec = self._empty_spec.copy()
        self.object: ObjectInstance | None = None
        self.last_rebuild_ms = 0.0
        self.model: mujoco.MjModel
        self.data: mujoco.MjData
        if obj is None:
            self._compile()
            self.reset_robot()
        else:
            self.set_object(obj, pos, yaw)

    # Building -----------------------------------------------------------------------------------
    def _base_spec(self) -> mujoco.MjSpec:
        cfg = self.config
        spec = robot_spec(finger_joints=True)
        spec.modelname = "openad_scene"
        spec.option.timestep = cfg.timestep
        spec.option.integrator = getattr(mujoco.mjtIntegrator, f"mjINT_{cfg.integrator.upper()}")
        spec.option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
        spec.option.impratio = 10.0
        if cfg.sleep:
            spec.option.enableflags |= int(mujoco.mjtEnableBit.mjENBL_SLEEP)
        spec.visual.headlight.ambient = [0.4, 0.4, 0.4]
        spec.visual.headlight.diffuse = [0.5, 0.5, 0.5]
        w, h = cfg.camera_resolution
        spec.visual.global_.offwidth = max(640, int(w))
        spec.visual.global_.offheight = max(480, int(h))
        _place_robot(spec, cfg)
        world = spec.worldbody
        world.add_geom(
            name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[3, 3, 0.05],
            pos=[0, 0, cfg.table_top_z - cfg.floor_depth], rgba=[0.82, 0.82, 0.85, 1],
            contype=WORLD_CONTYPE, conaffinity=WORLD_CONTYPE,  # catches dropped objects; the arm cannot reach it
        )
        add_table(spec, cfg, visual=True)
        world.add_light(name="key_light", pos=[0.6, -0.6, 2.0], dir=[0, 0.3, -1], castshadow=cfg.shadows,
                        diffuse=[0.6, 0.6, 0.6])
        cam_pos = np.asarray(cfg.camera_pos, float)
        cam_body = world.add_body(name=CAMERA_BODY, pos=cam_pos, quat=look_at_quat(cam_pos, np.asarray(cfg.camera_target)))
        cam = cam_body.add_camera(name=CAMERA_NAME, fovy=cfg.camera_fovy)
        cam.resolution = [int(w), int(h)]
        return spec

    def _add_object_body(self, obj: ObjectInstance, pos: np.ndarray, yaw: float) -> None:
        # The object library's own builder: one free body, one geom per part (contype 1 /
        # conaffinity 1, so it touches the table and the robot's contype-2 geoms).
        add_object(self._spec, obj, name=OBJECT_BODY, pos=pos, quat=yaw_quat(yaw), free=True,
                   condim=self.config.object_condim)

    def _compile(self) -> None:
        self.model = compile_spec(self._spec)
        self.data = mujoco.MjData(self.model)
        m = self.model
        self.arm_qpos_adr = arm_qpos_adr(m)
        self.arm_dof_adr = arm_dof_adr(m)
        self.arm_actuator_ids = name_ids(m, mujoco.mjtObj.mjOBJ_ACTUATOR, ARM_ACTUATORS)
        self.gripper_actuator_id = int(name_ids(m, mujoco.mjtObj.mjOBJ_ACTUATOR, (GRIPPER_ACTUATOR,))[0])
        self.tcp_site_id = int(name_ids(m, mujoco.mjtObj.mjOBJ_SITE, (TCP_SITE,))[0])
        self.pad_geom_ids = name_ids(m, mujoco.mjtObj.mjOBJ_GEOM, PAD_GEOMS)
        self.gripper_geom_ids = name_ids(m, mujoco.mjtObj.mjOBJ_GEOM, GRIPPER_GEOMS)
        self.table_geom_id = int(name_ids(m, mujoco.mjtObj.mjOBJ_GEOM, (TABLE_GEOM,))[0])
        self.camera_id = int(name_ids(m, mujoco.mjtObj.mjOBJ_CAMERA, (CAMERA_NAME,))[0])
        self.object_body_id = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, OBJECT_BODY)
        if self.object_body_id >= 0:
            self.object_geom_ids = np.flatnonzero(m.geom_bodyid == self.object_body_id)
            jnt = int(name_ids(m, mujoco.mjtObj.mjOBJ_JOINT, (OBJECT_JOINT,))[0])
            self.object_qpos_adr = int(m.jnt_qposadr[jnt])
        else:
            self.object_geom_ids = np.zeros(0, dtype=np.int64)
            self.object_qpos_adr = -1
        self.gripper = Gripper(m)
        # The home state: robot at home, gripper open, object where it was placed.
        qpos = m.qpos0.copy()
        qpos[self.arm_qpos_adr] = self.config.home_q
        ctrl = np.zeros(m.nu)
        ctrl[self.arm_actuator_ids] = self.config.home_q
        ctrl[self.gripper_actuator_id] = MAX_OPENING
        self._home_qpos, self._home_ctrl = qpos, ctrl

    def set_object(self, obj: ObjectInstance, pos: tuple[float, ...] = (0.62, 0.0), yaw: float = 0.0) -> None:
        """Replace the object with ``obj`` standing on the table at ``pos`` (x, y) or (x, y, z), turned by ``yaw``.

        Recompiles the model: ``model`` and ``data`` are new objects afterwards, the robot is at
        home with the gripper open. The cost is kept in ``last_rebuild_ms``.
        """
        if not isinstance(obj, ObjectInstance):
            raise ValueError(f"set_object expects an ObjectInstance, got {type(obj).__name__}")
        if not obj.parts and obj.shape is None:
            raise ValueError(f"object {obj.category!r} has no parts and no mesh shape")
        p = np.asarray(pos, dtype=float).ravel()
        if p.size == 2:
            p = np.array([p[0], p[1], self.config.table_top_z])
        if p.size != 3 or not np.all(np.isfinite(p)) or not np.isfinite(yaw):
            raise ValueError(f"set_object: pos must be 2 or 3 finite numbers and yaw finite, got {pos}, {yaw}")
        t0 = time.perf_counter()
        # a fresh copy, not a deletion: deleting a mesh object's pieces one by one cost more than its compile
        self._spec = self._empty_spec.copy()
        self._add_object_body(obj, p, float(yaw))
        self.object = obj
        self._compile()
        self.reset_robot()
        self.last_rebuild_ms = (time.perf_counter() - t0) * 1e3

    # Running ------------------------------------------------------------------------------------
    def reset_robot(self, q: np.ndarray | None = None, opening: float = MAX_OPENING) -> None:
        """Put the arm at ``q`` (home by default) at rest, the gripper at ``opening``, the object as placed."""
        q = np.asarray(self.config.home_q if q is None else q, dtype=float)
        if q.shape != (7,) or not np.all(np.isfinite(q)):
            raise ValueError(f"reset_robot: q must be 7 finite joint angles, got {q}")
        mujoco.mj_resetData(self.model, self.data)
        self.data.qpos[:] = self._home_qpos
        self.data.qpos[self.arm_qpos_adr] = q
        half = float(np.clip(opening, 0.0, MAX_OPENING)) / 2.0
        self.data.qpos[self.gripper.finger_qpos_adr] = half
        self.data.ctrl[:] = self._home_ctrl
        self.data.ctrl[self.arm_actuator_ids] = q
        self.gripper.set_opening(self.data, opening)
        mujoco.mj_forward(self.model, self.data)

    def step(self, ctrl: np.ndarray | None = None, n_substeps: int | None = None) -> None:
        """Advance physics ``n_substeps`` (config default) steps holding ``ctrl``.

        ``ctrl`` is either all ``model.nu`` actuator controls or the 7 arm joint targets (the
        gripper keeps its command); ``None`` keeps the current controls.
        """
        if ctrl is not None:
            c = np.asarray(ctrl, dtype=float).ravel()
            if not np.isfinite(c).all():
                raise ValueError(f"step: ctrl contains non-finite values {c}")
            if c.size == 7:
                self.data.ctrl[self.arm_actuator_ids] = c
            elif c.size == self.model.nu:
                self.data.ctrl[:] = c
            else:
                raise ValueError(f"step: ctrl must have 7 or {self.model.nu} entries, got {c.size}")
        n = self.config.n_substeps if n_substeps is None else int(n_substeps)
        if n < 1:
            raise ValueError(f"step: n_substeps must be >= 1, got {n_substeps}")
        mujoco.mj_step(self.model, self.data, nstep=n)

    # Reading ------------------------------------------------------------------------------------
    @property
    def tcp_pos(self) -> np.ndarray:
        """World position of the tool-centre point."""
        return self.data.site_xpos[self.tcp_site_id].copy()

    @property
    def tcp_mat(self) -> np.ndarray:
        """World rotation matrix (3, 3) of the tool-centre frame."""
        return self.data.site_xmat[self.tcp_site_id].reshape(3, 3).copy()

    @property
    def arm_q(self) -> np.ndarray:
        """Measured arm joint angles."""
        return self.data.qpos[self.arm_qpos_adr].copy()

    def object_frame(self) -> tuple[np.ndarray, np.ndarray]:
        """World position and rotation matrix (3, 3) of the object body (copies): the object frame."""
        d, b = self.data, self.object_body_id
        return d.xpos[b].copy(), d.xmat[b].reshape(3, 3).copy()

    def tcp_yaw(self) -> float:
        """Yaw (rad) of the top-down tool (:func:`openad_gym.transforms.tool_yaw`)."""
        return tool_yaw(self.data.site_xmat[self.tcp_site_id].reshape(3, 3))

    def fingertips(self) -> np.ndarray:
        """(2, 3) world points at the tips of the two pads (the pads' lower edge centres), left, right."""
        d, g = self.data, self.pad_geom_ids
        return d.geom_xpos[g] + d.geom_xmat[g][:, 2::3] * self.model.geom_size[g, 2:3]  # centre + z axis * half z

    def finger_geoms(self) -> list[list[int]]:
        """Geom ids of each finger (pad and link), left then right."""
        m = self.model
        groups = []
        for side in ("left", "right"):
            ids = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, f"{side}_{part}") for part in ("pad", "finger_link")]
            groups.append([i for i in ids if i >= 0])
        return groups

    def object_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """World position and quaternion (w, x, y, z) of the object body."""
        if self.object_body_id < 0:
            raise ValueError("the scene has no object; call set_object first")
        return self.data.xpos[self.object_body_id].copy(), self.data.xquat[self.object_body_id].copy()

    def ik_spec(self) -> mujoco.MjSpec:
        """The kinematic spec (arm, welded gripper, tabletop) for :class:`IKController`."""
        return ik_spec(self.config)

    def make_controller(self, config: IKConfig | None = None) -> IKController:
        """An :class:`IKController` on this scene's kinematic model, reset to the arm's current pose.

        Without ``config`` the default workspace is raised with the tabletop (``table_top_z``).
        """
        cfg = config or IKConfig()
        if config is None and self.config.table_top_z != 0.0:
            lo, hi = list(cfg.workspace_lo), list(cfg.workspace_hi)
            lo[2] += self.config.table_top_z
            hi[2] += self.config.table_top_z
            cfg = IKConfig(workspace_lo=tuple(lo), workspace_hi=tuple(hi))
        controller = IKController(compile_spec(self.ik_spec()), cfg)
        controller.reset(self.arm_q)
        return controller
