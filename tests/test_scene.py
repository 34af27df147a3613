"""The scene builder: composition, names, camera, object swap cost, reset, stepping, bad input."""

import time

import mujoco
import numpy as np
import pytest

from openad_gym.control.robot import HOME_Q, MAX_OPENING
from openad_gym.envs.scene import CAMERA_NAME, Scene, SceneConfig
from openad_gym.transforms import look_at_quat
from openad_gym.objects.base import ObjectInstance, Part


def box(half=(0.03, 0.02, 0.04), name="body"):
    return ObjectInstance("Bottle", {}, (Part(name, "box", half, (0.0, 0.0, half[2])),), ())


def two_part():
    return ObjectInstance("Mug", {}, (
        Part("cup", "cylinder", (0.035, 0.05, 0.0), (0.0, 0.0, 0.05)),
        Part("ear", "capsule", (0.006, 0.02, 0.0), (0.045, 0.0, 0.05)),
    ), ())


def test_scene_composes_robot_table_camera_and_object():
    scene = Scene(obj=box(), pos=(0.6, 0.1), yaw=0.5)
    m, d = scene.model, scene.data
    assert m.opt.timestep == 0.002 and scene.config.control_dt == pytest.approx(0.05)
    assert m.camera(CAMERA_NAME).fovy[0] == pytest.approx(58.0)
    assert tuple(m.cam_resolution[scene.camera_id]) == scene.config.camera_resolution
    assert m.body_jntnum[m.cam_bodyid[scene.camera_id]] == 0  # a static camera body
    assert all(m.light_castshadow == 0)
    pos, quat = scene.object_pose()
    np.testing.assert_allclose(pos, [0.6, 0.1, 0.0], atol=1e-9)
    np.testing.assert_allclose(quat, [np.cos(0.25), 0, 0, np.sin(0.25)], atol=1e-9)
    assert len(scene.object_geom_ids) == 1 and m.geom_bodyid[scene.object_geom_ids[0]] == scene.object_body_id
    np.testing.assert_allclose(scene.arm_q, HOME_Q)
    assert scene.gripper.opening(d) == pytest.approx(MAX_OPENING)
    # The camera sees the table: its optical axis (-z) points at the configured target.
    forward = -d.cam_xmat[scene.camera_id].reshape(3, 3)[:, 2]
    to_target = np.array(scene.config.camera_target) - d.cam_xpos[scene.camera_id]
    np.testing.assert_allclose(forward, to_target / np.linalg.norm(to_target), atol=1e-9)


def test_object_rests_on_the_table():
    scene = Scene(obj=box(), pos=(0.7, -0.1))
    for _ in range(20):
        scene.step()
    pos, _ = scene.object_pose()
    assert abs(pos[2] - scene.config.table_top_z) < 2e-3
    np.testing.assert_allclose(pos[:2], [0.7, -0.1], atol=2e-3)


def test_set_object_swaps_the_body_quickly():
    scene = Scene(obj=box())
    n_geom = scene.model.ngeom
    times = []
    for k in range(10):
        obj = two_part() if k % 2 == 0 else box(name=f"b{k}")
        t0 = time.perf_counter()
        scene.set_object(obj, pos=(0.6, 0.0), yaw=0.1 * k)
        times.append((time.perf_counter() - t0) * 1e3)
        expected = 2 if k % 2 == 0 else 1
        assert len(scene.object_geom_ids) == expected
        assert scene.model.ngeom == n_geom - 1 + expected
    assert mujoco.mj_name2id(scene.model, mujoco.mjtObj.mjOBJ_GEOM, "object/ear") < 0  # last was the box
    assert np.median(times) <= 30.0, times
    assert scene.last_rebuild_ms > 0


def test_reset_robot_and_step():
    scene = Scene(obj=box())
    q = HOME_Q + 0.1
    scene.reset_robot(q, opening=0.03)
    np.testing.assert_allclose(scene.arm_q, q)
    assert scene.gripper.opening(scene.data) == pytest.approx(0.03)
    scene.step(n_substeps=50)  # servos hold the pose they were reset to
    np.testing.assert_allclose(scene.arm_q, q, atol=2e-3)
    assert scene.data.time == pytest.approx(0.1)
    ctrl = scene.data.ctrl.copy()
    ctrl[scene.arm_actuator_ids] = HOME_Q
    scene.step(ctrl, n_substeps=250)
    np.testing.assert_allclose(scene.arm_q, HOME_Q, atol=5e-3)


def test_bad_input_is_refused_with_clear_errors():
    scene = Scene(obj=box())
    with pytest.raises(ValueError, match="non-finite"):
        scene.step(np.full(7, np.nan))
    with pytest.raises(ValueError, match="7 or 8"):
        scene.step(np.zeros(3))
    with pytest.raises(ValueError, match="n_substeps"):
        scene.step(n_substeps=0)
    with pytest.raises(ValueError, match="ObjectInstance"):
        scene.set_object("Mug")
    with pytest.raises(ValueError, match="no parts"):
        scene.set_object(ObjectInstance("Mug", {}, (), ()))
    with pytest.raises(ValueError, match="pos"):
        scene.set_object(box(), pos=(np.nan, 0.0))
    with pytest.raises(ValueError, match="q must be 7"):
        scene.reset_robot(np.zeros(3))
    with pytest.raises(ValueError, match="camera_resolution"):
        SceneConfig(camera_resolution=(0, 48))
    with pytest.raises(ValueError, match="coincide"):
        look_at_quat(np.zeros(3), np.zeros(3))
    with pytest.raises(ValueError, match="no object"):
        Scene().object_pose()


def test_config_changes_layout():
    cfg = SceneConfig(table_top_z=0.1, camera_resolution=(64, 48), camera_fovy=45.0)
    scene = Scene(cfg, obj=box())
    assert scene.object_pose()[0][2] == pytest.approx(0.1)
    assert scene.model.camera(CAMERA_NAME).fovy[0] == pytest.approx(45.0)
    assert scene.tcp_pos[2] == pytest.approx(0.45, abs=1e-4)  # robot base rides on the pedestal
    ik = scene.make_controller()
    assert ik.config.workspace_lo[2] == pytest.approx(0.1)


def test_depth_camera_sees_the_object_and_the_table():
    from openad_gym.perception.camera import RayCastDepthCamera

    scene = Scene(obj=box(half=(0.03, 0.03, 0.05)), pos=(0.62, 0.0))
    w, h = scene.config.camera_resolution
    frame = RayCastDepthCamera(scene.model, scene.camera_name, w, h).capture(scene.data)
    on_object = frame.mask_of(scene.object_geom_ids)
    on_table = frame.mask_of([scene.table_geom_id])
    assert on_object.sum() >= 30, on_object.sum()  # a 6 x 6 x 10 cm box at about 0.6 m
    assert on_table.mean() > 0.3
    assert 0.2 < np.median(frame.depth[on_object]) < 1.0  # inside the D435's working range
