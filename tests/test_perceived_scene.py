"""perceived_scene(): the scripted policies' one privileged read, in the observation's frame."""

import gymnasium as gym
import numpy as np
import pytest

import openad_gym  # noqa: F401
from openad_gym.transforms import object_to_world


def test_the_view_is_placed_at_the_object_pose_in_the_observation_frame():
    env = gym.make("OpenADTouch-v0", perception="oracle", num_points=256)
    with pytest.raises(RuntimeError, match=r"call reset\(\) before perceived_scene\(\)"):
        env.unwrapped.perceived_scene()
    obs, _ = env.reset(seed=3)
    u = env.unwrapped
    scene = u.perceived_scene()
    pos, mat = u.object_pose()
    origin = np.array([*u.scene_cfg.table_center, u.scene_cfg.table_top_z])
    np.testing.assert_allclose(scene.origin, origin)
    np.testing.assert_allclose(scene.points + origin, object_to_world(u.view.points, pos, mat), atol=1e-12)
    np.testing.assert_array_equal(scene.scores, u.view.scores)
    assert scene.plannable and scene.distinct <= len(scene.points) == 256
    tcp, rot = u.tool_frame()
    np.testing.assert_allclose(tcp, obs["tcp_pos"], atol=1e-6)  # the observation's frame
    np.testing.assert_allclose(rot, u.scene.tcp_mat)
    # the bounding-box centre where the observation puts it (gripper frame there)
    np.testing.assert_allclose(rot.T @ (scene.centre - tcp), obs["object_pos"], atol=1e-5)
    np.testing.assert_allclose(scene.camera + origin, u.scene_cfg.camera_pos)
    assert scene.table_z == pytest.approx(0.0) and scene.base_xy.tolist() == pytest.approx(list(-origin[:2]))
    env.close()
