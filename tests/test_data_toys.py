"""A small hand-made object (a mug-like cylinder with a handle) for the data tests, and its check.

``toy_object(category, rng)`` is importable as the factory ``test_data_toys:toy_object``.
"""

from __future__ import annotations

import numpy as np

from openad_gym.objects.base import ObjectInstance, Part, Region
from openad_gym.vocabulary import TRAIN_LABELS


def toy_object(category: str, rng: np.random.Generator) -> ObjectInstance:
    """A cylinder body (contain on its top third) with a box handle (grasp), 3 random sizes."""
    r = float(rng.uniform(0.03, 0.05))
    h = float(rng.uniform(0.04, 0.07))
    hw = float(rng.uniform(0.006, 0.012))
    parts = (
        Part("body", "cylinder", (r, h, 0.0), (0.0, 0.0, h)),
        Part("handle", "box", (0.01, hw, 0.6 * h), (r + 0.01, 0.0, h)),
    )
    regions = (
        Region("grasp", "box", (0.012, hw + 0.002, 0.6 * h + 0.002), (r + 0.01, 0.0, h)),
        Region("contain", "cylinder", (r + 0.001, 0.3 * h, 0.0), (0.0, 0.0, 1.7 * h)),
    )
    return ObjectInstance(category, {"r": r, "h": h, "hw": hw}, parts, regions)


def test_toy_labels_where_they_belong():
    obj = toy_object("Mug", np.random.default_rng(0))
    r, h = obj.params["r"], obj.params["h"]
    pts = np.array([[r + 0.02, 0.0, h], [0.0, 0.0, 2 * h], [0.0, r, 0.2 * h]])
    hard = obj.hard_labels(pts)
    assert [TRAIN_LABELS[i] for i in hard] == ["grasp", "contain", "none"]
