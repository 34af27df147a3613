"""``openad-gym evaluate``: language-conditioned success rates of a policy on an openad-gym env.

Episodes cycle through the goal phrases (each with a category that carries the phrase's
affordance, drawn from the evaluation seed), so every phrase gets about ``episodes / n_goals``
episodes. Episode ``i`` resets with ``seed + i`` and the same goal and category under every
perception mode, so detector and oracle runs are paired. Results: see :mod:`report`.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import gymnasium as gym
import numpy as np
from tqdm import tqdm

from openad_gym.agents.envs import make_env
from openad_gym.agents.policies import make_policy, shipped_policy_dir
from openad_gym.agents.policy_io import read_meta, resolve_policy_dir
from openad_gym.agents.wrappers import RecoverEnvErrors
from openad_gym.agents.report import EpisodeRecord, format_table, summarize, write_report
from openad_gym.envs.goals import Goal, can_draw, resolve_goal_set, restrict_goals
from openad_gym.vocabulary import CATEGORIES

PERCEPTIONS = ("detector", "oracle")


@dataclass
class EvalSettings:
    """What one ``evaluate`` call does."""

    env_id: str
    policy: str = "default"
    goals: str | list[Goal] = "train"
    episodes: int = 100
    seed: int = 0
    perceptions: tuple[str, ...] = ("detector",)
    out: Path | None = None
    video: int = 0
    env_kwargs: dict[str, Any] = field(default_factory=dict)
    progress_bar: bool = True


@dataclass
class EpisodePlan:
    """Which goal and category episode ``index`` uses, and its reset seed."""

    index: int
    seed: int
    goal: Goal
    category: str


def load_goals(goals: str | list[Goal]) -> list[Goal]:
    """The goal list of ``--goals``: ``train``, ``synonyms``, ``all``, a goal file, or a list."""
    if isinstance(goals, str) and goals not in ("train", "synonyms", "all"):
        path = Path(goals)
        if not path.exists():
            raise FileNotFoundError(f"goal file not found: {goals} (or use train, synonyms, all)")
        from openad_gym.envs.goals import load_goal_file

        return load_goal_file(path)
    return resolve_goal_set(goals)


def env_categories(env: gym.Env) -> tuple[str, ...]:
    """The categories the env draws objects from (all categories if it does not say)."""
    u = env.unwrapped
    cats = getattr(getattr(u, "cfg", None), "categories", None) or getattr(u, "categories", None)
    return tuple(cats) if cats else CATEGORIES


def env_task_affordances(env: gym.Env) -> tuple[str, ...] | None:
    """The affordances the env's task can be scored on (``None``: all of them)."""
    return getattr(env.unwrapped, "task_affordances", None)


def plan_episodes(goals: list[Goal], categories: tuple[str, ...], episodes: int, seed: int,
                  task_affordances: tuple[str, ...] | None = None) -> list[EpisodePlan]:
    """Cycle through the goals the task can draw; a random category that carries each reachably.

    Goals of affordances outside ``task_affordances``, or carried by no category where a gripper
    can reach them (envs/goals.py ``UNREACHABLE``), are left out of the plan.
    """
    if episodes < 1:
        raise ValueError(f"episodes must be >= 1, got {episodes}")
    goals = restrict_goals(goals, task_affordances, "this env")
    usable = [g for g in goals if any(can_draw(c, g.affordance) for c in categories)]
    if not usable:
        raise ValueError(
            f"no goal's affordance is carried by the env's categories {list(categories)}: "
            f"{[g.phrase for g in goals]}"
        )
    rng = np.random.default_rng(seed)
    order = list(rng.permutation(len(usable)))
    plans = []
    for i in range(episodes):
        goal = usable[order[i % len(usable)]]
        cats = [c for c in categories if can_draw(c, goal.affordance)]
        plans.append(EpisodePlan(i, seed + i, goal, cats[int(rng.integers(len(cats)))]))
    return plans


def run_episode(env: gym.Env, policy: Any, plan: EpisodePlan, perception: str,
                on_frame: Callable[[np.ndarray, dict[str, Any]], None] | None = None) -> EpisodeRecord:
    """Run one planned episode to termination or truncation; ``on_frame`` gets rendered frames."""
    options = {"goal": plan.goal.phrase, "affordance": plan.goal.affordance, "category": plan.category}
    obs, info = env.reset(seed=plan.seed, options=options)
    policy.reset(env, obs, info)
    if on_frame is not None:
        on_frame(env.render(), info)
    total, length, success = 0.0, 0, False
    while True:
        obs, reward, terminated, truncated, info = env.step(policy.act(obs))
        total += float(reward)
        length += 1
        success = success or bool(info.get("is_success", False))
        if on_frame is not None:
            on_frame(env.render(), info)
        if terminated or truncated:
            break
    return EpisodeRecord(
        episode=plan.index, seed=plan.seed, policy=policy.name, perception=perception,
        goal=str(info.get("goal", plan.goal.phrase)), affordance=str(info.get("affordance", plan.goal.affordance)),
        seen=bool(info.get("goal_seen", plan.goal.seen)), category=str(info.get("category", plan.category)),
        success=success, length=length, ret=total, failure=str(info.get("failure") or ""),
    )


@dataclass
class EvalResult:
    """Every episode, the grouped statistics, and where the files went."""

    records: list[EpisodeRecord]
    table: str
    paths: dict[str, Path]
    wall_s: float


def evaluate(s: EvalSettings, policy_factory: Callable[[gym.Env], Any] | None = None) -> EvalResult:
    """Evaluate ``s.policy`` under each perception mode in ``s.perceptions``; write the report."""
    for p in s.perceptions:
        if p not in PERCEPTIONS:
            raise ValueError(f"unknown perception {p!r}; use one or more of {', '.join(PERCEPTIONS)}")
    if s.video > 0 and s.out is None:
        raise ValueError("--video needs --out (the folder the recordings go to)")
    goals = load_goals(s.goals)
    start = time.time()
    records: list[EpisodeRecord] = []
    frames_dir = Path(s.out) / "videos" if (s.out is not None and s.video > 0) else None
    trained_kwargs = policy_env_kwargs(s.policy, s.env_id) if policy_factory is None else {}
    for perception in s.perceptions:
        kwargs = {**trained_kwargs, **s.env_kwargs, "perception": perception}
        if s.video > 0:
            kwargs["render_mode"] = "rgb_array"
        # an env error ends that episode as a failure (info["failure"] says "env_error: ...")
        env = RecoverEnvErrors(make_env(s.env_id, kwargs))
        try:
            policy = policy_factory(env) if policy_factory else make_policy(s.policy, env, s.env_id, s.seed)
            plans = plan_episodes(goals, env_categories(env), s.episodes, s.seed, env_task_affordances(env))
            bar = tqdm(plans, desc=f"{s.env_id} {policy.name[:30]} / {perception}", disable=not s.progress_bar)
            for plan in bar:
                recorder = None
                if frames_dir is not None and plan.index < s.video:
                    from openad_gym.agents.video import EpisodeRecorder

                    recorder = EpisodeRecorder()
                rec = run_episode(env, policy, plan, perception, recorder.add if recorder else None)
                records.append(rec)
                if recorder is not None:
                    recorder.save(frames_dir / f"{perception}_ep{plan.index:03d}_{_slug(plan.goal.phrase)}",
                                  title=f"{plan.goal.phrase} / {plan.category} / "
                                        f"{'success' if rec.success else 'fail'}")
                bar.set_postfix(success=f"{np.mean([r.success for r in records if r.perception == perception]):.2f}")
        finally:
            env.close()
    wall = time.time() - start
    rows = summarize(records)
    table = format_table(rows)
    paths: dict[str, Path] = {}
    if s.out is not None:
        meta = {"env_id": s.env_id, "policy": s.policy, "goals": s.goals if isinstance(s.goals, str) else "list",
                "episodes": s.episodes, "seed": s.seed, "perceptions": list(s.perceptions),
                "env_kwargs": s.env_kwargs, "wall_s": wall}
        paths = write_report(records, s.out, meta)
    return EvalResult(records, table, paths, wall)


def policy_env_kwargs(spec: str, env_id: str) -> dict[str, Any]:
    """The env keywords a trained policy was made with (its ``policy.json``), minus perception;
    for the scripted baseline, the control mode it plans for (a yaw-enabled one for Grasp).

    Evaluating under the same ``obs_mode`` / ``control_mode`` / ``reward_mode`` is what makes the
    policy's observation space match; perception is the evaluator's choice.
    """
    if spec == "scripted":
        from openad_gym.agents.scripted import scripted_env_kwargs

        return scripted_env_kwargs(env_id)
    if spec == "random":
        return {}
    path = shipped_policy_dir(env_id) if spec == "default" else Path(spec)
    try:
        meta = read_meta(resolve_policy_dir(path))
    except FileNotFoundError:
        return {}  # make_policy reports the missing policy with the full message
    kwargs = dict(meta.get("env_kwargs", {}))
    kwargs.pop("perception", None)
    return kwargs


def _slug(text: str) -> str:
    return "".join(c if c.isalnum() else "_" for c in text)[:24]
