"""Point operators and backbones: FPS determinism, grouping, shapes, parameter counts, gradients."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from openad_gym.affordance import pointops
from openad_gym.affordance.backbones import BACKBONES, build_backbone, count_parameters
from openad_gym.affordance.dgcnn import DGCNN, DGCNNConfig, edge_features
from openad_gym.affordance.pointops import (
    ball_query, farthest_point_sample, farthest_point_sample_torch, gather, interpolate_features, knn,
)

torch.set_num_threads(1)


def _cloud(n: int, seed: int = 0, b: int = 1) -> torch.Tensor:
    return torch.rand(b, n, 3, generator=torch.Generator().manual_seed(seed)) * 2 - 1


def test_fps_is_deterministic_starts_at_zero_and_spreads():
    x = _cloud(600, b=2)
    a, b = farthest_point_sample(x, 64), farthest_point_sample(x, 64)
    assert torch.equal(a, b) and (a[:, 0] == 0).all()
    assert all(len(set(r.tolist())) == 64 for r in a)
    # the second pick is the farthest point from the first
    d = ((x[0] - x[0, 0]) ** 2).sum(-1)
    assert a[0, 1] == d.argmax()
    # FPS centres cover the cloud better than the first 64 points do
    cover = lambda idx: pointops.square_distance(x[:1], gather(x[:1], idx[None])).min(-1).values.max()
    assert cover(a[0]) < cover(torch.arange(64))


def test_compiled_and_torch_fps_agree():
    x = _cloud(2048, seed=3, b=2)
    assert torch.equal(farthest_point_sample(x, 128), farthest_point_sample_torch(x, 128))


def test_fps_rejects_too_many():
    with pytest.raises(ValueError, match="asked for 20 points from a cloud of 10"):
        farthest_point_sample(_cloud(10), 20)


def test_knn_and_ball_query_pick_true_neighbours():
    xyz = torch.tensor([[[0.0, 0, 0], [0.1, 0, 0], [1.0, 0, 0], [0.05, 0, 0], [3.0, 0, 0]]])
    centres = xyz[:, :1]
    nn_idx = knn(centres, xyz, 3)[0, 0].sort().values.tolist()
    assert nn_idx == [0, 1, 3]
    ball = ball_query(0.2, 4, xyz, centres)[0, 0].tolist()
    assert ball == [0, 1, 3, 0]  # in-ball points in index order, padded with the first
    ball_big = ball_query(5.0, 8, xyz, centres)[0, 0].tolist()
    assert ball_big[:5] == [0, 1, 2, 3, 4] and len(ball_big) == 8


def test_interpolation_reproduces_features_at_known_points():
    src = _cloud(50, seed=1)
    feats = torch.randn(1, 50, 4)
    out = interpolate_features(src, src, feats)
    assert torch.allclose(out, feats, atol=1e-3)


@pytest.mark.parametrize("name,lo,hi", [("fast", 150_000, 260_000), ("pointnet2", 1_650_000, 1_760_000),
                                        ("dgcnn", 500_000, 800_000)])
def test_backbone_sizes(name, lo, hi):
    n = count_parameters(build_backbone(name))
    assert lo <= n <= hi, n


def test_release_config_with_clip_head_matches_published_size():
    from openad_gym.affordance.model import ModelConfig, OpenADModel

    m = OpenADModel(ModelConfig(backbone="pointnet2", text_encoder="clip", text_dim=512))
    assert 1_740_000 <= count_parameters(m) <= 1_800_000  # the OpenAD release's pn2 model: about 1.78 M


@pytest.mark.parametrize("name", ["fast", "pointnet2"])
def test_pointnet_forward_backward(name):
    net = build_backbone(name)
    x = _cloud(2048, b=2)
    y = net(x)
    assert y.shape == (2, net.out_channels, 2048)
    y.square().mean().backward()
    assert all(p.grad is not None for p in net.parameters())


def test_pointnet_rejects_small_clouds():
    with pytest.raises(ValueError, match="at least 512 points"):
        build_backbone("fast")(_cloud(100))


def test_dgcnn_forward_and_edge_features():
    f = _cloud(30)
    e = edge_features(f, 5)
    assert e.shape == (1, 6, 30, 5)
    # the centre half of each edge feature is the point itself
    assert torch.allclose(e[0, 3:, :, 2].T, f[0])
    net = DGCNN(DGCNNConfig(k=8, emb_dims=64))
    y = net(_cloud(256, b=2))
    assert y.shape == (2, 128, 256)


def test_backbones_are_permutation_equivariant():
    net = build_backbone("dgcnn").eval()
    x = _cloud(300)
    perm = torch.randperm(300, generator=torch.Generator().manual_seed(0))
    with torch.no_grad():
        assert torch.allclose(net(x)[..., perm], net(x[:, perm]), atol=1e-4)


def test_unknown_backbone():
    with pytest.raises(ValueError, match="unknown backbone 'resnet'"):
        build_backbone("resnet")
    assert set(BACKBONES) == {"fast", "pointnet2", "dgcnn"}


def test_fast_centres_scale_with_input_size():
    net = build_backbone("fast", 1024)
    assert net.cfg.npoints == (256, 64)
    assert net(_cloud(1024)).shape == (1, net.out_channels, 1024)
    assert build_backbone("pointnet2", 1024).cfg.npoints == (512, 128)
    with pytest.raises(ValueError, match="npoints >= 64"):
        build_backbone("fast", 32)


def test_ball_query_survives_bf16_autocast_and_empty_balls():
    """Under bf16 autocast every ball still holds its centre; an empty ball takes its nearest point."""
    from openad_gym.affordance.pointops import ball_query

    g = torch.Generator().manual_seed(0)
    xyz = torch.rand(2, 1024, 3, generator=g) * 2 - 1
    centres = xyz[:, :64]
    with torch.autocast("cpu", dtype=torch.bfloat16):
        idx = ball_query(0.1, 32, xyz, centres)
    assert int(idx.max()) < 1024
    assert bool((idx == torch.arange(64)[None, :, None]).any(-1).all())  # each centre in its own ball
    far = torch.full((1, 1, 3), 10.0)
    idx = ball_query(0.1, 4, xyz[:1], far)
    nearest = ((xyz[0] - far[0, 0]) ** 2).sum(-1).argmin()
    assert bool((idx == nearest).all())
