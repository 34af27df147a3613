"""3D AffordanceNet and OpenAD readers/writers: round trips, the release's exact layout, bad files."""

from __future__ import annotations

import pickle

import numpy as np
import pytest

from openad_gym.data.build import PickledListWriter
from openad_gym.data.formats import (
    OpenADDataset,
    ShapeClouds,
    data_file,
    read_affordancenet,
    read_clouds,
    read_openad,
    write_split,
)
from openad_gym.objects.base import hard_from_soft
from openad_gym.vocabulary import AFFORDANCES, TRAIN_LABELS


def _shape(k: int, n: int = 64, views: int = 2) -> ShapeClouds:
    rng = np.random.default_rng(k)

    def cloud():
        pts = rng.normal(size=(n, 3)).astype(np.float32) * 0.05 + 0.3
        soft = np.zeros((n, 18), np.float32)
        soft[: n // 2, 0] = rng.uniform(0.5, 1.0, n // 2)
        soft[n // 2:, 1] = rng.uniform(0.0, 1.0, n - n // 2)
        return pts, soft, hard_from_soft(soft)

    return ShapeClouds(f"Mug_{k:04d}", "Mug", cloud(), {str(v): cloud() for v in range(views)})


def test_round_trip_both_formats(tmp_path):
    shapes = [_shape(0), _shape(1)]
    written = write_split(shapes, tmp_path, "train")
    assert sorted(p.name for p in written) == sorted(
        [data_file(f, "train", p) for f in ("affordancenet", "openad") for p in (False, True)]
    )
    anet = read_affordancenet(tmp_path / "affordancenet" / "full_shape_train_data.pkl", normalize=False)
    opad = read_openad(tmp_path / "openad" / "full_shape_train_data.pkl", normalize=False)
    for s, a, o in zip(shapes, anet, opad):
        assert a.shape_id == o.shape_id == s.shape_id and a.category == "Mug"
        assert np.array_equal(a.coords, s.full[0]) and np.array_equal(o.coords, s.full[0])
        assert np.array_equal(a.soft, s.full[1])
        assert np.array_equal(a.labels, s.full[2]) and np.array_equal(o.labels, s.full[2])
        assert o.soft is None and o.label_names == TRAIN_LABELS
    part = read_openad(tmp_path / "openad" / "partial_view_train_data.pkl", partial=True, normalize=False)
    assert [(p.shape_id, p.view_id) for p in part] == [("Mug_0000", "0"), ("Mug_0000", "1"), ("Mug_0001", "0"), ("Mug_0001", "1")]
    assert np.array_equal(part[3].labels, shapes[1].views["1"][2])


def test_dataset_reads_built_folder_with_soft_labels(tmp_path):
    shapes = [_shape(0), _shape(1)]
    write_split(shapes, tmp_path, "val")
    ds = OpenADDataset(tmp_path, "val", partial=True)
    assert len(ds) == 4 and ds.categories == ("Mug",)
    item = ds[1]
    assert item["coords"].dtype == np.float32 and item["labels"].dtype == np.int64
    assert np.allclose(np.linalg.norm(item["coords"], axis=1).max(), 1.0, atol=1e-5)
    assert np.allclose(item["coords"].mean(axis=0), 0.0, atol=1e-5)
    assert np.array_equal(item["soft"], shapes[0].views["1"][1])
    with pytest.raises(FileNotFoundError, match="full_shape_test_data.pkl"):
        OpenADDataset(tmp_path, "test")


def _release_openad_record(n=2048, order=TRAIN_LABELS):
    rng = np.random.default_rng(0)
    coords = rng.uniform(-2, 5, size=(n, 3))
    labels = rng.integers(0, len(order), size=n).astype(np.float64)  # the release stores numbers
    return {"shape_id": "abc123", "semantic class": "Bottle", "affordance": list(order),
            "full_shape": {"coordinate": coords, "label": labels}}


def test_reads_release_layout_openad(tmp_path):
    rec = _release_openad_record()
    path = tmp_path / "full_shape_train_data.pkl"
    path.write_bytes(pickle.dumps([rec]))
    (s,) = read_openad(path)
    assert s.coords.shape == (2048, 3) and s.labels.dtype == np.int64
    assert np.array_equal(s.labels, rec["full_shape"]["label"].astype(np.int64))
    assert np.linalg.norm(s.coords, axis=1).max() == pytest.approx(1.0, abs=1e-5)
    ds = OpenADDataset(tmp_path, "train")  # a release folder: files at the root
    assert len(ds) == 1 and ds[0]["category"] == "Bottle"
    # a file whose label list is ordered differently is remapped to TRAIN_LABELS
    shuffled = tuple(reversed(TRAIN_LABELS))
    path.write_bytes(pickle.dumps([_release_openad_record(order=shuffled)]))
    (r,) = read_openad(path)
    raw = _release_openad_record(order=shuffled)["full_shape"]["label"].astype(int)
    assert [TRAIN_LABELS[i] for i in r.labels[:20]] == [shuffled[i] for i in raw[:20]]


def test_reads_release_layout_affordancenet(tmp_path):
    rng = np.random.default_rng(1)
    labels = {a: rng.uniform(0, 1, size=(2048, 1)) for a in AFFORDANCES}  # column vectors as released
    rec = {"shape_id": "s1", "semantic class": "Chair", "affordance": list(AFFORDANCES),
           "partial": {0: {"coordinate": rng.normal(size=(2048, 3)), "label": labels},
                       1: {"coordinate": rng.normal(size=(2048, 3)), "label": labels}}}
    path = tmp_path / "partial_train_data.pkl"
    path.write_bytes(pickle.dumps([rec]))
    samples = read_affordancenet(path, partial=True)
    assert [s.view_id for s in samples] == ["0", "1"]
    assert samples[0].soft[:, AFFORDANCES.index("sittable")] == pytest.approx(labels["sittable"][:, 0])
    assert np.array_equal(samples[0].labels, hard_from_soft(samples[0].soft))
    assert read_clouds(path, partial=True)[1].view_id == "1"  # format told apart by the labels
    ds = OpenADDataset(tmp_path, "train", partial=True)
    assert len(ds) == 2 and ds[0]["soft"] is not None


@pytest.mark.parametrize(
    "mutate, message",
    [
        (lambda r: r.pop("semantic class"), "no key 'semantic class'"),
        (lambda r: r.pop("full_shape"), "no key 'full_shape'"),
        (lambda r: r["full_shape"].pop("coordinate"), r"\['full_shape'\] has no key 'coordinate'"),
        (lambda r: r["full_shape"].update(label=np.zeros(5)), "5 values for 2048 points"),
        (lambda r: r["full_shape"].update(label=np.full(2048, 40)), "values must be in"),
        (lambda r: r["full_shape"].update(coordinate=np.zeros((2048, 2))), r"must be \(N, 3\)"),
    ],
)
def test_malformed_openad_names_key_and_file(tmp_path, mutate, message):
    rec = _release_openad_record()
    mutate(rec)
    path = tmp_path / "full_shape_val_data.pkl"
    path.write_bytes(pickle.dumps([rec]))
    with pytest.raises(ValueError, match=message) as err:
        read_openad(path)
    assert str(path) in str(err.value)


def test_malformed_affordancenet_and_not_a_list(tmp_path):
    path = tmp_path / "full_shape_train_data.pkl"
    labels = {a: np.zeros(10) for a in AFFORDANCES if a != "cut"}
    path.write_bytes(pickle.dumps([{"shape_id": "x", "semantic class": "Knife", "affordance": list(AFFORDANCES),
                                    "full_shape": {"coordinate": np.zeros((10, 3)), "label": labels}}]))
    with pytest.raises(ValueError, match=r"\['label'\] has no key 'cut'") as err:
        read_affordancenet(path)
    assert str(path) in str(err.value)
    path.write_bytes(pickle.dumps({"not": "a list"}))
    with pytest.raises(ValueError, match="expected a list"):
        read_openad(path)
    path.write_bytes(b"garbage")
    with pytest.raises(ValueError, match="not a readable pickle"):
        read_openad(path)
    with pytest.raises(FileNotFoundError, match="missing.pkl"):
        read_openad(tmp_path / "missing.pkl")


def test_streamed_pickle_is_a_plain_list(tmp_path):
    path = tmp_path / "x.pkl"
    w = PickledListWriter(path)
    items = [{"a": np.arange(5) * i, "b": [str(i)] * 3} for i in range(4)]
    for it in items:
        w.append(it)
    assert not path.exists()  # appears only when closed
    w.close()
    back = pickle.loads(path.read_bytes())
    assert len(back) == 4 and np.array_equal(back[3]["a"], items[3]["a"]) and back[2]["b"] == ["2"] * 3
