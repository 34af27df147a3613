"""Which text encoder and label prompts read unseen phrases best: a text-side-only comparison.

No point network is involved. For each text encoder that loads here and each prompt set in
:data:`~openad_gym.affordance.text.PROMPT_SETS`, the 19 training labels are embedded,
``T = embed_labels(encoder, TRAIN_LABELS, prompts)``, and so are the phrases of a label set (our
dev paraphrases, OpenAD's synonyms), through the same prompts. Two scores per label set:

- **phrase -> class**: the share of phrases whose nearest training label (cosine) is their own
  class. This is how a phrase would be mapped onto the closed set.
- **class -> phrase**: the share of classes ``c`` with ``argmax_j cos(T_c, P_j) == c`` when the
  label set holds one phrase per class. This mirrors the detector: a point of class ``c`` has a
  feature near ``T_c`` and competes over the evaluation phrases ``P_j``. The dev list has 2-3
  phrases per class, so it is scored as three label sets (the ``k``-th phrase of every class,
  ``k = 0, 1, 2``; a class with fewer phrases reuses its last one) and the scores averaged.

Selection uses the dev list only: the row with the best mean of its two dev scores is marked
``selected`` (ties go to the earlier row, encoders and prompt sets in the order they were
asked for). OpenAD's synonyms are the test list and are only reported, with the synonyms the
class -> phrase reading misses.

    openad-gym detector text-compare --encoders minilm,mpnet --out assets/detector/text

writes ``text_compare.json`` (raw numbers) and ``text_compare.md`` (the table) atomically.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path

import torch

from openad_gym.affordance.labelsets import DEV, OPEN, LabelSet
from openad_gym.affordance.text import PROMPT_SETS, TEXT_ENCODERS, embed_labels, load_text_encoder
from openad_gym.atomic import write_json, write_text
from openad_gym.vocabulary import NUM_CLASSES, SYNONYM_LABELS, TRAIN_LABELS

DEV_VARIANTS = 3
"""Class -> phrase on the dev list is averaged over this many one-phrase-per-class label sets."""

JSON_NAME = "text_compare.json"
MD_NAME = "text_compare.md"


def phrase_to_class(phrases: torch.Tensor, classes: Sequence[int], labels: torch.Tensor) -> torch.Tensor:
    """(n,) bool: whether each phrase embedding's nearest label embedding (cosine) is its class.

    ``phrases`` (n, D) and ``labels`` (19, D) need not be normalised.
    """
    p = torch.nn.functional.normalize(phrases, dim=-1)
    t = torch.nn.functional.normalize(labels, dim=-1)
    return (p @ t.T).argmax(1) == torch.as_tensor(list(classes), dtype=torch.long)


def class_to_phrase(labels: torch.Tensor, phrases: torch.Tensor) -> torch.Tensor:
    """(19,) bool: for a label set of one phrase per class (``phrases[c]`` stands for class c),
    whether each class's label embedding is nearest (cosine) to its own phrase."""
    if len(phrases) != len(labels):
        raise ValueError(f"class -> phrase needs one phrase per class ({len(labels)}), got {len(phrases)}")
    p = torch.nn.functional.normalize(phrases, dim=-1)
    t = torch.nn.functional.normalize(labels, dim=-1)
    return (t @ p.T).argmax(1) == torch.arange(len(labels))


def one_phrase_per_class(label_set: LabelSet, k: int) -> list[int]:
    """Indices into ``label_set.phrases`` of every class's ``k``-th phrase (a class with fewer
    phrases gives its last one); a ValueError if a class has none."""
    out = []
    for c in range(NUM_CLASSES):
        own = [i for i, cls in enumerate(label_set.classes) if cls == c]
        if not own:
            raise ValueError(f"label set {label_set.name!r} has no phrase for class {TRAIN_LABELS[c]!r}")
        out.append(own[min(k, len(own) - 1)])
    return out


@dataclass
class CompareRow:
    """The scores of one (encoder, prompt set); accuracies are fractions in [0, 1]."""

    encoder: str
    prompt_set: str
    templates: tuple[str, ...]
    dev_phrase_to_class: float
    dev_class_to_phrase: float
    dev_class_to_phrase_each: tuple[float, ...]
    """The class -> phrase score of each of the ``DEV_VARIANTS`` dev label sets."""
    synonym_phrase_to_class: float
    synonym_class_to_phrase: float
    synonyms_missed: tuple[str, ...]
    """Synonyms whose class's label embedding lands nearer another synonym (class -> phrase),
    written ``synonym->the synonym it took``."""
    synonyms_missed_phrase_to_class: tuple[str, ...] = ()
    """Synonyms nearer another training label than their own, ``synonym->that label``."""
    selected: bool = False

    @property
    def dev_mean(self) -> float:
        return (self.dev_phrase_to_class + self.dev_class_to_phrase) / 2


@dataclass
class TextCompareResult:
    """Every row, the encoders that were skipped (with the reason) and what each loaded one was."""

    rows: list[CompareRow]
    skipped: dict[str, str] = field(default_factory=dict)
    encoders: dict[str, dict] = field(default_factory=dict)
    """Per loaded encoder: ``folder`` and ``dim``."""
    dev_phrases: int = len(DEV.phrases)
    synonyms: int = len(SYNONYM_LABELS)

    @property
    def selected(self) -> CompareRow | None:
        return next((r for r in self.rows if r.selected), None)

    def to_dict(self) -> dict:
        rows = []
        for r in self.rows:
            d = asdict(r)
            d["dev_mean"] = r.dev_mean
            rows.append(d)
        sel = self.selected
        return {"selection": "best mean of dev phrase->class and dev class->phrase",
                "selected": None if sel is None else {"encoder": sel.encoder, "prompt_set": sel.prompt_set},
                "dev_label_set": DEV.name, "dev_phrases": self.dev_phrases, "dev_variants": DEV_VARIANTS,
                "synonyms": self.synonyms, "encoders": self.encoders, "skipped": self.skipped, "rows": rows}


def score_encoder(encoder, name: str, prompt_set: str, templates: Sequence[str],
                  dev: LabelSet = DEV, synonyms: LabelSet = OPEN) -> CompareRow:
    """One row: ``encoder`` (anything with ``encode(list[str]) -> (m, D)``) read through
    ``templates``, scored on the dev list and on the synonyms (one phrase per class)."""
    templates = tuple(templates)
    labels = embed_labels(encoder, list(TRAIN_LABELS), templates)
    dev_emb = embed_labels(encoder, list(dev.phrases), templates)
    dev_p2c = phrase_to_class(dev_emb, dev.classes, labels).float().mean().item()
    each = tuple(class_to_phrase(labels, dev_emb[one_phrase_per_class(dev, k)]).float().mean().item()
                 for k in range(DEV_VARIANTS))
    syn_idx = one_phrase_per_class(synonyms, 0)
    if len(set(syn_idx)) != len(synonyms.phrases):
        raise ValueError(f"label set {synonyms.name!r} must hold exactly one phrase per class")
    syn_emb = embed_labels(encoder, [synonyms.phrases[i] for i in syn_idx], templates)
    syn_c2p = class_to_phrase(labels, syn_emb)
    syn_p2c = phrase_to_class(syn_emb, range(NUM_CLASSES), labels)
    syn = [synonyms.phrases[i] for i in syn_idx]
    cos = torch.nn.functional.normalize(labels, dim=-1) @ torch.nn.functional.normalize(syn_emb, dim=-1).T
    took, nearest = cos.argmax(1), cos.argmax(0)  # the synonym each class takes; each synonym's nearest label
    return CompareRow(
        encoder=name, prompt_set=prompt_set, templates=templates,
        dev_phrase_to_class=dev_p2c, dev_class_to_phrase=sum(each) / len(each), dev_class_to_phrase_each=each,
        synonym_phrase_to_class=syn_p2c.float().mean().item(),
        synonym_class_to_phrase=syn_c2p.float().mean().item(),
        synonyms_missed=tuple(f"{syn[c]}->{syn[int(took[c])]}" for c in range(NUM_CLASSES) if not syn_c2p[c]),
        synonyms_missed_phrase_to_class=tuple(f"{syn[c]}->{TRAIN_LABELS[int(nearest[c])]}"
                                              for c in range(NUM_CLASSES) if not syn_p2c[c]),
    )


def _check_names(names: Iterable[str], known: Iterable[str], what: str) -> list[str]:
    names, known = list(dict.fromkeys(names)), list(known)
    bad = [n for n in names if n not in known]
    if bad or not names:
        raise ValueError(f"unknown {what} {bad}; choose from {', '.join(known)}")
    return names


def compare_text_encoders(encoders: Sequence[str] = TEXT_ENCODERS, prompt_sets: Sequence[str] | None = None,
                          paths: Mapping[str, str | os.PathLike] | None = None,
                          load: Callable = load_text_encoder) -> TextCompareResult:
    """Score every encoder in ``encoders`` that loads (``load(name, paths.get(name))``) with every
    prompt set; an encoder whose weights are not found is skipped and its reason recorded."""
    encoders = _check_names(encoders, TEXT_ENCODERS, "text encoders")
    prompt_sets = _check_names(prompt_sets or list(PROMPT_SETS), PROMPT_SETS, "prompt sets")
    paths = dict(paths or {})
    result = TextCompareResult(rows=[])
    for name in encoders:
        try:
            enc = load(name, paths.get(name))
        except (FileNotFoundError, ImportError) as err:
            result.skipped[name] = str(err)
            continue
        result.encoders[name] = {"folder": str(getattr(enc, "folder", "")), "dim": int(getattr(enc, "dim", 0))}
        for ps in prompt_sets:
            result.rows.append(score_encoder(enc, name, ps, PROMPT_SETS[ps]))
        del enc  # free one encoder's weights before the next one loads
    if result.rows:
        best = max(range(len(result.rows)), key=lambda i: (result.rows[i].dev_mean, -i))
        result.rows[best].selected = True
    return result


def _pct(x: float) -> str:
    return f"{100 * x:.1f}"


def render_markdown(result: TextCompareResult) -> str:
    """The comparison as a Markdown table with a short legend."""
    lines = [
        "# Text encoders x label prompts: label retrieval, text side only",
        "",
        "`openad-gym detector text-compare`. No point network: the 19 training labels and each phrase are",
        "read through the same prompts. Percent. *phrase->class*: share of phrases whose nearest",
        "training label (cosine) is their class. *class->phrase*: share of the 19 classes whose label",
        "embedding is nearest its own phrase in a one-phrase-per-class label set (as the detector",
        f"competes over the evaluation phrases); on dev the mean over {DEV_VARIANTS} such sets.",
        f"Dev: our {result.dev_phrases} paraphrases (`--labels dev`); selection uses dev only (best mean",
        f"of the two dev columns). Synonyms: OpenAD's {result.synonyms}, reported only; *missed* lists",
        "class->phrase misses as `synonym->the synonym its class took`.",
        "",
        "| encoder | prompts | dev phrase->class | dev class->phrase | dev mean | synonyms phrase->class "
        "| synonyms class->phrase | synonyms missed (class->phrase) | |",
        "|---|---|---:|---:|---:|---:|---:|---|---|",
    ]
    for r in result.rows:
        lines.append(f"| {r.encoder} | {r.prompt_set} | {_pct(r.dev_phrase_to_class)} | {_pct(r.dev_class_to_phrase)} "
                     f"| {_pct(r.dev_mean)} | {_pct(r.synonym_phrase_to_class)} | {_pct(r.synonym_class_to_phrase)} "
                     f"| {', '.join(r.synonyms_missed) or '-'} | {'**selected**' if r.selected else ''} |")
    lines += ["", "Prompt sets:", ""]
    used = dict.fromkeys(r.prompt_set for r in result.rows)
    for ps in used:
        lines.append(f"- `{ps}`: " + ", ".join(f"`{t}`" for t in PROMPT_SETS[ps]))
    if result.encoders:
        lines += ["", "Encoders: " + ", ".join(f"`{n}` (D = {e['dim']})" for n, e in result.encoders.items()) + "."]
    if result.skipped:
        lines += ["", "Skipped:", ""]
        lines += [f"- `{n}`: {reason}" for n, reason in result.skipped.items()]
    sel = result.selected
    if sel is not None:
        lines += ["", f"Selected on dev: `{sel.encoder}` with prompts `{sel.prompt_set}` "
                      f"(dev mean {_pct(sel.dev_mean)}; synonyms class->phrase {_pct(sel.synonym_class_to_phrase)})."]
    return "\n".join(lines) + "\n"


def write_results(result: TextCompareResult, out: str | os.PathLike) -> tuple[Path, Path]:
    """``out/text_compare.json`` and ``out/text_compare.md``, each written atomically."""
    out = Path(out)
    js = write_json(out / JSON_NAME, result.to_dict())
    md = write_text(out / MD_NAME, render_markdown(result))
    return js, md
