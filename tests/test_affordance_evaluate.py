"""Evaluation harness: label sets, metrics through the detector, rotation, categories, table."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from openad_gym.affordance.dataset import load_split
from openad_gym.affordance.detector import AffordanceDetector
from openad_gym.affordance.evaluate import EvalConfig, class_probabilities, evaluate, evaluate_split, write_results
from openad_gym.affordance.labelsets import CLOSED, OPEN, LabelSet, read_label_file, resolve_label_set
from openad_gym.affordance.model import ModelConfig, OpenADModel
from openad_gym.affordance.toy import write_tiny_text_model, write_toy_dataset
from openad_gym.affordance.text import load_text_encoder
from openad_gym.vocabulary import NONE_INDEX, SYNONYM_LABELS, TRAIN_LABELS, affordance_index

torch.set_num_threads(1)


@pytest.fixture(scope="module")
def toy(tmp_path_factory):
    root = tmp_path_factory.mktemp("toy")
    write_toy_dataset(root, {"train": 3, "val": 3, "test": 6}, n=512, views=2)
    return root


@pytest.fixture(scope="module")
def bert(tmp_path_factory):
    return load_text_encoder("bert", write_tiny_text_model(tmp_path_factory.mktemp("bert"), "bert"))


def test_label_sets_builtin_and_files(tmp_path):
    assert resolve_label_set("closed") is CLOSED and CLOSED.phrases == TRAIN_LABELS
    assert resolve_label_set("open").phrases == SYNONYM_LABELS
    j = tmp_path / "mine.json"
    j.write_text(json.dumps({"grasp": ["grab", "hold"], "none": "background"}))
    ls = read_label_file(j)
    assert ls.phrases == ("grab", "hold", "background")
    assert ls.classes == (affordance_index("grasp"),) * 2 + (NONE_INDEX,)
    assert ls.phrase_of(0) == "grab/hold" and ls.phrase_of(5) == "-"
    t = tmp_path / "map.txt"
    t.write_text("# comment\ncut: slice\nstab: poke\n")
    assert read_label_file(t).classes == (affordance_index("cut"), affordance_index("stab"))
    bare = tmp_path / "bare.txt"
    bare.write_text("\n".join(SYNONYM_LABELS))
    assert read_label_file(bare).phrases == SYNONYM_LABELS
    bad = tmp_path / "bad.txt"
    bad.write_text("grab\nhold\n")
    with pytest.raises(ValueError, match="2 bare phrases"):
        read_label_file(bad)
    unknown = tmp_path / "unk.txt"
    unknown.write_text("fly: soar\n")
    with pytest.raises(ValueError, match="unknown affordance 'fly'"):
        read_label_file(unknown)
    with pytest.raises(FileNotFoundError):
        resolve_label_set(str(tmp_path / "nope.txt"))
    with pytest.raises(ValueError, match="repeated"):
        LabelSet("x", ("a", "a"), (0, 1))


def test_class_probabilities_sum_phrases_of_a_class():
    ls = LabelSet("x", ("grab", "hold", "none"), (0, 0, NONE_INDEX))
    p = np.array([[0.2, 0.3, 0.5]], dtype=np.float32)
    c = class_probabilities(p, ls)
    assert c.shape == (1, 19) and c[0, 0] == pytest.approx(0.5) and c[0, NONE_INDEX] == pytest.approx(0.5)


def test_load_split_filters_categories(toy):
    full = load_split(toy, "test", "full_shape")
    assert len(full) == 6 and set(full.categories) == {"Mug", "Knife", "Chair"}
    part = load_split(toy, "test", "partial_view")
    assert len(part) == 12
    both = load_split(toy, "test", "both")
    assert len(both) == 18 and both.names[0] == full.names[0] and "/" in both.names[-1]
    mugs = load_split(toy, "test", "full_shape", categories=["mug"])
    assert set(mugs.categories) == {"Mug"}
    rest = load_split(toy, "test", "full_shape", exclude=["Mug"])
    assert "Mug" not in rest.categories
    with pytest.raises(ValueError, match="unknown task"):
        load_split(toy, "test", "rotated")
    with pytest.raises(FileNotFoundError):
        load_split(toy / "nowhere", "test")


class _Oracle:
    """A stand-in 'detector' that knows the truth: checks the harness's bookkeeping exactly."""

    def __init__(self, split, ls, flip=0):
        self.split, self.ls, self.flip, self.i = split, ls, flip, 0

    def predict(self, clouds, phrases, batch_size=16):
        out = []
        for _ in clouds:
            lab = self.split.labels[self.i].copy()
            self.i += 1
            lab[: self.flip] = NONE_INDEX
            p = np.zeros((len(lab), len(phrases)), dtype=np.float32)
            p[np.arange(len(lab)), lab] = 1.0
            out.append(p)
        return out


def test_harness_scores_a_perfect_predictor_as_perfect(toy):
    split = load_split(toy, "test", "full_shape")
    res, scores = evaluate_split(_Oracle(split, CLOSED), split, CLOSED, progress=False)
    present = (scores.confusion.sum(1) > 0)
    assert res["Acc"] == pytest.approx(1.0)
    # OpenAD's mean over all 19 classes: absent classes score 0
    assert res["mIoU"] == pytest.approx(present.sum() / 19, abs=1e-6)
    assert res["affordancenet"]["mean"]["AP"] == pytest.approx(1.0)
    flipped, _ = evaluate_split(_Oracle(split, CLOSED, flip=100), split, CLOSED, progress=False)
    assert flipped["Acc"] < 1.0 and flipped["mIoU"] < res["mIoU"]


def test_evaluate_real_model_json_markdown_rotation(toy, bert, tmp_path):
    torch.manual_seed(0)
    model = OpenADModel(ModelConfig(text_encoder="bert", text_dim=bert.dim, npoints=512)).eval()
    det = AffordanceDetector.from_model(model, bert)
    res, md = evaluate(det, EvalConfig(data=str(toy), task="partial_view", labels="open"), progress=False)
    assert res["clouds"] == 12 and res["points"] == 12 * 512 and 0 <= res["mIoU"] <= 1
    assert res["per_class"]["grasp"]["phrase"] == "grab"
    assert "| grasp | grab |" in md and "mIoU" in md
    js, mdp = write_results(res, md, tmp_path / "r")
    assert json.loads(js.read_text())["label_set"] == "open" and mdp.read_text() == md
    a, _ = evaluate(det, EvalConfig(data=str(toy), rotation="z"), progress=False)
    b, _ = evaluate(det, EvalConfig(data=str(toy), rotation="z"), progress=False)
    assert a["mIoU"] == b["mIoU"]  # seeded rotations
    m, _ = evaluate(det, EvalConfig(data=str(toy), categories=("Mug",)), progress=False)
    assert m["clouds"] == 2
