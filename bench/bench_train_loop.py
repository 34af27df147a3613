"""How close ``openad-gym train``'s loop comes to the env's own speed, measured in one run.

    MUJOCO_GL=egl python bench/bench_train_loop.py [--env OpenADTouch-v0] [--n-envs 1,2,4,8]
        [--timesteps 4096] [--env-steps 2000] [--obs-mode state]
        [--vec-env dummy|subproc] [--no-progress]

For each ``--n-envs`` value it first times the env alone (one ``gymnasium.make`` env, unwrapped,
random actions, 100-step episodes with their resets, as the time limit gives in training: the
``bench/bench_env.py`` timer's ``steps_per_s_with_resets``; ``steps_per_s`` is without resets),
then builds the training stack exactly as ``agents/train.py`` does (``build_vec_env``:
RecoverEnvErrors + Monitor + DummyVecEnv + VecNormalize, the PPO model from the hyperparameter
file, the checkpoint and evaluation callbacks with frequencies beyond the run) and runs
``learn`` for ``--timesteps`` steps, timing each part:

- ``env``: the env's own ``step`` and ``reset`` inside the stack (the same code the env-alone
  figure times);
- ``wrappers``: the rest of ``VecEnv.step`` (TimeLimit, OrderEnforcing, RecoverEnvErrors, Monitor,
  DummyVecEnv's obs copying, VecNormalize);
- ``policy+buffer+callbacks``: the rest of ``collect_rollouts`` (obs to tensor, policy forward,
  rollout buffer, callbacks);
- ``update``: PPO's ``train`` (the gradient epochs), per env step.

All rates use the process's CPU time (one thread; on a shared machine CPU time estimates what
an idle core gives; wall-clock rates are printed too). ``rollout_ratio`` is the rollout's steps/s
(collect_rollouts, updates excluded) over the env-alone steps/s with resets;
``learn_ratio`` counts the updates too (``--vec-env subproc`` spreads the envs over processes:
then only the wall-clock ``learn_wall_steps_per_s`` counts); ``env_share_of_rollout`` is the env's own share of the
rollout's time measured inside the stack (the same steps, the policy's actions). Issue #12's
target: rollout_ratio >= 0.70. ``--rollout R`` keeps R steps per rollout for every ``--n-envs``
(``n_steps = R // n_envs``), so only the batching changes. One JSON row per setting is printed
and appended to ``bench/results/bench_train_loop.jsonl``.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("MUJOCO_GL", "egl")

import gymnasium as gym  # noqa: E402
import numpy as np  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
RESULTS = REPO / "bench" / "results" / "bench_train_loop.jsonl"
WARM_RESETS = 30
"""Untimed resets before the env-alone timing: a training run has embedded its goals' labels long before."""


class _Clock:
    """Accumulates CPU and wall seconds of wrapped calls under one name each."""

    def __init__(self) -> None:
        self.cpu: dict[str, float] = {}
        self.wall: dict[str, float] = {}
        self.calls: dict[str, int] = {}
        self.inside: dict[str, int] = {}

    def wrap(self, obj, name: str, label: str, within: str | None = None) -> None:
        """Time ``obj.name`` under ``label``; with ``within``, only calls made inside that label's calls."""
        fn = getattr(obj, name)

        def timed(*args, **kwargs):
            if within is not None and not self.inside.get(within):
                return fn(*args, **kwargs)
            c, w = time.process_time(), time.perf_counter()
            self.inside[label] = self.inside.get(label, 0) + 1
            try:
                return fn(*args, **kwargs)
            finally:
                self.inside[label] -= 1
                self.cpu[label] = self.cpu.get(label, 0.0) + time.process_time() - c
                self.wall[label] = self.wall.get(label, 0.0) + time.perf_counter() - w
                self.calls[label] = self.calls.get(label, 0) + 1

        setattr(obj, name, timed)


def env_alone(env_id: str, env_kwargs: dict, steps: int, seed: int) -> dict:
    """Steps/s of one unwrapped env with random actions, timed by ``bench/bench_env.py``'s timer
    (CPU time: between resets, and in 100-step episodes with their resets), and the median of 10
    fresh resets (wall clock, ms), after ``WARM_RESETS`` untimed ones."""
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from bench_env import _time_env

    env = gym.make(env_id, disable_env_checker=True, **env_kwargs)
    base = env.unwrapped
    for i in range(WARM_RESETS):  # the detector embeds each goal's labels once: warm that cache first
        base.reset(seed=seed + 500 + i)
    r = _time_env(base, steps, resets=10, seed=seed)
    env.close()
    return {"env_steps_per_s": r["cpu_steps_per_s"], "env_steps_per_s_with_resets": r["cpu_steps_per_s_with_resets"],
            "env_wall_steps_per_s_with_resets": r["steps_per_s_with_resets"], "env_reset_ms_median": r["reset_ms_median"]}


def train_loop(env_id: str, n_envs: int, timesteps: int, seed: int, env_kwargs: dict, n_steps: int | None,
               progress: bool, vec_env: str | None = None) -> dict:
    """Time ``learn`` on the stack ``agents/train.py`` builds (see the module doc)."""
    import torch

    from openad_gym.agents.callbacks import AtomicCheckpointCallback, SuccessEvalCallback
    from openad_gym.agents.config import algo_class
    from openad_gym.agents.extractors import default_policy_kwargs
    from openad_gym.agents.train import TrainSettings, build_vec_env, resolve_config
    from stable_baselines3.common.callbacks import CallbackList

    torch.set_num_threads(1)
    cfg = resolve_config(TrainSettings(env_id, n_envs=n_envs, timesteps=timesteps, seed=seed,
                                       env_kwargs=env_kwargs, progress_bar=progress,
                                       vec_env=vec_env))
    kwargs = cfg.sb3_kwargs()
    if n_steps is not None:
        kwargs["n_steps"] = n_steps
    rollout = int(kwargs.get("n_steps", 2048)) * n_envs
    if kwargs.get("batch_size", 64) > rollout:
        kwargs["batch_size"] = rollout
    venv = build_vec_env(cfg, n_envs, seed, training=True)
    eval_env = build_vec_env(cfg, 1, seed + 10_000, training=False)
    kwargs["policy_kwargs"] = default_policy_kwargs(venv.observation_space, kwargs.get("policy_kwargs"))
    model = algo_class("ppo")(cfg.policy, venv, seed=seed, device="cpu", verbose=0, **kwargs)
    clock = _Clock()
    for e in venv.unwrapped.envs if hasattr(venv.unwrapped, "envs") else []:
        clock.wrap(e.unwrapped, "step", "env", within="vec_step")  # the step's auto-resets count,
        clock.wrap(e.unwrapped, "reset", "env", within="vec_step")  # learn()'s first reset does not
    clock.wrap(venv, "step", "vec_step", within="rollout")
    clock.wrap(model, "collect_rollouts", "rollout")
    clock.wrap(model, "train", "update")
    # finer parts of the rollout (each counted only inside collect_rollouts)
    from stable_baselines3.common import on_policy_algorithm as opa

    clock.wrap(opa, "obs_as_tensor", "obs_as_tensor", within="rollout")
    clock.wrap(model.policy, "forward", "policy_forward", within="rollout")
    clock.wrap(model.rollout_buffer, "add", "buffer_add", within="rollout")
    inner = venv.venv if hasattr(venv, "venv") else None
    if inner is not None:
        clock.wrap(inner, "step_wait", "dummy_vec_env", within="vec_step")
    with tempfile.TemporaryDirectory() as tmp:
        meta = {"env_id": env_id, "algo": "ppo", "env_kwargs": cfg.env_kwargs, "seed": seed}
        callbacks = CallbackList([
            AtomicCheckpointCallback(Path(tmp) / "checkpoints", 10 * timesteps, meta),
            SuccessEvalCallback(eval_env, Path(tmp) / "best", meta, eval_freq=10 * timesteps,
                                n_eval_episodes=1, log_path=None),
        ])
        clock.wrap(callbacks, "on_step", "callbacks", within="rollout")
        clock.wrap(callbacks, "update_locals", "callbacks", within="rollout")
        c, w = time.process_time(), time.perf_counter()
        model.learn(total_timesteps=timesteps, callback=callbacks, progress_bar=progress)
        learn_cpu, learn_wall = time.process_time() - c, time.perf_counter() - w
    steps = int(model.num_timesteps)
    venv.close()
    eval_env.close()
    cpu = clock.cpu
    env_s, vec_s, roll_s, upd_s = (cpu.get(k, 0.0) for k in ("env", "vec_step", "rollout", "update"))
    ms = {"env": env_s, "wrappers": vec_s - env_s, "policy+buffer+callbacks": roll_s - vec_s, "update": upd_s}
    dummy = cpu.get("dummy_vec_env", vec_s)
    parts = {"dummy_vec_env_and_gym_wrappers": dummy - env_s, "vec_normalize": vec_s - dummy,
             **{k: cpu.get(k, 0.0) for k in ("obs_as_tensor", "policy_forward", "buffer_add", "callbacks")}}
    parts["rest_of_collect_rollouts"] = (roll_s - vec_s) - sum(cpu.get(k, 0.0) for k in
                                                               ("obs_as_tensor", "policy_forward", "buffer_add",
                                                                "callbacks"))
    return {
        "n_envs": n_envs, "timesteps": steps, "n_steps": int(kwargs.get("n_steps", 2048)),
        "batch_size": int(kwargs.get("batch_size", 64)), "n_epochs": int(kwargs.get("n_epochs", 10)),
        "rollout_steps_per_s": round(steps / roll_s, 1),
        "learn_steps_per_s": round(steps / learn_cpu, 1),
        "learn_wall_steps_per_s": round(steps / learn_wall, 1),
        "ms_per_step": {k: round(v / steps * 1e3, 4) for k, v in ms.items()},
        "ms_per_step_detail": {k: round(v / steps * 1e3, 4) for k, v in parts.items()},
    }


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--env", default="OpenADTouch-v0")
    p.add_argument("--n-envs", default="1,2,4,8", help="comma-separated DummyVecEnv sizes")
    p.add_argument("--timesteps", type=int, default=4096, help="learn() steps per setting")
    p.add_argument("--n-steps", type=int, default=None, help="PPO n_steps per env (default: the YAML's)")
    p.add_argument("--rollout", type=int, default=None,
                   help="steps per rollout over all envs: n_steps = rollout // n_envs (overrides --n-steps)")
    p.add_argument("--env-steps", type=int, default=2000, help="steps of the env-alone timing")
    p.add_argument("--obs-mode", default=None, help="env obs_mode (default: the YAML's env_kwargs)")
    p.add_argument("--perception", default=None, help="env perception (default: the YAML's / the env's: detector)")
    p.add_argument("--vec-env", choices=("dummy", "subproc"), default=None,
                   help="subproc: one process per env, both cores; only the wall-clock rates mean anything then "
                        "(the parts are the main process's CPU)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", default=str(RESULTS), help="JSONL file the rows are appended to ('' : none)")
    p.add_argument("--no-progress", action="store_true")
    args = p.parse_args()
    import openad_gym  # noqa: F401  (registers the envs)
    from openad_gym.agents.config import load_algo_config

    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from soak import provenance

    env_kwargs = dict(load_algo_config(args.env, "ppo").env_kwargs)
    if args.obs_mode:
        env_kwargs["obs_mode"] = args.obs_mode
    if args.perception:
        env_kwargs["perception"] = args.perception
    rows = []
    for n in [int(x) for x in args.n_envs.split(",")]:
        alone = env_alone(args.env, env_kwargs, args.env_steps, args.seed)
        n_steps = args.rollout // n if args.rollout else args.n_steps
        loop = train_loop(args.env, n, args.timesteps, args.seed, env_kwargs, n_steps, not args.no_progress,
                          args.vec_env)
        row = {"env": args.env, "env_kwargs": env_kwargs,
               "vec_env": args.vec_env or "dummy", **alone, **loop,
               "rollout_ratio": round(loop["rollout_steps_per_s"] / alone["env_steps_per_s_with_resets"], 3),
               "learn_ratio": round(loop["learn_steps_per_s"] / alone["env_steps_per_s_with_resets"], 3),
               "env_share_of_rollout": round(loop["ms_per_step"]["env"] / (1e3 / loop["rollout_steps_per_s"]),
                                             3),
               "provenance": provenance()}
        print(json.dumps(row), flush=True)
        rows.append(row)
    if args.out:
        out = Path(args.out)
        out.parent.mkdir(parents=True, exist_ok=True)
        with out.open("a") as f:  # an append-only log: one line per setting, like bench_env.jsonl
            for row in rows:
                f.write(json.dumps(row) + "\n")
    print("# rollout_ratio = rollout steps/s (CPU) / env-alone steps/s with resets (CPU); target >= 0.70",
          file=sys.stderr)


if __name__ == "__main__":
    main()
