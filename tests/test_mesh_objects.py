"""Mesh shapes (openad_gym/objects/mesh.py): a mesh file plus labelled points, in the object frame."""

import numpy as np
import pytest

trimesh = pytest.importorskip("trimesh", reason="the objects extra is not installed (pip install 'openad-gym[objects]')")

from openad_gym.objects.mesh import LabelledPoints, MeshAlignment, MeshShape  # noqa: E402
from openad_gym.vocabulary import AFFORDANCES, TRAIN_LABELS  # noqa: E402

GRASP = AFFORDANCES.index("grasp")


def box_with_top_labels(extents=(0.06, 0.04, 0.10), centre=(0.3, -0.2, 0.5), n=4000, seed=0):
    """A box mesh somewhere in its file's frame and labelled points on its top face ('grasp')."""
    box = trimesh.creation.box(extents=extents)
    box.apply_translation(centre)
    pts, _ = trimesh.sample.sample_surface(box, n, seed=seed)
    top = pts[:, 2] > centre[2] + extents[2] / 2 - 1e-6
    labels = np.where(top, TRAIN_LABELS.index("grasp"), TRAIN_LABELS.index("none"))
    return box, pts, labels


def test_a_mesh_file_and_its_labels_land_in_the_object_frame_and_label_the_surface(tmp_path):
    box, pts, labels = box_with_top_labels()
    path = tmp_path / "box.obj"
    box.export(path)
    shape = MeshShape.load(path, LabelledPoints.from_labels(pts, labels))
    lo, hi = shape.bounds()
    np.testing.assert_allclose(lo, [-0.03, -0.02, 0.0], atol=1e-6)  # lowest point at z = 0, footprint centred
    np.testing.assert_allclose(hi, [0.03, 0.02, 0.10], atol=1e-6)
    shape.check_labels("box")  # the labels moved with the mesh
    surface, normals = shape.sample_surface(3000, np.random.default_rng(1))
    assert np.allclose(np.linalg.norm(normals, axis=1), 1.0)
    scores = shape.soft_labels(surface)[:, GRASP]
    on_top = surface[:, 2] > 0.10 - 1e-6
    assert scores[on_top].mean() > 0.9 and np.mean(scores[on_top] > 0.5) > 0.9  # the face's edges are shared
    far = surface[:, 2] < 0.07  # 3 cm below the labelled face
    assert scores[far].max() == 0.0
    assert shape.soft_labels(surface).shape == (3000, len(AFFORDANCES))


def test_a_y_up_file_is_stood_up_and_scaled():
    box, pts, labels = box_with_top_labels(extents=(20.0, 100.0, 30.0), centre=(0.0, 0.0, 0.0))  # millimetres, y up
    shape = MeshShape.from_arrays(box.vertices, box.faces, LabelledPoints.from_labels(pts / 1.0, labels, radius=10.0),
                                  MeshAlignment(scale=0.001, up="y"))
    lo, hi = shape.bounds()
    np.testing.assert_allclose(hi - lo, [0.03, 0.02, 0.10], atol=1e-9)  # file y (100 mm) is now z (0.1 m)


def test_labels_from_a_matrix_an_npz_and_a_pkl_cloud_sample_agree(tmp_path):
    from openad_gym.data.formats import CloudSample

    box, pts, labels = box_with_top_labels(n=500)
    hard = LabelledPoints.from_labels(pts, labels)
    np.savez(tmp_path / "labels.npz", points=pts, labels=hard.soft)
    from_npz = LabelledPoints.from_npz(tmp_path / "labels.npz")
    sample = CloudSample("s0", "Box", None, pts.astype(np.float32), labels, None, TRAIN_LABELS)
    from_pkl = LabelledPoints.from_sample(sample)
    np.testing.assert_array_equal(from_npz.soft, hard.soft)
    np.testing.assert_array_equal(from_pkl.soft, hard.soft)
    assert hard.soft[:, GRASP].sum() == (labels == TRAIN_LABELS.index("grasp")).sum()


@pytest.mark.parametrize("make, match", [
    (lambda p: LabelledPoints(p, np.zeros((len(p), 5))), r"labels must be \(500, 18\) scores"),
    (lambda p: LabelledPoints(p[:, :2], np.zeros((len(p), 18))), r"non-empty \(N, 3\) array"),
    (lambda p: LabelledPoints.from_labels(p, np.zeros(len(p), int), names=("handle",)), r"\['handle'\] are not in the vocabulary"),
    (lambda p: LabelledPoints(p, np.full((len(p), 18), 2.0)), r"scores in \[0, 1\]"),
    (lambda p: LabelledPoints(p, np.zeros((len(p), 18)), radius=0.0), "radius must be a positive distance"),
])
def test_bad_labels_are_refused_by_name(make, match):
    _, pts, _ = box_with_top_labels(n=500)
    with pytest.raises(ValueError, match=match):
        make(pts)


def test_a_missing_mesh_an_unknown_format_and_labels_for_another_mesh_are_named(tmp_path):
    box, pts, labels = box_with_top_labels()
    lab = LabelledPoints.from_labels(pts, labels)
    with pytest.raises(FileNotFoundError, match="no such file"):
        MeshShape.load(tmp_path / "gone.obj", lab)
    with pytest.raises(ValueError, match=r"unknown format '\.txt'"):
        MeshShape.load(tmp_path / "box.txt", lab)
    shape = MeshShape.from_arrays(box.vertices, box.faces, LabelledPoints.from_labels(pts * 2.0, labels))
    with pytest.raises(ValueError, match="object 'mug': its labelled points lie off the mesh"):
        shape.check_labels("mug")
    with pytest.raises(ValueError, match="up must be one of"):
        MeshAlignment(up="w")
