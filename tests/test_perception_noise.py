"""The D435-like depth noise model: seeded, grows with z^2, drops edges and out-of-range pixels."""

from __future__ import annotations

import numpy as np
import pytest

from openad_gym.perception.noise import DepthNoiseConfig, apply_depth_noise, edge_pixels


def test_seeded_and_quadratic():
    cfg = DepthNoiseConfig(random_dropout=0.0, edge_dropout=0.0)
    near = np.full((200, 200), 0.5)
    far = np.full((200, 200), 2.0)
    a = apply_depth_noise(near, np.random.default_rng(1), cfg)
    b = apply_depth_noise(near, np.random.default_rng(1), cfg)
    assert np.array_equal(a, b) and a.dtype == np.float32
    s_near = (a - near).std()
    s_far = (apply_depth_noise(far, np.random.default_rng(2), cfg) - far).std()
    assert s_near == pytest.approx(cfg.sigma_per_m2 * 0.25, rel=0.05)
    assert s_far / s_near == pytest.approx(16.0, rel=0.1)


def test_dropout_edges_and_range():
    depth = np.full((50, 50), 1.0)
    depth[:, 25:] = 2.0  # a depth edge down the middle
    depth[0, 0] = 0.0  # already invalid
    depth[10, 10] = 0.1  # below the D435's minimum range
    edges = edge_pixels(depth, 0.02)
    assert edges[:, 24].all() and edges[:, 25].all() and not edges[30, 5]
    out = apply_depth_noise(depth, np.random.default_rng(0), DepthNoiseConfig(edge_dropout=1.0, random_dropout=0.0))
    assert np.all(out[:, 24:26] == 0.0)
    assert out[0, 0] == 0.0 and out[10, 10] == 0.0
    assert np.all(out[20:40, 2:20] > 0)
    rnd = apply_depth_noise(np.full((100, 100), 1.0), np.random.default_rng(0), DepthNoiseConfig(random_dropout=0.2))
    assert (rnd == 0).mean() == pytest.approx(0.2, abs=0.03)


def test_bad_config():
    with pytest.raises(ValueError, match="random_dropout"):
        DepthNoiseConfig(random_dropout=1.5)
    with pytest.raises(ValueError, match="depth_range"):
        DepthNoiseConfig(depth_range=(2.0, 1.0))
