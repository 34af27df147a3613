"""Gripper commands, measured opening, finger coupling, pad contacts and the grasp check."""

import mujoco
import numpy as np
import pytest

from openad_gym.control.gripper import Gripper, grasp_check
from openad_gym.control.robot import MAX_OPENING
from openad_gym.envs.scene import Scene
from openad_gym.objects.base import ObjectInstance, Part


def settle(scene, steps=20):
    for _ in range(steps):
        scene.step()


@pytest.fixture()
def scene():
    return Scene()


def test_open_and_close_reach_their_stroke_with_fingers_coupled(scene):
    g = scene.gripper
    g.close(scene.data)
    settle(scene)
    assert g.opening(scene.data) == pytest.approx(0.0, abs=1e-3)
    g.open(scene.data)
    settle(scene)
    assert g.opening(scene.data) == pytest.approx(MAX_OPENING, abs=1e-3)
    g.set_opening(scene.data, 0.04)
    settle(scene)
    assert g.opening(scene.data) == pytest.approx(0.04, abs=1e-3)
    left, right = scene.data.qpos[g.finger_qpos_adr]
    assert left == pytest.approx(right, abs=5e-4)
    # The measured opening is the real gap between the pad faces.
    gap = abs(scene.data.geom_xpos[g.pad_geom_ids[0]] - scene.data.geom_xpos[g.pad_geom_ids[1]])
    assert np.linalg.norm(gap) - 2 * 0.003 == pytest.approx(g.opening(scene.data), abs=1e-4)


def test_opening_command_is_clipped_and_nan_is_refused(scene):
    g = scene.gripper
    assert g.set_opening(scene.data, 0.5) == MAX_OPENING
    assert g.set_opening(scene.data, -1.0) == 0.0
    g.set_opening(scene.data, 0.03)
    with pytest.raises(ValueError, match="finite"):
        g.set_opening(scene.data, float("nan"))
    assert g.command(scene.data) == pytest.approx(0.03)


def test_grasp_check_needs_both_pads_on_the_same_body():
    half = 0.02
    obj = ObjectInstance("Bottle", {}, (Part("body", "box", (half, half, 0.05), (0, 0, 0.05)),), ())
    scene = Scene(obj=obj, pos=(0.6, 0.0))
    # Put the open gripper around the box with the IK, then close.
    ik = scene.make_controller()
    for target in ([0.6, 0.0, 0.2], [0.6, 0.0, 0.06]):
        for _ in range(40):
            ik.set_target(target, yaw=0.0)
            scene.step(ik.compute(scene.data))
    assert not scene.gripper.grasp_check(scene.data, scene.object_body_id)
    scene.gripper.close(scene.data)
    for _ in range(10):
        scene.step(ik.compute(scene.data))
    assert scene.gripper.grasp_check(scene.data, scene.object_body_id)
    assert grasp_check(scene.model, scene.data, scene.object_body_id)
    contacts = scene.gripper.pad_contacts(scene.data, scene.object_body_id)
    assert {c.pad for c in contacts} == {0, 1} and all(c.normal_force > 0 for c in contacts)
    for c in contacts:  # contact points lie on the box's side faces, between the pads
        assert abs(abs(c.pos[1]) - half) < 3e-3
    assert scene.gripper.opening(scene.data) == pytest.approx(2 * half, abs=2e-3)
    # The table is a body too (the world): the pads do not touch it.
    assert not grasp_check(scene.model, scene.data, 0)
    with pytest.raises(ValueError, match="body id 999"):
        grasp_check(scene.model, scene.data, 999)


def test_gripper_needs_a_model_with_the_gripper():
    model = mujoco.MjModel.from_xml_string("<mujoco><worldbody/></mujoco>")
    with pytest.raises(ValueError, match="gripper"):
        Gripper(model)
