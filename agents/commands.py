"""The agents' subcommands: ``openad-gym train``, ``openad-gym curves``, ``openad-gym evaluate``, ``openad-gym demo``,
``openad-gym policy export-hub | import-hub`` (agents/hub.py), ``openad-gym demos collect | info | bc``
(agents/demos.py, agents/bc.py)."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any


def _json_dict(text: str) -> dict[str, Any]:
    try:
        value = json.loads(text)
    except json.JSONDecodeError as err:
        raise argparse.ArgumentTypeError(f"--env-kwargs is not valid JSON ({err}): {text!r}") from None
    if not isinstance(value, dict):
        raise argparse.ArgumentTypeError(f"--env-kwargs must be a JSON object, got {text!r}")
    return value


def add_commands(sub: argparse._SubParsersAction) -> None:
    """Add ``train``, ``evaluate`` and ``demo`` to the top-level parser."""
    p = sub.add_parser("train", help="train a PPO (or SAC) agent on an openad-gym env")
    p.add_argument("--env", required=True, help="env id, e.g. OpenADTouch-v0")
    p.add_argument("--algo", default="ppo", help="ppo (default) or sac")
    p.add_argument("--timesteps", type=int, default=None, help="total env steps (default: the YAML's; with --resume, the checkpoint's budget)")
    p.add_argument("--n-envs", type=int, default=None, help="parallel envs (default: the YAML's)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", type=Path, default=None, help="run folder (default runs/<env>_<algo>_s<seed>)")
    p.add_argument("--resume", type=Path, default=None, help="checkpoint folder or run folder to resume")
    p.add_argument("--env-kwargs", type=_json_dict, default={}, help="JSON object of gymnasium.make keywords")
    p.add_argument("--vec-env", choices=("dummy", "subproc"), default=None)
    p.add_argument("--eval-freq", type=int, default=None, help="env steps between evaluations")
    p.add_argument("--eval-episodes", type=int, default=None)
    p.add_argument("--checkpoint-freq", type=int, default=None, help="env steps between checkpoints")
    p.add_argument("--hyperparams", type=Path, default=None,
                   help="RL Zoo hyperparameter file, or a folder of <algo>.yaml ones (default: the shipped ones)")
    p.add_argument("--threads", type=int, default=1, help="torch threads (default 1)")
    p.add_argument("--route", default="ppo_scratch",
                   help="route name of the run's learning curve (curves.csv; default ppo_scratch)")
    p.add_argument("--curve-every", type=int, default=100_000, metavar="STEPS",
                   help="env steps between learning-curve evaluations on the same validation episodes "
                        "(seeds 5000+, agents/curves.py; 0: no curve; default 100000)")
    p.add_argument("--curve-episodes", type=int, default=50, help="validation episodes per curve point (default 50)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--backend", choices=("sb3", "rllib"), default="sb3",
                   help="sb3 (default) or rllib: PPO with rollouts on Ray env runners (agents/rllib_train.py)")
    p.add_argument("--ray", default=None, metavar="ADDRESS",
                   help="with --backend rllib: Ray cluster HOST:PORT or auto (default: start Ray here)")
    p.set_defaults(func=_train)

    e = sub.add_parser("evaluate", help="language-conditioned success rates of a policy")
    e.add_argument("--env", required=True)
    e.add_argument("--policy", default="default", help="policy folder | default | scripted | ground-truth (Touch: the privileged teacher) | random")
    e.add_argument("--goals", default="train", help="train | synonyms | all | goal file")
    e.add_argument("--episodes", type=int, default=100)
    e.add_argument("--seed", type=int, default=0)
    e.add_argument("--perception", default="detector", help="detector, oracle or detector,oracle (each once)")
    e.add_argument("--out", type=Path, default=None,
                   help="report folder (JSON, CSV, PNG, videos); must be new or empty unless --overwrite")
    e.add_argument("--overwrite", action="store_true",
                   help="replace an --out that holds files (an earlier report) as a whole")
    e.add_argument("--video", type=int, default=0, help="record the first K episodes")
    e.add_argument("--env-kwargs", type=_json_dict, default={})
    e.add_argument("--force", action="store_true",
                   help="run a policy on another env id / env keywords than its policy.json's")
    e.add_argument("--no-progress", action="store_true")
    e.add_argument("--ray", nargs="?", const="local", default=None, metavar="ADDRESS",
                   help="run the episodes on Ray workers: alone, a Ray started here; or HOST:PORT / auto")
    e.add_argument("--ray-workers", type=int, default=None, help="Ray workers (default: one per cluster CPU)")
    e.set_defaults(func=_evaluate)

    c = sub.add_parser("curves", help="gather runs' learning curves into one curves.csv and curves.png")
    c.add_argument("runs", nargs="+", type=Path, help="run folders (or curves.csv files) of openad-gym train")
    c.add_argument("--out", type=Path, required=True, help="folder for curves.csv and curves.png (a policy folder)")
    c.set_defaults(func=_curves)

    d = sub.add_parser("demo", help="the main job: shipped policies on both envs, success table + chart")
    d.add_argument("--episodes", type=int, default=30, help="episodes per env")
    d.add_argument("--seed", type=int, default=0)
    d.add_argument("--out", type=Path, default=Path("runs/demo"))
    d.add_argument("--no-progress", action="store_true")
    d.set_defaults(func=_demo)

    from openad_gym.agents.hub import add_commands as add_hub_commands

    policy_actions = add_hub_commands(sub)  # policy export-hub | import-hub

    from openad_gym.agents.tables import add_commands as add_table_commands

    add_table_commands(sub, policy_actions)  # tables | policy card

    from openad_gym.agents.demos import add_commands as add_demos_commands

    add_demos_commands(sub)  # demos collect | info | bc (agents/demos.py, agents/bc.py)


def _train(args: argparse.Namespace) -> int:
    if args.backend == "rllib":
        from openad_gym.agents.rllib_train import train_from_args

        return train_from_args(args)
    from openad_gym.agents.config import HYPERPARAMS_DIR
    from openad_gym.agents.curves import CurveSettings
    from openad_gym.agents.train import TrainSettings, train

    result = train(TrainSettings(
        env_id=args.env, algo=args.algo, timesteps=args.timesteps, n_envs=args.n_envs, seed=args.seed,
        out=args.out, resume=args.resume, env_kwargs=args.env_kwargs, vec_env=args.vec_env,
        eval_freq=args.eval_freq, eval_episodes=args.eval_episodes, checkpoint_freq=args.checkpoint_freq,
        hyperparams_dir=args.hyperparams or HYPERPARAMS_DIR, torch_threads=args.threads,
        progress_bar=not args.no_progress,
        curve=None if args.curve_every == 0 else CurveSettings(route=args.route, every=args.curve_every,
                                                               episodes=args.curve_episodes),
    ))
    state = "interrupted" if result.interrupted else "done"
    print(f"{state}: {result.num_timesteps} steps in {result.wall_s:.0f} s; run folder {result.out}"
          + ("" if result.interrupted else f"; final policy {result.final}")
          + (f"; best policy {result.best}" if result.best else ""))
    return 130 if result.interrupted else 0


def _evaluate(args: argparse.Namespace) -> int:
    from openad_gym.agents.evaluate import EvalSettings, evaluate

    perceptions = tuple(p.strip() for p in args.perception.split(",") if p.strip())
    result = evaluate(EvalSettings(
        env_id=args.env, policy=args.policy, goals=args.goals, episodes=args.episodes, seed=args.seed,
        perceptions=perceptions, out=args.out, video=args.video, env_kwargs=args.env_kwargs,
        progress_bar=not args.no_progress, force=args.force, ray=args.ray, ray_workers=args.ray_workers,
        overwrite=args.overwrite,
    ))
    print(result.table)
    if result.paths:
        print("wrote " + ", ".join(str(p) for p in result.paths.values()))
    if result.interrupted:
        print(f"openad-gym: evaluate interrupted after {len(result.records)} of {result.planned} episodes; "
              + (f"partial report in {args.out}" if args.out is not None else "nothing written (no --out)"),
              file=sys.stderr)
        return 130
    return 0


def _curves(args: argparse.Namespace) -> int:
    from openad_gym.agents.curves import collect_curves, curve_bands, read_curve_rows

    csv_path, png = collect_curves(args.runs, args.out)
    for route, pts in curve_bands(read_curve_rows(csv_path)).items():
        t, mean, lo, hi, seeds = pts[-1]
        print(f"{route}: {seeds} seed(s), at {t} steps {mean:.1%} (min {lo:.1%}, max {hi:.1%})")
    print(f"wrote {csv_path}, {png}")
    return 0


def _demo(args: argparse.Namespace) -> int:
    from openad_gym.agents.demo import DemoSettings, demo

    return demo(DemoSettings(episodes=args.episodes, seed=args.seed, out=args.out,
                             progress_bar=not args.no_progress))
