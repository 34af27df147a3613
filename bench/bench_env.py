"""Benchmark the OpenAD envs against gymnasium-robotics' FetchPickAndPlace-v4, measured in one run.

    MUJOCO_GL=egl python bench/bench_env.py [--perception oracle|detector] [--checkpoint C] [--steps 2000]
        [--fetch-python .venv-fetch/bin/python | --no-fetch] [--rounds 1]

Prints, for each obs_mode: steps/s between resets, steps/s counting resets in 100-step
episodes, and the mean / median / 95th percentile reset time. Single process, one thread, no
rendering, random actions, resets not counted in ``steps_per_s``. The ``cpu_*`` rates divide by the
process's CPU time instead of wall time: on a shared, oversubscribed machine they estimate what an
idle core gives.

Fetch is timed the same way (``unwrapped`` env, same action count, same 100-step episodes) back
to back with the OpenAD runs, and each OpenAD figure is printed as a ratio to Fetch's
(``x_fetch``: OpenAD steps/s over Fetch steps/s, so > 1 means faster than Fetch). gymnasium-robotics
needs mujoco < 3.12, so it lives in its own venv and runs as a subprocess::

    python3.11 -m venv .venv-fetch && .venv-fetch/bin/pip install -q "mujoco<3.12" gymnasium-robotics
    # measured with: gymnasium-robotics==1.4.2 gymnasium==1.4.0 mujoco==3.11.0 numpy==2.4.6 (Python 3.11)

``--fetch-python`` defaults to ``.venv-fetch/bin/python`` at the repository root when it exists;
otherwise gymnasium_robotics is imported in this process if it can be, else Fetch is skipped
with a message. With ``--rounds N`` every round times Fetch and then each obs mode, and the
medians over rounds are printed (and the ratios are taken between medians).

Targets (issue #12): state >= 2.5x Fetch; depth and pointcloud >= 1.5x Fetch; with the detector,
a reset <= 40 ms median.

``--objects LIBRARY`` times resets with mesh objects from an object library against procedural
objects of the same categories instead, and prints ``x_procedural`` (mesh median over procedural
median). Target (issue 26): <= 2 with a cached mesh object.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")

import gymnasium as gym  # noqa: E402
import numpy as np  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
DEFAULT_FETCH_PYTHON = REPO / ".venv-fetch" / "bin" / "python"
FETCH_ENV = "FetchPickAndPlace-v4"
RATE_KEYS = ("steps_per_s", "steps_per_s_with_resets", "cpu_steps_per_s", "cpu_steps_per_s_with_resets")
RESET_KEYS = ("reset_ms_mean", "reset_ms_median", "reset_ms_p95")


def _time_env(base, steps: int, resets: int, seed: int, label: str = "", progress: bool = False) -> dict:
    """Time ``base`` (an unwrapped env, already reset once): resets, steps between resets, 100-step episodes.

    Shared, verbatim, by the OpenAD runs and the Fetch subprocess (see ``_FETCH_SNIPPET``)."""
    if progress:
        from tqdm import tqdm
    else:
        def tqdm(x, **_):
            return x
    rng = np.random.default_rng(seed)
    reset_ms = []
    for i in tqdm(range(resets), desc=f"{label} resets", leave=False):
        t = time.perf_counter()
        base.reset(seed=seed + 1 + i)
        reset_ms.append((time.perf_counter() - t) * 1e3)
    low, high = base.action_space.low, base.action_space.high
    actions = rng.uniform(low, high, (steps,) + base.action_space.shape).astype(base.action_space.dtype)
    base.reset(seed=seed)
    t, c = time.perf_counter(), time.process_time()
    for a in tqdm(actions, desc=f"{label} steps", leave=False):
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
            _, _, terminated, truncated, _ = base.step(a)
            n += 1
            if terminated or truncated:
                base.reset()
    with_resets = n / (time.perf_counter() - t)
    with_resets_cpu = n / (time.process_time() - c)
    return {"steps_per_s": round(between, 1), "steps_per_s_with_resets": round(with_resets, 1),
            "cpu_steps_per_s": round(between_cpu, 1), "cpu_steps_per_s_with_resets": round(with_resets_cpu, 1),
            "reset_ms_mean": round(float(np.mean(reset_ms)), 2),
            "reset_ms_median": round(float(np.median(reset_ms)), 2),
            "reset_ms_p95": round(float(np.percentile(reset_ms, 95)), 2)}


def bench(env_id: str, obs_mode: str, perception: str, steps: int, resets: int, seed: int,
          checkpoint: str = "default", progress: bool = True) -> dict:
    import openad_gym  # noqa: F401  (registers the envs)

    extra = {"checkpoint": checkpoint} if perception == "detector" else {}
    env = gym.make(env_id, obs_mode=obs_mode, perception=perception, disable_env_checker=True, **extra)
    base = env.unwrapped  # steps between resets: no TimeLimit truncation
    base.reset(seed=seed)
    row = _time_env(base, steps, resets, seed, obs_mode, progress)
    env.close()
    return {"env": env_id, "obs_mode": obs_mode, "perception": perception, **row}


# Run by the Fetch interpreter: `python -c _FETCH_SNIPPET '{"steps": ..., ...}'`, prints one JSON row.
_FETCH_SNIPPET = """
import json, os, sys, time, warnings
warnings.filterwarnings("ignore")
import numpy as np
import gymnasium as gym
import gymnasium_robotics
gym.register_envs(gymnasium_robotics)
args = json.loads(sys.argv[1])
exec(args["timer"])
env = gym.make(args["env"], disable_env_checker=True)
base = env.unwrapped
base.reset(seed=args["seed"])
row = _time_env(base, args["steps"], args["resets"], args["seed"])
import mujoco
row = {"env": args["env"], "obs_mode": "fetch", "perception": "-", **row,
       "versions": {"gymnasium_robotics": gymnasium_robotics.__version__, "gymnasium": gym.__version__,
                    "mujoco": mujoco.__version__, "numpy": np.__version__}}
env.close()
print("FETCH_ROW " + json.dumps(row))
"""


def _timer_source() -> str:
    import inspect
    return inspect.getsource(_time_env)


def bench_fetch(fetch_python: str | None, steps: int, resets: int, seed: int) -> dict | None:
    """Time FetchPickAndPlace-v4 in ``fetch_python`` (a subprocess, one thread) or in-process; None if unavailable."""
    args = {"env": FETCH_ENV, "steps": steps, "resets": resets, "seed": seed, "timer": _timer_source()}
    if fetch_python:
        env = {**os.environ, "OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
        env.pop("PYTHONPATH", None)
        # cwd outside the repository so its packages (envs/, openad_gym/) cannot shadow anything
        proc = subprocess.run([fetch_python, "-c", _FETCH_SNIPPET, json.dumps(args)], capture_output=True,
                              text=True, env=env, cwd="/", timeout=3600)
        rows = [ln for ln in proc.stdout.splitlines() if ln.startswith("FETCH_ROW ")]
        if proc.returncode != 0 or not rows:
            tail = (proc.stderr or proc.stdout).strip().splitlines()[-3:]
            print(f"# Fetch skipped: {fetch_python} failed (rc={proc.returncode}): {' | '.join(tail)}", file=sys.stderr)
            return None
        return json.loads(rows[-1][len("FETCH_ROW "):])
    try:
        import gymnasium_robotics
    except ImportError as err:
        print(f"# Fetch skipped: no --fetch-python interpreter ({DEFAULT_FETCH_PYTHON} does not exist) and "
              f"gymnasium_robotics does not import here ({err}); create it with: python3.11 -m venv .venv-fetch "
              '&& .venv-fetch/bin/pip install -q "mujoco<3.12" gymnasium-robotics', file=sys.stderr)
        return None
    gym.register_envs(gymnasium_robotics)
    env = gym.make(FETCH_ENV, disable_env_checker=True)
    env.unwrapped.reset(seed=seed)
    row = _time_env(env.unwrapped, steps, resets, seed)
    env.close()
    return {"env": FETCH_ENV, "obs_mode": "fetch", "perception": "-", **row}


def bench_objects(env_id: str, library: str, resets: int, seed: int, progress: bool = True) -> dict:
    """Reset times with mesh objects drawn from ``library`` against procedural ones of the same
    categories (perception oracle, obs_mode state), interleaved in rounds of ten so both see the
    same machine load. Every library object is drawn once first, so each reset is one "with a
    cached mesh object" (its convex pieces on disk, its labels' k-d tree built)."""
    import openad_gym  # noqa: F401  (registers the envs)
    from openad_gym.objects.library import ObjectLibrary
    from openad_gym.vocabulary import TABLETOP_CATEGORIES

    lib = ObjectLibrary(library)
    cats = tuple(c for c in lib.categories if c in TABLETOP_CATEGORIES) or lib.categories
    envs = {"procedural": gym.make(env_id, perception="oracle", obs_mode="state", categories=cats,
                                   disable_env_checker=True).unwrapped,
            "mesh": gym.make(env_id, perception="oracle", obs_mode="state", categories=cats, objects=library,
                             disable_env_checker=True).unwrapped}
    for obj in lib.objects:
        if obj.category in cats:
            envs["mesh"].reset(seed=seed, options={"category": obj.category})
    envs["procedural"].reset(seed=seed)
    times: dict[str, list[float]] = {k: [] for k in envs}
    from tqdm import tqdm

    for start in tqdm(range(0, resets, 10), desc="object resets", disable=not progress, leave=False):
        for name, base in envs.items():
            for i in range(start, min(start + 10, resets)):
                t = time.perf_counter()
                base.reset(seed=seed + 1 + i)
                times[name].append((time.perf_counter() - t) * 1e3)
    for base in envs.values():
        base.close()
    med = {k: float(np.median(v)) for k, v in times.items()}
    return {"env": env_id, "objects": library, "categories": len(cats), "resets": resets,
            "procedural_reset_ms_median": round(med["procedural"], 2), "mesh_reset_ms_median": round(med["mesh"], 2),
            "procedural_reset_ms_mean": round(float(np.mean(times["procedural"])), 2),
            "mesh_reset_ms_mean": round(float(np.mean(times["mesh"])), 2),
            "x_procedural": round(med["mesh"] / med["procedural"], 2)}


def _median_row(rows: list[dict]) -> dict:
    out = dict(rows[0])
    for k in RATE_KEYS + RESET_KEYS:
        out[k] = round(float(np.median([r[k] for r in rows])), 2)
    if len(rows) > 1:
        out["rounds"] = len(rows)
        out["steps_per_s_all"] = [r["steps_per_s"] for r in rows]
    return out


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--env", default="OpenADTouch-v0")
    p.add_argument("--perception", default="oracle", choices=("oracle", "detector"))
    p.add_argument("--checkpoint", default="default", help="detector checkpoint (with --perception detector)")
    p.add_argument("--obs-modes", default="state,depth,pointcloud")
    p.add_argument("--steps", type=int, default=2000)
    p.add_argument("--resets", type=int, default=30)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--threads", type=int, default=1, help="torch threads (1: the targets are per core)")
    p.add_argument("--rounds", type=int, default=1, help="repeat Fetch + every obs mode, report medians")
    p.add_argument("--fetch-python", default=str(DEFAULT_FETCH_PYTHON) if DEFAULT_FETCH_PYTHON.exists() else "",
                   help="interpreter with gymnasium-robotics (default: .venv-fetch/bin/python if it exists; "
                        "'' imports gymnasium_robotics in-process)")
    p.add_argument("--no-fetch", action="store_true", help="skip the Fetch baseline")
    p.add_argument("--no-progress", action="store_true")
    p.add_argument("--objects", default=None, metavar="LIBRARY",
                   help="instead: reset times with this object library's meshes against procedural objects")
    args = p.parse_args()
    import torch
    torch.set_num_threads(args.threads)
    if args.objects is not None:
        from openad_gym.provenance import provenance

        row = bench_objects(args.env, args.objects, args.resets, args.seed, progress=not args.no_progress)
        print(json.dumps({**row, "provenance": provenance()}))
        return
    modes = args.obs_modes.split(",")
    fetch_rows, rows = [], {m: [] for m in modes}
    for _ in range(args.rounds):
        if not args.no_fetch:
            f = bench_fetch(args.fetch_python or None, args.steps, args.resets, args.seed)
            if f is not None:
                fetch_rows.append(f)
        for m in modes:
            rows[m].append(bench(args.env, m, args.perception, args.steps, args.resets, args.seed, args.checkpoint,
                                 progress=not args.no_progress))
    fetch = _median_row(fetch_rows) if fetch_rows else None
    if fetch is not None:
        print(json.dumps(fetch))
    for m in modes:
        r = _median_row(rows[m])
        if fetch is not None:
            r["x_fetch"] = {k: round(r[k] / fetch[k], 2) for k in RATE_KEYS}
        print(json.dumps(r))
    if fetch is None and not args.no_fetch:
        print("# no Fetch figures: ratios not printed", file=sys.stderr)


if __name__ == "__main__":
    main()
