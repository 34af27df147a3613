"""The point-cloud features extractor and the choice of keys VecNormalize scales."""

import numpy as np
import pytest
import torch
from gymnasium import spaces

from openad_gym.agents.extractors import PointCloudExtractor, default_policy_kwargs, normalized_keys

torch.set_num_threads(1)

SPACE = spaces.Dict({
    "points": spaces.Box(-1, 1, (64, 3), np.float32),
    "point_scores": spaces.Box(0, 1, (64,), np.float32),
    "tcp_pos": spaces.Box(-1, 1, (3,), np.float32),
    "depth": spaces.Box(0, 255, (1, 36, 36), np.uint8),
})


def test_pointcloud_features_ignore_point_order():
    ext = PointCloudExtractor(spaces.Dict({k: SPACE[k] for k in ("points", "point_scores", "tcp_pos")}))
    obs = {"points": torch.randn(2, 64, 3), "point_scores": torch.rand(2, 64), "tcp_pos": torch.randn(2, 3)}
    feats = ext(obs)
    assert feats.shape == (2, ext.features_dim) == (2, 128 + 3)
    perm = torch.randperm(64)
    shuffled = {**obs, "points": obs["points"][:, perm], "point_scores": obs["point_scores"][:, perm]}
    torch.testing.assert_close(ext(shuffled), feats)


def test_extractor_requires_a_cloud():
    with pytest.raises(ValueError, match="points"):
        PointCloudExtractor(spaces.Dict({"tcp_pos": SPACE["tcp_pos"]}))


def test_normalized_keys_skip_images_and_clouds():
    assert normalized_keys(SPACE) == ["tcp_pos"]
    assert normalized_keys(spaces.Box(-1, 1, (3,))) is None
    assert default_policy_kwargs(SPACE, {"net_arch": [8]})["features_extractor_class"] is PointCloudExtractor
    assert "features_extractor_class" not in default_policy_kwargs(spaces.Dict({"tcp_pos": SPACE["tcp_pos"]}), None)
