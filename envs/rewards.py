"""Rewards: ``reward_mode="dense"`` (staged shaping toward the ground-truth region) or ``"sparse"``.

Dense Touch follows the early learning probe (what made touching learnable by PPO in minutes):
minus the distance from the nearer fingertip (the pads' lower edge centres) to the nearest
ground-truth region point, plus a success bonus, minus a penalty for shoving the object away.

Dense Grasp is staged (reach, align, close, lift, hold), each stage bounded so a later stage
always pays more than an earlier one:

- reach: ``1 - tanh(10 d)`` with ``d`` the tool-centre distance to the region;
- align: up to 1 for pads touching the object, counted only for contacts in the goal region;
- close: 1 when both pads touch the object in the region;
- lift: up to 2 for raising the object (while grasped in the region) toward ``LIFT_HEIGHT``;
- hold: ``HOLD_BONUS`` each step the lifted grasp lasts, and ``SUCCESS_BONUS`` on success.

Grasp primitive (``control_mode="pd_ee_delta_pos_yaw_grasp"``): minus the tool-centre distance
to the region each step plus the success bonus, Touch-style: ending an episode early never pays,
so the policy gains nothing by grasping before it is in place.

Sparse: 1 on a success step, 0 otherwise.
"""

from __future__ import annotations

import math
from typing import Any

from openad_gym.envs.success import LIFT_HEIGHT

REWARD_MODES = ("dense", "sparse")
SUCCESS_BONUS = 10.0
HOLD_BONUS = 1.0
PUSH_PENALTY = 5.0  # per metre the object is shoved from where it rested (Touch)


def check_reward_mode(mode: str) -> str:
    if mode not in REWARD_MODES:
        raise ValueError(f"unknown reward_mode {mode!r}; use one of {REWARD_MODES}")
    return mode


def touch_reward(mode: str, facts: dict[str, Any]) -> float:
    """Touch reward for one step from its facts (``OpenADTouchEnv.evaluate``)."""
    if mode == "sparse":
        return float(facts["success"])
    return (-facts["distance"] - PUSH_PENALTY * max(facts["object_shift"] - 0.01, 0.0)
            + (SUCCESS_BONUS if facts["success"] else 0.0))


def grasp_reward(mode: str, facts: dict[str, Any]) -> float:
    """Grasp reward for one step from its facts (``OpenADGraspEnv.evaluate``; the stages: module doc)."""
    if mode == "sparse":
        return float(facts["success"])
    reward = 1.0 - math.tanh(10.0 * facts["distance"])
    reward += 0.5 * min(facts["pads_touching"], 2)
    if facts["grasped"]:
        reward += 1.0 + 2.0 * min(max(facts["height_gain"], 0.0) / LIFT_HEIGHT, 1.0)
    if facts["holding"]:
        reward += HOLD_BONUS
    if facts["success"]:
        reward += SUCCESS_BONUS
    return reward


def grasp_primitive_reward(mode: str, minus_distance: float, success: bool) -> float:
    """Grasp reward of one step under the grasp primitive (see the module doc)."""
    if mode == "sparse":
        return float(success)
    return minus_distance + (SUCCESS_BONUS if success else 0.0)
