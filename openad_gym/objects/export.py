"""Procedural objects written out as a mesh library: the round trip's first half.

:func:`parts_mesh` turns an object's primitives into one closed surface (each primitive
tessellated, then united with ``manifold3d`` through ``trimesh.boolean``), and
:func:`export_library` writes, per object, that surface as an OBJ file, its labelled points as an
``.npz`` (area-uniform samples of the exposed surface and their soft labels from the object's
own labelling function, normals included) and an :mod:`~openad_gym.objects.library` manifest
entry. The entry's ``source`` names the procedural object (category, seed and parameters), so
the same object can be rebuilt natively and compared with its mesh twin. The manifest's
density gives the mesh the parts' total mass (overlapping primitives count twice in MuJoCo, once
in the united mesh).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

import numpy as np

from openad_gym.atomic import atomic_dir
from openad_gym.objects.base import ObjectInstance, Part
from openad_gym.objects.geometry import quat_to_mat
from openad_gym.objects.library import MANIFEST
from openad_gym.objects.mesh import _trimesh
from openad_gym.vocabulary import CATEGORIES


@dataclass(frozen=True)
class ExportSettings:
    """How finely a procedural object is written: ``sections`` around a cylinder or capsule (a
    capsule's caps get half as many rings), ``sphere_subdivisions`` of an icosphere (spheres,
    ellipsoids), labelled
    ``points`` per object, the labels' ``radius`` (m), and the ``convex`` settings written to
    each entry (CoACD's, :class:`~openad_gym.objects.convex.DecompositionSettings`; none: its
    defaults)."""

    sections: int = 24
    sphere_subdivisions: int = 3
    points: int = 100_000
    radius: float = 0.005
    convex: dict | None = None

    def __post_init__(self) -> None:
        for name, low in (("sections", 8), ("sphere_subdivisions", 1), ("points", 100)):
            value = getattr(self, name)
            if not isinstance(value, int) or value < low:
                raise ValueError(f"ExportSettings.{name} must be a whole number >= {low}, got {value!r}")
        if not (np.isfinite(self.radius) and self.radius > 0):
            raise ValueError(f"ExportSettings.radius must be a positive distance (m), got {self.radius!r}")
        if self.convex is not None:
            from openad_gym.objects.convex import DecompositionSettings

            DecompositionSettings(**self.convex)  # a bad name or value is refused here, not at load


def part_mesh(part: Part, settings: ExportSettings = ExportSettings()):
    """One primitive as a closed ``trimesh.Trimesh`` in the object frame."""
    creation = _trimesh().creation
    sx, sy, sz = (float(v) for v in part.size)
    # built at unit radius, then scaled: trimesh merges vertices closer than its tolerance, which
    # would tear a millimetre-sized capsule's caps
    if part.kind == "box":
        mesh = creation.box(extents=(2 * sx, 2 * sy, 2 * sz))
    elif part.kind == "cylinder":
        mesh = creation.cylinder(radius=1.0, height=2 * sy / sx, sections=settings.sections)
        mesh.apply_scale(sx)
    elif part.kind == "capsule":
        mesh = creation.capsule(height=2 * sy / sx, radius=1.0, count=(settings.sections // 2, settings.sections))
        mesh.apply_scale(sx)
    elif part.kind == "sphere":
        mesh = creation.icosphere(subdivisions=settings.sphere_subdivisions, radius=1.0)
        mesh.apply_scale(sx)
    elif part.kind == "ellipsoid":
        mesh = creation.icosphere(subdivisions=settings.sphere_subdivisions, radius=1.0)
        mesh.apply_scale((sx, sy, sz))
    else:  # pragma: no cover - Part checks its kind
        raise ValueError(f"part {part.name!r}: no mesh for primitive {part.kind!r}")
    transform = np.eye(4)
    transform[:3, :3] = quat_to_mat(part.quat)
    transform[:3, 3] = part.pos
    mesh.apply_transform(transform)
    return mesh


def part_volume(part: Part) -> float:
    """The primitive's exact volume (m^3), as MuJoCo computes its mass from it."""
    sx, sy, sz = (float(v) for v in part.size)
    return {"box": 8.0 * sx * sy * sz,
            "cylinder": np.pi * sx * sx * 2.0 * sy,
            "capsule": np.pi * sx * sx * 2.0 * sy + 4.0 / 3.0 * np.pi * sx ** 3,
            "sphere": 4.0 / 3.0 * np.pi * sx ** 3,
            "ellipsoid": 4.0 / 3.0 * np.pi * sx * sy * sz}[part.kind]


def parts_mesh(parts: Sequence[Part], settings: ExportSettings = ExportSettings()):
    """The union of ``parts`` as one closed surface (``trimesh.Trimesh``, object frame)."""
    meshes = [part_mesh(p, settings) for p in parts]
    if not meshes:
        raise ValueError("parts_mesh: no parts")
    united = meshes[0] if len(meshes) == 1 else _trimesh().boolean.union(meshes, engine="manifold")
    if not united.is_watertight:  # pragma: no cover - manifold's output is closed by construction
        raise RuntimeError("parts_mesh: the union is not a closed surface")
    return united


def labelled_surface(obj: ObjectInstance, n: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``n`` points of the object's exposed surface, their outward normals and soft labels (N, 18)."""
    points, normals = obj.sample_surface(n, rng)
    return points, normals, obj.soft_labels(points, normals)


def export_object(obj: ObjectInstance, folder: Path, name: str, settings: ExportSettings = ExportSettings(),
                  seed: int = 0) -> dict:
    """Write ``name.obj`` and ``name.npz`` of a procedural ``obj`` into ``folder``; its manifest entry."""
    if obj.shape is not None:
        raise ValueError(f"export_object: {name!r} is a mesh object already; only procedural objects are exported")
    mesh = parts_mesh(obj.parts, settings)
    points, normals, soft = labelled_surface(obj, settings.points, np.random.default_rng(seed))
    mesh.export(str(folder / f"{name}.obj"))
    np.savez_compressed(folder / f"{name}.npz", points=points.astype(np.float32), normals=normals.astype(np.float32),
                        labels=soft.astype(np.float32))
    mass = sum(float(p.density) * part_volume(p) for p in obj.parts)  # MuJoCo's mass of the parts
    entry = {"name": name, "category": obj.category, "mesh": f"{name}.obj", "labels": f"{name}.npz",
             "density": mass / float(mesh.volume), "radius": settings.radius,
             "source": {"category": obj.category, "seed": obj.seed, "params": dict(obj.params)}}
    if settings.convex is not None:
        entry["convex"] = dict(settings.convex)
    return entry


def export_library(out: str | Path, categories: Sequence[str] | None = None, per_category: int = 1, seed: int = 0,
                   settings: ExportSettings = ExportSettings(), overwrite: bool = False, progress: bool = False) -> Path:
    """Export ``per_category`` procedural objects of each category (seeds ``seed``, ``seed + 1``, ...)
    as a mesh library at ``out``; written whole into a temporary sibling folder, then moved into place."""
    from openad_gym.objects.registry import make_object

    out = Path(out)
    cats = tuple(CATEGORIES if categories is None else categories)
    unknown = [c for c in cats if c not in CATEGORIES]
    if unknown:
        raise ValueError(f"unknown categories {unknown}; known: {list(CATEGORIES)}")
    if not isinstance(per_category, int) or per_category < 1:
        raise ValueError(f"per_category must be a whole number >= 1, got {per_category!r}")
    if out.exists() and not overwrite:
        raise FileExistsError(f"{out} exists; pass overwrite=True (--overwrite) to replace it")
    jobs = [(c, seed + k) for c in cats for k in range(per_category)]
    entries = []
    from tqdm import tqdm

    with atomic_dir(out, overwrite=overwrite) as tmp:  # written whole, or not at all
        for category, s in tqdm(jobs, desc="export", unit="object", disable=not progress):
            obj = make_object(category, s)
            entries.append(export_object(obj, tmp, f"{category.lower()}_{s}", settings, seed=s))
        (tmp / MANIFEST).write_text(json.dumps({"objects": entries}, indent=1) + "\n")
    return out
