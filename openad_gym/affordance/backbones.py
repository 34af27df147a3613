"""The registry of point backbones: a name -> a module mapping (B, N, 3) to (B, C, N) features."""

from __future__ import annotations

from dataclasses import replace

from torch import nn

from openad_gym.affordance.dgcnn import DGCNN, DGCNNConfig
from openad_gym.affordance.pointnet2 import FAST_SSG, RELEASE_MSG, PointNet2

BACKBONES: tuple[str, ...] = ("fast", "pointnet2", "dgcnn")
"""``fast``: compact PointNet++ SSG for CPUs; ``pointnet2``: the OpenAD release's MSG; ``dgcnn``."""


def build_backbone(name: str, npoints: int = 2048) -> nn.Module:
    """A fresh backbone by name; its ``out_channels`` attribute is the feature width.

    The fast net scales its centres with the input size (``npoints / 4`` and ``/ 16``: 512 and 128
    at 2048 points, 256 and 64 at 1024); the release's PointNet++ keeps its fixed 512 and 128.
    """
    if name == "fast":
        if npoints < 64:
            raise ValueError(f"the fast backbone needs npoints >= 64, got {npoints}")
        return PointNet2(replace(FAST_SSG, npoints=(npoints // 4, npoints // 16)))
    if name == "pointnet2":
        return PointNet2(RELEASE_MSG)
    if name == "dgcnn":
        return DGCNN(DGCNNConfig())
    raise ValueError(f"unknown backbone {name!r}; choose one of {', '.join(BACKBONES)}")


def count_parameters(module: nn.Module) -> int:
    """Number of trainable parameters."""
    return sum(p.numel() for p in module.parameters() if p.requires_grad)
