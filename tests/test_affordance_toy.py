"""The toy data set and tiny text models used by smoke tests."""

from __future__ import annotations

import numpy as np
import pytest

from openad_gym.affordance.dataset import load_split
from openad_gym.affordance.text import load_text_encoder
from openad_gym.affordance.toy import toy_cloud, write_tiny_text_model, write_toy_dataset
from openad_gym.vocabulary import CATEGORY_AFFORDANCES, NONE_INDEX, TRAIN_LABELS


@pytest.mark.parametrize("cat", ["Mug", "Knife", "Chair"])
def test_toy_labels_belong_to_the_category(cat):
    pts, lab = toy_cloud(cat, 400, np.random.default_rng(0))
    assert pts.shape == (400, 3) and lab.shape == (400,)
    names = {TRAIN_LABELS[i] for i in np.unique(lab) if i != NONE_INDEX}
    assert names and names <= set(CATEGORY_AFFORDANCES[cat])
    with pytest.raises(ValueError, match="unknown toy category"):
        toy_cloud("Dragon", 10, np.random.default_rng(0))


def test_toy_dataset_round_trips_through_the_readers(tmp_path):
    write_toy_dataset(tmp_path, {"train": 3, "test": 3}, n=256, views=2, seed=1)
    full = load_split(tmp_path, "test", "full_shape")
    assert len(full) == 3 and full.coords[0].shape == (256, 3)
    assert np.isclose(np.linalg.norm(full.coords[0], axis=1).max(), 1.0, atol=1e-4)  # unit sphere
    soft = full.soft[0]
    assert soft.shape == (256, 18) and set(np.unique(soft)) <= {0.0, 1.0}
    assert len(load_split(tmp_path, "test", "partial_view")) == 6


def test_tiny_text_model_knows_every_label_word(tmp_path):
    enc = load_text_encoder("clip", write_tiny_text_model(tmp_path, "clip"))
    unk = enc.tokenizer.unk_token_id
    ids = enc.tokenizer(["take a seat", "wrap grasp", "jab"])["input_ids"]
    assert all(unk not in row for row in ids)
    with pytest.raises(ValueError, match="bert and clip"):
        write_tiny_text_model(tmp_path / "x", "gpt")
