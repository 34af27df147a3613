"""``openad-gym train``: Stable-Baselines3 PPO (or SAC) on an openad-gym env, resumable.

One run folder holds everything::

    run.json           what was run (command, config, seed, machine) and, at the end, wall time
    tb/                TensorBoard logs (rollout/*, train/*, eval/mean_reward, eval/success_rate)
    checkpoints/step_N policy folders every ``checkpoint_freq`` steps (and on interrupt)
    best/              the policy with the best eval success rate
    final/             the policy at the end of training
    evaluations.npz    SB3's evaluation log
    curves.csv         success on the same validation episodes every ``curve_every`` steps (agents/curves.py)

Resuming from a checkpoint (or a run folder: its newest checkpoint) restores the weights, the
optimiser, the normalisation statistics and the step count, and trains up to the same total
(``--timesteps``, or the budget the checkpoint was trained for), ending at the step count an
uninterrupted run ends at. Checkpoints are only taken between updates, and an interrupted run
saves the step count of its last completed update: the steps of an unfinished rollout are dropped,
never counted without being trained on.

A run that is refused (bad settings, env keywords, algo, budget) leaves ``--out`` as it found it:
everything is checked, and the envs and the model are made, before anything is written.
"""

from __future__ import annotations

import os
import platform
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import torch
from stable_baselines3.common.callbacks import CallbackList
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecEnv, VecNormalize

from openad_gym.agents.callbacks import AtomicCheckpointCallback, SuccessEvalCallback, checkpoint_dirs
from openad_gym.agents.curves import CURVES_FILE, CurveCallback, CurveSettings
from openad_gym.agents.config import HYPERPARAMS_DIR, AlgoConfig, algo_class, check_int, load_algo_config
from openad_gym.agents.envs import check_env_id, check_env_kwargs
from openad_gym.agents.extractors import default_policy_kwargs, normalized_keys
from openad_gym.agents import resume
from openad_gym.agents.interrupt import Terminated, sigterm_raises
from openad_gym.agents.wrappers import RecoverEnvErrors
from openad_gym.agents.policy_io import MODEL_FILE, VECNORM_FILE, read_meta, resolve_policy_dir, save_policy
from openad_gym.atomic import write_json

MAX_SEED = 2**31 - 1


@dataclass
class TrainSettings:
    """What one ``train`` call does; ``None`` fields take the hyperparameter file's value."""

    env_id: str
    algo: str = "ppo"
    timesteps: int | None = None
    n_envs: int | None = None
    seed: int = 0
    out: Path | None = None
    resume: Path | None = None
    env_kwargs: dict[str, Any] = field(default_factory=dict)
    vec_env: str | None = None
    eval_freq: int | None = None
    eval_episodes: int | None = None
    checkpoint_freq: int | None = None
    hyperparams_dir: Path = HYPERPARAMS_DIR  # a folder of RL Zoo files <algo>.yaml, or one zoo file
    torch_threads: int = 1
    progress_bar: bool = True
    verbose: int = 0
    curve: CurveSettings | None = None  # a learning curve (curves.csv); the CLI's default: every 100k steps

    def __post_init__(self) -> None:
        check_seed(self.seed)
        for name, flag in (("timesteps", "--timesteps"), ("n_envs", "--n-envs"), ("eval_freq", "--eval-freq"),
                           ("eval_episodes", "--eval-episodes"), ("checkpoint_freq", "--checkpoint-freq")):
            value = getattr(self, name)
            if value is not None:
                check_int(value, f"{name} ({flag})")
        check_int(self.torch_threads, "torch_threads (--threads)")
        if self.vec_env is not None and self.vec_env not in ("dummy", "subproc"):
            raise ValueError(f"vec_env (--vec-env) must be 'dummy' or 'subproc', got {self.vec_env!r}")
        if not isinstance(self.env_kwargs, dict):
            raise ValueError(f"env_kwargs (--env-kwargs) must be a dict, got {self.env_kwargs!r}")


def check_seed(seed: Any, name: str = "seed (--seed)") -> int:
    """Return ``seed`` if it is an integer in [0, 2**31 - 1] (numpy and SB3 take those)."""
    if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed <= MAX_SEED:
        raise ValueError(f"{name} must be an integer from 0 to {MAX_SEED}, got {seed!r}")
    return seed


@dataclass
class TrainResult:
    """Where a run went and what it did."""

    out: Path
    final: Path
    best: Path | None
    num_timesteps: int
    wall_s: float
    interrupted: bool = False


def resolve_config(s: TrainSettings) -> AlgoConfig:
    """The hyperparameter file's section for ``s.env_id`` / ``s.algo`` with ``s``'s overrides."""
    check_env_id(s.env_id)
    cfg = load_algo_config(s.env_id, s.algo, s.hyperparams_dir)
    for name in ("n_envs", "vec_env", "eval_freq", "eval_episodes", "checkpoint_freq"):
        value = getattr(s, name)
        if value is not None:
            setattr(cfg, name, value)
    if s.timesteps is not None:
        cfg.n_timesteps = s.timesteps
    cfg.env_kwargs = {**cfg.env_kwargs, **s.env_kwargs}
    return cfg.check()


def build_vec_env(cfg: AlgoConfig, n_envs: int, seed: int, training: bool) -> VecEnv:
    """Monitor-wrapped envs in a Dummy/SubprocVecEnv, under VecNormalize when configured."""
    vec_cls = SubprocVecEnv if (cfg.vec_env == "subproc" and n_envs > 1) else DummyVecEnv
    # RecoverEnvErrors sits *inside* Monitor, so an episode it cuts short is still an episode to
    # Monitor (and to SB3's evaluation, which counts episodes by Monitor's records). The scene pool
    # is for training only: evaluation always draws fresh.
    venv = make_vec_env(
        _RecoveringEnv(cfg.env_id), n_envs=n_envs, seed=seed,
        vec_env_cls=vec_cls, env_kwargs=cfg.env_kwargs,
        monitor_kwargs={"info_keywords": ("is_success",)},
    )
    if cfg.normalize:
        norm = dict(cfg.normalize)
        if not training:
            norm["norm_reward"] = False
        norm.setdefault("norm_obs_keys", normalized_keys(venv.observation_space))
        venv = VecNormalize(venv, training=training, gamma=cfg.algo_kwargs.get("gamma", 0.99), **norm)
    return venv


class _RecoveringEnv:
    """A picklable env factory (SubprocVecEnv needs one): ``gym.make`` under RecoverEnvErrors."""

    def __init__(self, env_id: str):
        self.env_id = env_id

    def __call__(self, **kwargs: Any) -> Any:
        import gymnasium as gym

        return RecoverEnvErrors(gym.make(self.env_id, **kwargs))


def _default_out(s: TrainSettings) -> Path:
    return Path("runs") / f"{s.env_id}_{s.algo}_s{s.seed}"


def _resume_dir(path: Path) -> Path:
    """A checkpoint folder from ``--resume``: a policy folder, a model.zip, or a run folder."""
    path = Path(path)
    if path.is_dir() and (path / "checkpoints").is_dir():
        found = checkpoint_dirs(path / "checkpoints")
        if not found:
            raise FileNotFoundError(f"run folder {path} has no complete checkpoint to resume from")
        return found[-1]
    return resolve_policy_dir(path)


def train(s: TrainSettings) -> TrainResult:
    """Train (or resume) one agent as ``s`` says; returns where the results went.

    Everything is checked, and the envs and the model are made, before anything is written, so
    a refused run leaves ``s.out`` as it was (a folder that did not exist still does not).
    """
    s.algo = s.algo.lower()
    cfg = resolve_config(s)
    resume_from = _resume_dir(s.resume) if s.resume is not None else None
    if resume_from is not None:
        meta = read_meta(resume_from)
        if meta.get("env_id") not in (None, s.env_id) or meta.get("algo") not in (None, s.algo):
            raise ValueError(
                f"checkpoint {resume_from} is for {meta.get('env_id')} / {meta.get('algo')}, "
                f"not {s.env_id} / {s.algo}"
            )
        cfg.env_kwargs = {**meta.get("env_kwargs", {}), **s.env_kwargs}
        if s.timesteps is None and meta.get("budget_timesteps"):
            cfg.n_timesteps = int(meta["budget_timesteps"])  # resume to the run's own total
        _check_budget(resume_from, int(meta.get("num_timesteps", 0)), cfg.n_timesteps)
    out = Path(s.out) if s.out is not None else (
        resume_from.parent.parent if resume_from is not None and resume_from.parent.name == "checkpoints"
        else _default_out(s))
    if resume_from is None and (out / "final").exists():
        raise FileExistsError(f"{out} already holds a finished run; pass another --out or --resume")
    if out.exists() and not out.is_dir():
        raise FileExistsError(f"--out {out} is a file, not a run folder")
    check_env_kwargs(s.env_id, cfg.env_kwargs)

    algo_cls = algo_class(s.algo)
    meta = {"env_id": s.env_id, "algo": s.algo, "env_kwargs": cfg.env_kwargs, "seed": s.seed,
            "normalize": cfg.normalize, "budget_timesteps": cfg.n_timesteps}
    threads_before = torch.get_num_threads()
    torch.set_num_threads(s.torch_threads)
    # The eval env first: it is made in this process, so a bad env keyword value is a plain error
    # here (a SubprocVecEnv worker would only report a broken pipe).
    eval_env: VecEnv | None = None
    venv: VecEnv | None = None
    try:
        eval_env = build_vec_env(cfg, 1, s.seed + 10_000, training=False)
        recipe = {"env_id": s.env_id, "env_kwargs": cfg.env_kwargs, "n_envs": cfg.n_envs}
        venv = build_vec_env(cfg, cfg.n_envs, s.seed, training=True)
        if resume_from is not None:
            if isinstance(venv, VecNormalize) and (resume_from / VECNORM_FILE).is_file():
                venv = VecNormalize.load(str(resume_from / VECNORM_FILE), venv.venv)
                venv.training = True  # the statistics go on updating, as in an unbroken run
            model = algo_cls.load(str(resume_from / MODEL_FILE), env=venv, device="cpu",
                                  tensorboard_log=str(out / "tb"))
            _check_budget(resume_from, int(model.num_timesteps), cfg.n_timesteps)
            state = resume.load(resume_from) if cfg.vec_env == "dummy" else None
            why = None if state is None else resume.mismatch(state, recipe)
            if state is not None and why is None:  # the envs, returns and random numbers then: an exact resume
                resume.restore(model, state)
            else:  # weights alone (an older checkpoint, subproc, other envs): the envs start over on a new seed
                if why is not None:
                    print(f"resuming {resume_from} from its weights alone (the envs start over): {why}",
                          file=sys.stderr)
                model.set_random_seed(s.seed + model.num_timesteps)
        else:
            kwargs = cfg.sb3_kwargs()
            kwargs["policy_kwargs"] = default_policy_kwargs(venv.observation_space, kwargs.get("policy_kwargs"))
            model = algo_cls(cfg.policy, venv, seed=s.seed, device="cpu", verbose=s.verbose,
                             tensorboard_log=str(out / "tb"), **kwargs)
        checkpoint = AtomicCheckpointCallback(out / "checkpoints", cfg.checkpoint_freq, meta,
                                              recipe=recipe if cfg.vec_env == "dummy" else None)
        evaluator = SuccessEvalCallback(
            eval_env, out / "best", meta, eval_freq=max(cfg.eval_freq // cfg.n_envs, 1),
            n_eval_episodes=cfg.eval_episodes, log_path=out,
        )
        curve = None if s.curve is None else CurveCallback(out / CURVES_FILE, s.curve, s.env_id, cfg.env_kwargs,
                                                            s.seed)
        # Nothing was written up to here: a refused run leaves --out as it found it.
        run_info = {
            "command": " ".join(sys.argv), "settings": {k: str(v) for k, v in vars(s).items()},
            "config": cfg.to_dict(), "machine": machine_description(),
            "resumed_from": str(resume_from) if resume_from else None,
            "started": time.strftime("%Y-%m-%d %H:%M:%S"),
        }
        run_file = out / ("run.json" if resume_from is None else f"run_resume_{int(time.time())}.json")
        out.mkdir(parents=True, exist_ok=True)
        write_json(run_file, run_info)
    except BaseException:
        for env in (venv, eval_env):
            if env is not None:
                env.close()
        torch.set_num_threads(threads_before)
        raise

    remaining = cfg.n_timesteps - int(model.num_timesteps)
    start = time.time()
    interrupted = False
    with sigterm_raises():
        try:
            if remaining > 0:
                # With reset_num_timesteps=False SB3 trains while num_timesteps < num_timesteps +
                # remaining, i.e. up to the budget, exactly as an uninterrupted run does.
                callbacks = [checkpoint, evaluator] + ([curve] if curve is not None else [])
                model.learn(total_timesteps=remaining, callback=CallbackList(callbacks),
                            reset_num_timesteps=resume_from is None, tb_log_name="run",
                            progress_bar=s.progress_bar)
        except (KeyboardInterrupt, Terminated):
            interrupted = True
            reached = int(model.num_timesteps)
            path = _save_interrupted(checkpoint, model)
            dropped = reached - int(model.num_timesteps)
            print(f"interrupted at {reached} steps; saved the last completed update ({model.num_timesteps} steps"
                  + (f"; the {dropped} steps of the unfinished rollout are dropped" if dropped else "")
                  + f") to {path} (resume with --resume {out})", file=sys.stderr)
        except Exception:
            path = _save_interrupted(checkpoint, model)  # whatever went wrong, keep the work done so far
            print(f"training failed at {model.num_timesteps} steps; checkpoint saved to {path} "
                  f"(resume with --resume {out})", file=sys.stderr)
            raise
        finally:
            venv.close()
            eval_env.close()
    wall = time.time() - start
    final = out / "final"
    if not interrupted:
        save_policy(model, model.get_vec_normalize_env(), final,
                    {**meta, "kind": "final", "wall_s": wall, "machine": machine_description()})
    run_info.update({"finished": time.strftime("%Y-%m-%d %H:%M:%S"), "wall_s": wall,
                     "num_timesteps": int(model.num_timesteps), "interrupted": interrupted})
    write_json(run_file, run_info)
    best = out / "best" if (out / "best" / MODEL_FILE).is_file() else None
    return TrainResult(out, final, best, int(model.num_timesteps), wall, interrupted)


def _check_budget(checkpoint: Path, done: int, budget: int) -> None:
    if done > budget:
        raise ValueError(
            f"checkpoint {checkpoint} has already trained {done} steps, more than the budget of "
            f"{budget} (--timesteps); pass --timesteps {done} or more to resume it"
        )


def _save_interrupted(checkpoint: AtomicCheckpointCallback, model: Any) -> Path:
    """The checkpoint of an interrupted or failed run, at its last completed update."""
    if checkpoint.model is None:  # stopped before learn() handed the callbacks the model
        checkpoint.model = model
    return checkpoint.save_now(completed=True)


def machine_description() -> str:
    """A one-line description of this machine (for policy cards)."""
    return (f"{platform.system()} {platform.machine()}, {os.cpu_count()} CPU cores, "
            f"python {platform.python_version()}, torch {torch.__version__} "
            f"({torch.get_num_threads()} thread(s))")
