"""Text goals for the envs: a free-text phrase and the affordance it stands for (for scoring only).

The env never tells the policy or the detector which affordance a phrase means; the mapping is
used to score success through the one labelling function of the object library.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

from openad_gym.vocabulary import AFFORDANCES, CATEGORY_AFFORDANCES, SYNONYM_LABELS, TRAIN_LABELS

GOAL_SETS = ("train", "synonyms", "all")


@dataclass(frozen=True)
class Goal:
    """A goal phrase, the affordance that scores it, and whether training ever saw the phrase."""

    phrase: str
    affordance: str
    seen: bool

    def __post_init__(self) -> None:
        if not isinstance(self.phrase, str) or not self.phrase.strip():
            raise ValueError(f"goal phrase must be a non-empty string, got {self.phrase!r}")
        if self.affordance not in AFFORDANCES:
            raise ValueError(
                f"goal {self.phrase!r}: unknown affordance {self.affordance!r}; known: {', '.join(AFFORDANCES)}"
            )


def training_goals() -> list[Goal]:
    """The 18 training labels as goals (the detector saw these words in training)."""
    return [Goal(label, label, True) for label in AFFORDANCES]


def synonym_goals() -> list[Goal]:
    """OpenAD's synonym list as goals (never seen in training)."""
    return [Goal(syn, lab, False) for syn, lab in zip(SYNONYM_LABELS, TRAIN_LABELS) if lab != "none"]


def is_seen(phrase: str, affordance: str) -> bool:
    """Whether training saw ``phrase`` for ``affordance``: the detector learned each affordance under
    its own label only, so ``grasp`` is seen for grasp but unseen when a goal file scores it as pourable."""
    return phrase == affordance and affordance in AFFORDANCES


def load_goal_file(path: str | Path) -> list[Goal]:
    """Goals from a file: JSON ``{"phrase": "affordance", ...}`` or lines ``phrase: affordance``.

    Read as UTF-8 (a byte-order mark is dropped); one phrase may stand for several affordances
    (one goal each), but the same (phrase, affordance) twice, or a phrase twice in JSON, is an error.
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"goal file not found: {path}")
    try:
        text = path.read_text(encoding="utf-8-sig").strip()
    except UnicodeDecodeError as err:
        raise ValueError(f"goal file {path} is not UTF-8 text ({err}); save it as UTF-8") from None
    if not text:
        raise ValueError(f"goal file {path} is empty")
    pairs: list[tuple[str, str]] = []
    where: list[str] = []
    if text.startswith("{"):
        try:
            items = json.loads(text, object_pairs_hook=list)
        except json.JSONDecodeError as err:
            raise ValueError(f"goal file {path}: bad JSON ({err})") from None
        if not isinstance(items, list) or not all(isinstance(a, str) for _, a in items):
            raise ValueError(f"goal file {path}: expected a JSON object of phrase: affordance strings")
        phrases = [p for p, _ in items]
        for p in phrases:
            if phrases.count(p) > 1:
                raise ValueError(f"goal file {path}: phrase {p!r} is given {phrases.count(p)} times (a JSON "
                                 f"object keeps only the last); write one 'phrase: affordance' line per goal instead")
        pairs = list(items)
        where = [f"phrase {p!r}" for p in phrases]
    else:
        for n, line in enumerate(text.splitlines(), 1):
            line = line.strip()
            if not line or line.startswith("#"):
                continue
            if ":" not in line:
                raise ValueError(f"goal file {path}, line {n}: expected 'phrase: affordance', got {line!r}")
            phrase, aff = (s.strip() for s in line.rsplit(":", 1))
            if (phrase, aff) in pairs:
                first = where[pairs.index((phrase, aff))]
                raise ValueError(f"goal file {path}, line {n}: {phrase!r}: {aff} repeats {first}")
            pairs.append((phrase, aff))
            where.append(f"line {n}")
    if not pairs:
        raise ValueError(f"goal file {path} holds no goals")
    goals = []
    for (p, a), at in zip(pairs, where):
        try:
            goals.append(Goal(p, a, is_seen(p, a)))
        except ValueError as err:
            raise ValueError(f"goal file {path}, {at}: {err}") from None
    return goals


def resolve_goal_set(goal_set: str | list[Goal] | list[tuple[str, str]]) -> list[Goal]:
    """A goal set by name (``train``, ``synonyms``, ``all``), a goal file path, or a user list."""
    if isinstance(goal_set, str):
        if goal_set == "train":
            return training_goals()
        if goal_set == "synonyms":
            return synonym_goals()
        if goal_set == "all":
            return training_goals() + synonym_goals()
        if Path(goal_set).suffix in (".json", ".txt", ".yaml"):
            return load_goal_file(goal_set)
        raise ValueError(f"unknown goal_set {goal_set!r}; use one of {GOAL_SETS}, a goal file or a list")
    goals = [_as_goal(g) for g in goal_set]
    if not goals:
        raise ValueError("goal_set is an empty list")
    return goals


def _as_goal(item: Goal | tuple[str, str] | str) -> Goal:
    """One entry of a user goal list: a Goal, a (phrase, affordance) pair, or a training word."""
    if isinstance(item, Goal):
        return item
    if isinstance(item, str):  # one phrase, never its characters
        if item in AFFORDANCES:
            return Goal(item, item, True)
        raise ValueError(f"goal {item!r} is not a training word: give it with its affordance, "
                         f"e.g. ({item!r}, 'grasp')")
    if not isinstance(item, (tuple, list)) or len(item) != 2 or not all(isinstance(v, str) for v in item):
        raise ValueError(f"a goal must be a training word or a (phrase, affordance) pair of strings, got {item!r}")
    return Goal(item[0], item[1], is_seen(item[0], item[1]))


UNREACHABLE: frozenset[tuple[str, str]] = frozenset({("Hat", "wear"), ("Microwave", "contain")})
"""(category, affordance) pairs no gripper can touch as the object rests on the table: the
inside of a hat lying crown-up, the inside of a microwave behind its closed door. Measured with
the env's own reachability check (``GroundTruthRegion.reachable``): 0 of 8 instances each, where
every other tabletop pair passes in 3-8 of 8 (tests/test_env.py re-measures the two)."""


GRASP_UNREACHABLE: frozenset[tuple[str, str]] = UNREACHABLE | frozenset({("Bowl", "wrap_grasp")})
"""Grasp's pairs: ``UNREACHABLE`` plus a bowl's body, 12-20 cm across, wider than the gripper's
8.5 cm stroke (the side approach took 0 of 23 bowl bodies, oracle masks; a finger can still touch
one, so Touch keeps the pair)."""


def can_draw(category: str, affordance: str, unreachable: frozenset[tuple[str, str]] = UNREACHABLE) -> bool:
    """Whether an episode may pair this category with this affordance: it carries it, reachably."""
    return affordance in CATEGORY_AFFORDANCES[category] and (category, affordance) not in unreachable


def goals_for_category(goals: list[Goal], category: str,
                       unreachable: frozenset[tuple[str, str]] = UNREACHABLE) -> list[Goal]:
    """The goals an episode on this category can be scored on (carried and reachable)."""
    return [g for g in goals if can_draw(category, g.affordance, unreachable)]


def restrict_goals(goals: list[Goal], affordances: tuple[str, ...] | None, task: str) -> list[Goal]:
    """The goals whose affordance is one of the task's (``None``: every affordance)."""
    if affordances is None:
        return goals
    kept = [g for g in goals if g.affordance in affordances]
    if not kept:
        raise ValueError(
            f"{task}: none of the goals {[g.phrase for g in goals]} names an affordance it can be "
            f"scored on ({', '.join(affordances)})"
        )
    return kept
