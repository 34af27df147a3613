"""Collision geometry of a mesh shape: a convex decomposition (CoACD), computed once and cached.

MuJoCo collides a mesh geom as its convex hull, so a concave shape (a mug, a bowl) needs convex
pieces to keep its inside open. :func:`convex_pieces` runs CoACD (``coacd`` from PyPI) on the
shape's surface and stores the pieces under the cache folder, keyed by the SHA-256 of the mesh's
vertices, faces and the decomposition settings: the same mesh is decomposed once per machine.
The cache folder is ``$OPENAD_GYM_CACHE/convex`` (default ``~/.cache/openad-gym/convex``).
"""

from __future__ import annotations

import hashlib
import io
import os
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from openad_gym.atomic import write_bytes


@dataclass(frozen=True)
class DecompositionSettings:
    """CoACD's settings (its ``threshold`` is the concavity allowed, relative to the shape's size);
    a mesh object takes its own from ``meta["convex"]`` (a library entry's ``convex`` field).

    CoACD's own preprocessing remeshes the surface on a grid of 50 cells across the shape, which
    swells a laptop's 5 mm screen to a grid cell; a closed mesh needs none, so it is off here."""

    threshold: float = 0.02      # 0.05 bridged a bag's walls and a bin's lid (the round trip's route table)
    max_convex_hull: int = -1    # no limit: merging pieces down to a count swells them over concavities
    resolution: int = 1000       # surface samples CoACD measures concavity on
    mcts_iterations: int = 60    # its search per cut (fewer: faster, coarser cuts)
    seed: int = 0
    preprocess: str = "off"      # CoACD's manifold remeshing: "off" (a library's meshes are closed), "auto", "on"

    def __post_init__(self) -> None:
        if not (0.0 < self.threshold <= 1.0):
            raise ValueError(f"DecompositionSettings.threshold must lie in (0, 1], got {self.threshold!r}")
        if self.max_convex_hull == 0 or self.max_convex_hull < -1:
            raise ValueError(f"DecompositionSettings.max_convex_hull must be -1 (no limit) or >= 1, "
                             f"got {self.max_convex_hull!r}")
        if self.preprocess not in ("off", "auto", "on"):
            raise ValueError(f"DecompositionSettings.preprocess must be 'off', 'auto' or 'on', got {self.preprocess!r}")
        for name in ("resolution", "mcts_iterations"):
            if not isinstance(getattr(self, name), int) or getattr(self, name) < 1:
                raise ValueError(f"DecompositionSettings.{name} must be a whole number >= 1, got {getattr(self, name)!r}")


def cache_folder() -> Path:
    """Where convex decompositions are kept (``$OPENAD_GYM_CACHE/convex``, default ``~/.cache/openad-gym/convex``)."""
    root = os.environ.get("OPENAD_GYM_CACHE") or Path.home() / ".cache" / "openad-gym"
    return Path(root) / "convex"


def mesh_key(vertices: np.ndarray, faces: np.ndarray, settings: DecompositionSettings) -> str:
    """The cache key of a decomposition: the mesh's arrays and the settings, hashed."""
    h = hashlib.sha256()
    h.update(np.ascontiguousarray(vertices, dtype=np.float64).tobytes())
    h.update(np.ascontiguousarray(faces, dtype=np.int64).tobytes())
    h.update(repr(sorted(asdict(settings).items())).encode())
    return h.hexdigest()


def convex_pieces(vertices: np.ndarray, faces: np.ndarray, settings: DecompositionSettings = DecompositionSettings(),
                  cache: Path | None = None) -> list[tuple[np.ndarray, np.ndarray]]:
    """Convex pieces ``(vertices, faces)`` of a closed surface mesh, from the cache or CoACD."""
    folder = cache_folder() if cache is None else Path(cache)
    path = folder / f"{mesh_key(vertices, faces, settings)}.npz"
    if path.is_file():
        with np.load(path) as f:
            count = int(f["count"])
            return [(f[f"v{i}"], f[f"f{i}"]) for i in range(count)]
    pieces = _decompose(vertices, faces, settings)
    buffer = io.BytesIO()
    arrays = {"count": np.array(len(pieces))}
    for i, (v, f) in enumerate(pieces):
        arrays[f"v{i}"], arrays[f"f{i}"] = v, f
    np.savez(buffer, **arrays)
    write_bytes(path, buffer.getvalue())  # whole or not at all: a killed run leaves no half file
    return pieces


@dataclass(frozen=True)
class ConvexPieces:
    """Convex pieces as half-space sets, for clearance tests against the collision geometry.

    ``planes[i]`` (F, 4): the outward unit normals and offsets of piece ``i``'s faces, so a point
    ``p`` is inside when every ``n . p + b <= 0``; ``bounds[i]``: its (lo, hi) box."""

    planes: tuple[np.ndarray, ...]
    bounds: tuple[tuple[np.ndarray, np.ndarray], ...]

    @classmethod
    def from_pieces(cls, pieces: list[tuple[np.ndarray, np.ndarray]]) -> "ConvexPieces":
        from scipy.spatial import ConvexHull

        planes, bounds = [], []
        for vertices, _ in pieces:
            v = np.asarray(vertices, dtype=np.float64)
            planes.append(ConvexHull(v).equations)  # unit outward normals (qhull), offsets
            bounds.append((v.min(axis=0), v.max(axis=0)))
        return cls(tuple(planes), tuple(bounds))

    def near(self, lo: np.ndarray, hi: np.ndarray) -> list[int]:
        """The pieces whose boxes meet the box [lo, hi]."""
        return [i for i, (plo, phi) in enumerate(self.bounds) if np.all(plo <= hi) and np.all(phi >= lo)]

    def distance(self, points: np.ndarray, pieces: list[int] | None = None) -> np.ndarray:
        """(N,) signed distance of ``points`` to the union of the pieces (all, or ``pieces``),
        negative inside: exact inside a piece, and outside a lower bound of the true distance
        (the farthest face plane), so a clearance it grants is always there."""
        pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        out = np.full(len(pts), np.inf)
        for i in range(len(self.planes)) if pieces is None else pieces:
            eq = self.planes[i]
            np.minimum(out, (pts @ eq[:, :3].T + eq[:, 3]).max(axis=1), out=out)
        return out


def object_pieces(obj) -> ConvexPieces:
    """The collision pieces of a mesh :class:`~openad_gym.objects.base.ObjectInstance` (its
    ``meta["convex"]`` settings; from the cache, as the MuJoCo model has them)."""
    if obj.shape is None:
        raise ValueError(f"object_pieces: the {obj.category} is procedural; its parts are its collision geometry")
    settings = DecompositionSettings(**obj.meta.get("convex", {}))
    return ConvexPieces.from_pieces(obj.shape.collision_pieces(settings))


def _decompose(vertices: np.ndarray, faces: np.ndarray, s: DecompositionSettings) -> list[tuple[np.ndarray, np.ndarray]]:
    try:
        import coacd
    except ImportError as err:  # pragma: no cover - the extra is installed by scripts/setup.sh
        raise ImportError("mesh objects need coacd for their collision pieces: pip install 'openad-gym[objects]'") from err
    coacd.set_log_level("error")
    mesh = coacd.Mesh(np.asarray(vertices, dtype=np.float64), np.asarray(faces, dtype=np.int64))
    parts = coacd.run_coacd(mesh, threshold=s.threshold, max_convex_hull=s.max_convex_hull, resolution=s.resolution,
                            mcts_iterations=s.mcts_iterations, seed=s.seed, preprocess_mode=s.preprocess)
    return [(np.asarray(v, dtype=np.float64), np.asarray(f, dtype=np.int64)) for v, f in parts]
