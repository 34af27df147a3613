"""The small hand-made object (``toy_object``, defined in conftest.py) labels where it should."""

from __future__ import annotations

import numpy as np

from openad_gym.vocabulary import TRAIN_LABELS


def test_toy_labels_where_they_belong(toy_object):
    obj = toy_object("Mug", np.random.default_rng(0))
    r, h = obj.params["r"], obj.params["h"]
    pts = np.array([[r + 0.02, 0.0, h], [0.0, 0.0, 2 * h], [0.0, r, 0.2 * h]])
    hard = obj.hard_labels(pts)
    assert [TRAIN_LABELS[i] for i in hard] == ["grasp", "contain", "none"]
