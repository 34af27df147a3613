"""AffordanceDetector on awkward input: labels given as a str, stray points, far-away clouds,
overflowing coordinates, empty batches, and the bounded label-embedding cache."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from openad_gym.affordance import detector as det_mod
from openad_gym.affordance.detector import AffordanceDetector
from openad_gym.affordance.labelsets import LabelSet
from openad_gym.affordance.model import ModelConfig, OpenADModel
from openad_gym.affordance.text import load_text_encoder
from openad_gym.affordance.toy import TOY_CATEGORIES, toy_cloud
from openad_gym.perception.sampling import cloud_frame, inlier_mask, normalize_cloud

torch.set_num_threads(1)
LABELS = ["grasp", "pour", "grab"]


def _mug(n: int, seed: int = 0) -> np.ndarray:
    """A 10 cm mug-like cylinder, float32 (as in tests/test_detector.py)."""
    rng = np.random.default_rng(seed)
    t = rng.uniform(0, 2 * np.pi, n)
    z = rng.uniform(0, 0.1, n)
    return np.stack([0.04 * np.cos(t), 0.04 * np.sin(t), z], 1).astype(np.float32)


@pytest.fixture(scope="module")
def det():
    torch.manual_seed(0)
    m = OpenADModel(ModelConfig())
    m.train()  # non-trivial BatchNorm statistics, so predictions vary over the cloud
    with torch.no_grad():
        m(torch.rand(2, 2048, 3) * 2 - 1, torch.randn(3, 384))
    return AffordanceDetector.from_model(m.eval(), load_text_encoder("minilm"))


# 1. labels given as one str ------------------------------------------------------------------
def test_a_string_label_is_one_label_not_characters(det):
    pts = _mug(2048)
    p = det.predict(pts, "grasp")
    assert p.shape == (2048, 1)
    np.testing.assert_allclose(p, det.predict(pts, ["grasp"]))
    assert det.segment(pts, "grasp").max() == 0
    with pytest.raises(ValueError, match="one string with commas"):
        det.segment(pts, "grasp,none")
    np.testing.assert_allclose(det.predict([pts, pts[:500]], "grasp")[1], det.predict(pts[:500], ["grasp"]))
    assert det.label_embeddings("grasp").shape == (1, 384)
    with pytest.raises(ValueError, match="label 1 is an empty string"):
        det.predict(pts, ["grasp", " "])


def test_linear_model_and_label_sets_take_a_string():
    torch.manual_seed(0)
    lin = AffordanceDetector.from_model(OpenADModel(ModelConfig(head="linear")).eval(), None)
    assert lin.predict(_mug(100), "grasp").shape == (100, 1)
    ls = LabelSet("one", "grasp", (0,))
    assert ls.phrases == ("grasp",)
    with pytest.raises(ValueError, match="class index 99"):
        LabelSet("bad", ("grasp",), (99,))


# 2. outliers, far-away clouds, overflow --------------------------------------------------------
def _agreement(a: np.ndarray, b: np.ndarray) -> float:
    return float((a == b).mean())


def test_one_stray_point_does_not_wreck_the_prediction(det):
    pts = _mug(2048)
    ref = det.segment(pts, LABELS)
    assert len(np.unique(ref)) > 1  # the test model does not predict one label everywhere
    stray = np.r_[pts.astype(np.float64), [[1.0, 0.0, 0.0]]]  # 1 m away from a 10 cm mug
    seg = det.segment(stray, LABELS)
    assert _agreement(seg[:-1], ref) >= 0.95
    # the stray point gets the scores of its nearest sampled inlier
    probs = det.predict(stray, LABELS)
    assert (probs[:-1] == probs[-1]).all(1).any()
    few = np.r_[pts.astype(np.float64), [[1.0, 0, 0], [0, -3.0, 0], [0, 0, 50.0]]]
    assert _agreement(det.segment(few, LABELS)[:-3], ref) >= 0.95


def test_a_far_away_cloud_is_centred_in_float64(det):
    pts = _mug(2048)
    ref = det.segment(pts, LABELS)
    far = pts.astype(np.float64) + 1e6
    assert _agreement(det.segment(far, LABELS), ref) >= 0.95
    batch = det.predict(np.stack([far, pts.astype(np.float64) - 1e6]), LABELS)
    assert _agreement(batch[1].argmax(1), ref) >= 0.95


def test_float32_clouds_are_normalised_bit_for_bit_as_in_training():
    """The data sets are float32: they are centred in float32 as before, so scores are unchanged."""
    rng = np.random.default_rng(1)
    for c in TOY_CATEGORIES:
        pts = toy_cloud(c, 2048, rng)[0].astype(np.float32)
        centred = pts - pts.mean(0, keepdims=True)  # the training-time formula
        old = (centred / float(np.sqrt((centred ** 2).sum(1)).max())).astype(np.float32)
        np.testing.assert_array_equal(normalize_cloud(pts), old)


def test_clean_clouds_are_normalised_as_before(det):
    """No outliers in clean clouds: centre = mean, scale = farthest point, as in training."""
    rng = np.random.default_rng(0)
    clouds = [_mug(2048)] + [toy_cloud(c, 2048, rng)[0] for c in TOY_CATEGORIES for _ in range(5)]
    for pts in clouds:
        assert inlier_mask(pts).all()
        centre, scale, _ = cloud_frame(pts)
        old_centre = pts.mean(0)  # the old float32 formula
        old_scale = np.sqrt(((pts - old_centre) ** 2).sum(1)).max()
        np.testing.assert_allclose(centre, old_centre, atol=1e-5)  # the old mean was float32
        np.testing.assert_allclose(scale, old_scale, rtol=1e-5)
        old = ((pts - old_centre) / old_scale).astype(np.float32)
        np.testing.assert_allclose(normalize_cloud(pts), old, atol=1e-5)
    # and the scores of a clean cloud equal the network's output on the old normalisation
    pts = _mug(2048)
    old = ((pts - pts.mean(0)) / np.sqrt(((pts - pts.mean(0)) ** 2).sum(1)).max()).astype(np.float32)
    with torch.no_grad():
        logits = det.model(torch.from_numpy(old)[None], det.label_embeddings(LABELS))
    want = torch.softmax(logits, 1)[0].T.numpy()
    np.testing.assert_allclose(det.predict(pts, LABELS), want, atol=1e-5)


@pytest.mark.parametrize("value,msg", [(1e39, r"magnitude 1e\+39, beyond the float32 range"),
                                       (np.inf, "1 points with NaN or infinite"),
                                       (np.nan, "1 points with NaN or infinite")])
def test_overflowing_or_non_finite_coordinates_are_named(det, value, msg):
    pts = _mug(100).astype(np.float64)
    pts[7, 1] = value
    with pytest.raises(ValueError, match=msg):
        det.predict(pts, LABELS)


# 3. empty batches and small clouds -------------------------------------------------------------
def test_empty_array_batch_is_a_clear_error(det):
    with pytest.raises(ValueError, match=r"empty batch: points has shape \(0, 2048, 3\)"):
        det.predict(np.zeros((0, 2048, 3), np.float32), LABELS)
    with pytest.raises(ValueError, match="empty batch"):
        det.predict([], LABELS)


@pytest.mark.parametrize("shape,msg", [((5, 3), "points has 5 points; the detector needs at least 16"),
                                       ((0, 3), "points has 0 points"),
                                       ((2, 7, 3), r"points\[0\] has 7 points")])
def test_too_few_points_names_n(det, shape, msg):
    with pytest.raises(ValueError, match=msg):
        det.predict(np.random.default_rng(0).random(shape), LABELS)


@pytest.mark.parametrize("bad", [0, -1, 2.5, True])
def test_bad_batch_size(det, bad):
    with pytest.raises(ValueError, match=f"batch_size must be an integer >= 1, got {bad!r}"):
        det.predict([_mug(100)], LABELS, batch_size=bad)


# 7. the label-embedding cache is bounded -------------------------------------------------------
def test_label_cache_is_bounded_and_results_unchanged(det, monkeypatch):
    assert det._label_cache.maxsize == det_mod.LABEL_CACHE_SIZE == 1024
    monkeypatch.setattr(det._label_cache, "maxsize", 8)
    first = {}
    for i in range(20):
        labels = ["grasp", f"goal {i}"]
        first[i] = det.label_embeddings(labels).clone()
        assert len(det._label_cache) <= 8
    assert len(det._label_cache) == 8
    for i in (0, 19):  # one evicted, one still cached: same embeddings
        torch.testing.assert_close(det.label_embeddings(["grasp", f"goal {i}"]), first[i])
