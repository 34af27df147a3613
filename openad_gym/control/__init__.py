"""Arm and gripper control: the robot model's names, mink differential IK, gripper commands."""

from openad_gym.control.gripper import Gripper, PadContact, grasp_check
from openad_gym.control.ik import ClipInfo, IKConfig, IKController, IKResult, top_down_quat
from openad_gym.control.robot import (
    ARM_JOINTS,
    FINGER_JOINTS,
    GRIPPER_GEOMS,
    HOME_Q,
    MAX_OPENING,
    PAD_GEOMS,
    TCP_SITE,
    robot_spec,
)

__all__ = [
    "ARM_JOINTS", "FINGER_JOINTS", "GRIPPER_GEOMS", "HOME_Q", "MAX_OPENING", "PAD_GEOMS", "TCP_SITE",
    "ClipInfo", "Gripper", "IKConfig", "IKController", "IKResult", "PadContact", "grasp_check",
    "robot_spec", "top_down_quat",
]
