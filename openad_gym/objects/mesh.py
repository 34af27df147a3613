"""Mesh objects: a shape from a mesh file, labelled by points that carry affordance scores.

OpenAD's and 3D AffordanceNet's shapes are meshes sampled to points and labelled per point. Here
a :class:`MeshShape` is such a shape: its surface (an OBJ, STL or GLB file, read with
``trimesh``) and a :class:`LabelledPoints` cloud (from an OpenAD / 3D AffordanceNet pkl entry,
or a ``.npz`` of points and a label matrix), both moved by one :class:`MeshAlignment` (scale,
up axis, then the project's object frame: lowest point at z = 0, footprint centred on the z
axis). Its :meth:`MeshShape.soft_labels` is the labelling function for any surface point: the
scores of the labelled points near it, weighted by distance, falling smoothly to 0 past
``LabelledPoints.radius`` from every labelled point.

Needs the ``objects`` extra (``pip install 'openad-gym[objects]'``: trimesh, coacd).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from openad_gym.vocabulary import AFFORDANCES, TRAIN_LABELS

if TYPE_CHECKING:
    from openad_gym.objects.convex import DecompositionSettings

MESH_SUFFIXES = (".obj", ".stl", ".glb", ".gltf", ".ply", ".off")
UP_AXES = ("x", "y", "z")
NEIGHBOURS = 4
"""Labelled points a surface point's score is drawn from (the nearest ones)."""
FACING_COS = 0.3
"""A labelled point faces a query's way when their normals' cosine is above this."""
CHECK_SAMPLES = 20_000
"""Surface samples the labels are checked against (a millimetre apart on a mug-sized shape)."""


def _trimesh():
    try:
        import trimesh
    except ImportError as err:  # pragma: no cover - the extra is installed by scripts/setup.sh
        raise ImportError("mesh objects need trimesh: pip install 'openad-gym[objects]'") from err
    return trimesh


@dataclass(frozen=True)
class MeshAlignment:
    """How a mesh file's frame becomes the object frame: ``scale`` (metres per file unit), then
    the file's ``up`` axis turned to +z (a y-up file: ``up="y"``), then the result moved so its
    lowest point is at z = 0 and its footprint is centred on the z axis. The labelled points go
    through the same transform, so they stay on the surface they label."""

    scale: float = 1.0
    up: str = "z"

    def __post_init__(self) -> None:
        if not (np.isfinite(self.scale) and self.scale > 0):
            raise ValueError(f"MeshAlignment.scale must be a positive number, got {self.scale!r}")
        if self.up not in UP_AXES:
            raise ValueError(f"MeshAlignment.up must be one of {UP_AXES}, got {self.up!r}")

    def rotation(self) -> np.ndarray:
        """The rotation taking the file's up axis to +z (right-handed, a cyclic relabelling)."""
        return {"z": np.eye(3),
                "y": np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]),   # (x, y, z) -> (z, x, y)
                "x": np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]])}[self.up]  # (x, y, z) -> (y, z, x)

    def frame(self, vertices: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(rot, offset)`` with object-frame points ``scale * p @ rot.T + offset`` for the mesh ``vertices``."""
        rot = self.rotation()
        v = self.scale * np.asarray(vertices, dtype=float) @ rot.T
        lo, hi = v.min(axis=0), v.max(axis=0)
        return rot, np.array([-(lo[0] + hi[0]) / 2.0, -(lo[1] + hi[1]) / 2.0, -lo[2]])

    def apply(self, points: np.ndarray, rot: np.ndarray, offset: np.ndarray) -> np.ndarray:
        return self.scale * np.asarray(points, dtype=float) @ rot.T + offset


@dataclass(frozen=True)
class LabelledPoints:
    """Points on a shape's surface and their soft affordance scores, (N, 18) in ``AFFORDANCES`` order.

    ``radius`` (m, object frame): past it from every labelled point a surface point scores 0.
    ``normals`` (N, 3), optional: the outward normals at the points. With them a surface point
    reads only the labelled points facing its way, so the two sides of a thin wall (a mug's
    inside and outside, 3 mm apart) keep their own labels."""

    points: np.ndarray
    soft: np.ndarray
    radius: float = 0.01
    normals: np.ndarray | None = None

    def __post_init__(self) -> None:
        pts, soft = np.asarray(self.points), np.asarray(self.soft)
        if pts.ndim != 2 or pts.shape[1] != 3 or len(pts) == 0:
            raise ValueError(f"labelled points must be a non-empty (N, 3) array, got shape {pts.shape}")
        if soft.shape != (len(pts), len(AFFORDANCES)):
            raise ValueError(f"labels must be ({len(pts)}, {len(AFFORDANCES)}) scores in AFFORDANCES order for "
                             f"{len(pts)} points, got shape {soft.shape}")
        if not (np.isfinite(pts).all() and np.isfinite(soft).all()) or soft.min() < 0 or soft.max() > 1:
            raise ValueError("labelled points need finite coordinates and scores in [0, 1]")
        if not (np.isfinite(self.radius) and self.radius > 0):
            raise ValueError(f"LabelledPoints.radius must be a positive distance (m), got {self.radius!r}")
        if self.normals is not None:
            nrm = np.asarray(self.normals)
            if nrm.shape != pts.shape or not np.isfinite(nrm).all():
                raise ValueError(f"labelled points' normals must be finite and shaped like the points {pts.shape}, "
                                 f"got shape {nrm.shape}")

    @classmethod
    def from_labels(cls, points: np.ndarray, labels: np.ndarray, names: tuple[str, ...] | None = None,
                    radius: float = 0.01, normals: np.ndarray | None = None) -> "LabelledPoints":
        """From a label matrix (N, 18) in ``AFFORDANCES`` order, or from class indices (N,) into
        ``names`` (default ``TRAIN_LABELS``, ``none`` scoring 0 everywhere)."""
        labels = np.asarray(labels)
        normals = None if normals is None else np.asarray(normals, dtype=float)
        if labels.ndim == 2:
            return cls(np.asarray(points, dtype=float), labels.astype(float), radius, normals)
        names = TRAIN_LABELS if names is None else tuple(names)
        unknown = sorted(set(names) - set(AFFORDANCES) - {"none"})
        if unknown:
            raise ValueError(f"label names {unknown} are not in the vocabulary {AFFORDANCES}")
        if labels.ndim != 1 or len(labels) and (labels.min() < 0 or labels.max() >= len(names)):
            raise ValueError(f"class labels must be (N,) indices into {len(names)} names, got shape {labels.shape}")
        soft = np.zeros((len(labels), len(AFFORDANCES)))
        for i, name in enumerate(names):
            if name != "none":
                soft[labels == i, AFFORDANCES.index(name)] = 1.0
        return cls(np.asarray(points, dtype=float), soft, radius, normals)

    @classmethod
    def from_npz(cls, path: str | Path, radius: float = 0.01) -> "LabelledPoints":
        """A ``.npz`` with ``points`` (N, 3) and ``labels``: (N, 18) scores, or (N,) class indices
        into ``names`` (optional; default ``TRAIN_LABELS``); ``normals`` (N, 3) optional."""
        with np.load(Path(path), allow_pickle=False) as f:
            for key in ("points", "labels"):
                if key not in f:
                    raise ValueError(f"{path}: no {key!r} array (has {sorted(f.files)})")
            names = tuple(str(n) for n in f["names"]) if "names" in f else None
            return cls.from_labels(f["points"], f["labels"], names, radius, f["normals"] if "normals" in f else None)

    @classmethod
    def from_sample(cls, sample: Any, radius: float = 0.01) -> "LabelledPoints":
        """From a :class:`~openad_gym.data.formats.CloudSample` (the OpenAD / 3D AffordanceNet pkl
        readers, read with ``normalize=False`` so the points keep the mesh's frame)."""
        if sample.soft is not None:
            return cls.from_labels(sample.coords, sample.soft, radius=radius)
        return cls.from_labels(sample.coords, sample.labels, sample.label_names, radius)

    @functools.cached_property
    def _tree(self):
        """The labelled points' k-d tree, built once (a query per step must not rebuild it)."""
        from scipy.spatial import cKDTree

        return cKDTree(self.points)

    def scores(self, queries: np.ndarray, normals: np.ndarray | None = None) -> np.ndarray:
        """(M, 18) scores of object-frame ``queries``: the :data:`NEIGHBOURS` nearest labelled
        points' scores weighted by distance, times a fall-off: 1 within ``radius / 2`` of the
        nearest labelled point, smoothly to 0 at ``radius``. With the labelled points' normals,
        only neighbours facing the query's way count: its own ``normals`` where given, else the
        nearest labelled point's (within :data:`FACING_COS` of it)."""
        q = np.asarray(queries, dtype=float).reshape(-1, 3)
        k = min(NEIGHBOURS, len(self.points))
        dist, idx = self._tree.query(q, k=k)
        dist, idx = dist.reshape(len(q), k), idx.reshape(len(q), k)
        weights = np.exp(-(dist / (0.5 * self.radius)) ** 2) + 1e-12
        if self.normals is not None:
            ref = self.normals[idx[:, 0]] if normals is None else np.asarray(normals, dtype=float).reshape(-1, 3)
            facing = np.einsum("mkd,md->mk", self.normals[idx], ref) > FACING_COS
            weights = np.where(facing.any(axis=1, keepdims=True), weights * facing, weights)
        weights /= weights.sum(axis=1, keepdims=True)
        blended = np.einsum("mk,mka->ma", weights, self.soft[idx])
        t = np.clip(2.0 * dist[:, 0] / self.radius - 1.0, 0.0, 1.0)
        falloff = 1.0 - t * t * (3.0 - 2.0 * t)  # smoothstep: 1 within radius / 2 of a labelled point, 0 at radius
        return blended * falloff[:, None]


@dataclass(frozen=True)
class MeshShape:
    """A shape: its surface mesh (object frame, metres) and its labelled points (the same frame)."""

    vertices: np.ndarray
    faces: np.ndarray
    labels: LabelledPoints

    @classmethod
    def load(cls, mesh_path: str | Path, labels: LabelledPoints, alignment: MeshAlignment = MeshAlignment()
             ) -> "MeshShape":
        """Read ``mesh_path`` with trimesh and move it and ``labels`` (given in the file's frame)
        into the object frame (:class:`MeshAlignment`)."""
        path = Path(mesh_path)
        if path.suffix.lower() not in MESH_SUFFIXES:
            raise ValueError(f"mesh {path}: unknown format {path.suffix!r}; use one of {MESH_SUFFIXES}")
        if not path.is_file():
            raise FileNotFoundError(f"mesh {path}: no such file")
        mesh = _trimesh().load(str(path), force="mesh")
        if len(mesh.faces) == 0:
            raise ValueError(f"mesh {path}: no faces")
        return cls.from_arrays(mesh.vertices, mesh.faces, labels, alignment)

    @classmethod
    def from_arrays(cls, vertices: np.ndarray, faces: np.ndarray, labels: LabelledPoints,
                    alignment: MeshAlignment = MeshAlignment()) -> "MeshShape":
        rot, offset = alignment.frame(vertices)
        normals = None if labels.normals is None else labels.normals @ rot.T  # a rotation: normals stay unit
        moved = LabelledPoints(alignment.apply(labels.points, rot, offset), labels.soft, labels.radius, normals)
        return cls(alignment.apply(vertices, rot, offset), np.asarray(faces, dtype=np.int64), moved)

    def collision_pieces(self, settings: DecompositionSettings | None = None) -> list[tuple[np.ndarray, np.ndarray]]:
        """The convex pieces ``(vertices, faces)`` of the surface under ``settings`` (a
        :class:`~openad_gym.objects.convex.DecompositionSettings`, default its defaults): from
        CoACD or its disk cache the first time, then from memory, so a reset does not re-read them."""
        from openad_gym.objects.convex import DecompositionSettings, convex_pieces

        settings = DecompositionSettings() if settings is None else settings
        if settings not in self._pieces:
            self._pieces[settings] = convex_pieces(self.vertices, self.faces, settings)
        return self._pieces[settings]

    @functools.cached_property
    def _pieces(self) -> dict:
        return {}

    def mesh(self):
        """The surface as a ``trimesh.Trimesh``."""
        return _trimesh().Trimesh(self.vertices, self.faces, process=False)

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        return self.vertices.min(axis=0), self.vertices.max(axis=0)

    def sample_surface(self, n: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
        """``n`` area-uniform surface points and their outward face normals (object frame)."""
        mesh = self.mesh()
        points, face = _trimesh().sample.sample_surface(mesh, n, seed=int(rng.integers(2**31)))
        return np.asarray(points), np.asarray(mesh.face_normals[face])

    def normals_at(self, points: np.ndarray) -> np.ndarray:
        """Outward unit normals at (or near) ``points``: those of the nearest face sample."""
        from scipy.spatial import cKDTree

        surface, normals = self.sample_surface(CHECK_SAMPLES, np.random.default_rng(0))
        return normals[cKDTree(surface).query(np.asarray(points, dtype=float).reshape(-1, 3), k=1)[1]]

    def soft_labels(self, points: np.ndarray, normals: np.ndarray | None = None) -> np.ndarray:
        """(N, 18) scores of surface ``points`` (object frame; ``normals``, outward, optional):
        :meth:`LabelledPoints.scores`."""
        return self.labels.scores(points, normals)

    def check_labels(self, name: str, tolerance: float | None = None) -> None:
        """Raise if the labelled points do not lie on the surface (within ``tolerance`` m, default
        the labels' radius, plus the spacing of the surface samples they are measured against):
        labels meant for another mesh, scale or up axis."""
        from scipy.spatial import cKDTree

        tol = self.labels.radius if tolerance is None else tolerance
        surface, _ = self.sample_surface(CHECK_SAMPLES, np.random.default_rng(0))
        # a point on the surface is up to about the samples' spacing from the nearest sample
        tol += float(np.sqrt(self.mesh().area / CHECK_SAMPLES))
        dist = cKDTree(surface).query(self.labels.points, k=1)[0]
        far = float(np.percentile(dist, 95))
        if far > tol:
            raise ValueError(f"object {name!r}: its labelled points lie off the mesh (95% within {far:.4f} m, "
                             f"more than {tol:.4f} m): labels for another mesh, scale or up axis?")
