"""Env wrappers for long training runs."""

from __future__ import annotations

import sys
from typing import Any

import gymnasium as gym

from openad_gym.envs.sampler import retry_seed


class RecoverEnvErrors(gym.Wrapper):
    """Turn an exception raised inside ``step`` into a truncated episode instead of a dead run.

    A long training run should not die on one rare simulation or perception error: the episode
    ends (``truncated=True``, ``info["failure"] = "env_error: ..."``, no reward) and the next
    reset starts afresh; a failing reset is retried with a seed derived from the episode seed
(``envs/sampler.py: retry_seed``: the same retry under the detector and under the oracle, so a
paired evaluation stays paired; an unseeded reset is retried unseeded). Every error is printed
    to stderr (so it is seen and can be fixed where it arises) and counted in ``errors``.
    ``ValueError`` from a bad action is *not* hidden: those are the caller's bug.
    """

    def __init__(self, env: gym.Env, max_reset_tries: int = 5):
        super().__init__(env)
        self.errors = 0
        self.max_reset_tries = max_reset_tries
        self._last_obs: Any = None
        self._last_info: dict[str, Any] = {}

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        for attempt in range(self.max_reset_tries):
            try:
                obs, info = self.env.reset(seed=retry_seed(seed, attempt), options=options)
                self._last_obs, self._last_info = obs, info
                return obs, info
            except Exception as err:  # noqa: BLE001 - reported, counted and retried
                self._report("reset", err)
                if attempt == self.max_reset_tries - 1:
                    raise
        raise RuntimeError("unreachable")

    def step(self, action):
        try:
            obs, reward, terminated, truncated, info = self.env.step(action)
        except Exception as err:  # noqa: BLE001 - reported, counted, episode truncated
            if isinstance(err, ValueError) and "action" in str(err):
                raise
            self._report("step", err)
            info = {**self._last_info, "is_success": False, "failure": f"env_error: {err}"}
            return self._last_obs, 0.0, False, True, info
        self._last_obs, self._last_info = obs, info
        return obs, reward, terminated, truncated, info

    def _report(self, where: str, err: Exception) -> None:
        self.errors += 1
        print(f"[RecoverEnvErrors] {where} raised {type(err).__name__}: {err} (error {self.errors}); "
              f"episode truncated", file=sys.stderr)
