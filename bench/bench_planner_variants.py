"""Scripted Grasp planner variants on validation episodes (success rates, not speed).

    .venv/bin/python bench/bench_planner_variants.py [--episodes 200] [--seed 5000] [--perception oracle]
        [--variants shallow6,above6] [--out bench/results/planner_variants.jsonl]

Each variant is a :class:`~openad_gym.agents.scripted.ScriptedConfig` (the grasp heights tried
below a part's top, the width preference, the lift speed) run by ``openad-gym evaluate``'s own
loop under ``control_mode="pd_ee_delta_pos_yaw"`` on the same planned episodes (validation seeds
5000+, off the reported 1000+ / 2000+). One JSON line per variant is appended to ``--out``.
The results file also holds the ``before`` variant (rank the part nearest 3 cm wide first, not the
narrowest: oracle 73.5% against 75.0%); its ``snug_width`` option was removed after commit 464de59.
"""

from __future__ import annotations

import argparse
import json
import os
import time
from collections import Counter
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")

from openad_gym.agents.evaluate import EvalSettings, evaluate  # noqa: E402
from openad_gym.agents.scripted import ScriptedConfig  # noqa: E402
from openad_gym.agents.scripted_grasp import ScriptedGraspPolicy  # noqa: E402

ENV = "OpenADGrasp-v0"
VARIANTS: dict[str, dict] = {
    "narrowest": {"grasp_depths": (0.012, 0.024)},
    "shallow8": {"grasp_depths": (0.008, 0.012, 0.024)},
    "shallow6": {"grasp_depths": (0.006, 0.012, 0.024)},  # before the above-the-top height
    "shallow8_mid18": {"grasp_depths": (0.008, 0.012, 0.018, 0.024)},
    "above6": {"grasp_depths": (-0.006, 0.006, 0.012, 0.024)},  # the planner now (defaults)
    "above10": {"grasp_depths": (-0.010, 0.006, 0.012, 0.024)},
    "above2": {"grasp_depths": (-0.002, 0.006, 0.012, 0.024)},
    "narrowest_slow_lift": {"grasp_depths": (0.012, 0.024), "lift_speed": 0.25},
}


def run(name: str, episodes: int, seed: int, perception: str) -> dict:
    settings = VARIANTS[name]
    result = evaluate(EvalSettings(env_id=ENV, policy="scripted", goals="train", episodes=episodes, seed=seed,
                                   perceptions=(perception,), env_kwargs={"control_mode": "pd_ee_delta_pos_yaw"},
                                   progress_bar=True),
                      policy_factory=lambda env: ScriptedGraspPolicy(ScriptedConfig(**settings)))
    ok = sum(r.success for r in result.records)
    fails = Counter(f"{r.goal}/{r.category}" for r in result.records if not r.success)
    return {"variant": name, "settings": {k: list(v) if isinstance(v, tuple) else v for k, v in settings.items()},
            "perception": perception, "episodes": episodes, "seed": seed, "successes": ok, "rate": ok / episodes,
            "failures": dict(fails.most_common()), "wall_s": result.wall_s,
            "when": time.strftime("%Y-%m-%d")}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--episodes", type=int, default=200)
    ap.add_argument("--seed", type=int, default=5000)
    ap.add_argument("--perception", default="oracle", choices=("oracle", "detector"))
    ap.add_argument("--variants", default=",".join(VARIANTS), help=f"comma-separated: {', '.join(VARIANTS)}")
    ap.add_argument("--out", type=Path, default=Path("bench/results/planner_variants.jsonl"))
    args = ap.parse_args()
    names = [v for v in args.variants.split(",") if v]
    unknown = [v for v in names if v not in VARIANTS]
    if unknown:
        raise SystemExit(f"unknown variant(s) {unknown}; choose from {', '.join(VARIANTS)}")
    rows = []
    for name in names:
        row = run(name, args.episodes, args.seed, args.perception)
        rows.append(row)
        with args.out.open("a") as f:
            f.write(json.dumps(row) + "\n")
    base = rows[0]
    print(f"{'variant':22s} {'success':>9s} {'vs ' + base['variant']:>14s}")
    for row in rows:
        print(f"{row['variant']:22s} {row['rate']:9.1%} {row['successes'] - base['successes']:+14d} episodes")


if __name__ == "__main__":
    main()
