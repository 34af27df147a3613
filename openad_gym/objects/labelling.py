"""The project's one labelling function: soft affordance scores of surface points from regions.

See :class:`openad_gym.objects.base.Region` for the semantics. A region scores its ``weight``
inside its volume and falls smoothly (smoothstep) to 0 at ``margin`` metres outside it; an
optional normal condition scales the score by how well the point's outward normal agrees with a
direction (fixed ``normal``, or per point toward / away from the region's axis with ``inward`` /
``outward``). Scores of regions with the same affordance combine by maximum.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np

from openad_gym.objects.base import Region
from openad_gym.objects.geometry import quat_to_mat, sdf
from openad_gym.vocabulary import AFFORDANCES

NORMAL_RAMP = 0.3
"""The normal factor rises from 0 at ``cos = normal_cos - NORMAL_RAMP`` to 1 at ``normal_cos``."""


def _smoothstep_falloff(d: np.ndarray, margin: float) -> np.ndarray:
    """1 for d <= 0, smooth descent to 0 at d = margin."""
    s = np.clip(d / margin, 0.0, 1.0)
    return 1.0 - s * s * (3.0 - 2.0 * s)


def _agreement(cos: np.ndarray, normal_cos: float) -> np.ndarray:
    return np.clip((cos - (normal_cos - NORMAL_RAMP)) / NORMAL_RAMP, 0.0, 1.0)


def _radial_directions(region: Region, points: np.ndarray) -> np.ndarray:
    """Unit vectors from the region's axis to each point, perpendicular to it (0 on the axis)."""
    axis = quat_to_mat(region.quat)[:, 2]
    rel = points - np.asarray(region.pos)
    radial = rel - np.outer(rel @ axis, axis)
    norm = np.linalg.norm(radial, axis=1, keepdims=True)
    return np.where(norm > 1e-9, radial / np.maximum(norm, 1e-9), 0.0)


def normal_factor(region: Region, points: np.ndarray, normals: np.ndarray) -> np.ndarray:
    """(N,) in [0, 1]: how well the normals satisfy the region's normal condition (1 if none)."""
    factors = []
    if region.normal is not None:
        direction = np.asarray(region.normal, dtype=np.float64)
        direction = direction / np.linalg.norm(direction)
        factors.append(_agreement(normals @ direction, region.normal_cos))
    if region.inward or region.outward:
        radial = _radial_directions(region, points)
        sign = -1.0 if region.inward else 1.0
        factors.append(_agreement(sign * np.einsum("ij,ij->i", normals, radial), region.normal_cos))
    if not factors:
        return np.ones(len(points))
    return np.max(factors, axis=0)


def region_score(region: Region, points: np.ndarray, normals: np.ndarray | None = None) -> np.ndarray:
    """(N,) score of one region at the points (normal condition skipped without normals)."""
    score = region.weight * _smoothstep_falloff(sdf(region, points), region.margin)
    has_condition = region.normal is not None or region.inward or region.outward
    if normals is not None and has_condition:
        score = score * normal_factor(region, points, normals)
    return score


def soft_scores(regions: Sequence[Region], points: np.ndarray, normals: np.ndarray | None = None) -> np.ndarray:
    """(N, 18) float32 soft scores in [0, 1], one column per affordance in ``AFFORDANCES`` order."""
    points = np.asarray(points, dtype=np.float64)
    if points.ndim != 2 or points.shape[1] != 3:
        raise ValueError(f"soft_scores: points must be (N, 3), got shape {points.shape}")
    if normals is not None:
        normals = np.asarray(normals, dtype=np.float64)
        if normals.shape != points.shape:
            raise ValueError(f"soft_scores: normals shape {normals.shape} != points shape {points.shape}")
    out = np.zeros((len(points), len(AFFORDANCES)), dtype=np.float64)
    for region in regions:
        col = AFFORDANCES.index(region.affordance)
        np.maximum(out[:, col], region_score(region, points, normals), out=out[:, col])
    return np.clip(out, 0.0, 1.0).astype(np.float32)
