"""An object library from an OpenAD / 3D AffordanceNet pkl and the shapes' meshes
(openad_gym/objects/cloud_library.py, ``openad-gym objects from-clouds``)."""

import json

import numpy as np
import pytest

trimesh = pytest.importorskip("trimesh", reason="the objects extra is not installed (pip install 'openad-gym[objects]')")

from openad_gym.data.formats import ShapeClouds, write_split  # noqa: E402
from openad_gym.objects.base import hard_from_soft  # noqa: E402
from openad_gym.objects.cloud_library import library_from_clouds  # noqa: E402
from openad_gym.objects.library import ObjectLibrary  # noqa: E402
from openad_gym.objects.mesh import MeshAlignment  # noqa: E402
from openad_gym.vocabulary import AFFORDANCES  # noqa: E402

GRASP = AFFORDANCES.index("grasp")


def box_shape(shape_id: str, extents=(60.0, 100.0, 40.0)):
    """A box in millimetres with its y axis up, and its points labelled 'grasp' on the top (+y) face."""
    box = trimesh.creation.box(extents=extents)
    pts, _ = trimesh.sample.sample_surface(box, 3000, seed=1)
    soft = np.zeros((len(pts), len(AFFORDANCES)), np.float32)
    soft[pts[:, 1] > extents[1] / 2 - 1e-6, GRASP] = 1.0
    return box, ShapeClouds(shape_id, "Mug", (pts.astype(np.float32), soft, hard_from_soft(soft)), {})


def make_release(tmp_path, ids=("a1", "b2"), meshes_for=("a1",)):
    """A pkl of full shapes in both formats, and a mesh folder holding the meshes of ``meshes_for``."""
    shapes, meshes = [], tmp_path / "meshes"
    meshes.mkdir()
    for shape_id in ids:
        box, clouds = box_shape(shape_id)
        shapes.append(clouds)
        if shape_id in meshes_for:
            box.export(meshes / f"{shape_id}.stl")
    write_split(shapes, tmp_path / "release", "train", partial=False)
    return tmp_path / "release", meshes


@pytest.mark.parametrize("fmt", ["affordancenet", "openad"])
def test_a_pkl_and_its_meshes_make_a_library_that_labels_the_meshes(tmp_path, fmt):
    release, meshes = make_release(tmp_path)
    pkl = release / fmt / "full_shape_train_data.pkl"
    result = library_from_clouds(pkl, meshes, tmp_path / "lib", MeshAlignment(scale=0.001, up="y"))
    assert (result.objects, result.without_mesh) == (1, ("b2",))  # the shape without a mesh is left out, named
    entry = json.loads((tmp_path / "lib" / "objects.json").read_text())["objects"][0]
    assert (entry["name"], entry["category"], entry["mesh"], entry["scale"], entry["up"]) == ("a1", "Mug", "a1.stl",
                                                                                              0.001, "y")
    assert entry["source"] == {"clouds": "full_shape_train_data.pkl", "shape_id": "a1"}
    obj = ObjectLibrary(tmp_path / "lib").named("a1")
    lo, hi = obj.shape.bounds()
    np.testing.assert_allclose(hi - lo, [0.04, 0.06, 0.10], atol=1e-6)  # metres, stood up: file (z, x, y) is (x, y, z)
    pts, _ = obj.shape.sample_surface(2000, np.random.default_rng(0))
    scores = obj.instance().soft_labels(pts)[:, GRASP]
    top = pts[:, 2] > 0.1 - 1e-6
    assert scores[top].mean() > 0.9 and scores[pts[:, 2] < 0.08].max() == 0.0  # the labels stood up with it


def test_labels_off_the_meshes_are_refused_and_nothing_is_written(tmp_path):
    release, meshes = make_release(tmp_path)
    with pytest.raises(ValueError, match=r"object 'a1': field 'labels': .*lie off the mesh"):
        # a mesh ten times larger than the one the points were sampled from
        big = trimesh.creation.box(extents=(600.0, 1000.0, 400.0))
        big.export(meshes / "a1.stl")
        library_from_clouds(release / "openad" / "full_shape_train_data.pkl", meshes, tmp_path / "lib")
    assert not (tmp_path / "lib").exists() and not (tmp_path / "lib.part").exists()


def test_no_mesh_at_all_and_a_missing_folder_are_named(tmp_path):
    release, meshes = make_release(tmp_path, meshes_for=())
    pkl = release / "openad" / "full_shape_train_data.pkl"
    with pytest.raises(ValueError, match=r"no mesh in .*meshes for any of the 2 shapes .*a1\.obj"):
        library_from_clouds(pkl, meshes, tmp_path / "lib")
    with pytest.raises(NotADirectoryError, match="meshes folder .*nowhere: no such folder"):
        library_from_clouds(pkl, tmp_path / "nowhere", tmp_path / "lib")
    assert not (tmp_path / "lib").exists()


def test_the_command_line_makes_the_library(tmp_path, capsys):
    from openad_gym.cli import main

    release, meshes = make_release(tmp_path)
    args = ["objects", "from-clouds", "--clouds", str(release / "openad" / "full_shape_train_data.pkl"),
            "--meshes", str(meshes), "--out", str(tmp_path / "lib"), "--scale", "0.001", "--up", "y"]
    assert main(args) == 0
    out = capsys.readouterr().out
    assert "1 objects" in out and "left out 1 shapes with no mesh" in out and "b2" in out
    assert main(args) == 2 and "exists" in capsys.readouterr().err
