"""Mesh shapes (openad_gym/objects/mesh.py): a mesh file plus labelled points, in the object frame."""

import numpy as np
import pytest

trimesh = pytest.importorskip("trimesh", reason="the objects extra is not installed (pip install 'openad-gym[objects]')")

from openad_gym.objects.mesh import LabelledPoints, MeshAlignment, MeshShape  # noqa: E402
from openad_gym.vocabulary import AFFORDANCES, TRAIN_LABELS  # noqa: E402

GRASP = AFFORDANCES.index("grasp")
FAST = {"threshold": 0.1, "max_convex_hull": 8, "resolution": 300, "mcts_iterations": 20}
"""Coarse, quick CoACD settings for the tests (the default decomposition takes seconds to minutes an object)."""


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


def cup_mesh(radius=0.04, height=0.09, wall=0.005, bottom=0.008, sections=16):
    """A closed cup (a solid of revolution): outer wall, rim, inner wall and an inner floor."""
    profile = np.array([[0.0, 0.0], [radius, 0.0], [radius, height], [radius - wall, height],
                        [radius - wall, bottom], [0.0, bottom]])
    return trimesh.creation.revolve(profile, sections=sections)


def cup_object():
    from openad_gym.objects.base import ObjectInstance

    cup = cup_mesh()
    pts, _ = trimesh.sample.sample_surface(cup, 3000, seed=0)
    inside = (np.hypot(pts[:, 0], pts[:, 1]) < 0.0351) & (pts[:, 2] > 0.0079)
    labels = np.where(inside, TRAIN_LABELS.index("contain"), TRAIN_LABELS.index("none"))
    shape = MeshShape.from_arrays(cup.vertices, cup.faces, LabelledPoints.from_labels(pts, labels))
    return ObjectInstance("Mug", {}, (), (), meta={"density": 500.0, "convex": FAST}, shape=shape)


def test_the_convex_pieces_are_computed_once_and_cached_by_the_mesh_hash(tmp_path):
    from openad_gym.objects.convex import DecompositionSettings, convex_pieces

    cup, fast = cup_mesh(sections=12), DecompositionSettings(**FAST)
    first = convex_pieces(cup.vertices, cup.faces, fast, cache=tmp_path)
    files = sorted(tmp_path.iterdir())
    assert len(files) == 1 and files[0].suffix == ".npz" and len(first) >= 3  # concave: more than one hull
    again = convex_pieces(cup.vertices, cup.faces, fast, cache=tmp_path)
    assert len(again) == len(first) and all(np.array_equal(a[0], b[0]) for a, b in zip(first, again))
    convex_pieces(cup.vertices, cup.faces, DecompositionSettings(**{**FAST, "threshold": 0.2}), cache=tmp_path)
    assert len(list(tmp_path.iterdir())) == 2  # other settings: another entry
    with pytest.raises(ValueError, match="threshold must lie in"):
        DecompositionSettings(threshold=0.0)


def test_a_mesh_cup_rests_on_the_table_weighs_what_its_density_says_and_is_open_inside():
    import mujoco

    from openad_gym.objects.mjcf import standalone_spec

    obj = cup_object()
    np.testing.assert_allclose(obj.bounds()[0][2], 0.0, atol=1e-9)
    model = standalone_spec(obj).compile()
    data = mujoco.MjData(model)
    body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "object")
    from openad_gym.objects.convex import DecompositionSettings, convex_pieces

    pieces = convex_pieces(obj.shape.vertices, obj.shape.faces, DecompositionSettings(**FAST))  # cached
    volume = sum(trimesh.Trimesh(v, f).convex_hull.volume for v, f in pieces)
    assert model.body_mass[body] == pytest.approx(500.0 * volume, rel=1e-3)  # density x the pieces' volume
    assert volume == pytest.approx(cup_mesh().volume, rel=0.6)  # coarse pieces (FAST) round the inner corners
    start = data.xpos[body].copy()
    for _ in range(500):  # 1 s
        mujoco.mj_step(model, data)
    assert np.linalg.norm(data.xpos[body] - start) < 0.003  # it rests where it was put
    assert data.xmat[body].reshape(3, 3)[2, 2] > 0.999      # upright
    # a ray down the middle meets the collision pieces at the floor inside, not a lid over the opening
    origin, down = np.array([0.003, 0.002, 0.2]), np.array([0.0, 0.0, -1.0])
    pieces = [g for g in range(model.ngeom) if model.geom_bodyid[g] == body and model.geom_group[g] == 3]
    hits = [mujoco.mj_rayMesh(model, data, g, origin, down) for g in pieces]
    hit = min(h for h in hits if h > 0)
    assert 0.2 - hit < 0.02, hit  # the floor at about 8 mm, far below the 9 cm rim
    geomid = np.zeros(1, dtype=np.int32)
    seen = mujoco.mj_ray(model, data, origin, down, None, 0, -1, geomid)  # what a camera sees: the surface
    assert model.geom_group[geomid[0]] == 0 and abs(seen - hit) < 0.01  # (the pieces are transparent to rays)
    scores = obj.soft_labels(np.array([[0.0, 0.0, 0.0085], [0.0, 0.0, 0.0]]))[:, AFFORDANCES.index("contain")]
    assert scores[0] > 0.9 and scores[1] < 0.1  # the inner floor contains; the outer bottom does not


def test_a_scene_swapping_mesh_objects_keeps_no_stale_meshes_and_reads_the_pieces_once(monkeypatch):
    import openad_gym.objects.convex as convex
    from openad_gym.envs.scene import Scene
    from openad_gym.objects.registry import make_object

    calls = []
    real = convex.convex_pieces
    monkeypatch.setattr(convex, "convex_pieces", lambda *a, **k: calls.append(1) or real(*a, **k))
    cup = cup_object()
    scene = Scene(obj=make_object("Knife", 0))
    empty = scene.model.nmesh
    for _ in range(3):
        scene.set_object(cup, pos=(0.6, 0.0))
        assert scene.model.nmesh == empty + 1 + len(cup.shape.collision_pieces(convex.DecompositionSettings(**FAST)))
        scene.set_object(make_object("Knife", 0), pos=(0.6, 0.0))
        assert scene.model.nmesh == empty  # the cup's surface and pieces went with it
    assert len(calls) == 1  # later draws of the same shape take its pieces from memory
