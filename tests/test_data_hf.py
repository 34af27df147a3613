"""``data build --hf``: a Hugging Face ``datasets`` folder beside the pkl files, loaded back with
``datasets`` and compared with the pkl content exactly; same bytes from the same seed."""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("HF_DATASETS_OFFLINE", "1")
os.environ.setdefault("HF_HUB_OFFLINE", "1")

import json
import sys

import numpy as np
import pytest

datasets = pytest.importorskip("datasets")

from openad_gym.cli import main
from openad_gym.data.build import BuildConfig, build_dataset
from openad_gym.data.clouds import ViewConfig
from openad_gym.data.formats import HF_CONFIGS, hf_file, read_affordancenet, read_openad
from openad_gym.vocabulary import AFFORDANCES, TRAIN_LABELS

TOY = "conftest:toy_object"
SMALL_VIEW = ViewConfig(resolution=48, max_resolution=96)


def _config(out, **kw):
    args = dict(shapes_per_category=4, views=2, seed=5, categories=("Mug", "Bowl"), points=256,
                workers=1, progress=False, factory=TOY, view=SMALL_VIEW, hf=True)
    args.update(kw)
    return BuildConfig(out, **args)


def _files(root):
    return {p.relative_to(root).as_posix(): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}


def _pkl(root, split, partial):
    kind = "partial_view" if partial else "full_shape"
    hard = read_openad(root / "openad" / f"{kind}_{split}_data.pkl", partial, normalize=False)
    soft = read_affordancenet(root / "affordancenet" / f"{'partial' if partial else 'full_shape'}_{split}_data.pkl",
                              partial, normalize=False)
    return hard, soft


def _assert_same(rows, hard, soft, split):
    assert len(rows) == len(hard) == len(soft) > 0
    for row, h, s in zip(rows, hard, soft):
        assert (row["shape_id"], row["category"], row["view_id"], row["split"]) == (h.shape_id, h.category, h.view_id,
                                                                                    split)
        assert row["coords"].dtype == np.float32 and np.array_equal(row["coords"], h.coords)
        assert row["labels"].dtype == np.int64 and np.array_equal(row["labels"], h.labels)
        scores = np.stack([row["affordance_scores"][a] for a in AFFORDANCES], axis=1)
        assert scores.dtype == np.float32 and np.array_equal(scores, s.soft)


def test_hf_folder_loads_with_datasets_and_equals_the_pkl_files(tmp_path):
    root = tmp_path / "ds"
    build_dataset(_config(root))
    cache = tmp_path / "cache"
    for config in HF_CONFIGS:
        partial = config == "partial_view"
        loaded = datasets.load_dataset(str(root / "hf"), config, cache_dir=str(cache))
        assert set(loaded) == {"train", "val", "test"}
        for split in ("train", "val", "test"):
            ds = loaded[split]
            assert ds.features["labels"].feature.names == list(TRAIN_LABELS)
            _assert_same(list(ds.with_format("numpy")), *_pkl(root, split, partial), split)
    # the plain Parquet loader on one config's folder reads the same rows (val is named validation there)
    plain = datasets.load_dataset("parquet", data_dir=str(root / "hf" / "full_shape"), cache_dir=str(cache))
    assert set(plain) == {"train", "validation", "test"}
    _assert_same(list(plain["validation"].with_format("numpy")), *_pkl(root, "val", False), "val")
    meta = json.loads((root / "meta.json").read_text())
    assert meta["formats"]["hf"]["test"] == [hf_file("full_shape", "test"), hf_file("partial_view", "test")]
    card = (root / "hf" / "README.md").read_text()
    assert card.startswith("---\nconfigs:\n- config_name: full_shape\n") and "seed 5" in card


def test_cli_flag_writes_the_hf_folder(tmp_path):
    out = tmp_path / "cli"
    assert main(["data", "build", "--out", str(out), "--shapes-per-category", "3", "--views", "1",
                 "--categories", "Mug", "--points", "64", "--workers", "1", "--no-progress", "--hf"]) == 0
    assert sorted(p.relative_to(out / "hf").as_posix() for p in (out / "hf").rglob("*.parquet")) == sorted(
        hf_file(c, s) for c in HF_CONFIGS for s in ("train", "val", "test"))
    loaded = datasets.load_dataset(str(out / "hf"), "partial_view", cache_dir=str(tmp_path / "c"))
    assert [loaded[s]["shape_id"] for s in ("train", "val", "test")] == [["Mug_0000"], ["Mug_0001"], ["Mug_0002"]]
    _assert_same(list(loaded["val"].with_format("numpy")), *_pkl(out, "val", True), "val")


def test_hf_bytes_depend_on_the_seed_only_and_leave_the_pkl_files_as_they_were(tmp_path):
    build_dataset(_config(tmp_path / "a", workers=1))
    build_dataset(_config(tmp_path / "b", workers=2))
    build_dataset(_config(tmp_path / "plain", hf=False))
    a, b, plain = _files(tmp_path / "a"), _files(tmp_path / "b"), _files(tmp_path / "plain")
    assert a == b
    assert {k for k in a if k.startswith("hf/")} == {"hf/README.md", *(f"hf/{hf_file(c, s)}" for c in HF_CONFIGS
                                                                       for s in ("train", "val", "test"))}
    assert {k: v for k, v in a.items() if not k.startswith("hf/") and k != "meta.json"} == \
        {k: v for k, v in plain.items() if k != "meta.json"}
    meta_a, meta_plain = json.loads(a["meta.json"]), json.loads(plain["meta.json"])
    assert meta_a["formats"].pop("hf") and meta_a == meta_plain


def test_full_shapes_only_build_has_one_config(tmp_path):
    root = tmp_path / "full"
    build_dataset(_config(root, views=0))
    assert sorted(p.name for p in (root / "hf").iterdir()) == ["README.md", "full_shape"]
    assert "partial_view" not in (root / "hf" / "README.md").read_text().split("---")[1]
    loaded = datasets.load_dataset(str(root / "hf"), cache_dir=str(tmp_path / "c"))
    _assert_same(list(loaded["test"].with_format("numpy")), *_pkl(root, "test", False), "test")


def test_missing_datasets_package_is_a_clear_error_and_writes_nothing(tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "datasets", None)
    with pytest.raises(ImportError, match=r"pip install 'openad-gym\[datasets\]'"):
        build_dataset(_config(tmp_path / "x"))
    assert not (tmp_path / "x").exists()
    assert [p.name for p in tmp_path.iterdir()] == []


@pytest.mark.parametrize("n, empty", [(1, "val, test"), (2, "val")])
def test_too_few_shapes_for_every_split_is_refused_before_anything_is_written(tmp_path, capsys, n, empty):
    with pytest.raises(ValueError, match=rf"--hf needs at least 3 shapes per category .* with {n}, split\(s\) {empty} "
                                         r"would be empty"):
        _config(tmp_path / "x", shapes_per_category=n)
    out = tmp_path / "cli"
    assert main(["data", "build", "--out", str(out), "--shapes-per-category", str(n), "--views", "0",
                 "--categories", "Mug", "--points", "64", "--workers", "1", "--no-progress", "--hf"]) == 2
    assert f"split(s) {empty} would be empty" in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []
    assert build_dataset(_config(tmp_path / "pkl", shapes_per_category=n, hf=False))["counts"]["val"]["shapes"] == 0
