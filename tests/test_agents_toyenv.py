"""The toy env (``ToyTouch-v0``, defined in conftest.py) is a valid, solvable Gymnasium env."""

from __future__ import annotations

import numpy as np


def test_toy_env_passes_the_checkers(toy_env_cls):
    from gymnasium.utils.env_checker import check_env

    check_env(toy_env_cls(), skip_render_check=True)


def test_toy_env_can_be_solved_by_moving_to_the_region(toy_env_cls):
    env = toy_env_cls(perception="oracle")
    obs, _ = env.reset(seed=0)
    for _ in range(40):
        world = np.diag([-1.0, 1.0, -1.0]) @ obs["region_centroid"]  # the gripper frame at yaw 0, in the world
        obs, _, term, _, info = env.step(np.append(np.clip(world / 0.02, -1, 1), 0))
        if term:
            break
    assert info["is_success"]
