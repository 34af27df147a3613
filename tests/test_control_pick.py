"""Scripted picks with real physics: approach, close, lift 10 cm, hold 2 s without slip; stress run."""

import numpy as np
import pytest

from openad_gym.control.robot import JOINT_LIMITS, MAX_OPENING
from openad_gym.envs.scene import Scene
from openad_gym.objects.base import ObjectInstance, Part

STEPS_PER_S = 20  # control rate


def box_object(half=(0.025, 0.025, 0.05)):
    return ObjectInstance("Bottle", {}, (Part("body", "box", half, (0.0, 0.0, half[2]), density=500.0),), ())


def drive(scene, ik, target, yaw, steps, opening):
    for _ in range(steps):
        ik.set_target(target, yaw=yaw)
        scene.gripper.set_opening(scene.data, opening)
        scene.step(ik.compute(scene.data))


def scripted_pick(scene, grasp_point, yaw=0.0, lift=0.10):
    """Approach from above, descend, close, lift; returns (object z rise, slip over a 2 s hold, grasped)."""
    ik = scene.make_controller()
    above = grasp_point + [0, 0, 0.15]
    drive(scene, ik, above, yaw, 40, MAX_OPENING)
    drive(scene, ik, grasp_point, yaw, 40, MAX_OPENING)
    drive(scene, ik, grasp_point, yaw, 15, 0.0)
    z_before = scene.object_pose()[0][2]
    drive(scene, ik, grasp_point + [0, 0, lift], yaw, 30, 0.0)
    rise = scene.object_pose()[0][2] - z_before
    offset_start = scene.object_pose()[0] - scene.tcp_pos
    drive(scene, ik, grasp_point + [0, 0, lift], yaw, 2 * STEPS_PER_S, 0.0)
    slip = np.linalg.norm(scene.object_pose()[0] - scene.tcp_pos - offset_start)
    grasped = scene.gripper.grasp_check(scene.data, scene.object_body_id)
    assert ik.n_failures == 0
    return rise, slip, grasped


def test_pick_box():
    scene = Scene(obj=box_object(), pos=(0.6, 0.05), yaw=0.3)
    rise, slip, grasped = scripted_pick(scene, np.array([0.6, 0.05, 0.06]), yaw=0.3)
    assert grasped
    assert rise == pytest.approx(0.10, abs=0.01)
    assert slip < 3e-3
    assert scene.gripper.opening(scene.data) == pytest.approx(0.05, abs=3e-3)  # stopped by the box


def test_pick_mug_by_its_body():
    try:
        from openad_gym.objects.registry import make_object
    except ImportError as err:  # the object library is built alongside; skip until it imports
        pytest.skip(f"object registry not importable yet: {err}")
    mug = make_object("Mug", params=dict(
        radius=0.034, height=0.1, wall=0.004, handle_clearance=0.025, handle_radius=0.006,
        handle_span=0.55, segments=16,
    ))
    # The object frame centres the bounding box (handle included): the body's axis is the bottom's centre.
    axis_x, axis_y = next(p.pos for p in mug.parts if p.name == "bottom")[:2]
    scene = Scene(obj=mug, pos=(0.62, -0.05), yaw=0.0)  # handle along +x, fingers close along y
    rise, slip, grasped = scripted_pick(scene, np.array([0.62 + axis_x, -0.05 + axis_y, 0.06]), yaw=0.0)
    assert grasped
    assert rise == pytest.approx(0.10, abs=0.015)
    assert slip < 5e-3


def test_open_gripper_does_not_lift():
    scene = Scene(obj=box_object(), pos=(0.6, 0.0))
    ik = scene.make_controller()
    drive(scene, ik, np.array([0.6, 0.0, 0.21]), 0.0, 40, MAX_OPENING)
    drive(scene, ik, np.array([0.6, 0.0, 0.06]), 0.0, 40, MAX_OPENING)
    drive(scene, ik, np.array([0.6, 0.0, 0.16]), 0.0, 30, MAX_OPENING)
    assert scene.object_pose()[0][2] < 0.005
    assert not scene.gripper.grasp_check(scene.data, scene.object_body_id)


def test_random_commands_for_10000_physics_steps_stay_finite_and_in_limits():
    scene = Scene(obj=box_object(), pos=(0.6, 0.0))
    ik = scene.make_controller()
    rng = np.random.default_rng(0)
    lo, hi = np.array(ik.config.workspace_lo) - 0.2, np.array(ik.config.workspace_hi) + 0.2
    n_control = 10_000 // scene.config.n_substeps
    for k in range(n_control):
        if k % 5 == 0:
            target, yaw = rng.uniform(lo, hi), rng.uniform(-np.pi, np.pi)
            opening = rng.uniform(0.0, MAX_OPENING)
        ik.set_target(target, yaw=yaw)
        scene.gripper.set_opening(scene.data, opening)
        scene.step(ik.compute(scene.data))
        assert np.all(np.isfinite(scene.data.qpos)) and np.all(np.isfinite(scene.data.qvel))
        assert np.all(np.abs(scene.arm_q) <= JOINT_LIMITS + 0.01)
        assert 0.0 - 1e-3 <= scene.gripper.opening(scene.data) <= MAX_OPENING + 2e-3
    assert scene.data.time == pytest.approx(n_control * scene.config.control_dt)
