"""PointNet++ segmentation backbones: the OpenAD release's MSG configuration and a compact SSG.

Both map a cloud ``xyz`` (B, N, 3) to per-point features (B, C, N). Set abstraction groups
neighbours around farthest-point centres (ball query or kNN), runs a shared MLP on
(relative xyz, features) and max-pools; feature propagation interpolates back to the points.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import torch
from torch import nn

from openad_gym.affordance.pointops import (
    ball_query, farthest_point_sample, gather, interpolate_features, knn,
)


def conv_bn(dims: list[int], conv: type[nn.Module]) -> nn.Sequential:
    """Shared MLP of 1x1 convolutions, each followed by BatchNorm and ReLU."""
    bn = nn.BatchNorm2d if conv is nn.Conv2d else nn.BatchNorm1d
    layers: list[nn.Module] = []
    for a, b in zip(dims[:-1], dims[1:]):
        layers += [conv(a, b, 1, bias=False), bn(b), nn.ReLU(inplace=True)]
    return nn.Sequential(*layers)


class SetAbstraction(nn.Module):
    """One set-abstraction level with one or more grouping scales (MSG when several).

    ``radii`` None means kNN grouping; ``npoint`` None means group-all (one global feature).
    """

    def __init__(self, npoint: int | None, radii: list[float] | None, nsamples: list[int],
                 in_channels: int, mlps: list[list[int]]) -> None:
        super().__init__()
        self.npoint, self.radii, self.nsamples = npoint, radii, nsamples
        self.mlps = nn.ModuleList(conv_bn([in_channels + 3] + m, nn.Conv2d) for m in mlps)
        self.out_channels = sum(m[-1] for m in mlps)

    def forward(self, xyz: torch.Tensor, feats: torch.Tensor | None) -> tuple[torch.Tensor, torch.Tensor]:
        """``xyz`` (B, N, 3), ``feats`` (B, N, C) or None -> centres (B, S, 3), features (B, S, C')."""
        if self.npoint is None:
            grouped = xyz.unsqueeze(1)  # (B, 1, N, 3), relative to the origin
            if feats is not None:
                grouped = torch.cat([grouped, feats.unsqueeze(1)], -1)
            out = self.mlps[0](grouped.permute(0, 3, 1, 2)).amax(-1)  # (B, C', 1)
            return xyz.new_zeros(xyz.shape[0], 1, 3), out.transpose(1, 2)
        centres = gather(xyz, farthest_point_sample(xyz, self.npoint))
        outs = []
        for i, mlp in enumerate(self.mlps):
            k = self.nsamples[i]
            if self.radii is None:
                idx = knn(centres, xyz, min(k, xyz.shape[1]))
            else:
                idx = ball_query(self.radii[i], k, xyz, centres)
            grouped = gather(xyz, idx) - centres.unsqueeze(2)  # (B, S, K, 3)
            if feats is not None:
                grouped = torch.cat([grouped, gather(feats, idx)], -1)
            outs.append(mlp(grouped.permute(0, 3, 1, 2)).amax(-1))  # (B, C_i, S)
        return centres, torch.cat(outs, 1).transpose(1, 2)


class FeaturePropagation(nn.Module):
    """Interpolate coarse features onto finer points, concatenate the skip features, shared MLP."""

    def __init__(self, in_channels: int, mlp: list[int]) -> None:
        super().__init__()
        self.mlp = conv_bn([in_channels] + mlp, nn.Conv1d)
        self.out_channels = mlp[-1]

    def forward(self, xyz_fine: torch.Tensor, xyz_coarse: torch.Tensor, feats_fine: torch.Tensor | None,
                feats_coarse: torch.Tensor) -> torch.Tensor:
        up = interpolate_features(xyz_fine, xyz_coarse, feats_coarse)
        if feats_fine is not None:
            up = torch.cat([feats_fine, up], -1)
        return self.mlp(up.transpose(1, 2)).transpose(1, 2)


@dataclass
class PointNet2Config:
    """A three-level PointNet++ for segmentation. ``radii`` entries None mean kNN grouping."""

    npoints: tuple[int, int] = (512, 128)
    radii: tuple[list[float] | None, list[float] | None] = ([0.1, 0.2, 0.4], [0.4, 0.8])
    nsamples: tuple[list[int], list[int]] = ([32, 64, 128], [64, 128])
    sa1_mlps: list[list[int]] = field(default_factory=lambda: [[32, 32, 64], [64, 64, 128], [64, 96, 128]])
    sa2_mlps: list[list[int]] = field(default_factory=lambda: [[128, 128, 256], [128, 196, 256]])
    sa3_mlp: list[int] = field(default_factory=lambda: [256, 512, 1024])
    fp3_mlp: list[int] = field(default_factory=lambda: [256, 256])
    fp2_mlp: list[int] = field(default_factory=lambda: [256, 128])
    fp1_mlp: list[int] = field(default_factory=lambda: [128, 128])


RELEASE_MSG = PointNet2Config()
"""OpenAD's released PointNet++ MSG configuration (its ``pn2`` backbone, about 1.78 M parameters with the CLIP head)."""

FAST_SSG = PointNet2Config(
    npoints=(512, 128), radii=(None, None), nsamples=([32], [32]),
    sa1_mlps=[[32, 32, 64]], sa2_mlps=[[64, 96, 128]], sa3_mlp=[128, 256],
    fp3_mlp=[192], fp2_mlp=[128], fp1_mlp=[128, 128],
)
"""The compact single-scale net for CPU use inside the envs (kNN grouping, about 0.2 M parameters)."""


class PointNet2(nn.Module):
    """PointNet++ segmentation trunk: ``xyz`` (B, N, 3) -> per-point features (B, C, N)."""

    def __init__(self, cfg: PointNet2Config = RELEASE_MSG) -> None:
        super().__init__()
        self.cfg = cfg
        self.sa1 = SetAbstraction(cfg.npoints[0], cfg.radii[0], cfg.nsamples[0], 0, cfg.sa1_mlps)
        self.sa2 = SetAbstraction(cfg.npoints[1], cfg.radii[1], cfg.nsamples[1], self.sa1.out_channels, cfg.sa2_mlps)
        self.sa3 = SetAbstraction(None, None, [0], self.sa2.out_channels, [cfg.sa3_mlp])
        self.fp3 = FeaturePropagation(self.sa3.out_channels + self.sa2.out_channels, cfg.fp3_mlp)
        self.fp2 = FeaturePropagation(self.fp3.out_channels + self.sa1.out_channels, cfg.fp2_mlp)
        # the finest skip features are the coordinates themselves, twice (xyz and xyz-as-features)
        self.fp1 = FeaturePropagation(self.fp2.out_channels + 6, cfg.fp1_mlp)
        self.out_channels = self.fp1.out_channels

    def forward(self, xyz: torch.Tensor) -> torch.Tensor:
        n = xyz.shape[1]
        if n < max(self.cfg.npoints):
            raise ValueError(f"PointNet2 needs at least {max(self.cfg.npoints)} points, got {n}")
        l1_xyz, l1 = self.sa1(xyz, None)
        l2_xyz, l2 = self.sa2(l1_xyz, l1)
        l3_xyz, l3 = self.sa3(l2_xyz, l2)
        l2 = self.fp3(l2_xyz, l3_xyz, l2, l3)
        l1 = self.fp2(l1_xyz, l2_xyz, l1, l2)
        l0 = self.fp1(xyz, l1_xyz, torch.cat([xyz, xyz], -1), l1)
        return l0.transpose(1, 2)
