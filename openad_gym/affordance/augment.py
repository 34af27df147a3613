"""Training-time augmentation of unit-sphere clouds: rotation, anisotropic scale, point jitter.

All randomness comes from the generator passed in, so a seeded generator per (epoch, sample)
makes every run repeatable and every resume exact. Clouds are z-up (the object frame).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

ROTATIONS: tuple[str, ...] = ("none", "z", "so3")


@dataclass
class AugmentConfig:
    """``rotation``: none | z (about the vertical axis) | so3; ``scale`` per-axis factor range;
    ``jitter`` Gaussian sigma and clip (unit-sphere units)."""

    rotation: str = "z"
    scale: tuple[float, float] = (0.8, 1.25)
    jitter_sigma: float = 0.01
    jitter_clip: float = 0.05

    def __post_init__(self) -> None:
        if self.rotation not in ROTATIONS:
            raise ValueError(f"unknown rotation {self.rotation!r}; use one of {ROTATIONS}")
        lo, hi = self.scale
        if not 0 < lo <= hi:
            raise ValueError(f"scale range must satisfy 0 < lo <= hi, got {self.scale}")
        if self.jitter_sigma < 0 or self.jitter_clip < 0:
            raise ValueError("jitter sigma and clip must be >= 0")


def rotation_z(angle: float) -> np.ndarray:
    """3x3 rotation about the z axis."""
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def random_rotation(rng: np.random.Generator, mode: str) -> np.ndarray:
    """A random 3x3 rotation: identity, about z, or uniform over SO(3)."""
    if mode == "none":
        return np.eye(3)
    if mode == "z":
        return rotation_z(rng.uniform(0.0, 2 * np.pi))
    if mode == "so3":
        q = rng.normal(size=4)
        w, x, y, z = q / np.linalg.norm(q)
        return np.array([
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ])
    raise ValueError(f"unknown rotation {mode!r}; use one of {ROTATIONS}")


def unit_sphere(points: np.ndarray) -> np.ndarray:
    """Centre on the mean and scale into the unit sphere (what the detector does at inference)."""
    p = points - points.mean(0, keepdims=True)
    r = np.sqrt((p ** 2).sum(1)).max()
    return p / max(r, 1e-12)


def augment(points: np.ndarray, cfg: AugmentConfig, rng: np.random.Generator) -> np.ndarray:
    """One augmented copy of a (N, 3) cloud, renormalised to the unit sphere, float32."""
    p = points @ random_rotation(rng, cfg.rotation).T
    p = p * rng.uniform(cfg.scale[0], cfg.scale[1], size=3)
    if cfg.jitter_sigma > 0:
        p = p + np.clip(rng.normal(0.0, cfg.jitter_sigma, p.shape), -cfg.jitter_clip, cfg.jitter_clip)
    return unit_sphere(p).astype(np.float32)
