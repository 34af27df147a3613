"""Training losses: OpenAD's class-weighted NLL and the ZSLPC-style embedding regression."""

from __future__ import annotations

import numpy as np
import torch
from torch.nn import functional as F


def class_weights(counts: np.ndarray | torch.Tensor) -> torch.Tensor:
    """w_j = (max_k c_k / c_j)^(1/3) from per-class training point counts (OpenAD's weighting).

    A class with no training points gets the largest finite weight (it never occurs in the
    targets, so its weight only matters for consistency).
    """
    c = torch.as_tensor(np.asarray(counts, dtype=np.float64))
    if c.ndim != 1 or len(c) == 0 or (c < 0).any():
        raise ValueError(f"class counts must be a non-empty 1-d array of counts >= 0, got {c.tolist()}")
    if c.max() <= 0:
        raise ValueError("class counts are all zero")
    w = (c.max() / c.clamp_min(1.0)) ** (1.0 / 3.0)
    w[c == 0] = w[c > 0].max()
    return w.float()


def weighted_nll(logits: torch.Tensor, target: torch.Tensor, weights: torch.Tensor | None = None) -> torch.Tensor:
    """Weighted NLL of log-softmax(``logits`` (B, m, N)) against ``target`` (B, N) class indices.

    As ``F.nll_loss`` with class weights: the sum of w_{y_i} * -log p_i(y_i) over points divided
    by the sum of w_{y_i}.
    """
    return F.nll_loss(F.log_softmax(logits, dim=1), target, weight=weights)


def embedding_regression(point_emb: torch.Tensor, text: torch.Tensor, target: torch.Tensor,
                         weights: torch.Tensor | None = None) -> torch.Tensor:
    """ZSLPC-style loss: squared error between each unit point embedding (B, D, N) and the unit
    text embedding (m, D) of its target class (B, N), averaged over points with the same class
    weighting as :func:`weighted_nll` (sum of w_{y_i} * err_i over the sum of w_{y_i}); no
    ``weights`` is the plain mean."""
    p = F.normalize(point_emb, dim=1).transpose(1, 2)  # (B, N, D)
    t = F.normalize(text, dim=1)[target]  # (B, N, D)
    err = ((p - t) ** 2).sum(-1)
    if weights is None:
        return err.mean()
    w = weights.to(err.dtype)[target]
    return (w * err).sum() / w.sum()
