"""The affordance vocabulary shared by every layer: label lists, synonyms, category table.

The orders here are the OpenAD release's (its label and synonym lists); index ``i`` of ``TRAIN_LABELS``
and ``SYNONYM_LABELS`` name the same class, and ``none`` (background) is always last.
"""

from __future__ import annotations

AFFORDANCES: tuple[str, ...] = (
    "grasp", "contain", "lift", "openable", "layable", "sittable", "support", "wrap_grasp",
    "pourable", "move", "display", "pushable", "pull", "listen", "wear", "press", "cut", "stab",
)
"""The 18 affordances, in OpenAD's class order."""

NONE_LABEL = "none"
TRAIN_LABELS: tuple[str, ...] = AFFORDANCES + (NONE_LABEL,)
"""The 19 closed-set class names (18 affordances + ``none``)."""

SYNONYM_LABELS: tuple[str, ...] = (
    "grab", "accommodate", "raise", "unlock", "rest", "take a seat", "bear", "wrap", "pour",
    "reposition", "demonstrate", "push", "drag", "hear", "clothe", "thumb", "slice", "jab", "none",
)
"""OpenAD's open-vocabulary test list: one synonym per class, same order as ``TRAIN_LABELS``."""

DEV_PARAPHRASES: dict[str, tuple[str, ...]] = {
    "grasp": ("grip", "hold in the hand", "clutch"),
    "contain": ("store things in", "fill", "put things inside"),
    "lift": ("pick up", "hoist", "carry"),
    "openable": ("open", "uncover", "be opened"),
    "layable": ("lie down", "lie on", "sleep on"),
    "sittable": ("sit", "sit on", "be seated"),
    "support": ("hold up", "prop up", "put things on"),
    "wrap_grasp": ("hold around", "close the hand around", "encircle"),
    "pourable": ("empty out", "decant", "tip out liquid"),
    "move": ("shift", "relocate", "slide along"),
    "display": ("show", "look at", "show a picture"),
    "pushable": ("shove", "nudge", "thrust"),
    "pull": ("tug", "yank", "draw toward you"),
    "listen": ("listen to", "play sound", "listen to music"),
    "wear": ("put on", "don", "wear on the head"),
    "press": ("tap", "type on", "click"),
    "cut": ("trim", "chop", "carve"),
    "stab": ("pierce", "poke", "puncture"),
    "none": ("nothing", "no function"),
}
"""Our own development paraphrases, 2-3 per training class, written for this project and kept
apart from OpenAD's synonyms (no phrase of ``SYNONYM_LABELS`` appears here). Text encoders,
label prompts and temperatures are selected on this list (``--labels dev``); the synonyms stay
a test set, used only to report. Neither list is ever trained on."""

NUM_CLASSES = len(TRAIN_LABELS)
NONE_INDEX = TRAIN_LABELS.index(NONE_LABEL)

CATEGORY_AFFORDANCES: dict[str, tuple[str, ...]] = {
    "Bag": ("grasp", "lift", "contain", "openable"),
    "Bed": ("layable", "sittable", "support"),
    "Bottle": ("contain", "openable", "wrap_grasp", "grasp", "pourable"),
    "Bowl": ("contain", "wrap_grasp", "pourable"),
    "Chair": ("sittable", "support", "move"),
    "Clock": ("display",),
    "Dishwasher": ("openable", "contain"),
    "Display": ("display",),
    "Door": ("openable", "pushable", "pull"),
    "Earphone": ("grasp", "listen"),
    "Faucet": ("grasp", "openable"),
    "Hat": ("grasp", "wear"),
    "Keyboard": ("press",),
    "Knife": ("grasp", "cut", "stab"),
    "Laptop": ("display", "press"),
    "Microwave": ("openable", "contain", "support"),
    "Mug": ("contain", "pourable", "wrap_grasp", "grasp"),
    "Refrigerator": ("contain", "openable"),
    "Scissors": ("grasp", "cut", "stab"),
    "StorageFurniture": ("contain", "openable"),
    "Table": ("support", "move"),
    "TrashCan": ("contain", "pourable", "openable"),
    "Vase": ("contain", "pourable", "wrap_grasp"),
}
"""3D AffordanceNet's 23 categories and the affordances annotated on each."""

CATEGORIES: tuple[str, ...] = tuple(CATEGORY_AFFORDANCES)

TABLETOP_CATEGORIES: tuple[str, ...] = (
    "Bag", "Bottle", "Bowl", "Clock", "Display", "Earphone", "Faucet", "Hat", "Keyboard", "Knife",
    "Laptop", "Microwave", "Mug", "Scissors", "TrashCan", "Vase",
)
"""Categories generated at real size; the rest are furniture built at model scale."""


def affordance_index(name: str) -> int:
    """Class index of an affordance (or ``none``) in ``TRAIN_LABELS``; a clear error otherwise."""
    try:
        return TRAIN_LABELS.index(name)
    except ValueError:
        raise ValueError(
            f"unknown affordance {name!r}; known: {', '.join(TRAIN_LABELS)}"
        ) from None


def check_category(name: str) -> str:
    """Return ``name`` if it is a known category, else raise an error listing the known ones."""
    if name not in CATEGORY_AFFORDANCES:
        raise ValueError(f"unknown category {name!r}; known: {', '.join(CATEGORIES)}")
    return name
