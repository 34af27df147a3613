"""The labelling function: region volume, margin falloff, normal conditions, max per affordance."""

from __future__ import annotations

import numpy as np
import pytest

from openad_gym.objects.base import Region, hard_from_soft
from openad_gym.objects.labelling import soft_scores
from openad_gym.vocabulary import AFFORDANCES, NONE_INDEX, TRAIN_LABELS

GRASP = AFFORDANCES.index("grasp")
CONTAIN = AFFORDANCES.index("contain")


def test_inside_is_one_and_falls_smoothly_to_zero_at_the_margin():
    region = Region("grasp", "box", (0.1, 0.1, 0.1), margin=0.02)
    x = np.array([0.0, 0.1, 0.105, 0.11, 0.115, 0.12, 0.2])
    pts = np.stack([x, np.zeros_like(x), np.zeros_like(x)], axis=1)
    s = soft_scores([region], pts)
    assert s.shape == (7, len(AFFORDANCES)) and s.dtype == np.float32
    assert s[:, GRASP] == pytest.approx([1.0, 1.0, 0.84375, 0.5, 0.15625, 0.0, 0.0], abs=1e-6)
    assert np.all(np.delete(s, GRASP, axis=1) == 0)


def test_weight_max_over_regions_and_clip():
    pts = np.array([[0.0, 0.0, 0.0], [0.5, 0.0, 0.0]])
    regions = [
        Region("cut", "sphere", (0.1, 0, 0), weight=0.6),
        Region("cut", "sphere", (0.1, 0, 0), pos=(0.5, 0, 0), weight=1.7),
        Region("cut", "sphere", (0.1, 0, 0), pos=(0.5, 0, 0), weight=0.2),
    ]
    s = soft_scores(regions, pts)[:, AFFORDANCES.index("cut")]
    assert s == pytest.approx([0.6, 1.0])


def test_fixed_normal_condition():
    region = Region("sittable", "box", (0.1, 0.1, 0.1), normal=(0, 0, 1), normal_cos=0.5)
    pts = np.zeros((4, 3))
    normals = np.array([[0, 0, 1.0], [0, 0, -1.0], [1.0, 0, 0], [0.0, np.sqrt(1 - 0.35 ** 2), 0.35]])
    s = soft_scores([region], pts, normals)[:, AFFORDANCES.index("sittable")]
    assert s == pytest.approx([1.0, 0.0, 0.0, 0.5], abs=1e-6)
    # Without normals the condition is skipped.
    assert soft_scores([region], pts)[:, AFFORDANCES.index("sittable")] == pytest.approx([1.0] * 4)


def test_inward_and_outward_tell_inner_from_outer_wall():
    contain = Region("contain", "cylinder", (0.05, 0.05, 0), (0.2, 0, 0.05), inward=True, normal=(0, 0, 1), margin=0.01)
    wrap = Region("wrap_grasp", "cylinder", (0.05, 0.05, 0), (0.2, 0, 0.05), outward=True, margin=0.01)
    # inner wall point (normal toward the axis), outer wall point, inner floor (normal up), outer bottom
    pts = np.array([[0.245, 0, 0.05], [0.245, 0, 0.05], [0.21, 0.01, 0.005], [0.21, 0.01, 0.0]])
    normals = np.array([[-1.0, 0, 0], [1.0, 0, 0], [0, 0, 1.0], [0, 0, -1.0]])
    s = soft_scores([contain, wrap], pts, normals)
    assert s[:, CONTAIN] == pytest.approx([1, 0, 1, 0])
    assert s[:, AFFORDANCES.index("wrap_grasp")] == pytest.approx([0, 1, 0, 0])


def test_hard_labels():
    soft = np.zeros((3, len(AFFORDANCES)), dtype=np.float32)
    soft[0, GRASP] = 0.9
    soft[0, CONTAIN] = 0.4
    soft[1, CONTAIN] = 0.49
    soft[2, CONTAIN] = 0.7
    soft[2, AFFORDANCES.index("stab")] = 0.8
    assert hard_from_soft(soft).tolist() == [GRASP, NONE_INDEX, TRAIN_LABELS.index("stab")]


def test_bad_input():
    region = Region("grasp", "box", (0.1, 0.1, 0.1))
    with pytest.raises(ValueError, match=r"\(N, 3\)"):
        soft_scores([region], np.zeros((4, 2)))
    with pytest.raises(ValueError, match="normals shape"):
        soft_scores([region], np.zeros((4, 3)), np.zeros((3, 3)))
    with pytest.raises(ValueError, match="unknown affordance 'grab'"):
        Region("grab", "box", (0.1, 0.1, 0.1))
    with pytest.raises(ValueError, match="margin"):
        Region("grasp", "box", (0.1, 0.1, 0.1), margin=0.0)
    with pytest.raises(ValueError, match="exclusive"):
        Region("grasp", "box", (0.1, 0.1, 0.1), inward=True, outward=True)
