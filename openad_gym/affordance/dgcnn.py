"""DGCNN segmentation backbone (OpenAD's alternative trunk): k = 40, three EdgeConv layers, emb 1024.

Each EdgeConv builds a kNN graph in the current feature space, runs a shared MLP on
(neighbour - centre, centre) and max-pools over the neighbours. The three outputs are
concatenated, lifted to a 1024-d global feature by max pooling, and mixed back per point.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import nn

from openad_gym.affordance.pointops import gather, knn


@dataclass
class DGCNNConfig:
    """Width and graph size of the DGCNN trunk."""

    k: int = 40
    emb_dims: int = 1024
    edge_channels: int = 64
    out_channels: int = 128


def edge_features(feats: torch.Tensor, k: int) -> torch.Tensor:
    """(B, 2C, N, k) edge features (x_j - x_i, x_i) over the kNN graph of ``feats`` (B, N, C)."""
    k = min(k, feats.shape[1])
    idx = knn(feats, feats, k)
    nbrs = gather(feats, idx)  # (B, N, k, C)
    centre = feats.unsqueeze(2).expand_as(nbrs)
    return torch.cat([nbrs - centre, centre], -1).permute(0, 3, 1, 2)


def _conv2d(a: int, b: int) -> nn.Sequential:
    return nn.Sequential(nn.Conv2d(a, b, 1, bias=False), nn.BatchNorm2d(b), nn.LeakyReLU(0.2))


def _conv1d(a: int, b: int) -> nn.Sequential:
    return nn.Sequential(nn.Conv1d(a, b, 1, bias=False), nn.BatchNorm1d(b), nn.LeakyReLU(0.2))


class DGCNN(nn.Module):
    """DGCNN trunk: ``xyz`` (B, N, 3) -> per-point features (B, C, N)."""

    def __init__(self, cfg: DGCNNConfig = DGCNNConfig()) -> None:
        super().__init__()
        self.cfg = cfg
        e = cfg.edge_channels
        self.edge1 = nn.Sequential(_conv2d(6, e), _conv2d(e, e))
        self.edge2 = nn.Sequential(_conv2d(2 * e, e), _conv2d(e, e))
        self.edge3 = _conv2d(2 * e, e)
        self.lift = _conv1d(3 * e, cfg.emb_dims)
        self.mix = nn.Sequential(_conv1d(cfg.emb_dims + 3 * e, 256), _conv1d(256, 256),
                                 _conv1d(256, cfg.out_channels))
        self.out_channels = cfg.out_channels

    def forward(self, xyz: torch.Tensor) -> torch.Tensor:
        x1 = self.edge1(edge_features(xyz, self.cfg.k)).amax(-1)  # (B, e, N)
        x2 = self.edge2(edge_features(x1.transpose(1, 2), self.cfg.k)).amax(-1)
        x3 = self.edge3(edge_features(x2.transpose(1, 2), self.cfg.k)).amax(-1)
        local = torch.cat([x1, x2, x3], 1)
        glob = self.lift(local).amax(-1, keepdim=True).expand(-1, -1, xyz.shape[1])
        return self.mix(torch.cat([glob, local], 1))
