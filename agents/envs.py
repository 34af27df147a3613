"""Making the envs agents train and evaluate on, with clear errors for unknown ids and keywords."""

from __future__ import annotations

import dataclasses
import inspect
from typing import Any

import gymnasium as gym

OPENAD_ENV_IDS: tuple[str, ...] = ("OpenADTouch-v0", "OpenADGrasp-v0")

_MAKE_KEYWORDS: tuple[str, ...] = tuple(
    name for name, p in inspect.signature(gym.make).parameters.items()
    if name != "id" and p.kind is not inspect.Parameter.VAR_KEYWORD
)
"""Keywords ``gymnasium.make`` itself takes (``max_episode_steps``, ``render_mode``, ...)."""

REQUIRED = object()
"""The "default" of an env keyword that has none (see :func:`env_keywords`)."""


def check_env_id(env_id: str) -> str:
    """Return ``env_id`` if Gymnasium knows it (after registering openad-gym's envs), else raise."""
    import openad_gym  # noqa: F401  (registers the OpenAD envs)

    if env_id not in gym.registry:
        openad = [e for e in OPENAD_ENV_IDS if e in gym.registry]
        raise ValueError(
            f"unknown env id {env_id!r}; openad-gym envs: {', '.join(openad) or 'none registered'}"
        )
    return env_id


def env_keywords(env_id: str) -> dict[str, Any] | None:
    """The keywords ``gymnasium.make(env_id, ...)`` hands the env, with the defaults it uses.

    Read from the entry point's signature and the registered kwargs. An env whose ``__init__``
    takes ``**kwargs`` declares them as a dataclass in its ``config_class`` attribute (the OpenAD
    envs do); without one the keywords are unknown: ``None``.
    Keywords without a default map to :data:`REQUIRED`.
    """
    spec = gym.spec(check_env_id(env_id))
    creator = spec.entry_point
    if isinstance(creator, str):
        from gymnasium.envs.registration import load_env_creator

        creator = load_env_creator(creator)
    try:
        params = inspect.signature(creator).parameters
    except (TypeError, ValueError):
        return None
    found: dict[str, Any] = {}
    open_ended = False
    for name, p in params.items():
        if p.kind is inspect.Parameter.VAR_KEYWORD:
            open_ended = True
        elif p.kind in (inspect.Parameter.POSITIONAL_OR_KEYWORD, inspect.Parameter.KEYWORD_ONLY):
            found[name] = REQUIRED if p.default is inspect.Parameter.empty else p.default
    if open_ended:
        config = getattr(creator, "config_class", None)
        if not (isinstance(config, type) and dataclasses.is_dataclass(config)):
            return None
        for f in dataclasses.fields(config):
            if f.default is not dataclasses.MISSING:
                found.setdefault(f.name, f.default)
            elif f.default_factory is not dataclasses.MISSING:
                found.setdefault(f.name, f.default_factory())
            else:
                found.setdefault(f.name, REQUIRED)
    found.update(spec.kwargs or {})
    return found


def check_env_kwargs(env_id: str, env_kwargs: dict[str, Any]) -> dict[str, Any]:
    """Return ``env_kwargs`` if ``env_id`` takes every keyword in it; else a ValueError naming one.

    Only names are checked here (values are the env's to judge when it is made); an env whose
    keywords cannot be read (see :func:`env_keywords`) passes.
    """
    if not isinstance(env_kwargs, dict):
        raise ValueError(f"env kwargs must be a dict of keyword -> value, got {env_kwargs!r}")
    known = env_keywords(env_id)
    if known is None:
        return env_kwargs
    allowed = set(known) | set(_MAKE_KEYWORDS)
    unknown = sorted(set(env_kwargs) - allowed)
    if unknown:
        raise ValueError(f"unknown env keyword {unknown[0]!r} for {env_id}; known: {', '.join(sorted(known))}")
    return env_kwargs


def make_env(env_id: str, env_kwargs: dict[str, Any] | None = None, **extra: Any) -> gym.Env:
    """``gymnasium.make(env_id, **env_kwargs, **extra)`` after checking the id and keyword names."""
    kwargs = {**(env_kwargs or {}), **extra}
    check_env_kwargs(check_env_id(env_id), kwargs)
    return gym.make(env_id, **kwargs)
