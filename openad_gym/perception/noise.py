"""An optional, seeded depth noise model in the manner of an Intel RealSense D435.

Stereo depth error grows with the square of the distance: sigma(z) = ``sigma_per_m2 * z**2``
(about 2.5 mm at 1 m for the D435's 50 mm baseline and 0.08 px subpixel error). Pixels on depth
edges (a neighbour differs by more than ``edge_jump`` m) drop out with ``edge_dropout``
probability, every pixel with ``random_dropout``, and readings outside ``depth_range`` are
invalid. Invalid pixels read 0, as the camera reports them.

The envs apply it to the depth observation with ``depth_noise=True`` (drawn from the env's
``np_random``, so a seed gives the same noise; envs/observations.py ``EnvObserver``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class DepthNoiseConfig:
    """Parameters of :func:`apply_depth_noise` (defaults: a D435 at 848 x 480)."""

    sigma_per_m2: float = 0.0025
    edge_jump: float = 0.02
    edge_dropout: float = 0.5
    random_dropout: float = 0.01
    depth_range: tuple[float, float] = (0.2, 10.0)

    def __post_init__(self) -> None:
        for name in ("edge_dropout", "random_dropout"):
            p = getattr(self, name)
            if not 0.0 <= p <= 1.0:
                raise ValueError(f"DepthNoiseConfig.{name} must be in [0, 1], got {p}")
        if self.sigma_per_m2 < 0 or self.edge_jump <= 0:
            raise ValueError(
                f"DepthNoiseConfig: sigma_per_m2 >= 0 and edge_jump > 0 needed, got "
                f"{self.sigma_per_m2}, {self.edge_jump}"
            )
        lo, hi = self.depth_range
        if not 0 <= lo < hi:
            raise ValueError(f"DepthNoiseConfig.depth_range must satisfy 0 <= near < far, got {self.depth_range}")


def edge_pixels(depth: np.ndarray, jump: float) -> np.ndarray:
    """(H, W) bool: valid pixels whose 4-neighbour depth differs by more than ``jump`` (or is invalid)."""
    d = np.asarray(depth, dtype=np.float64)
    valid = d > 0
    pad = np.pad(d, 1, mode="edge")
    edge = np.zeros(d.shape, dtype=bool)
    for dy, dx in ((0, 1), (2, 1), (1, 0), (1, 2)):
        nb = pad[dy:dy + d.shape[0], dx:dx + d.shape[1]]
        edge |= (np.abs(nb - d) > jump) | (nb <= 0)
    return edge & valid


def apply_depth_noise(
    depth: np.ndarray, rng: np.random.Generator, config: DepthNoiseConfig | None = None
) -> np.ndarray:
    """A noisy copy (float32) of a depth image (metres, 0 = invalid), drawn from ``rng``."""
    cfg = config or DepthNoiseConfig()
    d = np.asarray(depth, dtype=np.float64)
    valid = d > 0
    noisy = d + rng.standard_normal(d.shape) * cfg.sigma_per_m2 * d ** 2
    drop = rng.random(d.shape) < cfg.random_dropout
    drop |= edge_pixels(d, cfg.edge_jump) & (rng.random(d.shape) < cfg.edge_dropout)
    lo, hi = cfg.depth_range
    keep = valid & ~drop & (noisy >= lo) & (noisy <= hi)
    return np.where(keep, noisy, 0.0).astype(np.float32)
