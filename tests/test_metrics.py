"""Metrics: OpenAD's mIoU / Acc / mAcc on a hand-computed case, 3D AffordanceNet's AP / AUC / aIoU."""

from __future__ import annotations

import numpy as np
import pytest

from openad_gym.affordance.metrics import (
    SegmentationScores, average_precision, iou_table, mean_iou_over_thresholds, roc_auc,
    soft_label_scores,
)


def test_openad_metrics_hand_computed():
    # 4 classes; class 3 never appears in truth or prediction and still counts (scores 0).
    s = SegmentationScores(4)
    s.update(np.array([0, 0, 1, 1, 2]), np.array([0, 1, 1, 1, 2]))   # shape 1
    s.update(np.array([2, 2, 0]), np.array([2, 0, 0]))               # shape 2: sums over the split
    # class 0: pred {0,1,7}, truth {0,6,7}: I=2, U=4 ; class 1: pred {2,3}, truth {1,2,3}: I=2, U=3
    # class 2: pred {4,5,6}, truth {4,5}: I=2, U=3 ; class 3: I=0, U=0
    iou = [2 / 4, 2 / 3, 2 / 3, 0.0]
    out = s.summary()
    assert out["mIoU"] == pytest.approx(np.mean(iou), abs=1e-6)
    assert out["Acc"] == pytest.approx(6 / 8)
    assert out["mAcc"] == pytest.approx(np.mean([2 / 3, 2 / 3, 2 / 2, 0.0]), abs=1e-6)
    np.testing.assert_allclose(s.iou(), iou, atol=1e-6)


def test_metrics_sum_over_split_not_mean_over_shapes():
    a = SegmentationScores(2)
    a.update([0, 0, 0, 0], [0, 0, 0, 0])
    a.update([1], [0])
    # per-shape mean would be (1 + 0)/2 for class 0; split-wide it is 4/5
    assert a.iou()[0] == pytest.approx(4 / 5)


def test_merge_and_bad_input():
    a, b = SegmentationScores(3), SegmentationScores(3)
    a.update([0, 1], [0, 1])
    b.update([2], [1])
    a.merge(b)
    assert a.confusion.sum() == 3 and a.confusion[1, 2] == 1
    with pytest.raises(ValueError, match="outside"):
        a.update([3], [0])
    with pytest.raises(ValueError, match="2 points, target 1"):
        a.update([0, 1], [0])


def test_iou_table_lists_every_class():
    s = SegmentationScores(2)
    s.update([0, 1, 1], [0, 1, 0])
    md = iou_table(s, ["grasp", "none"], ["grab", "none"])
    assert "| grasp | grab | 50.00 |" in md and "| none | none | 50.00 |" in md
    with pytest.raises(ValueError):
        iou_table(s, ["a"])


def test_average_precision_hand_computed_and_sklearn():
    scores = np.array([0.9, 0.8, 0.7, 0.6])
    pos = np.array([1, 0, 1, 0], bool)
    # recall steps 0.5 at precision 1, 0.5 at precision 2/3
    assert average_precision(scores, pos) == pytest.approx(0.5 * 1 + 0.5 * 2 / 3)
    sk = pytest.importorskip("sklearn.metrics")
    rng = np.random.default_rng(0)
    s = np.round(rng.random(300), 2)  # ties included
    y = rng.random(300) < 0.3
    assert average_precision(s, y) == pytest.approx(sk.average_precision_score(y, s))
    assert roc_auc(s, y) == pytest.approx(sk.roc_auc_score(y, s))


def test_auc_and_aiou_extremes():
    y = np.array([0, 0, 1, 1], bool)
    assert roc_auc(np.array([0.1, 0.2, 0.8, 0.9]), y) == 1.0
    assert roc_auc(np.array([0.9, 0.8, 0.2, 0.1]), y) == 0.0
    # a perfect 0/1 predictor: IoU 0.5 at t = 0 (everything predicted), 1 for every t in (0, 1]
    perfect = mean_iou_over_thresholds(y.astype(float), y)
    assert perfect == pytest.approx((0.5 + 19 * 1.0) / 20)


def test_soft_label_scores_skip_shapes_without_the_affordance():
    soft = np.zeros((2, 4, 2))
    soft[0, :2, 0] = 1.0          # shape 0 has affordance a; nobody has b
    pred = soft.copy()
    out = soft_label_scores(pred, soft, ["a", "b"])
    assert set(out) == {"a", "mean"} and out["a"]["shapes"] == 1
    assert out["a"]["AP"] == pytest.approx(1.0) and out["a"]["MSE"] == 0.0
    with pytest.raises(ValueError, match="must both be"):
        soft_label_scores(pred[:, :, :1], soft, ["a", "b"])
