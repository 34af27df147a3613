"""Why Touch episodes fail: each failed episode of a policy sorted into one of three kinds.

    .venv/bin/python bench/touch_failures.py --policy default [--episodes 100] [--seed 5000]
        [--perception detector] [--out bench/results/touch_failures.jsonl]

The episodes are ``openad-gym evaluate``'s own plan (goals cycled, a category carrying each, the
env keywords of the policy's ``policy.json``), so the successes match its report on the same
seeds. A failed episode is

- ``blocked``: a finger touched the object outside the goal region in at least 10 steps (it
  pressed on a part in the way: a shoulder over a body, a rim over an inside, a crown over a brim);
- ``hovering``: not blocked, and a fingertip came within 3 cm of the true region (it stalled or
  dithered short of it);
- ``far``: neither.

One JSON line per policy is appended to ``--out`` (every failed episode listed with its seed,
category, goal, kind, closest fingertip distance in mm and steps in contact).
"""

from __future__ import annotations

import argparse
import json
import os
from collections import Counter
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")

import gymnasium as gym  # noqa: E402
from tqdm import tqdm  # noqa: E402

import openad_gym  # noqa: E402, F401
from openad_gym.agents.evaluate import (  # noqa: E402
    env_categories,
    env_task_affordances,
    env_unreachable,
    load_goals,
    plan_episodes,
    policy_env_kwargs,
    run_episode,
)
from openad_gym.agents.policies import make_policy  # noqa: E402

ENV = "OpenADTouch-v0"
BLOCKED_STEPS = 10
"""Steps with a finger on the object (outside the region: the episode failed) that make it ``blocked``."""
HOVER_DISTANCE = 0.03
"""m: a failed, unblocked episode whose fingertip came this close to the true region is ``hovering``."""


def failure_kind(contact_steps: int, closest: float) -> str:
    """The kind of a failed episode from its steps in contact and its closest fingertip distance (m)."""
    if contact_steps >= BLOCKED_STEPS:
        return "blocked"
    return "hovering" if closest < HOVER_DISTANCE else "far"


def classify(policy: str, episodes: int, seed: int, perception: str, goals: str = "train") -> dict:
    """Run ``policy`` on the evaluator's plan and sort its failed episodes (see the module doc)."""
    kwargs = {**policy_env_kwargs(policy, ENV), "perception": perception}
    env = gym.make(ENV, **kwargs)
    actor = make_policy(policy, env, ENV)
    plans = plan_episodes(load_goals(goals), env_categories(env), episodes, seed, env_task_affordances(env),
                          env_unreachable(env))
    kinds: Counter[str] = Counter()
    failed, successes = [], 0
    for plan in tqdm(plans, desc=f"{policy} / {perception}"):
        seen = {"contact_steps": 0, "closest": float("inf")}

        def track(info: dict) -> None:
            seen["contact_steps"] += info["contacts"]["count"] > 0
            seen["closest"] = min(seen["closest"], float(info["distance"]))

        rec = run_episode(env, actor, plan, perception, on_info=track)
        if rec.success:
            successes += 1
            continue
        kind = failure_kind(seen["contact_steps"], seen["closest"])
        kinds[kind] += 1
        failed.append({"seed": plan.seed, "category": rec.category, "goal": rec.goal, "kind": kind,
                       "closest_mm": round(1000 * seen["closest"], 1), "contact_steps": seen["contact_steps"]})
    env.close()
    return {"policy": policy, "env_kwargs": kwargs, "episodes": len(plans), "seed": seed, "goals": goals,
            "successes": successes, "failures": dict(kinds), "failed": failed}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--policy", action="append", required=True, help="policy folder or default (repeatable)")
    ap.add_argument("--episodes", type=int, default=100)
    ap.add_argument("--seed", type=int, default=5000)
    ap.add_argument("--perception", default="detector", choices=("detector", "oracle"))
    ap.add_argument("--out", type=Path, default=Path("bench/results/touch_failures.jsonl"))
    a = ap.parse_args()
    a.out.parent.mkdir(parents=True, exist_ok=True)
    for policy in a.policy:
        row = classify(policy, a.episodes, a.seed, a.perception)
        print(f"{policy}: {row['successes']}/{row['episodes']} touched; failed: {row['failures']}")
        with a.out.open("a") as f:
            f.write(json.dumps(row) + "\n")


if __name__ == "__main__":
    main()
