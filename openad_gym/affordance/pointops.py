"""Point-cloud operators for the backbones, in plain PyTorch (CPU and CUDA).

Shapes: ``xyz`` is (B, N, 3); index tensors are int64. Farthest point sampling starts at a fixed
point (index 0), so the same cloud always gives the same centres.
"""

from __future__ import annotations

import numpy as np
import torch

from openad_gym.perception.sampling import exact_fps


def gather(points: torch.Tensor, idx: torch.Tensor) -> torch.Tensor:
    """Rows of ``points`` (B, N, C) picked by ``idx`` (B, ...) -> (B, ..., C)."""
    b, _, c = points.shape
    flat = idx.reshape(b, -1)
    out = torch.gather(points, 1, flat.unsqueeze(-1).expand(-1, -1, c))
    return out.reshape(*idx.shape, c)


def farthest_point_sample(xyz: torch.Tensor, npoint: int) -> torch.Tensor:
    """(B, npoint) indices of a farthest-point subset of ``xyz`` (B, N, 3), starting at index 0.

    On the CPU: the package's one exact FPS (:func:`openad_gym.perception.sampling.exact_fps`,
    fpsample's kernel, ~6x faster); on other devices the same algorithm as a torch loop.
    """
    b, n, _ = xyz.shape
    if npoint > n:
        raise ValueError(f"farthest_point_sample: asked for {npoint} points from a cloud of {n}")
    if xyz.device.type == "cpu":
        pts = xyz.detach().float().numpy()
        return torch.from_numpy(np.stack([exact_fps(p, npoint) for p in pts]))
    return farthest_point_sample_torch(xyz, npoint)


def farthest_point_sample_torch(xyz: torch.Tensor, npoint: int) -> torch.Tensor:
    """The same farthest point sampling as a batched torch loop (any device; ties may go another way)."""
    b, n, _ = xyz.shape
    idx = torch.zeros(b, npoint, dtype=torch.long, device=xyz.device)
    dist = torch.full((b, n), float("inf"), dtype=xyz.dtype, device=xyz.device)
    farthest = torch.zeros(b, dtype=torch.long, device=xyz.device)
    rows = torch.arange(b, device=xyz.device)
    for i in range(npoint):
        idx[:, i] = farthest
        centre = xyz[rows, farthest].unsqueeze(1)
        dist = torch.minimum(dist, ((xyz - centre) ** 2).sum(-1))
        farthest = dist.argmax(-1)
    return idx


def square_distance(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """(B, S, N) squared distances between ``a`` (B, S, C) and ``b`` (B, N, C)."""
    d = -2.0 * a @ b.transpose(1, 2)
    d += (a ** 2).sum(-1, keepdim=True)
    d += (b ** 2).sum(-1).unsqueeze(1)
    return d.clamp_min_(0.0)


def knn(query: torch.Tensor, ref: torch.Tensor, k: int) -> torch.Tensor:
    """(B, S, k) indices of the ``k`` nearest ``ref`` (B, N, C) points to each ``query`` (B, S, C)."""
    return square_distance(query, ref).topk(k, dim=-1, largest=False, sorted=False).indices


def ball_query(radius: float, nsample: int, xyz: torch.Tensor, centres: torch.Tensor) -> torch.Tensor:
    """(B, S, nsample) indices of up to ``nsample`` points within ``radius`` of each centre.

    As in PointNet++: the lowest-index points inside the ball, padded with the first one found.
    """
    n = xyz.shape[1]
    k = min(nsample, n)
    # Distances in float32 even under bf16 autocast: bf16 rounding of |a|^2 - 2ab + |b|^2 is
    # coarser than a small ball's radius^2 and would leave balls empty.
    with torch.autocast(xyz.device.type, enabled=False):
        d = square_distance(centres.float(), xyz.float())
    ids = torch.arange(n, device=xyz.device).expand_as(d).clone()
    ids[d > radius ** 2] = n
    group = ids.topk(k, dim=-1, largest=False, sorted=True).values
    # An empty ball (possible only for a centre that is not a cloud point) takes its nearest point.
    nearest = d.argmin(-1, keepdim=True)
    first = torch.where(group[..., :1] == n, nearest, group[..., :1]).expand_as(group)
    group = torch.where(group == n, first, group)
    if k < nsample:
        group = torch.cat([group, group[..., :1].expand(*group.shape[:-1], nsample - k)], -1)
    return group


def interpolate_features(xyz_to: torch.Tensor, xyz_from: torch.Tensor, feats_from: torch.Tensor,
                         k: int = 3) -> torch.Tensor:
    """Features of ``xyz_from`` (B, S, C) carried to ``xyz_to`` (B, N, 3) by inverse-distance
    weighting of the ``k`` nearest -> (B, N, C)."""
    s = xyz_from.shape[1]
    if s == 1:
        return feats_from.expand(-1, xyz_to.shape[1], -1)
    k = min(k, s)
    d, idx = square_distance(xyz_to, xyz_from).topk(k, dim=-1, largest=False)
    w = 1.0 / (d + 1e-8)
    w = w / w.sum(-1, keepdim=True)
    return (gather(feats_from, idx) * w.unsqueeze(-1)).sum(-2)
