"""The robot model: the iiwa 14 MJCF with the gripper attached at its flange, and its named parts.

Both the simulation scene and the IK controller build their models from :func:`robot_spec`, so the
names below are the one place the rest of the project learns what the robot's joints, actuators,
sites and geoms are called.
"""

from __future__ import annotations

import warnings
from importlib import resources
from pathlib import Path

import mujoco
import numpy as np

ARM_JOINTS: tuple[str, ...] = tuple(f"joint{i}" for i in range(1, 8))
ARM_ACTUATORS: tuple[str, ...] = tuple(f"act{i}" for i in range(1, 8))
GRIPPER_ACTUATOR = "gripper"
FINGER_JOINTS: tuple[str, str] = ("left_finger_joint", "right_finger_joint")
FINGER_BODIES: tuple[str, str] = ("left_finger", "right_finger")
PAD_GEOMS: tuple[str, str] = ("left_pad", "right_pad")
GRIPPER_GEOMS: tuple[str, ...] = ("coupling", "palm", "left_finger_link", "left_pad", "right_finger_link", "right_pad")
ARM_GEOMS: tuple[str, ...] = ("base_col",) + tuple(f"link{i}_col" for i in range(1, 8))
TCP_SITE = "tcp"
FLANGE_SITE = "flange"
GRIPPER_BODY = "gripper_base"
MAX_OPENING = 0.085  # m, pad-to-pad stroke of the Robotiq 2F-85

# Joint limits (rad) of the LBR iiwa 14 R820 and its maximum joint speeds (rad/s, KUKA data sheet).
JOINT_LIMITS = np.array([2.96706, 2.0944, 2.96706, 2.0944, 2.96706, 2.0944, 3.05433])
JOINT_SPEED_LIMITS = np.array([1.483, 1.483, 1.745, 1.309, 2.268, 2.356, 2.356])
TORQUE_LIMITS = np.array([320.0, 320.0, 176.0, 176.0, 110.0, 40.0, 40.0])

# Home pose: the tool-centre point at (0.55, 0, 0.35) m from the robot base, pointing down,
# fingers closing along the world y axis (found with IKController.solve; checked in tests/test_robot.py).
HOME_Q = np.array([0.0, 0.41535, 0.0, -1.46877, 0.0, 1.25747, 0.0])

_PREFIX = "gripper/"


def asset_path(name: str) -> Path:
    """Path of a packaged MJCF file under ``openad_gym.assets``."""
    path = Path(str(resources.files("openad_gym.assets") / name))
    if not path.is_file():
        raise FileNotFoundError(f"asset {name!r} not found at {path}")
    return path


def _strip(name: str | None) -> str | None:
    return name[len(_PREFIX):] if name and name.startswith(_PREFIX) else name


def robot_spec(finger_joints: bool = True, fixed_opening: float = MAX_OPENING) -> mujoco.MjSpec:
    """A fresh MjSpec of the iiwa 14 with the gripper attached at the ``flange`` site.

    The gripper spec is attached with ``MjSpec.attach`` under a temporary prefix, which is then
    removed so the gripper's names (``tcp``, ``left_pad``...) read the same as in its MJCF.
    With ``finger_joints=False`` the fingers are welded at ``fixed_opening`` (metres between the
    pads) and the gripper's equality and actuator are dropped: a purely kinematic arm for IK,
    whose only degrees of freedom are the seven arm joints.
    """
    if not 0.0 <= fixed_opening <= MAX_OPENING:
        raise ValueError(f"fixed_opening must be in [0, {MAX_OPENING}] m, got {fixed_opening}")
    arm = mujoco.MjSpec.from_file(str(asset_path("iiwa14.xml")))
    gripper = mujoco.MjSpec.from_file(str(asset_path("gripper.xml")))
    arm.attach(gripper, site=arm.site(FLANGE_SITE), prefix=_PREFIX)
    for collection in (arm.bodies, arm.geoms, arm.sites, arm.joints, arm.equalities, arm.actuators):
        for element in collection:
            element.name = _strip(element.name)
    for eq in arm.equalities:
        eq.name1, eq.name2 = _strip(eq.name1), _strip(eq.name2)
    for act in arm.actuators:
        act.target = _strip(act.target)
    if not finger_joints:
        for eq in list(arm.equalities):
            arm.delete(eq)
        arm.delete(arm.actuator(GRIPPER_ACTUATOR))
        for joint_name, body_name, sign in zip(FINGER_JOINTS, FINGER_BODIES, (1.0, -1.0)):
            arm.delete(arm.joint(joint_name))
            arm.body(body_name).pos = [0.0, sign * fixed_opening / 2.0, 0.0]
    return arm


def compile_spec(spec: mujoco.MjSpec) -> mujoco.MjModel:
    """Compile a spec, turning MuJoCo's compile errors into a ValueError that says so."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            return spec.compile()
        except Exception as err:  # mujoco raises a bare ValueError/RuntimeError with its message
            raise ValueError(f"MuJoCo could not compile the scene: {err}") from err


def name_ids(model: mujoco.MjModel, obj: mujoco.mjtObj, names: tuple[str, ...]) -> np.ndarray:
    """Ids of named elements; a missing name is a ValueError naming it."""
    ids = []
    for name in names:
        i = mujoco.mj_name2id(model, obj, name)
        if i < 0:
            raise ValueError(f"model has no {obj.name[6:].lower()} named {name!r}")
        ids.append(i)
    return np.asarray(ids, dtype=np.int64)


def arm_qpos_adr(model: mujoco.MjModel) -> np.ndarray:
    """qpos addresses of the seven arm joints in ``model``."""
    return model.jnt_qposadr[name_ids(model, mujoco.mjtObj.mjOBJ_JOINT, ARM_JOINTS)].copy()


def arm_dof_adr(model: mujoco.MjModel) -> np.ndarray:
    """qvel addresses of the seven arm joints in ``model``."""
    return model.jnt_dofadr[name_ids(model, mujoco.mjtObj.mjOBJ_JOINT, ARM_JOINTS)].copy()
