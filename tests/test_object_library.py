"""Object libraries (openad_gym/objects/library.py): mesh objects drawn by the envs, bad ones named."""

import json

import numpy as np
import pytest

trimesh = pytest.importorskip("trimesh", reason="the objects extra is not installed (pip install 'openad-gym[objects]')")

from openad_gym.objects.library import ObjectLibrary  # noqa: E402
from openad_gym.vocabulary import AFFORDANCES, TRAIN_LABELS  # noqa: E402


FAST = {"threshold": 0.1, "max_convex_hull": 8, "resolution": 300, "mcts_iterations": 20}
"""Coarse, quick CoACD settings for the tests (the default decomposition takes seconds to minutes an object)."""


def cup(radius=0.04, height=0.09, wall=0.005, bottom=0.008):
    profile = np.array([[0.0, 0.0], [radius, 0.0], [radius, height], [radius - wall, height],
                        [radius - wall, bottom], [0.0, bottom]])
    return trimesh.creation.revolve(profile, sections=16)


def write_library(folder, entries=None, labels=None, mesh=None):
    """A library with one cup ('Mug'): its inside 'contain', its outer wall 'wrap_grasp'."""
    folder.mkdir(parents=True, exist_ok=True)
    m = cup() if mesh is None else mesh
    m.export(folder / "cup.obj")
    pts, _ = trimesh.sample.sample_surface(cup(), 4000, seed=0)
    r = np.hypot(pts[:, 0], pts[:, 1])
    inside = (r < 0.0351) & (pts[:, 2] > 0.0079)
    outer = (r > 0.0399) & (pts[:, 2] > 0.01)
    hard = np.full(len(pts), TRAIN_LABELS.index("none"))
    hard[inside], hard[outer] = TRAIN_LABELS.index("contain"), TRAIN_LABELS.index("wrap_grasp")
    np.savez(folder / "cup.npz", points=pts, labels=hard if labels is None else labels)
    entry = {"name": "cup", "category": "Mug", "mesh": "cup.obj", "labels": "cup.npz", "density": 500, "convex": FAST}
    (folder / "objects.json").write_text(json.dumps({"objects": entries or [entry]}))
    return folder


def test_a_library_cup_is_drawn_perceived_and_stepped_in_the_env(tmp_path):
    import gymnasium as gym

    import openad_gym  # noqa: F401

    lib = write_library(tmp_path / "lib")
    env = gym.make("OpenADTouch-v0", perception="oracle", num_points=256, objects=str(lib))
    assert env.unwrapped.sampler.categories == ("Mug",)
    obs, info = env.reset(seed=0, options={"goal": "contain", "object_pose": (0.6, 0.0, 0.0)})
    assert info["category"] == "Mug" and info["goal_reachable"] and info["goal_observable"]
    u = env.unwrapped
    assert u.episode.obj.shape is not None and u.view.in_region.any()  # the oracle mask from the cup's labels
    for _ in range(10):
        obs, r, term, trunc, info = env.step(env.action_space.sample())
        assert np.isfinite(r) and obs in env.observation_space
    with pytest.raises(ValueError, match="reset option 'object_params' sets a procedural object's parameters"):
        env.reset(seed=0, options={"object_params": {"radius": 0.04}})
    env.close()


def test_the_env_refuses_a_library_path_that_is_not_a_folder_and_a_category_it_lacks(tmp_path):
    import gymnasium as gym

    import openad_gym  # noqa: F401

    with pytest.raises(ValueError, match="objects must be an object library folder"):
        gym.make("OpenADTouch-v0", perception="oracle", objects=str(tmp_path / "nowhere"))
    lib = write_library(tmp_path / "lib")
    with pytest.raises(ValueError, match=r"categories \['Bowl'\] have no object in the library"):
        gym.make("OpenADTouch-v0", perception="oracle", objects=str(lib), categories=["Bowl"])


def entry(**change):
    e = {"name": "cup", "category": "Mug", "mesh": "cup.obj", "labels": "cup.npz"}
    e.update(change)
    return {k: v for k, v in e.items() if v is not None}


@pytest.mark.parametrize("entries, match", [
    ([entry(mesh="gone.obj")], r"object 'cup': field 'mesh': no file"),
    ([entry(category="Teapot")], r"object 'cup': field 'category' 'Teapot' is not one of"),
    ([entry(colour="red")], r"object 'cup': unknown field 'colour'"),
    ([entry(labels=None)], r"object 'cup': field 'labels' is missing"),
    ([entry(scale=-1.0)], r"object 'cup': MeshAlignment.scale must be a positive number"),
    ([entry(), entry()], r"object names \['cup'\] appear more than once"),
    ([entry(convex={"threshold": 2.0})], r"object 'cup': field 'convex': .*threshold must lie in"),
    ([entry(category="Knife")], r"object 'cup': field 'labels' names \['contain', 'wrap_grasp'\], which a Knife does not"),
])
def test_a_bad_manifest_entry_is_named(tmp_path, entries, match):
    lib = write_library(tmp_path / "lib", entries=entries)
    with pytest.raises(ValueError, match=match):
        ObjectLibrary(lib)


def test_labels_for_another_mesh_an_open_mesh_and_an_unknown_label_are_named(tmp_path):
    big = cup(radius=0.08, height=0.18, wall=0.01, bottom=0.016)
    with pytest.raises(ValueError, match=r"object 'cup': field 'labels': object 'cup': its labelled points lie off"):
        ObjectLibrary(write_library(tmp_path / "a", mesh=big))
    tube = trimesh.creation.annulus(r_min=0.035, r_max=0.04, height=0.09)
    tube.update_faces(np.arange(len(tube.faces)) % 2 == 0)  # holes in its surface
    with pytest.raises(ValueError, match=r"object 'cup': field 'mesh': .* is not a closed \(watertight\) surface"):
        ObjectLibrary(write_library(tmp_path / "b", mesh=tube))
    folder = write_library(tmp_path / "c")
    pts = np.load(folder / "cup.npz")["points"]
    np.savez(folder / "cup.npz", points=pts, labels=np.zeros(len(pts), int), names=np.array(["handle"]))
    with pytest.raises(ValueError, match=r"object 'cup': label names \['handle'\] are not in the vocabulary"):
        ObjectLibrary(folder)
    (folder / "objects.json").unlink()
    with pytest.raises(ValueError, match="no objects.json in it"):
        ObjectLibrary(folder)


def test_a_good_library_opens_by_category_and_draws_mesh_objects(tmp_path):
    lib = ObjectLibrary(write_library(tmp_path / "lib"))
    assert lib.categories == ("Mug",) and [o.name for o in lib.objects] == ["cup"]
    obj = lib.draw("Mug", np.random.default_rng(0))
    assert obj.shape is not None and obj.meta["density"] == 500.0 and obj.category == "Mug"
    inside = obj.soft_labels(np.array([[0.0, 0.0, 0.0085]]))[0, AFFORDANCES.index("contain")]
    assert inside > 0.9
    with pytest.raises(ValueError, match=r"has no 'Bowl' object; it has \['Mug'\]"):
        lib.draw("Bowl", np.random.default_rng(0))
