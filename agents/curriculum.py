"""A start-state curriculum for OpenADGrasp-v0 training: some episodes start over the proposed grasp.

A policy that starts at home must first learn to reach before a grasp ever succeeds, while its
random grasp triggers spend the primitive's attempts far from the object. With
``openad-gym train --pregrasp-starts P --pregrasp-until N``, a share of the training episodes
(``P`` at the start, falling linearly to 0 at env step ``N``) reset with the reset option
``start="pregrasp"`` (envs/grasp.py): the open tool 5 cm over the grasp the observation proposes.
Evaluation episodes always start at home, and so do all training episodes after step ``N``.

:class:`PregraspStarts` (a Gymnasium wrapper, one per training env) draws which episodes do;
:class:`PregraspCurriculum` (an SB3 callback) sets the share before each rollout from the
model's step count, so a resumed run takes up the schedule where it stopped.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
from stable_baselines3.common.callbacks import BaseCallback


def check_share(share: float, name: str = "pregrasp share") -> float:
    """``share`` as a float in [0, 1]; else a ValueError naming it."""
    if isinstance(share, bool) or not isinstance(share, (int, float)) or not 0.0 <= float(share) <= 1.0:
        raise ValueError(f"{name} must be a number from 0 to 1, got {share!r}")
    return float(share)


def pregrasp_share(step: int, start: float, until: int) -> float:
    """The share of episodes starting over the proposal at env step ``step``: ``start`` falling
    linearly to 0 at ``until`` (0 from then on)."""
    if until <= 0 or step >= until:
        return 0.0
    return float(start) * (1.0 - step / until)


class PregraspStarts(gym.Wrapper):
    """Reset a share of episodes with ``options={"start": "pregrasp"}`` (the rest as asked)."""

    def __init__(self, env: gym.Env, share: float = 0.0, seed: int = 0):
        super().__init__(env)
        self.share = check_share(share)
        self._rng = np.random.default_rng([seed, 0x5EED])

    def set_pregrasp_share(self, share: float) -> None:
        """The share of the following resets that start over the proposal."""
        self.share = check_share(share)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        if seed is not None:  # a seeded reset seeds the draw too: the same run gives the same starts
            self._rng = np.random.default_rng([seed, 0x5EED])
        if self.share > 0.0 and self._rng.random() < self.share:
            options = {**(options or {}), "start": "pregrasp"}
        return self.env.reset(seed=seed, options=options)


class PregraspCurriculum(BaseCallback):
    """Before each rollout, set every training env's pregrasp share from the step count."""

    def __init__(self, start: float, until: int, verbose: int = 0):
        super().__init__(verbose)
        self.start = check_share(start, "pregrasp_starts (--pregrasp-starts)")
        self.until = int(until)

    def _on_rollout_start(self) -> None:
        share = pregrasp_share(int(self.model.num_timesteps), self.start, self.until)
        self.training_env.env_method("set_pregrasp_share", share)
        self.logger.record("curriculum/pregrasp_share", share)

    def _on_step(self) -> bool:
        return True
