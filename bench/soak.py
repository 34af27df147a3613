"""Soak test: many random-action steps over both envs, both perceptions, two obs modes, all categories.

    OMP_NUM_THREADS=1 python bench/soak.py --steps 60000 --out bench/results/soak_60k.json

The configurations (OpenADTouch-v0 / OpenADGrasp-v0 x detector / oracle x state / pointcloud, all
23 categories, the "all" goal set) take turns an episode at a time, so every one of them runs
throughout. Every other keyword is the env's registered default (``envs/registration.py:
ENV_DEFAULTS``: Grasp runs its grasp primitive, with the grasp proposal in the obs); the detector
is the shipped checkpoint. Prints steps, episodes, exceptions, NaN counts, observations outside
the space, reset time percentiles and the resident memory (RSS) growth after the warm-up
(``--warmup`` steps). The JSON output (``--out``) also records the command, the commit, the
package versions and the checkpoint's SHA-256. Targets (issue 13): 0 exceptions, RSS growth
< 20 MB after the first 10k steps.
"""

from __future__ import annotations

import argparse
import gc
import itertools
import os
import time
import traceback

import gymnasium as gym
import numpy as np
from tqdm import tqdm

import openad_gym  # noqa: F401  (registers the envs)
from openad_gym.atomic import write_json
from openad_gym.vocabulary import CATEGORIES

CONFIGS: tuple[tuple[str, str, str], ...] = tuple(itertools.product(
    ("OpenADTouch-v0", "OpenADGrasp-v0"), ("detector", "oracle"), ("state", "pointcloud")))


def provenance() -> dict:
    """What the numbers were measured on (``openad_gym.provenance``)."""
    from openad_gym.provenance import provenance as measured_on

    return measured_on()


def rss_mb() -> float:
    """This process's resident set size in MB (Linux ``/proc``)."""
    with open("/proc/self/statm") as f:
        pages = int(f.read().split()[1])
    return pages * os.sysconf("SC_PAGE_SIZE") / 2**20


def _finite(obs: dict) -> bool:
    return all(np.all(np.isfinite(v)) for v in obs.values())


def soak(steps: int, warmup: int = 10_000, seed: int = 0, configs=CONFIGS, progress: bool = True) -> dict:
    """Run ``steps`` random-action steps over ``configs``; returns the counts and memory figures."""
    envs = [gym.make(env_id, perception=perception, obs_mode=obs_mode, categories=CATEGORIES, goal_set="all")
            for env_id, perception, obs_mode in configs]
    rng = np.random.default_rng(seed)
    counts = {"steps": 0, "episodes": 0, "exceptions": 0, "nan_obs": 0, "nan_reward": 0, "outside_space": 0,
              "failed_resets": 0, "successes": 0, "grasp_attempts": 0}
    errors: list[str] = []
    reset_ms: list[float] = []
    rss_at_warmup = None
    rss_trace: list[tuple[int, float]] = []
    bar = tqdm(total=steps, desc="soak", disable=not progress, mininterval=2.0)
    episode_seed = seed
    t0 = time.perf_counter()
    while counts["steps"] < steps:
        env = envs[counts["episodes"] % len(envs)]
        episode_seed += 1
        t = time.perf_counter()
        try:
            obs, _ = env.reset(seed=episode_seed)
        except Exception:  # noqa: BLE001  (counting them is the point)
            counts["failed_resets"] += 1
            errors.append(traceback.format_exc(limit=3))
            continue
        reset_ms.append((time.perf_counter() - t) * 1e3)
        counts["episodes"] += 1
        done, info = False, {}
        while not done and counts["steps"] < steps:
            try:
                action = rng.uniform(-1, 1, env.action_space.shape).astype(np.float32)
                obs, reward, terminated, truncated, info = env.step(action)
            except Exception:  # noqa: BLE001
                counts["exceptions"] += 1
                errors.append(traceback.format_exc(limit=3))
                break
            counts["steps"] += 1
            bar.update(1)
            counts["nan_obs"] += int(not _finite(obs))
            counts["nan_reward"] += int(not np.isfinite(reward))
            counts["outside_space"] += int(not env.observation_space.contains(obs))
            counts["successes"] += int(bool(info.get("is_success")))
            done = terminated or truncated
            if counts["steps"] == warmup:
                gc.collect()
                rss_at_warmup = rss_mb()
            if counts["steps"] % 5_000 == 0:
                rss_trace.append((counts["steps"], round(rss_mb(), 1)))
        counts["grasp_attempts"] += int(info.get("grasp_attempts", 0))  # the primitive's closes (Grasp)
    bar.close()
    gc.collect()
    rss_end = rss_mb()
    control_modes = [env.unwrapped.cfg.control_mode for env in envs]  # what ran (the registered defaults)
    for env in envs:
        env.close()
    q = np.percentile(reset_ms, [50, 90, 99]) if reset_ms else [float("nan")] * 3
    return {
        **counts,
        "configs": [list(c) for c in configs],
        "env_kwargs": {"categories": "all 23", "goal_set": "all"},
        "registered_defaults": {env_id: dict(gym.spec(env_id).kwargs) for env_id in sorted({c[0] for c in configs})},
        "control_modes": {env_id: mode for env_id, mode in zip((c[0] for c in configs), control_modes)},
        "wall_s": round(time.perf_counter() - t0, 1),
        "reset_ms": {"p50": round(float(q[0]), 1), "p90": round(float(q[1]), 1), "p99": round(float(q[2]), 1)},
        "warmup_steps": warmup,
        "rss_mb_after_warmup": None if rss_at_warmup is None else round(rss_at_warmup, 1),
        "rss_mb_end": round(rss_end, 1),
        "rss_growth_mb": None if rss_at_warmup is None else round(rss_end - rss_at_warmup, 1),
        "rss_trace": rss_trace,
        "errors": errors[:10],
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--steps", type=int, default=250_000)
    parser.add_argument("--warmup", type=int, default=10_000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", default=None, help="also write the result as JSON here")
    args = parser.parse_args()
    if args.steps < 1 or args.warmup < 0:
        parser.error(f"--steps must be >= 1 and --warmup >= 0, got {args.steps} / {args.warmup}")
    meta = provenance()
    result = soak(args.steps, args.warmup, args.seed)
    for key in ("steps", "episodes", "exceptions", "failed_resets", "nan_obs", "nan_reward", "outside_space",
                "successes", "grasp_attempts", "wall_s"):
        print(f"{key:>16}: {result[key]}")
    print(f"{'reset ms':>16}: p50 {result['reset_ms']['p50']}  p90 {result['reset_ms']['p90']}  "
          f"p99 {result['reset_ms']['p99']}")
    print(f"{'RSS MB':>16}: {result['rss_mb_after_warmup']} after {args.warmup} steps -> {result['rss_mb_end']} "
          f"(growth {result['rss_growth_mb']})")
    for err in result["errors"][:3]:
        print(err)
    if args.out:
        write_json(args.out, {**meta, **result})


if __name__ == "__main__":
    main()
