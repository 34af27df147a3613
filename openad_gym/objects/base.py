"""The object contract: parts (MuJoCo primitives), labelled regions, and the labelling function.

An object is a set of :class:`Part` primitives (its exact collision and visual geometry) plus a
set of :class:`Region` volumes, each tied to one affordance. The *one* labelling function of the
project, :meth:`ObjectInstance.soft_labels`, scores any surface point (sampled, ray hit or contact)
by its distance to each region: 1 inside, falling smoothly to 0 over the region's ``margin``
(in the spirit of 3D AffordanceNet's propagated annotations). Everything else in the project
(detector training clouds, env success, oracle perception) calls it; nothing re-derives labels.

All coordinates are in the object frame, metres; the object's lowest point sits at z = 0 and its
footprint is centred on the z axis. Quaternions are MuJoCo's (w, x, y, z).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from openad_gym.vocabulary import AFFORDANCES, NONE_INDEX

PRIMITIVES = ("box", "capsule", "cylinder", "sphere", "ellipsoid")
IDENTITY_QUAT = (1.0, 0.0, 0.0, 0.0)

Vec3 = tuple[float, float, float]
Quat = tuple[float, float, float, float]


@dataclass(frozen=True)
class Part:
    """One MuJoCo primitive of an object.

    ``size`` follows MuJoCo's geom convention: box half-extents (x, y, z); sphere (r, 0, 0);
    capsule and cylinder (radius, half-length, 0) along the local z axis; ellipsoid semi-axes.
    """

    name: str
    kind: str
    size: Vec3
    pos: Vec3 = (0.0, 0.0, 0.0)
    quat: Quat = IDENTITY_QUAT
    density: float = 700.0  # kg / m^3 (MuJoCo's geom density)
    friction: float = 0.8
    rgba: tuple[float, float, float, float] = (0.7, 0.7, 0.7, 1.0)

    def __post_init__(self) -> None:
        if self.kind not in PRIMITIVES:
            raise ValueError(f"Part {self.name!r}: unknown primitive {self.kind!r}; use one of {PRIMITIVES}")
        if any(not np.isfinite(v) for v in (*self.size, *self.pos, *self.quat)):
            raise ValueError(f"Part {self.name!r}: non-finite size/pos/quat")


@dataclass(frozen=True)
class Region:
    """A volume of the object frame that carries one affordance.

    A surface point scores ``weight`` inside the volume, falling to 0 at ``margin`` metres
    outside it. With ``normal`` set, the score is also scaled by how well the point's outward
    normal agrees with that direction (1 at ``cos >= normal_cos``, 0 at ``cos <= normal_cos - 0.3``),
    which tells an inner wall (normal inward) from the outer wall at the same place, or a seat's
    top from its bottom. ``inward`` marks a region whose normal condition points toward the
    region's own axis (the inside of a container); the check is done per point. ``outward`` is
    its mirror, pointing away from the axis (the outer wall of a container). With ``inward`` or
    ``outward`` and ``normal`` both set, a point passes if either direction agrees. The region's
    axis is its local z axis through ``pos``; ``normal`` is given in the object frame.
    """

    affordance: str
    kind: str
    size: Vec3
    pos: Vec3 = (0.0, 0.0, 0.0)
    quat: Quat = IDENTITY_QUAT
    margin: float = 0.01
    weight: float = 1.0
    normal: Vec3 | None = None
    normal_cos: float = 0.5
    inward: bool = False
    outward: bool = False

    def __post_init__(self) -> None:
        if self.inward and self.outward:
            raise ValueError(f"Region {self.affordance!r}: inward and outward are exclusive")
        if self.affordance not in AFFORDANCES:
            raise ValueError(f"Region: unknown affordance {self.affordance!r}; known: {AFFORDANCES}")
        if self.kind not in PRIMITIVES:
            raise ValueError(f"Region {self.affordance!r}: unknown primitive {self.kind!r}")
        if self.margin <= 0:
            raise ValueError(f"Region {self.affordance!r}: margin must be > 0, got {self.margin}")


@dataclass
class ObjectInstance:
    """A concrete object: category, the parameters drawn for it, its parts and labelled regions;
    or, for a mesh object, its :class:`~openad_gym.objects.mesh.MeshShape` (``shape``: the surface
    and the labelled points; ``parts`` and ``regions`` are then empty and every geometry and
    labelling method reads the shape)."""

    category: str
    params: dict[str, float]
    parts: tuple[Part, ...]
    regions: tuple[Region, ...]
    seed: int | None = None
    meta: dict = field(default_factory=dict)
    shape: Any = None  # MeshShape | None (objects/mesh.py; trimesh is an optional extra)

    # The labelling function ------------------------------------------------------------------
    def soft_labels(self, points: np.ndarray, normals: np.ndarray | None = None) -> np.ndarray:
        """(N, 18) soft scores in [0, 1] for every affordance in ``AFFORDANCES`` order.

        ``points`` (N, 3) in the object frame; ``normals`` (N, 3) outward unit normals, needed
        only by regions with a normal condition (without them that condition is skipped).
        Affordances the category does not have are always 0.
        """
        if self.shape is not None:
            return self.shape.soft_labels(points, normals)
        from openad_gym.objects.labelling import soft_scores

        return soft_scores(self.regions, points, normals)

    def hard_labels(self, points: np.ndarray, normals: np.ndarray | None = None) -> np.ndarray:
        """(N,) int64 class index into ``TRAIN_LABELS``: argmax of the soft scores, ``none`` under 0.5."""
        return hard_from_soft(self.soft_labels(points, normals))

    # Geometry ---------------------------------------------------------------------------------
    def sample_surface(self, n: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
        """``n`` area-uniform points on the exposed surface and their outward normals (object frame)."""
        if self.shape is not None:
            return self.shape.sample_surface(n, rng)
        from openad_gym.objects.geometry import sample_exposed_surface

        return sample_exposed_surface(self.parts, n, rng)

    def normals_at(self, points: np.ndarray) -> np.ndarray:
        """Outward unit normals of the surface at (or near) ``points`` (object frame)."""
        if self.shape is not None:
            return self.shape.normals_at(points)
        from openad_gym.objects.geometry import surface_normals

        return surface_normals(self.parts, points)

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Axis-aligned bounding box (lo, hi) of all parts in the object frame."""
        if self.shape is not None:
            return self.shape.bounds()
        from openad_gym.objects.geometry import parts_bounds

        return parts_bounds(self.parts)

    @property
    def affordances(self) -> tuple[str, ...]:
        """The affordances this object carries (its category's)."""
        from openad_gym.vocabulary import CATEGORY_AFFORDANCES

        return CATEGORY_AFFORDANCES[self.category]


def hard_from_soft(soft: np.ndarray, threshold: float = 0.5) -> np.ndarray:
    """Hard class indices from (N, 18) soft scores: argmax, or ``none`` where all are < threshold."""
    soft = np.asarray(soft)
    idx = soft.argmax(axis=1).astype(np.int64)
    idx[soft.max(axis=1) < threshold] = NONE_INDEX
    return idx
