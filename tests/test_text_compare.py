"""The text-side comparison of encoders x prompt sets: its two scores, selection on dev, writers, CLI."""

from __future__ import annotations

import json

import pytest
import torch

from openad_gym.affordance import text_compare as tc
from openad_gym.affordance.labelsets import DEV, OPEN
from openad_gym.affordance.text import PROMPT_SETS, natural_text
from openad_gym.affordance.toy import write_tiny_text_model
from openad_gym.cli import main
from openad_gym.vocabulary import NUM_CLASSES, SYNONYM_LABELS, TRAIN_LABELS

torch.set_num_threads(1)


class LookupEncoder:
    """A stand-in encoder: each (template, phrase) text maps to the one-hot of a class chosen by
    ``pick(class of the phrase, kind)``, kind being train / dev / synonym."""

    dim = NUM_CLASSES

    def __init__(self, pick):
        self.vectors = {}
        sources = [("train", p, c) for c, p in enumerate(TRAIN_LABELS)]
        sources += [("dev", p, c) for p, c in zip(DEV.phrases, DEV.classes)]
        sources += [("synonym", p, c) for c, p in enumerate(SYNONYM_LABELS)]
        for templates in PROMPT_SETS.values():
            for t in templates:
                for kind, phrase, c in sources:
                    text = t.format(natural_text(phrase))
                    if kind == "train" or text not in self.vectors:  # "none" is a label and a synonym
                        self.vectors[text] = torch.nn.functional.one_hot(torch.tensor(pick(c, kind)),
                                                                         NUM_CLASSES).float()

    def encode(self, texts):
        return torch.stack([self.vectors[t] for t in texts])


def test_phrase_to_class_and_class_to_phrase_by_hand():
    labels = torch.tensor([[1.0, 0.0], [0.0, 1.0]])
    phrases = torch.tensor([[2.0, 0.1], [3.0, 1.0], [0.2, 1.0]])  # nearest: 0, 0, 1
    assert tc.phrase_to_class(phrases, [0, 1, 1], labels).tolist() == [True, False, True]
    # class 0 is nearest phrase 0, class 1 nearest phrase 1 -> both right; swapped -> both wrong
    one_each = torch.tensor([[1.0, 0.2], [0.1, 1.0]])
    assert tc.class_to_phrase(labels, one_each).tolist() == [True, True]
    assert tc.class_to_phrase(labels, one_each.flip(0)).tolist() == [False, False]
    # both classes nearest the same phrase: only its own class is right
    assert tc.class_to_phrase(labels, torch.tensor([[1.0, 0.9], [-1.0, 0.0]])).tolist() == [True, False]
    with pytest.raises(ValueError, match="one phrase per class"):
        tc.class_to_phrase(labels, phrases)


def test_one_phrase_per_class_reuses_the_last():
    for k in range(tc.DEV_VARIANTS):
        idx = tc.one_phrase_per_class(DEV, k)
        assert [DEV.classes[i] for i in idx] == list(range(NUM_CLASSES))
    none = TRAIN_LABELS.index("none")
    assert [DEV.phrases[tc.one_phrase_per_class(DEV, k)[none]] for k in range(3)] == \
        ["nothing", "no function", "no function"]
    assert [OPEN.phrases[i] for i in tc.one_phrase_per_class(OPEN, 0)] == list(SYNONYM_LABELS)


def test_scores_and_selection_with_known_embeddings(tmp_path):
    perfect = LookupEncoder(lambda c, kind: c)
    # dev phrases all read as class 0 (grasp); the synonyms stay right
    collapsed = LookupEncoder(lambda c, kind: 0 if kind == "dev" else c)
    encoders = {"minilm": collapsed, "mpnet": perfect}

    def load(name, path=None):
        if name not in encoders:
            raise FileNotFoundError(f"no weights for {name}")
        return encoders[name]

    res = tc.compare_text_encoders(["minilm", "mpnet", "clip"], ["plain", "four"], load=load)
    assert res.skipped == {"clip": "no weights for clip"}
    assert [(r.encoder, r.prompt_set) for r in res.rows] == [("minilm", "plain"), ("minilm", "four"),
                                                            ("mpnet", "plain"), ("mpnet", "four")]
    bad, good = res.rows[0], res.rows[2]
    n_dev = len(DEV.phrases)
    assert bad.dev_phrase_to_class == pytest.approx(DEV.classes.count(0) / n_dev)
    # every class's label is equally near all dev phrases (one-hot of class 0): argmax is the first,
    # so only class 0 is right in each of the three label sets
    assert bad.dev_class_to_phrase_each == pytest.approx((1 / 19,) * 3)
    assert bad.synonym_class_to_phrase == bad.synonym_phrase_to_class == 1.0 and bad.synonyms_missed == ()
    assert good.dev_phrase_to_class == good.dev_class_to_phrase == 1.0 == good.dev_mean
    # ties go to the earlier row: mpnet/plain, not mpnet/four
    assert [r.selected for r in res.rows] == [False, False, True, False] and res.selected is good

    js, md = tc.write_results(res, tmp_path / "out")
    data = json.loads(js.read_text())
    assert data["selected"] == {"encoder": "mpnet", "prompt_set": "plain"}
    assert data["skipped"] == {"clip": "no weights for clip"} and len(data["rows"]) == 4
    assert data["rows"][0]["dev_mean"] == pytest.approx(bad.dev_mean)
    text = md.read_text()
    assert "| mpnet | plain | 100.0 | 100.0 | 100.0 | 100.0 | 100.0 | - | **selected** |" in text
    assert "- `clip`: no weights for clip" in text
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == [tc.JSON_NAME, tc.MD_NAME]


def test_synonym_misses_are_named():
    # "take a seat" (sittable) reads as wrap_grasp's class
    seat, wrap = TRAIN_LABELS.index("sittable"), TRAIN_LABELS.index("wrap_grasp")
    enc = LookupEncoder(lambda c, kind: wrap if (kind == "synonym" and c == seat) else c)
    row = tc.score_encoder(enc, "fake", "plain", PROMPT_SETS["plain"])
    # sittable's label is orthogonal to every synonym (argmax: the first, grab); wrap_grasp's
    # label ties between "take a seat" and "wrap" (argmax: the first, take a seat)
    assert row.synonyms_missed == ("take a seat->grab", "wrap->take a seat")
    assert row.synonyms_missed_phrase_to_class == ("take a seat->wrap_grasp",)
    assert row.synonym_phrase_to_class == pytest.approx(18 / 19)
    assert row.synonym_class_to_phrase == pytest.approx(17 / 19)


def test_real_loading_skips_missing_weights_and_the_cli(tmp_path, monkeypatch, capsys):
    bert = write_tiny_text_model(tmp_path / "bert", "bert")
    monkeypatch.delenv("OPENAD_GYM_CLIP_PATH", raising=False)
    import huggingface_hub

    def no_cache(*a, **k):
        raise OSError("not cached")

    monkeypatch.setattr(huggingface_hub, "snapshot_download", no_cache)
    res = tc.compare_text_encoders(["bert", "clip"], ["plain", "part"], paths={"bert": bert})
    assert "openai/clip-vit-base-patch32" in res.skipped["clip"] and list(res.encoders) == ["bert"]
    assert res.encoders["bert"]["dim"] == 32 and len(res.rows) == 2 and sum(r.selected for r in res.rows) == 1
    for r in res.rows:
        assert 0 <= r.dev_phrase_to_class <= 1 and len(r.dev_class_to_phrase_each) == 3

    monkeypatch.setenv("OPENAD_GYM_BERT_PATH", str(bert))
    out = tmp_path / "cmp"
    assert main(["detector", "text-compare", "--encoders", "bert,clip", "--prompt-sets", "plain",
                 "--out", str(out), "--threads", "1"]) == 0
    printed = capsys.readouterr().out
    assert "| bert | plain |" in printed and "**selected**" in printed and "Skipped" in printed
    assert json.loads((out / tc.JSON_NAME).read_text())["selected"]["encoder"] == "bert"
    assert main(["detector", "text-compare", "--encoders", "clip", "--out", str(tmp_path / "none")]) == 2
    assert "no text encoder could be loaded" in capsys.readouterr().err
    assert not (tmp_path / "none").exists()
    assert main(["detector", "text-compare", "--encoders", "gpt", "--out", str(out)]) == 2
    assert "unknown text encoders ['gpt']" in capsys.readouterr().err
    assert main(["detector", "text-compare", "--prompt-sets", "fancy", "--out", str(out)]) == 2
    assert "unknown prompt sets ['fancy']" in capsys.readouterr().err
