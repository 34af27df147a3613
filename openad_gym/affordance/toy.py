"""A tiny synthetic data set in the project's format, for smoke tests and quick tries of the CLI.

Three made-up shapes drawn from numpy primitives with random proportions (a mug: body, rim and
handle; a knife: handle, blade and tip; a chair: seat, back and legs), labelled by part, written
with :func:`openad_gym.data.formats.write_split` in both file formats (full shape and partial
views). Not a benchmark: use ``openad-gym data build`` for the real procedural data.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from openad_gym.data.formats import ShapeClouds, write_split
from openad_gym.vocabulary import AFFORDANCES, NONE_INDEX, affordance_index

TOY_CATEGORIES: tuple[str, ...] = ("Mug", "Knife", "Chair")


def _box(rng: np.random.Generator, n: int, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """``n`` points on the surface of an axis-aligned box (faces picked by area)."""
    size = hi - lo
    areas = np.array([size[1] * size[2], size[0] * size[2], size[0] * size[1]]).repeat(2)
    face = rng.choice(6, n, p=areas / areas.sum())
    p = lo + rng.random((n, 3)) * size
    axis = face // 2
    p[np.arange(n), axis] = np.where(face % 2 == 0, lo[axis], hi[axis])
    return p


def _mug(rng, n):
    r, h = rng.uniform(0.3, 0.5), rng.uniform(0.8, 1.2)
    n_body, n_handle = int(n * 0.8), n - int(n * 0.8)
    t, z = rng.uniform(0, 2 * np.pi, n_body), rng.uniform(0, h, n_body)
    body = np.stack([r * np.cos(t), r * np.sin(t), z], 1)
    lab = np.where(z > 0.85 * h, affordance_index("contain"), affordance_index("wrap_grasp"))
    lab[z < 0.1 * h] = NONE_INDEX
    a = rng.uniform(-np.pi / 2, np.pi / 2, n_handle)
    handle = np.stack([r + 0.2 * np.cos(a), rng.uniform(-0.03, 0.03, n_handle), h / 2 + 0.3 * h * np.sin(a)], 1)
    return np.r_[body, handle], np.r_[lab, np.full(n_handle, affordance_index("grasp"))]


def _knife(rng, n):
    length = rng.uniform(0.8, 1.2)
    n_h = n // 3
    handle = _box(rng, n_h, np.array([-0.4 * length, -0.04, -0.06]), np.array([0.0, 0.04, 0.06]))
    blade = _box(rng, n - n_h, np.array([0.0, -0.01, -0.08]), np.array([length, 0.01, 0.08]))
    lab = np.where(blade[:, 0] > 0.85 * length, affordance_index("stab"), affordance_index("cut"))
    return np.r_[handle, blade], np.r_[np.full(n_h, affordance_index("grasp")), lab]


def _chair(rng, n):
    w, hs = rng.uniform(0.8, 1.1), rng.uniform(0.8, 1.0)
    parts = [
        (_box(rng, n // 3, np.array([-w / 2, -w / 2, hs - 0.05]), np.array([w / 2, w / 2, hs])), "sittable"),
        (_box(rng, n // 3, np.array([-w / 2, w / 2 - 0.05, hs]), np.array([w / 2, w / 2, hs + 0.8])), "support"),
    ]
    rest = n - 2 * (n // 3)
    legs = []
    for k, (sx, sy) in enumerate([(-1, -1), (-1, 1), (1, -1), (1, 1)]):
        m = rest // 4 + (1 if k < rest % 4 else 0)
        c = np.array([sx * (w / 2 - 0.05), sy * (w / 2 - 0.05)])
        legs.append(_box(rng, m, np.r_[c - 0.04, 0.0], np.r_[c + 0.04, hs - 0.05]))
    parts.append((np.concatenate(legs), "move"))
    pts = np.concatenate([p for p, _ in parts])
    lab = np.concatenate([np.full(len(p), affordance_index(a)) for p, a in parts])
    return pts, lab


_MAKERS = {"Mug": _mug, "Knife": _knife, "Chair": _chair}


def toy_cloud(category: str, n: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """(n, 3) float32 points and (n,) hard labels of one random toy shape."""
    if category not in _MAKERS:
        raise ValueError(f"unknown toy category {category!r}; use one of {TOY_CATEGORIES}")
    pts, lab = _MAKERS[category](rng, n)
    return pts.astype(np.float32), lab.astype(np.int64)


def _soft(hard: np.ndarray) -> np.ndarray:
    soft = np.zeros((len(hard), len(AFFORDANCES)), dtype=np.float32)
    keep = hard != NONE_INDEX
    soft[np.nonzero(keep)[0], hard[keep]] = 1.0
    return soft


def write_toy_dataset(root: str | Path, shapes_per_split: dict[str, int] | None = None, n: int = 512,
                      views: int = 2, seed: int = 0,
                      categories: tuple[str, ...] = TOY_CATEGORIES) -> Path:
    """Write train/val/test splits of toy shapes under ``root``; returns ``root``."""
    shapes_per_split = shapes_per_split or {"train": 24, "val": 6, "test": 6}
    root = Path(root)
    for s_i, (split, count) in enumerate(shapes_per_split.items()):
        rng = np.random.default_rng([seed, s_i])
        shapes = []
        for i in range(count):
            cat = categories[i % len(categories)]
            pts, hard = toy_cloud(cat, n, rng)
            view_clouds = {}
            for v in range(views):
                d = rng.normal(size=3)
                d /= np.linalg.norm(d)
                keep = np.nonzero((pts - pts.mean(0)) @ d > -0.1)[0]
                pick = rng.choice(keep, n, replace=len(keep) < n)
                view_clouds[str(v)] = (pts[pick], _soft(hard[pick]), hard[pick])
            shapes.append(ShapeClouds(f"{split}_{i:04d}", cat, (pts, _soft(hard), hard), view_clouds))
        write_split(shapes, root, split)
    return root


def write_tiny_text_model(folder: str | Path, kind: str = "bert", seed: int = 0,
                          words: tuple[str, ...] | None = None) -> Path:
    """Save a tiny randomly initialised ``bert`` or ``clip`` text model and a word-level tokenizer
    (every word of the training and synonym labels) to ``folder``, loadable by
    :func:`openad_gym.affordance.text.load_text_encoder`. For fast tests of the real loading code."""
    import torch
    from tokenizers import Tokenizer, models, pre_tokenizers, processors
    from transformers import PreTrainedTokenizerFast

    from openad_gym.vocabulary import SYNONYM_LABELS, TRAIN_LABELS

    if kind not in ("bert", "clip"):
        raise ValueError(f"tiny text models exist for bert and clip, not {kind!r}")
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    if words is None:
        words = tuple(dict.fromkeys(w for label in TRAIN_LABELS + SYNONYM_LABELS for w in label.replace("_", " ").split()))
    vocab = {w: i for i, w in enumerate(["[PAD]", "[UNK]", "[BOS]", "[EOS]", *words])}
    tok = Tokenizer(models.WordLevel(vocab, unk_token="[UNK]"))
    tok.pre_tokenizer = pre_tokenizers.Whitespace()
    tok.post_processor = processors.TemplateProcessing(
        single="[BOS] $A [EOS]", special_tokens=[("[BOS]", 2), ("[EOS]", 3)])
    PreTrainedTokenizerFast(tokenizer_object=tok, pad_token="[PAD]", unk_token="[UNK]", bos_token="[BOS]",
                            eos_token="[EOS]").save_pretrained(str(folder))
    torch.manual_seed(seed)
    if kind == "bert":
        from transformers import BertConfig, BertModel

        cfg = BertConfig(vocab_size=len(vocab), hidden_size=32, num_hidden_layers=1, num_attention_heads=2,
                         intermediate_size=37, max_position_embeddings=64)
        BertModel(cfg).save_pretrained(str(folder))
    else:
        from transformers import CLIPTextConfig, CLIPTextModelWithProjection

        cfg = CLIPTextConfig(vocab_size=len(vocab), hidden_size=32, intermediate_size=37, num_hidden_layers=1,
                             num_attention_heads=2, max_position_embeddings=64, projection_dim=24,
                             bos_token_id=2, eos_token_id=3, pad_token_id=0)
        CLIPTextModelWithProjection(cfg).save_pretrained(str(folder))
    return folder
