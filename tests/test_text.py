"""Text encoders: the real minilm weights, and the real clip / bert loading code on tiny models."""

from __future__ import annotations

from pathlib import Path

import pytest
import torch

from openad_gym.affordance import text
from openad_gym.affordance.text import check_phrases, load_text_encoder, resolve_folder
from openad_gym.affordance.toy import write_tiny_text_model

torch.set_num_threads(1)

WORDS = ("grasp", "grab", "take", "a", "seat", "support", "bear", "pour")


@pytest.fixture(scope="module")
def tiny_clip(tmp_path_factory) -> Path:
    return write_tiny_text_model(tmp_path_factory.mktemp("clip"), "clip", words=WORDS)


@pytest.fixture(scope="module")
def tiny_bert(tmp_path_factory) -> Path:
    return write_tiny_text_model(tmp_path_factory.mktemp("bert"), "bert", words=WORDS)


def test_minilm_default_is_offline_and_semantic():
    enc = load_text_encoder("minilm")
    assert enc.dim == 384
    emb = torch.nn.functional.normalize(enc.encode(["grasp", "grab", "cut"]), dim=1)
    assert emb.shape == (3, 384)
    # grab is closer to grasp than cut is
    assert emb[0] @ emb[1] > emb[0] @ emb[2]


@pytest.mark.parametrize("name,dim", [("clip", 24), ("bert", 32)])
def test_tiny_models_load_and_encode(name, dim, tiny_clip, tiny_bert):
    folder = tiny_clip if name == "clip" else tiny_bert
    enc = load_text_encoder(name, folder)
    assert enc.dim == dim and enc.name == name
    out = enc.encode(["grasp", "take a seat", "grasp"])
    assert out.shape == (3, dim) and out.dtype == torch.float32
    assert torch.allclose(out[0], out[2])
    assert not torch.allclose(out[0], out[1])
    # the frozen model gets no gradients
    assert all(not p.requires_grad for p in enc.model.parameters())


def test_cache_returns_same_embedding_without_recomputing(tiny_bert, monkeypatch):
    enc = load_text_encoder("bert", tiny_bert)
    first = enc.encode(["pour", "bear"])
    calls = []
    real = enc._embed
    monkeypatch.setattr(enc, "_embed", lambda t: calls.append(list(t)) or real(t))
    again = enc.encode(["bear", "pour", "seat"])
    assert calls == [["seat"]]
    assert torch.allclose(again[0], first[1]) and torch.allclose(again[1], first[0])


def test_clip_pooling_is_the_eos_projection(tiny_clip):
    enc = load_text_encoder("clip", tiny_clip)
    batch = enc.tokenizer(["take a seat"], return_tensors="pt")
    ref = enc.model(**batch).text_embeds
    assert torch.allclose(enc.encode(["take a seat"]), ref, atol=1e-5)


def test_bert_mean_pooling_option(tiny_bert):
    cls = load_text_encoder("bert", tiny_bert)
    mean = load_text_encoder("bert", tiny_bert, pooling="mean")
    assert not torch.allclose(cls.encode(["grasp"]), mean.encode(["grasp"]))


@pytest.mark.parametrize("bad,msg", [([], "empty label list"), (["grasp", " "], "empty string"),
                                     ("grasp,", "one string with commas"), ("", "label 0 is an empty"),
                                     (b"grasp", "bytes"), ([3], "not a string")])
def test_bad_phrases(bad, msg):
    with pytest.raises(ValueError, match=msg):
        check_phrases(bad)


def test_a_string_is_one_phrase_not_characters(tiny_bert):
    """Issue: a bare str was split into characters; now it is one phrase (with a comma, an error)."""
    assert check_phrases("grasp") == ["grasp"]
    assert check_phrases("take a seat") == ["take a seat"]
    assert check_phrases(("grasp", "pour")) == ["grasp", "pour"]
    assert check_phrases(["hold, then pour"]) == ["hold, then pour"]  # a list is taken as is
    with pytest.raises(ValueError, match=r"one string with commas; pass a list of phrases, e.g. \['grasp', 'pour'\]"):
        check_phrases("grasp, pour")
    enc = load_text_encoder("bert", tiny_bert)
    assert enc.encode("grasp").shape == (1, enc.dim)
    assert torch.allclose(enc.encode("grasp"), enc.encode(["grasp"]))


def test_lru_cache_keeps_the_most_recently_used():
    cache = text.LRUCache(2)
    cache.put("a", 1)
    cache.put("b", 2)
    assert cache.get("a") == 1  # a is now the most recent
    cache.put("c", 3)
    assert len(cache) == 2 and "b" not in cache and cache.get("a") == 1 and cache.get("c") == 3
    with pytest.raises(ValueError, match="cache size must be >= 1, got 0"):
        text.LRUCache(0)


def test_phrase_cache_is_bounded_and_results_unchanged(tiny_bert):
    """Issue: every phrase ever encoded stayed cached (RSS grew with each new goal phrase)."""
    enc = load_text_encoder("bert", tiny_bert)
    assert enc.cache_size == text.CACHE_SIZE == 1024
    phrases = [f"{a} {b} {c} {d}" for a in WORDS for b in WORDS for c in WORDS for d in WORDS[:3]][:1100]
    assert len(set(phrases)) == 1100 > enc.cache_size
    first = torch.cat([enc.encode(phrases[i:i + 100]) for i in range(0, 1100, 100)])
    assert len(enc._cache) == enc.cache_size
    fresh = load_text_encoder("bert", tiny_bert)
    assert torch.allclose(first, fresh.encode(phrases), atol=1e-5)
    assert len(fresh._cache) == fresh.cache_size  # one call with more phrases than the bound works too
    again = enc.encode(phrases[:50])  # evicted long ago: computed afresh, same values
    assert torch.allclose(again, first[:50], atol=1e-5) and len(enc._cache) == enc.cache_size


def test_missing_weights_name_the_cache_entry(tmp_path, monkeypatch):
    monkeypatch.delenv("OPENAD_GYM_CLIP_PATH", raising=False)
    monkeypatch.setenv("HF_HUB_CACHE", str(tmp_path / "empty_cache"))
    monkeypatch.setenv("HF_HUB_OFFLINE", "1")

    def no_cache(*a, **k):
        raise OSError("not cached")

    import huggingface_hub

    monkeypatch.setattr(huggingface_hub, "snapshot_download", no_cache)
    with pytest.raises(FileNotFoundError, match="openai/clip-vit-base-patch32"):
        resolve_folder("clip")
    with pytest.raises(FileNotFoundError, match="no config.json"):
        resolve_folder("bert", tmp_path)
    with pytest.raises(ValueError, match="unknown text encoder"):
        resolve_folder("gpt")


def test_env_var_folder_is_used(tiny_bert, monkeypatch):
    monkeypatch.setenv(text.ENV_VARS["bert"], str(tiny_bert))
    assert resolve_folder("bert") == tiny_bert


def test_underscores_read_as_spaces(tiny_bert):
    enc = load_text_encoder("bert", tiny_bert)
    assert text.natural_text("wrap_grasp") == "wrap grasp" and text.natural_text("  take  a seat ") == "take a seat"
    assert torch.allclose(enc.encode(["take_a_seat"]), enc.encode(["take a seat"]))
