"""Procedural objects exported as a mesh library (openad_gym/objects/export.py), and the round
trip back: the library's labels agree with the procedural ones, and the envs see the same scene."""

import json

import numpy as np
import pytest

trimesh = pytest.importorskip("trimesh", reason="the objects extra is not installed (pip install 'openad-gym[objects]')")

from openad_gym.objects.export import ExportSettings, export_library, part_mesh, part_volume, parts_mesh  # noqa: E402
from openad_gym.objects.library import ObjectLibrary  # noqa: E402
from openad_gym.objects.registry import make_object  # noqa: E402
from openad_gym.vocabulary import AFFORDANCES  # noqa: E402

FAST = {"threshold": 0.1, "max_convex_hull": 8, "resolution": 300, "mcts_iterations": 20}
"""Coarse, quick CoACD settings for the tests (the default decomposition takes seconds to minutes an object)."""
ROUND_TRIP = ("Mug", "Bowl", "Knife")  # two concave containers, a thin tool

pytestmark = pytest.mark.xdist_group("objects_export")  # one worker builds the library (and its pieces) once


def soft_iou(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.minimum(a, b).sum() / np.maximum(a, b).sum())


@pytest.fixture(scope="module")
def library(tmp_path_factory):
    out = tmp_path_factory.mktemp("export") / "lib"
    export_library(out, ROUND_TRIP, settings=ExportSettings(points=30_000, convex=FAST))
    return out


@pytest.mark.parametrize("kind,size", [("box", (0.02, 0.01, 0.03)), ("cylinder", (0.003, 0.02, 0.0)),
                                       ("capsule", (0.002, 0.004, 0.0)), ("sphere", (0.01, 0.0, 0.0)),
                                       ("ellipsoid", (0.01, 0.02, 0.005))])
def test_every_primitive_becomes_a_closed_mesh_of_its_volume(kind, size):
    from openad_gym.objects.base import Part

    part = Part("p", kind, size, pos=(0.1, -0.2, 0.3), quat=(0.9238795, 0.3826834, 0.0, 0.0))
    mesh = part_mesh(part)
    assert mesh.is_volume  # a millimetre capsule too (built at unit size, then scaled)
    assert mesh.volume == pytest.approx(part_volume(part), rel=0.02)
    np.testing.assert_allclose(mesh.centroid, part.pos, atol=1e-4)


def test_overlapping_parts_unite_into_one_closed_surface():
    obj = make_object("Mug", 0)
    mesh = parts_mesh(obj.parts)
    assert mesh.is_watertight and mesh.body_count == 1
    lo, hi = obj.bounds()
    np.testing.assert_allclose(mesh.bounds, np.array([lo, hi]), atol=1e-4)
    assert mesh.volume < sum(part_volume(p) for p in obj.parts)  # the overlaps count once


def test_the_export_writes_a_library_that_opens_with_its_sources(library):
    manifest = json.loads((library / "objects.json").read_text())
    assert [e["name"] for e in manifest["objects"]] == [f"{c.lower()}_0" for c in ROUND_TRIP]
    lib = ObjectLibrary(library)
    assert lib.categories == tuple(sorted(ROUND_TRIP, key=lambda c: lib.categories.index(c)))
    for obj in lib.objects:
        native = make_object(obj.source["category"], obj.source["seed"])
        assert obj.source["params"] == pytest.approx(native.params)
        # the density gives the mesh the native parts' mass (MuJoCo counts overlapping parts twice)
        mass = sum(p.density * part_volume(p) for p in native.parts)
        assert obj.density * obj.shape.mesh().volume == pytest.approx(mass, rel=0.02)
        assert obj.shape.labels.normals is not None


@pytest.mark.parametrize("category", ROUND_TRIP)
def test_round_trip_labels_agree_with_the_procedural_ones(library, category):
    obj = next(o for o in ObjectLibrary(library).objects if o.category == category)
    native = make_object(category, obj.source["seed"])
    lo, hi = native.bounds()
    np.testing.assert_allclose(obj.shape.bounds(), (lo, hi), atol=1e-4)  # the same object frame
    points, normals = native.sample_surface(10_000, np.random.default_rng(7))
    truth = native.soft_labels(points, normals)
    mesh = obj.instance()
    assert soft_iou(truth, mesh.soft_labels(points, normals)) >= 0.95
    assert soft_iou(truth, mesh.soft_labels(points)) >= 0.94  # without normals: the nearest labelled point's
    carried = [AFFORDANCES.index(a) for a in native.affordances]
    assert (mesh.soft_labels(points)[:, carried] > 0.5).any(axis=0).all()  # every affordance is on it


def test_round_trip_envs_see_the_same_scene(library):
    """The native object and its mesh twin on the same seed: the same draw, and oracle masks
    that cover the same part of the object."""
    import gymnasium as gym

    import openad_gym  # noqa: F401

    lib = ObjectLibrary(library)
    mesh_env = gym.make("OpenADTouch-v0", perception="oracle", num_points=256, objects=str(library))
    native_env = gym.make("OpenADTouch-v0", perception="oracle", num_points=256, categories=list(lib.categories))
    for seed in (0, 1, 2):
        _, info = mesh_env.reset(seed=seed)
        source = next(o for o in lib.objects if o.category == info["category"]).source
        _, native_info = native_env.reset(seed=seed, options={"object_params": source["params"]})
        assert (native_info["category"], native_info["goal"]) == (info["category"], info["goal"])
        m, n = mesh_env.unwrapped, native_env.unwrapped
        np.testing.assert_allclose(m.episode.pose, n.episode.pose)
        mv, nv = m.view, n.view
        assert abs(mv.num_pixels - nv.num_pixels) <= 0.05 * nv.num_pixels
        if nv.in_region.any():
            m_centre = mv.points[mv.in_region].mean(axis=0)
            n_centre = nv.points[nv.in_region].mean(axis=0)
            assert np.linalg.norm(m_centre - n_centre) < 0.01
            assert abs(mv.in_region.mean() - nv.in_region.mean()) < 0.1
    mesh_env.close()
    native_env.close()


def test_the_ground_truth_toucher_touches_the_mesh_twin(library):
    """The ground-truth toucher plans its clearance on a mesh object's convex pieces: on seeds
    where it touches the native object, it touches the mesh twin too."""
    import gymnasium as gym

    import openad_gym  # noqa: F401
    from openad_gym.agents.privileged import GroundTruthTouchPolicy

    env = gym.make("OpenADTouch-v0", perception="oracle", objects=str(library))
    policy = GroundTruthTouchPolicy("OpenADTouch-v0")
    for seed, (category, goal) in ((0, ("Mug", "wrap_grasp")), (1, ("Knife", "cut")), (3, ("Mug", "grasp"))):
        obs, info = env.reset(seed=seed)
        assert (info["category"], info["goal"]) == (category, goal)
        policy.reset(env, obs, info)
        for _ in range(100):
            obs, r, term, trunc, info = env.step(policy.act(obs))
            if term or trunc:
                break
        assert info["is_success"], (seed, category, goal)
    env.close()


def test_the_export_refuses_an_existing_folder_and_bad_settings(tmp_path):
    (tmp_path / "lib").mkdir()
    with pytest.raises(FileExistsError, match="lib exists"):
        export_library(tmp_path / "lib", ["Knife"])
    with pytest.raises(ValueError, match=r"unknown categories \['Spoon'\]"):
        export_library(tmp_path / "other", ["Spoon"])
    with pytest.raises(ValueError, match="ExportSettings.points must be a whole number >= 100, got 5"):
        ExportSettings(points=5)
    with pytest.raises(TypeError, match="unexpected keyword argument 'depth'"):
        ExportSettings(convex={"depth": 3})
    assert not (tmp_path / "other").exists() and not (tmp_path / "other.part").exists()


def test_an_interrupted_export_leaves_nothing(tmp_path, monkeypatch):
    import openad_gym.objects.export as export

    calls = []

    def interrupted(*args, **kwargs):
        if calls:
            raise KeyboardInterrupt
        calls.append(1)
        return real(*args, **kwargs)

    real = export.export_object
    monkeypatch.setattr(export, "export_object", interrupted)
    with pytest.raises(KeyboardInterrupt):
        export_library(tmp_path / "lib", ["Knife", "Mug"], settings=ExportSettings(points=500))
    assert list(tmp_path.iterdir()) == []


def test_the_command_line_exports_and_shows_a_library(tmp_path, capsys):
    from openad_gym.cli import main

    out = tmp_path / "lib"
    assert main(["objects", "export", "--out", str(out), "--categories", "Knife", "--points", "2000",
                 "--no-progress"]) == 0
    assert "wrote" in capsys.readouterr().out
    assert ObjectLibrary(out).categories == ("Knife",)
    assert main(["objects", "export", "--out", str(out), "--categories", "Knife"]) == 2  # exists
    assert "exists" in capsys.readouterr().err
    png = tmp_path / "lib.png"
    assert main(["objects", "show", "--objects", str(out), "--out", str(png)]) == 0
    assert png.stat().st_size > 5000
    assert main(["objects", "show", "--objects", str(out), "--out", str(png), "--names", "spoon"]) == 2
    assert "has no object 'spoon'" in capsys.readouterr().err
