"""Policies the evaluator can run: a trained SB3 policy folder, the scripted baseline, random.

Every policy has ``name``, ``reset(env, obs, info)`` (called after each ``env.reset``) and
``act(obs) -> action``. ``make_policy`` resolves the ``--policy`` argument of ``evaluate``;
``load_policy(folder, env)`` is the same for your own loop::

    env = gymnasium.make("OpenADGrasp-v0")          # the shipped policy's configuration
    policy = load_policy("default", env)              # or a policy folder
    obs, info = env.reset(seed=0)
    policy.reset(env, obs, info)
    obs, reward, terminated, truncated, info = env.step(policy.act(obs))

A trained policy is refused (ValueError naming the keyword, the policy's value and the env's) in
an env whose id or task keywords differ from its ``policy.json`` (``policy_io.check_env_matches``),
and so is a folder whose ``policy.json`` is missing, lacks ``env_id`` / ``env_kwargs``, or says it
normalised observations while its ``vecnormalize.pkl`` is missing (``policy_io.check_policy_folder``).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Protocol

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from openad_gym.agents.config import algo_class
from openad_gym.agents.policy_io import (MODEL_FILE, check_env_matches, check_policy_folder, load_vecnormalize,
                                         read_meta, resolve_policy_dir)

POLICY_SPECS = ("default", "scripted", "ground-truth", "random")
"""The named ``--policy`` values; anything else is a policy folder (``default`` is the shipped one)."""
BASELINE_SPECS = POLICY_SPECS[1:]
"""The named policies that are not trained folders (no ``policy.json``)."""


class Policy(Protocol):
    """What the evaluator runs: reset at each episode start, then one action per observation."""

    name: str

    def reset(self, env: gym.Env, obs: Any, info: dict[str, Any]) -> None: ...

    def act(self, obs: Any) -> np.ndarray: ...


class RandomPolicy:
    """Uniformly random actions (a floor for every score).

    Each seeded episode draws from its own stream (of ``seed`` and the episode's reset seed), so
    an episode's actions do not depend on which episodes ran before it (evaluations split over
    Ray workers match local ones per seed).
    """

    def __init__(self, action_space: spaces.Space, seed: int = 0):
        self.name = "random"
        self.seed = seed
        self._episode_seed: int | None = None
        self.action_space = action_space
        self.action_space.seed(seed)

    def reset(self, env: gym.Env, obs: Any, info: dict[str, Any]) -> None:
        episode_seed = getattr(env.unwrapped, "np_random_seed", None)
        if isinstance(episode_seed, int) and episode_seed >= 0 and episode_seed != self._episode_seed:
            self.action_space.seed(int(np.random.SeedSequence([self.seed, episode_seed]).generate_state(1)[0]))
        self._episode_seed = episode_seed  # an unseeded reset keeps the env's seed: go on drawing

    def act(self, obs: Any) -> np.ndarray:
        return np.asarray(self.action_space.sample())


class SB3Policy:
    """A trained policy folder (model + normalisation statistics), acting deterministically.

    The folder must pass :func:`~openad_gym.agents.policy_io.check_policy_folder` (a ``policy.json``
    naming its env, and the ``vecnormalize.pkl`` it says it needs).
    """

    def __init__(self, path: Path | str, observation_space: spaces.Space | None = None,
                 label: str | None = None, action_space: spaces.Space | None = None):
        self.path = resolve_policy_dir(path)
        self.meta = check_policy_folder(self.path)
        algo = str(self.meta.get("algo", "ppo")).lower()
        try:
            cls = algo_class(algo)
        except ValueError as err:
            raise ValueError(f"policy {self.path}: {err} (in policy.json)") from None
        self.model = cls.load(str(self.path / MODEL_FILE), device="cpu")
        self.vecnorm = load_vecnormalize(self.path, self.meta)
        self.name = label or f"{algo}:{self.path}"
        if observation_space is not None:
            check_same_space(self.model.observation_space, observation_space, self.path)
        trained = getattr(self.model.action_space, "shape", None)
        if action_space is not None and trained != action_space.shape:
            raise ValueError(f"policy {self.path} acts with shape {trained}, but this env takes actions of shape "
                             f"{action_space.shape} (check control_mode / grasp_approach)")

    def reset(self, env: gym.Env, obs: Any, info: dict[str, Any]) -> None:
        pass

    def act(self, obs: Any) -> np.ndarray:
        if self.vecnorm is not None:
            obs = self.vecnorm.normalize_obs(obs)
        action, _ = self.model.predict(obs, deterministic=True)
        return np.asarray(action)


def check_same_space(policy_space: spaces.Space, env_space: spaces.Space, where: Any) -> None:
    """Raise a ValueError naming the difference when a policy was trained on another obs space."""
    problems: list[str] = []
    if isinstance(policy_space, spaces.Dict) != isinstance(env_space, spaces.Dict):
        problems.append(f"policy space {type(policy_space).__name__}, env space {type(env_space).__name__}")
    elif isinstance(env_space, spaces.Dict):
        pk, ek = set(policy_space.spaces), set(env_space.spaces)
        if pk - ek:
            problems.append(f"keys only the policy has: {sorted(pk - ek)}")
        if ek - pk:
            problems.append(f"keys only the env has: {sorted(ek - pk)}")
        for key in sorted(pk & ek):
            a, b = policy_space.spaces[key], env_space.spaces[key]
            if a.shape != b.shape:
                problems.append(f"{key!r}: policy shape {a.shape}, env shape {b.shape}")
    elif policy_space.shape != env_space.shape:
        problems.append(f"policy shape {policy_space.shape}, env shape {env_space.shape}")
    if problems:
        raise ValueError(
            f"policy {where} was trained on another observation space than this env's "
            f"(check obs_mode / env kwargs): " + "; ".join(problems)
        )


def how_trained(meta: dict) -> str:
    """How a policy folder was made, for labels: ``BC`` (``demos bc``) or its algorithm (``PPO``)."""
    return "BC" if meta.get("kind") == "bc" else str(meta.get("algo", "ppo")).upper()


def shipped_policy_dir(env_id: str) -> Path:
    """Where the shipped policy of ``env_id`` lives: ``openad_gym/assets/policies/<env id>/``."""
    import openad_gym.assets

    return Path(openad_gym.assets.__file__).parent / "policies" / env_id


def make_policy(spec: str, env: gym.Env, env_id: str, seed: int = 0, force: bool = False) -> Policy:
    """Resolve ``default`` (shipped), ``scripted``, ``ground-truth``, ``random`` or a policy path for ``env``.

    A trained policy must match ``env`` (:func:`~openad_gym.agents.policy_io.check_env_matches`)
    unless ``force`` (``evaluate --force``, which has warned already).
    """
    if spec == "random":
        return RandomPolicy(env.action_space, seed)
    if spec == "scripted":
        from openad_gym.agents.scripted import scripted_policy

        return scripted_policy(env_id)
    if spec == "ground-truth":  # Touch's privileged teacher: reads the true region, not the observation
        from openad_gym.agents.privileged import GroundTruthTouchPolicy

        return GroundTruthTouchPolicy(env_id)
    if spec == "default":
        path = shipped_policy_dir(env_id)
        if not (path / MODEL_FILE).is_file():
            raise FileNotFoundError(
                f"no shipped policy for {env_id} (expected {path / MODEL_FILE}); train one with "
                f"`openad-gym train --env {env_id}` and pass its folder to --policy"
            )
        meta = check_policy_folder(path)
        if not force:
            check_env_matches(meta, env, where=path)
        return SB3Policy(path, env.observation_space, label=f"shipped {how_trained(meta)} ({env_id})",
                         action_space=env.action_space)
    meta = read_meta(resolve_policy_dir(spec), required=True)
    if not force:
        check_env_matches(meta, env, where=spec)
    from openad_gym.agents.rllib_policy import RLlibPolicy, is_rllib_checkpoint

    if is_rllib_checkpoint(spec):  # openad-gym train --backend rllib
        return RLlibPolicy(spec, env.observation_space)
    return SB3Policy(spec, env.observation_space, action_space=env.action_space)


def load_policy(path: Path | str, env: gym.Env) -> Policy:
    """A trained policy folder (or ``"default"``: the shipped policy of ``env``'s id), ready to act
    in ``env``; a ValueError names the first keyword where ``env`` differs from its ``policy.json``."""
    env_id = getattr(env.spec, "id", None)
    if str(path) == "default" and env_id is None:
        raise ValueError("load_policy('default', env) needs an env made by gymnasium.make (env.spec names its id)")
    return make_policy(str(path), env, env_id)
