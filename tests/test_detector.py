"""AffordanceDetector: shapes, any N, batches, scale/shift invariance, caching, bad input, loading."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from openad_gym.affordance import detector as det_mod
from openad_gym.affordance.checkpoint import read_checkpoint, save_checkpoint
from openad_gym.affordance.detector import AffordanceDetector, check_points
from openad_gym.affordance.model import ModelConfig, OpenADModel
from openad_gym.affordance.text import load_text_encoder
from openad_gym.perception.sampling import normalize_cloud
from openad_gym.vocabulary import TRAIN_LABELS

torch.set_num_threads(1)
LABELS = ["grasp", "pour", "grab"]


@pytest.fixture(scope="module")
def encoder():
    return load_text_encoder("minilm")


@pytest.fixture(scope="module")
def model():
    torch.manual_seed(0)
    m = OpenADModel(ModelConfig())
    # make BatchNorm statistics non-trivial so the test sees a model with real outputs
    m.train()
    with torch.no_grad():
        m(torch.rand(2, 2048, 3) * 2 - 1, torch.randn(3, 384))
    return m.eval()


@pytest.fixture(scope="module")
def det(model, encoder):
    return AffordanceDetector.from_model(model, encoder)


def _mug(n: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    t = rng.uniform(0, 2 * np.pi, n)
    z = rng.uniform(0, 0.1, n)
    return np.stack([0.04 * np.cos(t), 0.04 * np.sin(t), z], 1).astype(np.float32)


def test_predict_shape_and_probabilities(det):
    p = det.predict(_mug(2048), LABELS)
    assert p.shape == (2048, 3) and p.dtype == np.float32
    np.testing.assert_allclose(p.sum(1), 1.0, atol=1e-5)
    assert det.segment(_mug(2048), LABELS).shape == (2048,)


def test_scale_and_shift_invariance(det):
    pts = _mug(3000)
    ref = det.predict(pts, LABELS)
    for scale in (0.1, 10.0):
        np.testing.assert_allclose(det.predict(pts * scale, LABELS), ref, atol=2e-4)
    np.testing.assert_allclose(det.predict(pts + np.array([1.0, -1.0, 0.5]), LABELS), ref, atol=2e-4)


@pytest.mark.parametrize("n", [16, 500, 2048, 5000])
def test_any_point_count_maps_back_to_every_point(det, n):
    pts = _mug(n, seed=n)
    p = det.predict(pts, LABELS)
    assert p.shape == (n, 3)
    np.testing.assert_allclose(p.sum(1), 1.0, atol=1e-5)


def test_large_cloud_scores_come_from_nearest_sample(det):
    pts = _mug(4096, seed=1)
    p = det.predict(pts, LABELS)
    # points that were sampled keep the score the model gave them
    idx = det_mod.resample(normalize_cloud(pts), 2048)
    sub = det.predict(pts[idx], LABELS)
    np.testing.assert_allclose(p[idx], sub, atol=1e-3)


def test_batch_list_and_array(det):
    a, b = _mug(2048, 1), _mug(700, 2)
    out = det.predict([a, b], LABELS)
    assert [o.shape for o in out] == [(2048, 3), (700, 3)]
    np.testing.assert_allclose(out[0], det.predict(a, LABELS), atol=1e-5)
    arr = det.predict(np.stack([a, a]), LABELS)
    assert arr.shape == (2, 2048, 3)


def test_label_embeddings_cached(det, monkeypatch):
    det.predict(_mug(2048), ["contain", "none"])
    calls = []
    monkeypatch.setattr(det.text_encoder, "encode", lambda t: calls.append(t))
    det.predict(_mug(2048), ["contain", "none"])
    assert calls == []


def test_label_order_permutes_columns(det):
    pts = _mug(2048)
    a = det.predict(pts, ["grasp", "pour"])
    b = det.predict(pts, ["pour", "grasp"])
    np.testing.assert_allclose(a, b[:, ::-1], atol=1e-5)


@pytest.mark.parametrize("labels,msg", [([], "empty label list"), (["grasp", ""], "empty string")])
def test_bad_labels(det, labels, msg):
    with pytest.raises(ValueError, match=msg):
        det.predict(_mug(100), labels)


@pytest.mark.parametrize("pts,msg", [
    (np.full((100, 3), np.nan), "NaN or infinite"),
    (np.r_[np.zeros((99, 3)), [[np.inf, 0, 0]]], "1 points with NaN"),
    (np.zeros((10, 3)), "10 points"),
    (np.zeros((100, 2)), r"shape \(N, 3\)"),
    (np.zeros(300), r"shape \(N, 3\)"),
    (np.array([["a", "b", "c"]] * 20), "numeric"),
    (np.zeros((100, 3)), "coincide"),
])
def test_bad_points(det, pts, msg):
    with pytest.raises(ValueError, match=msg):
        det.predict(pts, LABELS)


def test_empty_batch(det):
    with pytest.raises(ValueError, match="empty batch"):
        det.predict([], LABELS)


def _save(model, path, **cfg_over):
    cfg = model.cfg.to_dict() | cfg_over
    return save_checkpoint(path, {"model_config": cfg, "state_dict": model.state_dict(),
                                  "labels": list(TRAIN_LABELS), "meta": {"note": "test"}})


def test_save_load_round_trip(model, encoder, det, tmp_path):
    path = _save(model, tmp_path / "d.pt")
    loaded = AffordanceDetector.load(path, text_encoder=encoder)
    assert loaded.meta == {"note": "test"} and loaded.labels == TRAIN_LABELS
    pts = _mug(2048)
    np.testing.assert_allclose(loaded.predict(pts, LABELS), det.predict(pts, LABELS), atol=1e-6)
    assert not list(tmp_path.glob(".*.tmp"))  # atomic write leaves no temp file


def test_checkpoint_of_another_text_encoder(model, encoder, tmp_path):
    path = _save(model, tmp_path / "clip.pt", text_encoder="clip")
    with pytest.raises(ValueError, match="trained with text encoder 'clip'"):
        AffordanceDetector.load(path, text_encoder=encoder)
    path = _save(model, tmp_path / "dim.pt", text_dim=512)
    with pytest.raises(ValueError, match="do not match"):
        AffordanceDetector.load(path, text_encoder=encoder)


def test_truncated_and_foreign_checkpoints(model, tmp_path):
    path = _save(model, tmp_path / "full.pt")
    raw = path.read_bytes()
    cut = tmp_path / "cut.pt"
    cut.write_bytes(raw[: len(raw) // 2])
    with pytest.raises(ValueError, match="truncated or corrupt"):
        AffordanceDetector.load(cut)
    other = tmp_path / "other.pt"
    torch.save({"weights": torch.zeros(2)}, other)
    with pytest.raises(ValueError, match="not an openad-gym detector checkpoint"):
        read_checkpoint(other)
    with pytest.raises(FileNotFoundError, match="no detector checkpoint"):
        AffordanceDetector.load(tmp_path / "missing.pt")


def test_default_missing_says_how_to_make_it(monkeypatch, tmp_path):
    monkeypatch.setattr(det_mod, "default_checkpoint_path", lambda: tmp_path / "detector.pt")
    with pytest.raises(FileNotFoundError, match="openad-gym detector train"):
        AffordanceDetector.load("default")


def test_linear_model_is_closed_set(tmp_path):
    torch.manual_seed(0)
    lin = OpenADModel(ModelConfig(head="linear")).eval()
    d = AffordanceDetector.from_model(lin, None)
    p = d.predict(_mug(2048), ["grasp", "none"])
    assert p.shape == (2048, 2)
    with pytest.raises(ValueError, match="closed-set"):
        d.predict(_mug(2048), ["grab"])


def test_check_points_accepts_float64_lists():
    arr = check_points(np.random.default_rng(0).random((20, 3)))
    assert arr.dtype == np.float32


def test_checkpoint_prompts_shape_the_label_embeddings(model, encoder, det, tmp_path):
    """A model's prompt templates travel in its checkpoint, and the detector reads labels through
    them: the embeddings are the normalised mean of the unit template embeddings."""
    from openad_gym.affordance.text import embed_labels

    prompts = ["{}", "the part of an object to {}"]
    loaded = AffordanceDetector.load(_save(model, tmp_path / "p.pt", prompts=prompts), text_encoder=encoder)
    assert loaded.model.cfg.prompts == tuple(prompts)
    emb = loaded.label_embeddings(["grasp", "pour"])
    a = torch.nn.functional.normalize(encoder.encode(["grasp", "pour"]), dim=-1)
    b = torch.nn.functional.normalize(encoder.encode(["the part of an object to grasp",
                                                      "the part of an object to pour"]), dim=-1)
    torch.testing.assert_close(emb, torch.nn.functional.normalize(a + b, dim=-1))
    pts = _mug(2048)
    assert not np.allclose(loaded.predict(pts, LABELS), det.predict(pts, LABELS))
    bad = _save(model, tmp_path / "bad.pt", prompts=["the part"])
    with pytest.raises(ValueError, match="'the part' must hold exactly one"):
        AffordanceDetector.load(bad, text_encoder=encoder)
