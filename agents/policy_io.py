"""A saved policy on disk: a folder with the SB3 model, its ``VecNormalize`` statistics and a card.

Layout of a policy folder (what training writes for checkpoints, the best and the final model,
and what ``assets/policies/<env id>/`` ships)::

    model.zip          the SB3 model (algorithm, network weights, spaces)
    vecnormalize.pkl   the observation / reward normalisation statistics (absent if not used)
    policy.json        env id, algo, env keywords, timesteps trained, and any scores

Folders are written to a temporary sibling and moved into place, so a reader never sees half of one.

A policy runs only where it was trained: :func:`check_env_matches` compares a made env with its
``policy.json`` (env id, and every keyword outside :data:`EVALUATION_KEYWORDS`).
"""

from __future__ import annotations

import json
import pickle
from pathlib import Path
from typing import Any

from openad_gym.atomic import atomic_dir, write_json, write_with

MODEL_FILE = "model.zip"
VECNORM_FILE = "vecnormalize.pkl"
META_FILE = "policy.json"

EVALUATION_KEYWORDS: frozenset[str] = frozenset({
    "perception", "checkpoint", "detector", "label_set",  # how the goal region is perceived
    "goal_set", "categories",                              # which goals / objects are drawn
    "render_mode", "render_size", "render_mask",          # what is recorded
})
"""Env keywords that are the evaluator's choice: they may differ from the policy's ``policy.json``.
Every other keyword (``obs_mode``, ``control_mode``, ``reward_mode``, ...) can change the
observation or action space or the task, so it must match what the policy was trained with."""


def save_policy(model: Any, vecnorm: Any | None, directory: Path | str, meta: dict[str, Any]) -> Path:
    """Save ``model`` (+ normalisation stats and ``meta``) as a policy folder, atomically.

    The folder is mode 0755 and its files 0644 whatever the umask (they are shared results).
    """
    directory = Path(directory)
    with atomic_dir(directory) as tmp:
        write_with(tmp / MODEL_FILE, model.save)
        if vecnorm is not None:
            write_with(tmp / VECNORM_FILE, vecnorm.save)
        write_json(tmp / META_FILE, {"num_timesteps": int(model.num_timesteps), **meta})
    return directory


def resolve_policy_dir(path: Path | str) -> Path:
    """The policy folder for ``path``: the folder itself, or the folder of a ``model.zip``."""
    path = Path(path)
    if path.is_file() and path.suffix == ".zip":
        return path.parent
    if path.is_dir():
        if not (path / MODEL_FILE).is_file() and not (path / "rllib_checkpoint.json").is_file():  # RLlib's
            raise FileNotFoundError(f"policy folder {path} has no {MODEL_FILE}")
        return path
    raise FileNotFoundError(f"policy not found: {path} (expected a policy folder or a {MODEL_FILE})")


def read_meta(directory: Path | str) -> dict[str, Any]:
    """The ``policy.json`` of a policy folder (empty if it has none)."""
    path = Path(directory) / META_FILE
    if not path.is_file():
        return {}
    with open(path) as f:
        return json.load(f)


def load_vecnormalize(directory: Path | str) -> Any | None:
    """The saved ``VecNormalize`` of a policy folder, frozen for evaluation (None if there is none)."""
    path = Path(directory) / VECNORM_FILE
    if not path.is_file():
        return None
    with open(path, "rb") as f:
        vecnorm = pickle.load(f)
    vecnorm.training = False
    vecnorm.norm_reward = False
    return vecnorm


def same_value(a: Any, b: Any) -> bool:
    """Equal once both are JSON (tuples and lists alike, as policy.json stores them)."""
    try:
        return json.loads(json.dumps(a, default=str)) == json.loads(json.dumps(b, default=str))
    except (TypeError, ValueError):
        return a == b


_UNKNOWN = object()


def env_keyword_value(env: Any, key: str) -> Any:
    """The value of env keyword ``key`` in the made ``env``: its config (``env.unwrapped.cfg``, the
    OpenAD envs), else its spec's keywords, else the registered default; ``_UNKNOWN`` if none says."""
    cfg = getattr(getattr(env, "unwrapped", env), "cfg", None)
    if cfg is not None and hasattr(cfg, key):
        return getattr(cfg, key)
    spec = getattr(env, "spec", None)
    if spec is not None and key in (spec.kwargs or {}):
        return spec.kwargs[key]
    if spec is not None:
        from openad_gym.agents.envs import REQUIRED, env_keywords

        try:
            value = (env_keywords(spec.id) or {}).get(key, _UNKNOWN)
        except ValueError:  # an id Gymnasium no longer knows
            return _UNKNOWN
        return _UNKNOWN if value is REQUIRED else value
    return _UNKNOWN


def check_env_matches(meta: dict[str, Any], env: Any, where: Any = "") -> None:
    """Raise a ValueError unless ``env`` is the env the policy (its ``policy.json`` ``meta``) was
    trained on: the same id, and for every keyword ``policy.json`` lists outside
    :data:`EVALUATION_KEYWORDS` the same value. The message names the keyword, the policy's value
    and the env's; a keyword the env does not say is not checked (the space check still is)."""
    spec = getattr(env, "spec", None)
    trained_id, env_id = meta.get("env_id"), getattr(spec, "id", None)
    if trained_id is not None and env_id is not None and trained_id != env_id:
        raise ValueError(f"policy {where} was trained on {trained_id}, not {env_id}; "
                         f"make the env with gymnasium.make({trained_id!r})")
    for key, trained in sorted((meta.get("env_kwargs") or {}).items()):
        if key in EVALUATION_KEYWORDS:
            continue
        value = env_keyword_value(env, key)
        if value is not _UNKNOWN and not same_value(trained, value):
            raise ValueError(
                f"policy {where} was trained with {key}={trained!r} (its policy.json), but this "
                f"{env_id or 'env'} has {key}={value!r}; make the env with {key}={trained!r} "
                f"(only {', '.join(sorted(EVALUATION_KEYWORDS))} may differ)")
