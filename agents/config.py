"""Training configuration: per-env hyperparameter files (rl-baselines3-zoo style) and run settings.

A hyperparameter file ``hyperparams/<env id>.yaml`` holds one section per algorithm. Each section
names the policy, the number of envs, the default training budget, the ``VecNormalize`` settings,
the env keywords, and every keyword the SB3 algorithm takes. Learning rates written ``lin_3e-4``
decay linearly from 3e-4 to 0 over training (SB3's progress-remaining schedule).
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import yaml

HYPERPARAMS_DIR = Path(__file__).parent / "hyperparams"
ALGOS: tuple[str, ...] = ("ppo", "sac")
"""Algorithms the trainer knows (PPO is the one tuned and shipped; SAC is SB3's own)."""


def algo_class(algo: str) -> type:
    """The SB3 algorithm class of ``algo`` (one of :data:`ALGOS`, any case), or a ValueError.

    The one name-to-class map of the package; Stable-Baselines3 is imported only when called.
    """
    from stable_baselines3 import PPO, SAC

    classes = {"ppo": PPO, "sac": SAC}
    name = str(algo).lower()
    if name not in classes:
        raise ValueError(f"unknown algo {algo!r}; known: {', '.join(ALGOS)}")
    return classes[name]

_RUN_KEYS = ("policy", "n_envs", "n_timesteps", "normalize", "env_kwargs", "eval_freq",
             "eval_episodes", "checkpoint_freq", "vec_env")


def check_int(value: Any, name: str, low: int = 1) -> int:
    """Return ``value`` if it is an integer >= ``low``; else a ValueError naming ``name`` and the value."""
    if isinstance(value, bool) or not isinstance(value, int) or value < low:
        raise ValueError(f"{name} must be an integer >= {low}, got {value!r}")
    return value


@dataclass
class AlgoConfig:
    """One algorithm's settings for one env, as read from the env's hyperparameter file."""

    env_id: str
    algo: str
    policy: str = "MultiInputPolicy"
    n_envs: int = 2
    n_timesteps: int = 500_000
    normalize: dict[str, Any] = field(default_factory=lambda: {"norm_obs": True, "norm_reward": True})
    env_kwargs: dict[str, Any] = field(default_factory=dict)
    eval_freq: int = 20_000
    eval_episodes: int = 50
    checkpoint_freq: int = 50_000
    vec_env: str = "dummy"
    algo_kwargs: dict[str, Any] = field(default_factory=dict)

    def check(self, where: str = "") -> "AlgoConfig":
        """Return ``self`` if its run settings are usable; else a ValueError naming the bad one."""
        prefix = f"{where}: " if where else ""
        for name in ("n_envs", "n_timesteps", "eval_freq", "eval_episodes", "checkpoint_freq"):
            check_int(getattr(self, name), f"{prefix}{name}")
        if self.vec_env not in ("dummy", "subproc"):
            raise ValueError(f"{prefix}vec_env must be 'dummy' or 'subproc', got {self.vec_env!r}")
        if not isinstance(self.env_kwargs, dict):
            raise ValueError(f"{prefix}env_kwargs must be a mapping, got {self.env_kwargs!r}")
        return self

    def sb3_kwargs(self) -> dict[str, Any]:
        """The algorithm keywords with schedules ("lin_3e-4") turned into callables."""
        kwargs = copy.deepcopy(self.algo_kwargs)
        for key in ("learning_rate", "clip_range"):
            if key in kwargs:
                kwargs[key] = parse_schedule(kwargs[key])
        return kwargs

    def to_dict(self) -> dict[str, Any]:
        """A JSON-serialisable view (saved beside each trained model)."""
        return {
            "env_id": self.env_id, "algo": self.algo, "policy": self.policy,
            "n_envs": self.n_envs, "n_timesteps": self.n_timesteps,
            "normalize": self.normalize, "env_kwargs": self.env_kwargs,
            "eval_freq": self.eval_freq, "eval_episodes": self.eval_episodes,
            "checkpoint_freq": self.checkpoint_freq, "vec_env": self.vec_env,
            "algo_kwargs": self.algo_kwargs,
        }


def linear_schedule(initial: float) -> Callable[[float], float]:
    """A schedule decaying linearly from ``initial`` (start of training) to 0 (end)."""

    def schedule(progress_remaining: float) -> float:
        return progress_remaining * initial

    return schedule


def parse_schedule(value: Any) -> Any:
    """``"lin_3e-4"`` -> a linear schedule; numbers pass through; anything else is an error."""
    if isinstance(value, str):
        if value.startswith("lin_"):
            try:
                return linear_schedule(float(value[4:]))
            except ValueError:
                raise ValueError(f"bad schedule {value!r}: expected 'lin_<number>'") from None
        try:
            return float(value)
        except ValueError:
            raise ValueError(f"bad schedule {value!r}: expected a number or 'lin_<number>'") from None
    if isinstance(value, (int, float)):
        return float(value)
    raise ValueError(f"bad schedule {value!r}: expected a number or 'lin_<number>'")


def hyperparams_path(env_id: str, directory: Path | str = HYPERPARAMS_DIR) -> Path:
    """The hyperparameter file of an env id (``<dir>/<env id>.yaml``)."""
    return Path(directory) / f"{env_id}.yaml"


def known_env_ids(directory: Path | str = HYPERPARAMS_DIR) -> list[str]:
    """The env ids that have a hyperparameter file."""
    return sorted(p.stem for p in Path(directory).glob("*.yaml"))


def load_algo_config(env_id: str, algo: str, directory: Path | str = HYPERPARAMS_DIR) -> AlgoConfig:
    """Read the ``algo`` section of ``env_id``'s hyperparameter file; clear errors for bad names."""
    algo = algo.lower()
    if algo not in ALGOS:
        raise ValueError(f"unknown algo {algo!r}; known: {', '.join(ALGOS)}")
    path = hyperparams_path(env_id, directory)
    if not path.is_file():
        raise ValueError(
            f"no hyperparameters for env id {env_id!r} (looked for {path}); "
            f"known env ids: {', '.join(known_env_ids(directory)) or 'none'}"
        )
    with open(path) as f:
        data = yaml.safe_load(f) or {}
    if not isinstance(data, dict):
        raise ValueError(f"{path}: expected a mapping of algo -> settings")
    if algo not in data:
        raise ValueError(f"{path} has no {algo!r} section; it has: {', '.join(data) or 'none'}")
    section = dict(data[algo] or {})
    run = {k: section.pop(k) for k in _RUN_KEYS if k in section}
    cfg = AlgoConfig(env_id=env_id, algo=algo, algo_kwargs=section, **run)
    if cfg.normalize is True:
        cfg.normalize = {"norm_obs": True, "norm_reward": True}
    elif cfg.normalize is False or cfg.normalize is None:
        cfg.normalize = {}
    return cfg.check(str(path))
