"""The data set builder and the ``data`` commands: byte-identical rebuilds, splits, meta, class
weights, what the readers read back, and refusals of bad input."""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import json

import numpy as np
import pytest

from openad_gym.cli import main
from openad_gym.data.build import BuildConfig, build_dataset, class_weights, split_counts, split_of
from openad_gym.data.clouds import ViewConfig
from openad_gym.data.formats import OpenADDataset, read_affordancenet, read_openad
from openad_gym.objects.base import hard_from_soft
from openad_gym.vocabulary import TRAIN_LABELS

TOY = "conftest:toy_object"
SMALL_VIEW = ViewConfig(resolution=48, max_resolution=96)


def _config(out, **kw):
    args = dict(shapes_per_category=4, views=2, seed=5, categories=("Mug", "Bowl"), points=256,
                workers=1, progress=False, factory=TOY, view=SMALL_VIEW)
    args.update(kw)
    return BuildConfig(out, **args)


def _files(root):
    return {p.relative_to(root).as_posix(): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}


def test_same_seed_same_bytes_any_worker_count(tmp_path):
    build_dataset(_config(tmp_path / "a", workers=1))
    build_dataset(_config(tmp_path / "b", workers=2))
    a, b = _files(tmp_path / "a"), _files(tmp_path / "b")
    assert set(a) == {
        "meta.json", "class_weights.json",
        *(f"openad/{k}_{s}_data.pkl" for k in ("full_shape", "partial_view") for s in ("train", "val", "test")),
        *(f"affordancenet/{k}_{s}_data.pkl" for k in ("full_shape", "partial") for s in ("train", "val", "test")),
    }
    assert a == b
    build_dataset(_config(tmp_path / "c", seed=6))
    c = _files(tmp_path / "c")
    assert c["openad/full_shape_train_data.pkl"] != a["openad/full_shape_train_data.pkl"]


def test_readers_round_trip_the_build(tmp_path):
    root = tmp_path / "ds"
    meta = build_dataset(_config(root))
    assert meta["counts"]["train"]["shapes"] == 2 * split_counts(4)["train"]
    full = read_openad(root / "openad" / "full_shape_train_data.pkl", normalize=False)
    soft = read_affordancenet(root / "affordancenet" / "full_shape_train_data.pkl", normalize=False)
    assert [s.shape_id for s in full] == ["Mug_0000", "Mug_0001", "Bowl_0000", "Bowl_0001"]
    for o, a in zip(full, soft):
        assert np.array_equal(o.coords, a.coords) and np.array_equal(o.labels, hard_from_soft(a.soft))
    part = read_openad(root / "openad" / "partial_view_test_data.pkl", partial=True)
    assert {(p.shape_id, p.view_id) for p in part} == {(f"{c}_0003", v) for c in ("Mug", "Bowl") for v in ("0", "1")}
    ds = OpenADDataset(root, "val", partial=True)
    assert len(ds) == 2 * 2 and ds[0]["soft"].shape == (256, 18)
    # instances never cross splits
    ids = {s: {x.shape_id for x in read_openad(root / "openad" / f"full_shape_{s}_data.pkl")} for s in ("train", "val", "test")}
    assert not (ids["train"] & ids["val"]) and not (ids["train"] & ids["test"]) and not (ids["val"] & ids["test"])
    # counts in meta match the files
    counts = np.zeros(len(TRAIN_LABELS), np.int64)
    for s in full:
        counts += np.bincount(s.labels, minlength=len(TRAIN_LABELS))
    got = meta["counts"]["train"]["points_per_label"]["full_shape"]
    assert [got[n] for n in TRAIN_LABELS] == counts.tolist()
    weights = json.loads((root / "class_weights.json").read_text())
    assert weights["full_shape"] == pytest.approx(class_weights(counts).round(6).tolist())
    assert meta["labels"] == list(TRAIN_LABELS) and meta["seed"] == 5 and meta["generator_version"]


def test_class_weights_formula():
    w = class_weights(np.array([800, 100, 0, 800 / 27]))
    assert w == pytest.approx([1.0, 2.0, 0.0, 3.0])


def test_split_counts():
    assert split_counts(10) == {"train": 7, "val": 1, "test": 2}
    assert split_counts(1) == {"train": 1, "val": 0, "test": 0}
    assert split_counts(3) == {"train": 1, "val": 1, "test": 1}
    assert [split_of(i, 10) for i in range(10)] == ["train"] * 7 + ["val"] + ["test"] * 2


def test_refuses_existing_out_and_overwrites(tmp_path):
    out = tmp_path / "ds"
    out.mkdir()
    (out / "keep.txt").write_text("x")
    with pytest.raises(FileExistsError, match="--overwrite"):
        build_dataset(_config(out, shapes_per_category=1, views=0))
    assert (out / "keep.txt").exists()
    build_dataset(_config(out, shapes_per_category=1, views=0, overwrite=True))
    assert not (out / "keep.txt").exists() and (out / "meta.json").exists()
    assert not (out / "openad" / "partial_view_train_data.pkl").exists()  # views=0: full shapes only
    assert [p.name for p in tmp_path.iterdir()] == ["ds"]  # no temporary folder left behind


def test_failed_build_leaves_nothing(tmp_path):
    with pytest.raises(ValueError, match="cannot load object factory"):
        build_dataset(_config(tmp_path / "ds", factory="conftest:no_such_function"))
    assert list(tmp_path.iterdir()) == []


def test_bad_config():
    with pytest.raises(ValueError, match="shapes per category must be > 0, got 0"):
        _config("x", shapes_per_category=0)
    with pytest.raises(ValueError, match="unknown category 'Cup'; known: Bag"):
        _config("x", categories=("Mug", "Cup"))
    with pytest.raises(ValueError, match="views must be >= 0"):
        _config("x", views=-1)


def test_cli_errors(tmp_path, capsys):
    assert main(["data", "build", "--out", str(tmp_path / "d"), "--shapes-per-category", "-3"]) == 2
    assert "shapes per category must be > 0, got -3" in capsys.readouterr().err
    assert main(["data", "build", "--out", str(tmp_path / "d"), "--shapes-per-category", "2",
                 "--categories", "Spoon"]) == 2
    assert "unknown category 'Spoon'" in capsys.readouterr().err
    (tmp_path / "e").mkdir()
    assert main(["data", "build", "--out", str(tmp_path / "e"), "--shapes-per-category", "2"]) == 2
    assert "exists" in capsys.readouterr().err


def test_cli_show_from_data(tmp_path):
    root = tmp_path / "ds"
    build_dataset(_config(root, shapes_per_category=2))
    png = tmp_path / "show.png"
    assert main(["data", "show", "--data", str(root), "--out", str(png), "--per-category", "1"]) == 0
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 5000
    assert main(["data", "show", "--data", str(root), "--out", str(png), "--categories", "Knife"]) == 2


@pytest.fixture(scope="module")
def small_library(tmp_path_factory):
    pytest.importorskip("trimesh", reason="the objects extra is not installed (pip install 'openad-gym[objects]')")
    from openad_gym.objects.export import ExportSettings, export_library

    return export_library(tmp_path_factory.mktemp("objects") / "lib", ["Knife", "Mug"], per_category=3,
                          settings=ExportSettings(points=20_000))


def test_a_library_builds_clouds_of_its_objects_split_by_object(tmp_path, small_library):
    from openad_gym.objects.library import ObjectLibrary

    root = tmp_path / "ds"
    meta = build_dataset(BuildConfig(root, None, views=1, points=256, workers=2, progress=False, view=SMALL_VIEW,
                                     objects=small_library))
    assert meta["categories"] == ["Knife", "Mug"] and meta["shapes_per_category"] == {"Knife": 3, "Mug": 3}
    assert meta["generator"] == f"object library {small_library}"
    ids = {s: [c.shape_id for c in read_openad(root / "openad" / f"full_shape_{s}_data.pkl", normalize=False)]
           for s in ("train", "val", "test")}
    assert ids == {"train": ["knife_0", "mug_0"], "val": ["knife_1", "mug_1"], "test": ["knife_2", "mug_2"]}
    library = ObjectLibrary(small_library)
    for cloud in read_affordancenet(root / "affordancenet" / "full_shape_train_data.pkl", normalize=False):
        obj = library.named(cloud.shape_id).instance()
        agree = np.mean(hard_from_soft(obj.soft_labels(cloud.coords)) == hard_from_soft(cloud.soft))
        assert agree > 0.95  # the clouds carry the library's labels
    views = read_openad(root / "openad" / "partial_view_train_data.pkl", partial=True, normalize=False)
    assert [(v.shape_id, v.view_id) for v in views] == [("knife_0", "0"), ("mug_0", "0")]
    mug = library.named("mug_0").shape
    from scipy.spatial import cKDTree

    surface, _ = mug.sample_surface(50_000, np.random.default_rng(0))
    assert cKDTree(surface).query(views[1].coords)[0].max() < 0.003  # the view sees the mesh's surface


def test_a_library_build_refuses_counts_and_categories_it_lacks(tmp_path, small_library):
    with pytest.raises(ValueError, match=r"shapes per category \(4\) counts generated shapes; with an object library"):
        BuildConfig(tmp_path / "ds", 4, objects=small_library)
    with pytest.raises(ValueError, match=r"categories \['Bowl'\] have no object in the library"):
        build_dataset(BuildConfig(tmp_path / "ds", None, categories=("Mug", "Bowl"), objects=small_library,
                                  progress=False))
    assert not (tmp_path / "ds").exists()


def test_the_cli_builds_from_a_library(tmp_path, capsys, small_library):
    assert main(["data", "build", "--out", str(tmp_path / "d"), "--objects", str(small_library), "--views", "0",
                 "--points", "64", "--workers", "1", "--no-progress"]) == 0
    assert "train 2 shapes, val 2 shapes, test 2 shapes" in capsys.readouterr().out
    assert main(["data", "build", "--out", str(tmp_path / "e"), "--shapes-per-category", "2", "--objects",
                 str(small_library)]) == 2
    assert "counts generated shapes" in capsys.readouterr().err
    assert main(["data", "build", "--out", str(tmp_path / "e")]) == 2
    err = capsys.readouterr().err
    assert "--shapes-per-category" in err and "--objects" in err
