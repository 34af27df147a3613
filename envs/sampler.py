"""The episode sampler: which goal, category, object instance and pose an episode is about.

One home for the draw logic, used by the env at reset (:meth:`EpisodeSampler.draw`, from the
env's ``np_random`` and the reset ``options``) and by the evaluation
(:meth:`EpisodeSampler.plan`, behind ``agents/evaluate.py: plan_episodes``): both ask the same
object which goals the task can draw on which categories.

A draw consumes the generator in a fixed order (category, goal, the instance's seed, x, y, yaw,
the ground truth's seed), so the same seed gives the same episode whatever the perception mode:
the detector and the oracle ablation of one seed are the same episode.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import gymnasium
import numpy as np

from openad_gym.envs.config import EnvConfig, check_placement
from openad_gym.envs.goals import (UNREACHABLE, Goal, can_draw, goals_for_category, is_seen, resolve_goal_set,
                                  restrict_goals)
from openad_gym.envs.scene import SceneConfig
from openad_gym.objects.base import ObjectInstance
from openad_gym.vocabulary import AFFORDANCES, CATEGORY_AFFORDANCES, check_category

RESET_OPTIONS = ("category", "goal", "affordance", "object_params", "object_pose")
SEED_HIGH = 2**63 - 1


@dataclass(frozen=True)
class EpisodeDraw:
    """What one draw decided: the goal, the object instance, its pose, the ground truth's seed."""

    category: str
    goal: Goal
    obj: ObjectInstance
    pose: tuple[float, float, float]  # x, y (m, world) and yaw (rad) on the table
    truth_seed: int


@dataclass
class EpisodePlan:
    """One planned evaluation episode: its index, reset seed, goal and category."""

    index: int
    seed: int
    goal: Goal
    category: str


def check_options(options: Any) -> dict:
    """The reset options as a dict (``None``: none); a non-dict or an unknown key is a ValueError."""
    if options is not None and not isinstance(options, dict):
        raise ValueError(f"reset options must be a dict such as {{'category': 'Mug'}}, got {options!r}")
    options = dict(options or {})
    unknown = sorted(set(options) - set(RESET_OPTIONS))
    if unknown:
        raise ValueError(f"unknown reset option {unknown[0]!r}; known: {', '.join(RESET_OPTIONS)}")
    return options


def retry_seed(seed: int | None, attempt: int) -> int | None:
    """The seed of the ``attempt``-th try of a reset that raised (0: the seed itself).

    Derived from the episode seed (never ``None``), so a retried episode is the same whatever
    the perception mode, and a detector run and its oracle ablation stay paired.
    """
    if seed is None or attempt == 0:
        return seed
    return int(np.random.SeedSequence([int(seed), int(attempt)]).generate_state(1, np.uint64)[0] >> 1)


class EpisodeSampler:
    """Draws episodes for one task (its goal set, categories and placement ranges)."""

    def __init__(self, goals: list[Goal], categories: tuple[str, ...], task_affordances: tuple[str, ...] | None = None,
                 task_name: str = "this env", reachable_goals: bool = True,
                 object_x: tuple[float, float] = (0.52, 0.7), object_y: tuple[float, float] = (-0.15, 0.15),
                 scene: SceneConfig | None = None, goal_set_name: Any = None, require_drawable: bool = True,
                 unreachable: frozenset[tuple[str, str]] = UNREACHABLE, library: Any = None) -> None:
        self.unreachable = frozenset(unreachable)  # (category, affordance) pairs the task never draws
        self.goals = restrict_goals(goals, task_affordances, task_name)
        self.library = library  # an ObjectLibrary (objects/library.py) the objects come from, or None: procedural
        if library is not None:
            categories = library.categories if categories is None else categories
            missing = [c for c in categories if c not in library.categories]
            if missing:
                raise ValueError(f"categories {missing} have no object in the library {library.folder} "
                                 f"(it has {list(library.categories)})")
        self.categories = tuple(categories)
        self.task_affordances = task_affordances
        self.task_name = task_name
        self.reachable_goals = bool(reachable_goals)
        self.object_x, self.object_y = object_x, object_y
        self.scene = scene or SceneConfig()
        self.category_goals = {c: goals_for_category(self.goals, c, self.unreachable) for c in self.categories}
        self.drawable = tuple(c for c in self.categories if self.category_goals[c])
        if require_drawable and not self.drawable:
            raise ValueError(
                f"no category in {self.categories} has an affordance of the goal set {goal_set_name!r}"
            )

    @classmethod
    def from_config(cls, cfg: EnvConfig, task_affordances: tuple[str, ...] | None = None,
                    task_name: str = "this env",
                    unreachable: frozenset[tuple[str, str]] = UNREACHABLE) -> "EpisodeSampler":
        """The sampler of an env made with ``cfg`` (its goal set cut down to the task's affordances;
        with ``cfg.objects``, the library is read and checked here, before any episode)."""
        library = None
        if cfg.objects is not None:
            from openad_gym.objects.library import ObjectLibrary

            library = ObjectLibrary(cfg.objects)
        return cls(resolve_goal_set(cfg.goal_set), cfg.categories, task_affordances, task_name,
                   cfg.reachable_goals, cfg.object_x, cfg.object_y, cfg.scene, goal_set_name=cfg.goal_set,
                   unreachable=unreachable, library=library)

    # The env's draw -------------------------------------------------------------------------------
    def draw(self, rng: np.random.Generator, options: dict) -> EpisodeDraw:
        """Draw (or take from ``options``) category, goal, instance and pose from ``rng``."""
        from openad_gym.objects.registry import make_object

        category, goal = self.choose_goal(rng, options)
        obj_rng = np.random.default_rng(int(rng.integers(SEED_HIGH)))
        if self.library is None:
            obj = make_object(category, obj_rng, options.get("object_params"))
        elif "object_params" in options:
            raise ValueError("reset option 'object_params' sets a procedural object's parameters; this env draws "
                             f"from the object library {self.library.folder}")
        else:
            obj = self.library.draw(category, obj_rng)
        pose = self.choose_pose(rng, options)
        return EpisodeDraw(category, goal, obj, pose, truth_seed=int(rng.integers(SEED_HIGH)))

    def choose_goal(self, rng: np.random.Generator, options: dict) -> tuple[str, Goal]:
        """The episode's category and goal: fixed by ``options`` where they say, else drawn."""
        category = self._option_category(rng, options)
        affordance = options.get("affordance")
        if affordance is not None and affordance not in AFFORDANCES:
            raise ValueError(f"unknown affordance {affordance!r}; known: {', '.join(AFFORDANCES)}")
        goal = None
        if "goal" in options:
            goal = self._option_goal(options["goal"], affordance)
            affordance = goal.affordance
        if category is None:  # draw a category that carries the goal's affordance
            pool = [c for c in self.categories if can_draw(c, affordance, self.unreachable)]
            if not pool:
                raise ValueError(
                    f"no category in {self.categories} carries affordance {affordance!r} where a gripper can reach it"
                )
            category = pool[int(rng.integers(len(pool)))]
        if goal is None:
            pool = self.category_goals.get(category) or goals_for_category(self.goals, category, self.unreachable)
            if affordance is not None:
                pool = [g for g in pool if g.affordance == affordance] or [Goal(affordance, affordance, True)]
            if not pool:
                raise ValueError(f"the goal set has no goal for category {category!r}")
            goal = pool[int(rng.integers(len(pool)))]
        self._check_goal(category, goal)
        return category, goal

    def _option_category(self, rng: np.random.Generator, options: dict) -> str | None:
        if "category" in options:
            if not isinstance(options["category"], str):
                raise ValueError(f"category must be a category name, got {options['category']!r}")
            return check_category(options["category"])
        if "goal" in options or "affordance" in options:
            return None  # drawn once the goal's affordance is known
        return self.drawable[int(rng.integers(len(self.drawable)))]

    def _option_goal(self, phrase: Any, affordance: str | None) -> Goal:
        if not isinstance(phrase, str) or not phrase.strip():
            raise ValueError(f"goal must be a non-empty phrase, got {phrase!r}")
        phrase = phrase.strip()
        if affordance is None:
            known = [g for g in self.goals + resolve_goal_set("all") if g.phrase == phrase]
            if not known:
                raise ValueError(
                    f"goal {phrase!r} is not in the goal set; give its affordance too: "
                    f"options={{'goal': {phrase!r}, 'affordance': ...}}"
                )
            affordance = known[0].affordance
        return Goal(phrase, affordance, seen=is_seen(phrase, affordance))

    def _check_goal(self, category: str, goal: Goal) -> None:
        if self.task_affordances is not None and goal.affordance not in self.task_affordances:
            raise ValueError(
                f"goal {goal.phrase!r} ({goal.affordance}) is not a {self.task_name} goal: its affordance "
                f"must be one of {', '.join(self.task_affordances)}"
            )
        if goal.affordance not in CATEGORY_AFFORDANCES[category]:
            raise ValueError(
                f"goal {goal.phrase!r} ({goal.affordance}) cannot be scored on a {category}: "
                f"it has {', '.join(CATEGORY_AFFORDANCES[category])}"
            )
        if (category, goal.affordance) in self.unreachable:
            why = (f"goal {goal.phrase!r} ({goal.affordance}) on a {category} is unreachable: no finger can touch "
                   f"that region as the object rests on the table (envs/goals.py: UNREACHABLE)")
            if (category, goal.affordance) not in UNREACHABLE:
                why = (f"goal {goal.phrase!r} ({goal.affordance}) on a {category} is out of {self.task_name}'s "
                       f"reach: no grasp can take that region (envs/goals.py: GRASP_UNREACHABLE)")
            if self.reachable_goals:
                raise ValueError(why + "; make the env with reachable_goals=False to draw it anyway")
            gymnasium.logger.warn(why)

    def choose_pose(self, rng: np.random.Generator, options: dict) -> tuple[float, float, float]:
        """(x, y, yaw) of the object on the table: ``options["object_pose"]`` or drawn."""
        if "object_pose" in options:
            try:
                pose = np.asarray(options["object_pose"], dtype=float).ravel()
            except (TypeError, ValueError):
                pose = np.zeros(0)
            if pose.shape != (3,) or not np.all(np.isfinite(pose)):
                raise ValueError(f"object_pose must be (x, y, yaw) finite, got {options['object_pose']!r}")
            check_placement(float(pose[0]), float(pose[1]), self.scene, what="object_pose")
            return float(pose[0]), float(pose[1]), float(pose[2])
        x = float(rng.uniform(*self.object_x))
        y = float(rng.uniform(*self.object_y))
        yaw = float(rng.uniform(-math.pi, math.pi))
        return x, y, yaw

    # The evaluation's plan ------------------------------------------------------------------------
    def usable_goals(self) -> list[Goal]:
        """The goals some category of the sampler carries where a gripper can reach them."""
        return [g for g in self.goals if any(can_draw(c, g.affordance, self.unreachable) for c in self.categories)]

    def plan(self, episodes: int, seed: int) -> list[EpisodePlan]:
        """``episodes`` evaluation episodes: the usable goals in a seeded random order, cycled,
        each on a random category that carries it reachably; episode ``i`` resets with
        ``seed + i``."""
        if episodes < 1:
            raise ValueError(f"episodes must be >= 1, got {episodes}")
        usable = self.usable_goals()
        if not usable:
            raise ValueError(
                f"no goal's affordance is carried by the env's categories {list(self.categories)}: "
                f"{[g.phrase for g in self.goals]}"
            )
        rng = np.random.default_rng(seed)
        order = list(rng.permutation(len(usable)))
        plans = []
        for i in range(episodes):
            goal = usable[order[i % len(usable)]]
            cats = [c for c in self.categories if can_draw(c, goal.affordance, self.unreachable)]
            plans.append(EpisodePlan(i, seed + i, goal, cats[int(rng.integers(len(cats)))]))
        return plans



def plan_options(plan: EpisodePlan) -> dict:
    """The reset options that make the env draw ``plan``'s goal on its category."""
    return {"goal": plan.goal.phrase, "affordance": plan.goal.affordance, "category": plan.category}
