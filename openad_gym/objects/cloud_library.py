"""An object library from an OpenAD / 3D AffordanceNet pkl file and the meshes of its shapes.

The data sets ship labelled points, not meshes. A user who has the meshes (PartNet's, for the
released sets) gives a folder holding one file per shape, named by the shape's id
(``<shape_id>.obj``, ``.stl``, ``.glb``, ...). :func:`library_from_clouds` reads the pkl's full
shapes with the coordinates as stored (``normalize=False``: the points must lie in the mesh
file's frame, as they do when they were sampled from it), copies each mesh beside an ``.npz`` of
its points and labels (soft scores where the file has them, else class indices and their names),
and writes the manifest. The library is opened and checked (labels on the mesh, names in the
vocabulary, closed meshes) before it is moved into place; a shape without a mesh is left out and
reported, never guessed.
"""

from __future__ import annotations

import json
import re
import shutil
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from openad_gym.atomic import atomic_dir
from openad_gym.objects.library import MANIFEST, ObjectLibrary
from openad_gym.objects.mesh import MESH_SUFFIXES, MeshAlignment


@dataclass(frozen=True)
class CloudLibraryResult:
    """What :func:`library_from_clouds` wrote: the library folder, the objects in it, and the
    shape ids it left out for want of a mesh."""

    path: Path
    objects: int
    without_mesh: tuple[str, ...]


def find_mesh(meshes: Path, shape_id: str) -> Path | None:
    """The mesh file of ``shape_id`` in ``meshes`` (any of ``MESH_SUFFIXES``), or None."""
    for suffix in MESH_SUFFIXES:
        for candidate in (meshes / f"{shape_id}{suffix}", meshes / f"{shape_id}{suffix.upper()}"):
            if candidate.is_file():
                return candidate
    return None


def library_from_clouds(clouds: str | Path, meshes: str | Path, out: str | Path,
                        alignment: MeshAlignment = MeshAlignment(), radius: float = 0.01,
                        overwrite: bool = False) -> CloudLibraryResult:
    """Write an object library at ``out`` from the full shapes of the pkl ``clouds`` whose mesh is
    in the folder ``meshes`` (see the module doc); ``alignment`` and ``radius`` go to every entry."""
    from openad_gym.data.formats import read_clouds

    clouds, meshes, out = Path(clouds), Path(meshes), Path(out)
    if not meshes.is_dir():
        raise NotADirectoryError(f"meshes folder {meshes}: no such folder")
    if out.exists() and not overwrite:
        raise FileExistsError(f"{out} exists; pass overwrite=True (--overwrite) to replace it")
    samples = [s for s in read_clouds(clouds, partial=False, normalize=False) if s.view_id is None]
    if not samples:
        raise ValueError(f"{clouds}: no full shapes in it (an object needs the whole shape's labelled points)")
    entries, missing = [], []
    with atomic_dir(out, overwrite=overwrite) as tmp:  # written whole, or not at all
        for sample in samples:
            mesh = find_mesh(meshes, sample.shape_id)
            if mesh is None:
                missing.append(sample.shape_id)
                continue
            name = _file_stem(sample.shape_id)
            shutil.copyfile(mesh, tmp / f"{name}{mesh.suffix.lower()}")
            arrays = {"points": np.asarray(sample.coords, dtype=np.float64)}
            if sample.soft is not None:
                arrays["labels"] = np.asarray(sample.soft, dtype=np.float32)
            else:
                arrays["labels"] = np.asarray(sample.labels, dtype=np.int64)
                arrays["names"] = np.array(sample.label_names)
            np.savez_compressed(tmp / f"{name}.npz", **arrays)
            entries.append({"name": name, "category": sample.category, "mesh": f"{name}{mesh.suffix.lower()}",
                            "labels": f"{name}.npz", "scale": alignment.scale, "up": alignment.up, "radius": radius,
                            "source": {"clouds": clouds.name, "shape_id": sample.shape_id}})
        if not entries:
            raise ValueError(f"no mesh in {meshes} for any of the {len(samples)} shapes of {clouds} "
                             f"(looked for <shape_id>{{{','.join(MESH_SUFFIXES)}}}, e.g. {samples[0].shape_id}.obj)")
        (tmp / MANIFEST).write_text(json.dumps({"objects": entries}, indent=1) + "\n")
        try:
            ObjectLibrary(tmp)
        except ValueError as err:
            raise ValueError(str(err).replace(str(tmp), str(out))) from None
    return CloudLibraryResult(out, len(entries), tuple(missing))


def _file_stem(shape_id: str) -> str:
    """A file name for a shape id (anything but letters, digits, ``-``, ``_`` and ``.`` becomes ``_``)."""
    return re.sub(r"[^A-Za-z0-9_.-]", "_", str(shape_id)) or "shape"
