"""The iiwa 14 + gripper model: kinematics, masses, limits, actuators, gripper attachment."""

import mujoco
import numpy as np
import pytest

from openad_gym.control.robot import (
    ARM_JOINTS,
    FINGER_JOINTS,
    HOME_Q,
    JOINT_LIMITS,
    MAX_OPENING,
    TORQUE_LIMITS,
    asset_path,
    compile_spec,
    robot_spec,
)


@pytest.fixture(scope="module")
def arm_model():
    return mujoco.MjModel.from_xml_path(str(asset_path("iiwa14.xml")))


def test_flange_is_1306_mm_above_base_at_zero(arm_model):
    data = mujoco.MjData(arm_model)
    mujoco.mj_forward(arm_model, data)
    flange = data.site("flange").xpos
    base = data.body("base").xpos
    np.testing.assert_allclose(flange - base, [0.0, 0.0, 1.306], atol=1e-9)


def test_link_masses_and_limits_match_published_model(arm_model):
    masses = [arm_model.body(f"link{i}").mass[0] for i in range(1, 8)]
    np.testing.assert_allclose(masses, [5.76, 6.35, 3.5, 3.5, 3.5, 1.8, 1.2])
    ranges = np.array([arm_model.joint(name).range for name in ARM_JOINTS])
    np.testing.assert_allclose(ranges[:, 1], JOINT_LIMITS)
    np.testing.assert_allclose(ranges[:, 0], -JOINT_LIMITS)
    forces = np.array([arm_model.actuator(f"act{i}").forcerange for i in range(1, 8)])
    np.testing.assert_allclose(forces[:, 1], TORQUE_LIMITS)
    assert all(arm_model.body_gravcomp[arm_model.body(f"link{i}").id] == 1.0 for i in range(1, 8))


def test_gripper_attached_with_tcp_between_pads():
    model = compile_spec(robot_spec())
    data = mujoco.MjData(model)
    data.qpos[: len(HOME_Q)] = HOME_Q
    for j in FINGER_JOINTS:
        data.joint(j).qpos = 0.02
    mujoco.mj_forward(model, data)
    tcp = data.site("tcp").xpos
    mid = (data.geom("left_pad").xpos + data.geom("right_pad").xpos) / 2
    np.testing.assert_allclose(tcp, mid, atol=1e-9)
    # The tool centre is 0.145 m along the flange's z axis.
    flange_z = data.site("flange").xmat.reshape(3, 3)[:, 2]
    np.testing.assert_allclose(tcp - data.site("flange").xpos, 0.145 * flange_z, atol=1e-9)
    assert model.actuator("gripper").ctrlrange[1] == pytest.approx(MAX_OPENING)


def test_home_pose_points_tool_down_over_the_table():
    model = compile_spec(robot_spec())
    data = mujoco.MjData(model)
    data.qpos[:7] = HOME_Q
    mujoco.mj_forward(model, data)
    np.testing.assert_allclose(data.site("tcp").xpos, [0.55, 0.0, 0.35], atol=1e-4)
    tool_z = data.site("tcp").xmat.reshape(3, 3)[:, 2]
    np.testing.assert_allclose(tool_z, [0, 0, -1], atol=1e-4)


def test_kinematic_variant_has_only_the_arm_dofs():
    model = compile_spec(robot_spec(finger_joints=False, fixed_opening=0.04))
    assert model.nq == 7 and model.nu == 7 and model.neq == 0
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    gap = np.linalg.norm(data.geom("left_pad").xpos - data.geom("right_pad").xpos) - 2 * 0.003
    assert gap == pytest.approx(0.04, abs=1e-9)


def test_bad_fixed_opening_and_missing_asset_are_errors():
    with pytest.raises(ValueError, match="fixed_opening"):
        robot_spec(finger_joints=False, fixed_opening=0.2)
    with pytest.raises(FileNotFoundError, match="nope.xml"):
        asset_path("nope.xml")
