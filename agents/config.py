"""Training configuration: RL Zoo hyperparameter files, read by ``openad-gym train`` and by the zoo.

``hyperparams/<algo>.yaml`` (``ppo.yaml``, ``sac.yaml``) is an rl-baselines3-zoo file: one
section per env id, passed as is to ``python -m rl_zoo3.train --algo <algo> -conf <file>``.
``openad-gym train`` reads the same section, so the numbers live in one place. A section holds
the zoo's own keys (``policy``, ``n_envs``, ``n_timesteps``, ``normalize``, ``env_kwargs``,
``env_wrapper``, ``callback``) and every keyword of the SB3 algorithm. Our run settings (the
per-goal evaluation's frequency and episodes, the checkpoint frequency) are the keywords of the
callback the zoo names by string, :class:`openad_gym.agents.zoo.OpenADRunCallback`, so both tools
run them. Learning rates written ``lin_3e-4`` decay linearly from 3e-4 to 0 over training (SB3's
progress-remaining schedule, the zoo's ``lin_`` prefix). ``docs/zoo.md`` shows a section.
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

RUN_CALLBACK = "openad_gym.agents.zoo.OpenADRunCallback"
"""The callback a section names for our run settings (its keywords: :data:`RUN_CALLBACK_KEYS`)."""
RUN_CALLBACK_KEYS: tuple[str, ...] = ("eval_freq", "eval_episodes", "checkpoint_freq")
ENV_WRAPPER = "openad_gym.agents.wrappers.RecoverEnvErrors"
"""The ``env_wrapper`` every section names first (``openad-gym train`` always puts it on)."""

_ZOO_RUN_KEYS = ("policy", "n_envs", "n_timesteps", "normalize", "env_kwargs")
# zoo keys that openad-gym train does not implement (the zoo does): refused, not ignored
_ZOO_ONLY_KEYS = ("frame_stack", "vec_env_wrapper", "monitor_kwargs", "noise_type", "noise_std")
# the pre-zoo layout's run keys: the zoo would hand them to the algorithm, which refuses them
_NOT_ZOO_KEYS = {
    "eval_freq": f"a keyword of the {RUN_CALLBACK} callback",
    "eval_episodes": f"a keyword of the {RUN_CALLBACK} callback",
    "checkpoint_freq": f"a keyword of the {RUN_CALLBACK} callback",
    "vec_env": "a command-line option (--vec-env, in both openad-gym train and rl_zoo3.train)",
}
_SCHEDULE_KEYS = ("learning_rate", "clip_range", "clip_range_vf")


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


def check_int(value: Any, name: str, low: int = 1) -> int:
    """Return ``value`` if it is an integer >= ``low``; else a ValueError naming ``name`` and the value."""
    if isinstance(value, bool) or not isinstance(value, int) or value < low:
        raise ValueError(f"{name} must be an integer >= {low}, got {value!r}")
    return value


@dataclass
class AlgoConfig:
    """One algorithm's settings for one env, as read from the algo's zoo hyperparameter file."""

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
        if not isinstance(self.policy, str):
            raise ValueError(f"{prefix}policy must be a policy name, got {self.policy!r}")
        return self

    def sb3_kwargs(self) -> dict[str, Any]:
        """The algorithm keywords with schedules ("lin_3e-4") turned into callables."""
        kwargs = copy.deepcopy(self.algo_kwargs)
        for key in _SCHEDULE_KEYS:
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


def check_env_wrapper(wrapper: Any, where: str) -> None:
    """A section's ``env_wrapper`` must be :data:`ENV_WRAPPER` (or absent); else a ValueError."""
    if wrapper not in (None, ENV_WRAPPER, [ENV_WRAPPER]):
        raise ValueError(f"{where}: env_wrapper {wrapper!r} is not taken by openad-gym train: it takes "
                         f"{ENV_WRAPPER} alone")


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


def hyperparams_path(algo: str, location: Path | str = HYPERPARAMS_DIR) -> Path:
    """The zoo file of ``algo``: ``location`` itself if it is a file, else ``<location>/<algo>.yaml``."""
    location = Path(location)
    return location if location.is_file() else location / f"{algo}.yaml"


def read_zoo_file(path: Path | str) -> dict[str, dict[str, Any]]:
    """A zoo hyperparameter file: a mapping of env id -> section; a ValueError if it is not one."""
    path = Path(path)
    with open(path) as f:
        data = yaml.safe_load(f) or {}
    if not isinstance(data, dict) or not all(isinstance(v, dict) for v in data.values()):
        raise ValueError(f"{path}: expected a zoo hyperparameter file, a mapping of env id -> settings")
    return data


def known_env_ids(algo: str, location: Path | str = HYPERPARAMS_DIR) -> list[str]:
    """The env ids that have a section in ``algo``'s zoo file (none if there is no file)."""
    path = hyperparams_path(algo, location)
    return sorted(read_zoo_file(path)) if path.is_file() else []


def zoo_section(env_id: str, algo: str, location: Path | str = HYPERPARAMS_DIR) -> tuple[Path, dict[str, Any]]:
    """``(file, section)``: ``env_id``'s section of ``algo``'s zoo file, as the zoo picks it.

    Like the zoo, a file without a section for ``env_id`` falls back to a ``default`` section;
    without either, the error names the env id and the ids the file is for.
    """
    path = hyperparams_path(algo, location)
    if not path.is_file():
        old = Path(location) / f"{env_id}.yaml"
        hint = (f"; {old} is the pre-zoo layout (one file per env, keyed by algo): move its {algo!r} "
                f"section to {path.name} under the key {env_id!r}") if old.is_file() else ""
        raise ValueError(f"no hyperparameter file for algo {algo!r} (looked for {path}){hint}")
    data = read_zoo_file(path)
    if env_id in data:
        return path, copy.deepcopy(data[env_id])
    if "default" in data:
        return path, copy.deepcopy(data["default"])
    algo_keys = [k for k in data if k in ALGOS]
    hint = (f"; its keys {', '.join(algo_keys)} are algos: the pre-zoo layout, a zoo file is keyed by env id"
            if algo_keys else " (a zoo YAML for another env?)")
    raise ValueError(f"{path} has no section for env id {env_id!r}; it has: {', '.join(map(str, data)) or 'none'}"
                     + hint)


def run_callback_kwargs(section: dict[str, Any], where: str) -> dict[str, Any]:
    """Pop ``callback`` from ``section``; the keywords of its :data:`RUN_CALLBACK` entry.

    The zoo's forms are taken: one entry or a list, each a class name or ``{name: {keywords}}``.
    Another callback is refused (``openad-gym train`` runs only its own; the zoo runs any).
    """
    entries = section.pop("callback", None)
    if entries is None:
        return {}
    kwargs: dict[str, Any] = {}
    for entry in entries if isinstance(entries, list) else [entries]:
        if isinstance(entry, dict) and len(entry) == 1:
            name, args = next(iter(entry.items()))
        elif isinstance(entry, str):
            name, args = entry, {}
        else:
            raise ValueError(f"{where}: bad callback entry {entry!r}: expected a class name or {{name: {{keywords}}}}")
        if name != RUN_CALLBACK:
            raise ValueError(f"{where}: callback {name!r} is not run by openad-gym train (it runs {RUN_CALLBACK} "
                             "only); train with python -m rl_zoo3.train to add callbacks")
        if not isinstance(args, dict):
            raise ValueError(f"{where}: {RUN_CALLBACK} takes a mapping of keywords, got {args!r}")
        unknown = sorted(set(args) - set(RUN_CALLBACK_KEYS))
        if unknown:
            raise ValueError(f"{where}: unknown {RUN_CALLBACK} keyword {unknown[0]!r}; "
                             f"known: {', '.join(RUN_CALLBACK_KEYS)}")
        kwargs.update(args)
    return kwargs


def load_algo_config(env_id: str, algo: str, location: Path | str = HYPERPARAMS_DIR) -> AlgoConfig:
    """Read ``env_id``'s section of ``algo``'s zoo file (``location``: a folder or the file itself)."""
    algo = algo.lower()
    if algo not in ALGOS:
        raise ValueError(f"unknown algo {algo!r}; known: {', '.join(ALGOS)}")
    path, section = zoo_section(env_id, algo, location)
    where = f"{path}: {env_id}"
    for key, home in _NOT_ZOO_KEYS.items():
        if key in section:
            raise ValueError(f"{where}: {key!r} is not a zoo key (the zoo would pass it to the algorithm, "
                             f"which refuses it); it is {home}")
    for key in _ZOO_ONLY_KEYS:
        if key in section:
            raise ValueError(f"{where}: the zoo key {key!r} is not taken by openad-gym train; "
                             "train with python -m rl_zoo3.train, or drop it")
    check_env_wrapper(section.pop("env_wrapper", None), where)
    run = run_callback_kwargs(section, where)
    run.update({k: section.pop(k) for k in _ZOO_RUN_KEYS if k in section})
    if isinstance(section.get("policy_kwargs"), str):
        raise ValueError(f"{where}: give policy_kwargs as a mapping, not the string "
                         f"{section['policy_kwargs']!r} (the zoo would eval it; openad-gym train does not)")
    cfg = AlgoConfig(env_id=env_id, algo=algo, algo_kwargs=section, **run)
    if cfg.normalize is True:
        cfg.normalize = {"norm_obs": True, "norm_reward": True}
    elif cfg.normalize is False or cfg.normalize is None:
        cfg.normalize = {}
    elif not isinstance(cfg.normalize, dict):
        raise ValueError(f"{where}: normalize must be true, false or a mapping of VecNormalize keywords, "
                         f"got {cfg.normalize!r}")
    return cfg.check(where)
