"""Making the envs agents train and evaluate on, with clear errors for unknown ids."""

from __future__ import annotations

from typing import Any

import gymnasium as gym

OPENAD_ENV_IDS: tuple[str, ...] = ("OpenADTouch-v0", "OpenADGrasp-v0")


def check_env_id(env_id: str) -> str:
    """Return ``env_id`` if Gymnasium knows it (after registering openad-gym's envs), else raise."""
    import openad_gym  # noqa: F401  (registers the OpenAD envs)

    if env_id not in gym.registry:
        openad = [e for e in OPENAD_ENV_IDS if e in gym.registry]
        raise ValueError(
            f"unknown env id {env_id!r}; openad-gym envs: {', '.join(openad) or 'none registered'}"
        )
    return env_id


def make_env(env_id: str, env_kwargs: dict[str, Any] | None = None, **extra: Any) -> gym.Env:
    """``gymnasium.make(env_id, **env_kwargs, **extra)`` after checking the id."""
    check_env_id(env_id)
    return gym.make(env_id, **{**(env_kwargs or {}), **extra})
