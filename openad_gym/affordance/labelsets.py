"""Label sets for evaluation: the closed set, OpenAD's synonyms, our dev paraphrases, or a file.

A label set is a list of phrases, each mapped to one training class; a point predicted as a
phrase counts as that phrase's class. A class may have several phrases (the argmax runs over all
of them), and a class with none can never be predicted.

File formats (``--labels FILE``):

- ``.json``: ``{"grasp": "grab", "support": ["bear", "hold up"], ...}`` (training class ->
  phrase or phrases);
- text: one ``class: phrase`` per line (``#`` comments allowed), or exactly 19 bare phrases in
  ``TRAIN_LABELS`` order.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

from openad_gym.affordance.text import check_phrases
from openad_gym.vocabulary import DEV_PARAPHRASES, SYNONYM_LABELS, TRAIN_LABELS, affordance_index


@dataclass(frozen=True)
class LabelSet:
    """Phrases and, for each, the index of its training class in ``TRAIN_LABELS``. ``phrases``
    is a list, or one str for one phrase, as everywhere labels are taken (:func:`check_phrases`)."""

    name: str
    phrases: tuple[str, ...]
    classes: tuple[int, ...]

    def __post_init__(self) -> None:
        if isinstance(self.phrases, str):
            object.__setattr__(self, "phrases", tuple(check_phrases(self.phrases)))
        if isinstance(self.classes, int):
            object.__setattr__(self, "classes", (self.classes,))
        object.__setattr__(self, "phrases", tuple(self.phrases))
        object.__setattr__(self, "classes", tuple(int(c) for c in self.classes))
        if self.phrases:
            check_phrases(self.phrases)
        for c in self.classes:
            if not 0 <= c < len(TRAIN_LABELS):
                raise ValueError(f"label set {self.name!r}: class index {c} is not in 0..{len(TRAIN_LABELS) - 1}")
        if not self.phrases or len(self.phrases) != len(self.classes):
            raise ValueError(f"label set {self.name!r}: need one class per phrase, at least one phrase")
        if len(set(self.phrases)) != len(self.phrases):
            raise ValueError(f"label set {self.name!r}: repeated phrases")

    def phrase_of(self, cls: int) -> str:
        """The phrases standing for training class ``cls``, joined with '/' (for tables)."""
        return "/".join(p for p, c in zip(self.phrases, self.classes) if c == cls) or "-"


CLOSED = LabelSet("closed", TRAIN_LABELS, tuple(range(len(TRAIN_LABELS))))
OPEN = LabelSet("open", SYNONYM_LABELS, tuple(range(len(SYNONYM_LABELS))))


def _from_mapping(name: str, mapping: dict) -> LabelSet:
    phrases, classes = [], []
    for cls, value in mapping.items():
        idx = affordance_index(str(cls))
        for phrase in [value] if isinstance(value, str) else list(value):
            if not isinstance(phrase, str) or not phrase.strip():
                raise ValueError(f"label set {name!r}: class {cls!r} has an empty or non-string phrase")
            phrases.append(phrase.strip())
            classes.append(idx)
    return LabelSet(name, tuple(phrases), tuple(classes))


DEV = _from_mapping("dev", DEV_PARAPHRASES)
"""Our development paraphrases (selection only; see ``vocabulary.DEV_PARAPHRASES``)."""


def read_label_file(path: str | Path) -> LabelSet:
    """A label set from a JSON or text file (formats in the module docstring)."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"no label file {path}")
    text = path.read_text()
    if path.suffix == ".json":
        data = json.loads(text)
        if not isinstance(data, dict):
            raise ValueError(f"{path}: expected a JSON object class -> phrase(s)")
        return _from_mapping(path.stem, data)
    lines = [l.split("#", 1)[0].strip() for l in text.splitlines()]
    lines = [l for l in lines if l]
    if not lines:
        raise ValueError(f"{path}: no phrases")
    if all(":" in l for l in lines):
        mapping: dict[str, list[str]] = {}
        for l in lines:
            cls, phrase = (s.strip() for s in l.split(":", 1))
            mapping.setdefault(cls, []).append(phrase)
        return _from_mapping(path.stem, mapping)
    if len(lines) != len(TRAIN_LABELS):
        raise ValueError(
            f"{path}: {len(lines)} bare phrases; give exactly {len(TRAIN_LABELS)} (one per class, in "
            f"the order {', '.join(TRAIN_LABELS)}) or 'class: phrase' lines"
        )
    return LabelSet(path.stem, tuple(lines), tuple(range(len(lines))))


def resolve_label_set(spec: str) -> LabelSet:
    """``closed``, ``open`` (OpenAD's synonyms), ``dev`` (our development paraphrases) or a path
    to a label file."""
    if spec == "closed":
        return CLOSED
    if spec == "open":
        return OPEN
    if spec == "dev":
        return DEV
    return read_label_file(spec)
