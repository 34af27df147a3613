"""An object library: a folder of mesh objects with a manifest (``objects.json``)::

    {"objects": [
      {"name": "mug_a", "category": "Mug", "mesh": "mug_a.obj", "labels": "mug_a.npz",
       "scale": 0.001, "up": "y", "density": 500, "radius": 0.01}
    ]}

``mesh`` and ``labels`` are paths relative to the folder (labels: an ``.npz`` of points and a
label matrix, :meth:`~openad_gym.objects.mesh.LabelledPoints.from_npz`); ``scale``, ``up``,
``density`` (kg/m^3), ``radius`` (m, the labels' reach), ``convex`` (the collision pieces'
CoACD settings, :class:`~openad_gym.objects.convex.DecompositionSettings`) and ``source`` (where
the object came from, kept as given: a data set's shape id, or the procedural object an export
wrote, :mod:`~openad_gym.objects.export`) are optional. The whole library is
read and checked when it is opened, before any episode: an unknown field, a category outside the
vocabulary, a missing file, labels off the mesh or naming an affordance the category does not
have, or a mesh that is not closed (its collision pieces need a watertight surface) is a
``ValueError`` naming the object and the field.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from openad_gym.objects.base import ObjectInstance
from openad_gym.objects.convex import DecompositionSettings
from openad_gym.objects.mesh import LabelledPoints, MeshAlignment, MeshShape, _trimesh
from openad_gym.vocabulary import AFFORDANCES, CATEGORIES, CATEGORY_AFFORDANCES

MANIFEST = "objects.json"
FIELDS = {"name": str, "category": str, "mesh": str, "labels": str, "scale": (int, float), "up": str,
          "density": (int, float), "radius": (int, float), "convex": dict, "source": dict}
REQUIRED = ("name", "category", "mesh", "labels")
LABEL_FLOOR = 0.5
"""A labelled point counts as carrying an affordance from this score on (the category check)."""


@dataclass(frozen=True)
class LibraryObject:
    """One manifest entry, read and checked."""

    name: str
    category: str
    shape: MeshShape
    density: float
    convex: dict
    source: dict

    def instance(self) -> ObjectInstance:
        return ObjectInstance(self.category, {}, (), (), shape=self.shape,
                              meta={"density": self.density, "convex": dict(self.convex), "library_object": self.name})


class ObjectLibrary:
    """The objects of a library folder, by category (see the module doc)."""

    def __init__(self, folder: str | Path) -> None:
        self.folder = Path(folder)
        manifest = self.folder / MANIFEST
        if not manifest.is_file():
            raise ValueError(f"object library {self.folder}: no {MANIFEST} in it")
        try:
            entries = json.loads(manifest.read_text())["objects"]
        except (json.JSONDecodeError, KeyError, TypeError) as err:
            raise ValueError(f"object library {manifest}: not a JSON object with an 'objects' list ({err})") from None
        if not isinstance(entries, list) or not entries:
            raise ValueError(f"object library {manifest}: 'objects' must be a non-empty list")
        self.objects = [self._read(i, e) for i, e in enumerate(entries)]
        names = [o.name for o in self.objects]
        twice = sorted({n for n in names if names.count(n) > 1})
        if twice:
            raise ValueError(f"object library {manifest}: object names {twice} appear more than once")
        self.by_category: dict[str, list[LibraryObject]] = {}
        for obj in self.objects:
            self.by_category.setdefault(obj.category, []).append(obj)
        self.categories = tuple(c for c in CATEGORIES if c in self.by_category)

    def named(self, name: str) -> LibraryObject:
        """The library's object called ``name``."""
        for obj in self.objects:
            if obj.name == name:
                return obj
        raise ValueError(f"object library {self.folder} has no object {name!r}; it has {[o.name for o in self.objects]}")

    def draw(self, category: str, rng: np.random.Generator) -> ObjectInstance:
        """One of the library's objects of ``category``, drawn from ``rng``."""
        pool = self.by_category.get(category)
        if not pool:
            raise ValueError(f"object library {self.folder} has no {category!r} object; it has {list(self.categories)}")
        return pool[int(rng.integers(len(pool)))].instance()

    def _read(self, index: int, entry: Any) -> LibraryObject:
        where = f"object library {self.folder / MANIFEST}, object {index}"
        if not isinstance(entry, dict):
            raise ValueError(f"{where}: an entry must be a JSON object, got {entry!r}")
        name = entry.get("name", f"#{index}")
        where = f"object library {self.folder / MANIFEST}, object {name!r}"
        for key in entry:
            if key not in FIELDS:
                raise ValueError(f"{where}: unknown field {key!r}; fields: {', '.join(FIELDS)}")
        for key in REQUIRED:
            if key not in entry:
                raise ValueError(f"{where}: field {key!r} is missing")
        for key, value in entry.items():
            if not isinstance(value, FIELDS[key]) or isinstance(value, bool):
                raise ValueError(f"{where}: field {key!r} must be {FIELDS[key]}, got {value!r}")
        category = entry["category"]
        if category not in CATEGORIES:
            raise ValueError(f"{where}: field 'category' {category!r} is not one of {list(CATEGORIES)}")
        files = {k: self.folder / entry[k] for k in ("mesh", "labels")}
        for key, path in files.items():
            if not path.is_file():
                raise ValueError(f"{where}: field {key!r}: no file {path}")
        try:
            labels = LabelledPoints.from_npz(files["labels"], radius=float(entry.get("radius", 0.01)))
            alignment = MeshAlignment(float(entry.get("scale", 1.0)), entry.get("up", "z"))
        except ValueError as err:
            raise ValueError(f"{where}: {err}") from None
        mesh = _trimesh().load(str(files["mesh"]), force="mesh")
        if len(mesh.faces) == 0 or not mesh.is_watertight:
            raise ValueError(f"{where}: field 'mesh': {files['mesh']} is not a closed (watertight) surface; its "
                             f"collision pieces and its mass need one")
        shape = MeshShape.from_arrays(mesh.vertices, mesh.faces, labels, alignment)
        try:
            shape.check_labels(name)
        except ValueError as err:
            raise ValueError(f"{where}: field 'labels': {err}") from None
        carried = {AFFORDANCES[j] for j in np.flatnonzero(labels.soft.max(axis=0) >= LABEL_FLOOR)}
        stray = sorted(carried - set(CATEGORY_AFFORDANCES[category]))
        if stray:
            raise ValueError(f"{where}: field 'labels' names {stray}, which a {category} does not have "
                             f"({sorted(CATEGORY_AFFORDANCES[category])})")
        density = float(entry.get("density", 700.0))
        if not density > 0:
            raise ValueError(f"{where}: field 'density' must be > 0 kg/m^3, got {density}")
        convex = dict(entry.get("convex", {}))
        try:
            DecompositionSettings(**convex)
        except (TypeError, ValueError) as err:
            raise ValueError(f"{where}: field 'convex': {err}") from None
        return LibraryObject(name, category, shape, density, convex, dict(entry.get("source", {})))
