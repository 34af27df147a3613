"""Benchmark the OpenAD envs: env steps per second (random actions) per obs_mode, and reset cost.

    MUJOCO_GL=egl python bench/bench_env.py [--perception oracle|detector] [--checkpoint C] [--steps 2000]

Prints, for each obs_mode: steps/s between resets, steps/s counting resets in 100-step
episodes, and the mean / 95th percentile reset time. Single process, no rendering. The
``cpu_*`` rates divide by the process's CPU time instead of wall time: on a shared, oversubscribed
machine they estimate what an idle core gives.
"""

from __future__ import annotations

import argparse
import json
import time

import gymnasium as gym
import numpy as np
import torch
from tqdm import tqdm

import openad_gym  # noqa: F401  (registers the envs)


def bench(env_id: str, obs_mode: str, perception: str, steps: int, resets: int, seed: int,
          checkpoint: str = "default") -> dict:
    extra = {"checkpoint": checkpoint} if perception == "detector" else {}
    env = gym.make(env_id, obs_mode=obs_mode, perception=perception, disable_env_checker=True, **extra)
    base = env.unwrapped  # steps between resets: no TimeLimit truncation
    rng = np.random.default_rng(seed)
    env.reset(seed=seed)
    reset_ms = []
    for i in tqdm(range(resets), desc=f"{obs_mode} resets", leave=False):
        t = time.perf_counter()
        base.reset(seed=seed + 1 + i)
        reset_ms.append((time.perf_counter() - t) * 1e3)
    actions = rng.uniform(-1, 1, (steps,) + base.action_space.shape).astype(np.float32)
    t, c = time.perf_counter(), time.process_time()
    for a in tqdm(actions, desc=f"{obs_mode} steps", leave=False):
        _, _, terminated, truncated, _ = base.step(a)
        if terminated or truncated:
            base.reset()
    between = steps / (time.perf_counter() - t)
    between_cpu = steps / (time.process_time() - c)
    # counting resets: 100-step episodes (a reset every 100 steps, as with the Touch time limit)
    t, c = time.perf_counter(), time.process_time()
    n = 0
    for i in range(steps // 100):
        base.reset(seed=seed + 1000 + i)
        for a in actions[i * 100:(i + 1) * 100]:
            base.step(a)
            n += 1
    with_resets = n / (time.perf_counter() - t)
    with_resets_cpu = n / (time.process_time() - c)
    env.close()
    return {"env": env_id, "obs_mode": obs_mode, "perception": perception, "steps_per_s": round(between, 1),
            "steps_per_s_with_resets": round(with_resets, 1),
            "cpu_steps_per_s": round(between_cpu, 1), "cpu_steps_per_s_with_resets": round(with_resets_cpu, 1),
            "reset_ms_mean": round(float(np.mean(reset_ms)), 1),
            "reset_ms_p95": round(float(np.percentile(reset_ms, 95)), 1)}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--env", default="OpenADTouch-v0")
    p.add_argument("--perception", default="oracle", choices=("oracle", "detector"))
    p.add_argument("--checkpoint", default="default", help="detector checkpoint (with --perception detector)")
    p.add_argument("--obs-modes", default="state,depth,pointcloud")
    p.add_argument("--steps", type=int, default=2000)
    p.add_argument("--resets", type=int, default=30)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--threads", type=int, default=2)
    args = p.parse_args()
    torch.set_num_threads(args.threads)
    rows = [bench(args.env, m, args.perception, args.steps, args.resets, args.seed, args.checkpoint)
            for m in args.obs_modes.split(",")]
    for r in rows:
        print(json.dumps(r))


if __name__ == "__main__":
    main()
