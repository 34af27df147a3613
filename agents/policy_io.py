"""A saved policy on disk: a folder with the SB3 model, its ``VecNormalize`` statistics and a card.

Layout of a policy folder (what training writes for checkpoints, the best and the final model,
and what ``assets/policies/<env id>/`` ships)::

    model.zip          the SB3 model (algorithm, network weights, spaces)
    vecnormalize.pkl   the observation / reward normalisation statistics (absent if not used)
    policy.json        env id, algo, env keywords, normalisation, timesteps trained, and any scores

Folders are written to a temporary sibling and moved into place, so a reader never sees half of one.

Every ``policy.json`` names ``env_id`` and ``env_kwargs`` (:data:`REQUIRED_META_KEYS`):
:func:`read_meta` refuses one without them, and one that is not valid JSON, naming the file. A
folder whose ``policy.json`` says it normalised observations (``normalize``) is refused without
its ``vecnormalize.pkl`` (:func:`load_vecnormalize`): it would act on raw observations.

A policy runs only where it was trained: :func:`check_env_matches` compares a made env with its
``policy.json`` (env id, and every keyword outside :data:`EVALUATION_KEYWORDS`).
"""

from __future__ import annotations

import json
import pickle
from pathlib import Path
from typing import Any

from openad_gym.atomic import atomic_dir, write_bytes, write_json, write_with

MODEL_FILE = "model.zip"
VECNORM_FILE = "vecnormalize.pkl"
META_FILE = "policy.json"

EVALUATION_KEYWORDS: frozenset[str] = frozenset({
    "perception", "checkpoint", "detector", "label_set",  # how the goal region is perceived
    "goal_set", "categories", "objects",                   # which goals / objects are drawn
    "render_mode", "render_size", "render_mask",          # what is recorded
})
"""Env keywords that are the evaluator's choice: they may differ from the policy's ``policy.json``.
Every other keyword (``obs_mode``, ``control_mode``, ``reward_mode``, ...) can change the
observation or action space or the task, so it must match what the policy was trained with."""


def save_policy(model: Any, vecnorm: Any | None, directory: Path | str, meta: dict[str, Any],
                extra: dict[str, bytes] | None = None) -> Path:
    """Save ``model`` (+ normalisation stats, ``meta`` and ``extra`` files: name -> bytes) as a
    policy folder, atomically.

    The folder is mode 0755 and its files 0644 whatever the umask (they are shared results).
    """
    directory = Path(directory)
    with atomic_dir(directory) as tmp:
        write_with(tmp / MODEL_FILE, model.save)
        if vecnorm is not None:
            write_with(tmp / VECNORM_FILE, vecnorm.save)
        for name, data in (extra or {}).items():
            write_bytes(tmp / name, data)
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


REQUIRED_META_KEYS = ("env_id", "env_kwargs")
"""What every ``policy.json`` must name: the env a policy runs in is that id made with those keywords."""


def read_meta(directory: Path | str, required: bool = False) -> dict[str, Any]:
    """The ``policy.json`` of a policy folder (empty if it has none, unless ``required``).

    A file that is not a JSON object, or that lacks a key of :data:`REQUIRED_META_KEYS`, is a
    ValueError naming the folder, the file and the key.
    """
    directory = Path(directory)
    path = directory / META_FILE
    if not path.is_file():
        if required:
            raise FileNotFoundError(f"policy folder {directory} has no {META_FILE} (the env id and env keywords "
                                    f"it was trained with); a huggingface_sb3 folder gets one from "
                                    f"`openad-gym policy import-hub`")
        return {}
    try:
        meta = json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as err:
        raise ValueError(f"policy folder {directory}: {META_FILE} is not valid JSON ({err})") from None
    if not isinstance(meta, dict):
        raise ValueError(f"policy folder {directory}: {META_FILE} holds a JSON {type(meta).__name__}, "
                         f"not an object")
    for key in REQUIRED_META_KEYS:
        if key not in meta:
            raise ValueError(f"policy folder {directory}: {META_FILE} has no {key!r} (every {META_FILE} names "
                             f"{' and '.join(REQUIRED_META_KEYS)}, the env the policy was trained on; add the "
                             f"values it was trained with)")
    if not isinstance(meta["env_id"], str) or not meta["env_id"]:
        raise ValueError(f"policy folder {directory}: {META_FILE} has env_id {meta['env_id']!r}, not an env id")
    if not isinstance(meta["env_kwargs"], dict):
        raise ValueError(f"policy folder {directory}: {META_FILE} has env_kwargs {meta['env_kwargs']!r}, "
                         f"not a mapping of env keywords")
    return meta


def normalizes_obs(meta: dict[str, Any]) -> bool:
    """Whether a ``policy.json`` says its policy was trained on normalised observations: a
    ``normalize`` that is true or a mapping of VecNormalize keywords (``norm_obs`` defaults to true,
    as in ``VecNormalize``)."""
    norm = meta.get("normalize")
    if isinstance(norm, dict):
        return bool(norm) and bool(norm.get("norm_obs", True))
    return norm is True


def check_vecnormalize(directory: Path | str, meta: dict[str, Any], file: str = VECNORM_FILE,
                       fix: str = f"Copy the {VECNORM_FILE} saved beside its {MODEL_FILE}") -> None:
    """Raise a FileNotFoundError naming ``file`` (``vecnormalize.pkl``; a Hub folder's is
    ``vec_normalize.pkl``) when the folder lacks it but its ``policy.json`` (``meta``) says the
    policy was trained on normalised observations; ``fix`` says how to mend it."""
    directory = Path(directory)
    if normalizes_obs(meta) and not (directory / file).is_file():
        raise FileNotFoundError(
            f"policy folder {directory} has no {file}, but its {META_FILE} says it was trained on "
            f"normalised observations (normalize: {meta['normalize']}); without those statistics it would act "
            f"on raw observations. {fix}")


def load_vecnormalize(directory: Path | str, meta: dict[str, Any] | None = None) -> Any | None:
    """The saved ``VecNormalize`` of a policy folder, frozen for evaluation (None if there is none).

    A folder whose ``policy.json`` (``meta``, read if not given) says it normalised observations
    must hold the file (:func:`check_vecnormalize`).
    """
    path = Path(directory) / VECNORM_FILE
    if not path.is_file():
        check_vecnormalize(directory, read_meta(directory) if meta is None else meta)
        return None
    with open(path, "rb") as f:
        vecnorm = pickle.load(f)
    vecnorm.training = False
    vecnorm.norm_reward = False
    return vecnorm


def check_policy_folder(directory: Path | str) -> dict[str, Any]:
    """The ``policy.json`` of a policy folder that can run as it was trained: it has one, with
    :data:`REQUIRED_META_KEYS`, and the ``vecnormalize.pkl`` it says it needs (errors name the
    folder and the file)."""
    meta = read_meta(directory, required=True)
    check_vecnormalize(directory, meta)
    return meta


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
