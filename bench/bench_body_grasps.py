"""Body grasps (``wrap_grasp``) of the scripted planner, per category (success rates, not speed).

    .venv/bin/python bench/bench_body_grasps.py [--episodes 12] [--seed 3000] [--perception oracle]
        [--categories Bottle,Vase,Mug] [--env-kwargs JSON] [--label NAME] [--out bench/results/body_grasps.jsonl]

Each episode: ``gymnasium.make("OpenADGrasp-v0")`` (its defaults: the grasp primitive, top-down or
horizontal grasps; ``--env-kwargs`` on top) with the one goal ``wrap_grasp``, reset with seed ``seed + i`` on the category,
and the scripted planner from there. It records whether the planner chose a horizontal grasp,
the plan's width, height and feasibility, and the outcome; one JSON line per category is
appended to ``--out`` with the commit and versions (openad_gym/provenance.py).
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")

import gymnasium as gym  # noqa: E402

import openad_gym  # noqa: E402,F401
from openad_gym.agents.scripted_grasp import ScriptedGraspPolicy  # noqa: E402
from openad_gym.provenance import provenance  # noqa: E402

ENV = "OpenADGrasp-v0"


def run(category: str, episodes: int, seed: int, perception: str, env_kwargs: dict) -> dict:
    """The planner on ``episodes`` body goals of ``category``; per-episode rows and the total."""
    env = gym.make(ENV, **{**env_kwargs, "perception": perception, "goal_set": [("wrap_grasp", "wrap_grasp")]})
    rows = []
    for i in range(episodes):
        obs, info = env.reset(seed=seed + i, options={"category": category})
        policy = ScriptedGraspPolicy()
        policy.reset(env, obs, info)
        plan = policy.plan.chosen
        steps, done = 0, False
        while not done:
            obs, _, term, trunc, info = env.step(policy.act(obs))
            done, steps = term or trunc, steps + 1
        rows.append({"seed": seed + i, "success": bool(info["is_success"]), "steps": steps,
                     "horizontal": bool(plan.side), "feasible": bool(plan.feasible),
                     "width_mm": round(1000 * float(plan.width), 1), "height_mm": round(1000 * float(plan.centre[2]), 1),
                     "attempts": int(info["grasp_attempts"])})
    env.close()
    return {"category": category, "episodes": episodes, "successes": sum(r["success"] for r in rows),
            "horizontal": sum(r["horizontal"] for r in rows), "rows": rows}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--episodes", type=int, default=12)
    ap.add_argument("--seed", type=int, default=3000)
    ap.add_argument("--perception", default="oracle", choices=("oracle", "detector"))
    ap.add_argument("--categories", default="Bottle,Vase,Mug")
    ap.add_argument("--env-kwargs", type=json.loads, default={}, help="JSON object of gymnasium.make keywords")
    ap.add_argument("--label", default="", help="what this run measures (a variant's name)")
    ap.add_argument("--out", type=Path, default=Path("bench/results/body_grasps.jsonl"))
    args = ap.parse_args()
    prov = provenance()
    for category in [c.strip() for c in args.categories.split(",") if c.strip()]:
        start = time.time()
        result = run(category, args.episodes, args.seed, args.perception, args.env_kwargs)
        line = {"label": args.label, "perception": args.perception, "seed": args.seed, "env_kwargs": args.env_kwargs,
                **result,
                "wall_s": round(time.time() - start, 1), "provenance": prov}
        print(f"{category}: {result['successes']}/{result['episodes']} grasped "
              f"({result['horizontal']} planned horizontal)", flush=True)
        args.out.parent.mkdir(parents=True, exist_ok=True)
        with args.out.open("a") as f:
            f.write(json.dumps(line) + "\n")


if __name__ == "__main__":
    main()
