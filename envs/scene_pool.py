"""A training-time pool of perceived scenes, reused across resets (ManiSkill's reconfiguration idea).

A fresh reset draws an object, a pose and a goal, builds the scene, renders the depth camera and
runs the detector: about 100 ms (Touch) to 250 ms (Grasp, with its grasp plan) on one core, more
than all the steps of a short episode. :class:`ScenePool` keeps the last ``size`` fresh scenes as
:class:`~openad_gym.envs.base.SceneSnapshot` and starts each new episode on one of them, in turn,
until it has served ``reuse`` episodes; then that slot is drawn fresh. A replayed episode is the
snapshot's episode again from the very same initial state, so only the policy's choices differ;
one reset in ``reuse`` pays for perception.

Only unseeded resets without options are pooled (the autoresets of training). A reset with a seed
or options is passed through as it is and never enters the pool, so evaluation, which seeds every
episode, always draws fresh. ``openad-gym train`` puts the pool under the training envs only
(``scene_pool`` in ``agents/hyperparams/ppo.yaml``); ``policy.json`` never sees it.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import gymnasium


@dataclass(frozen=True)
class ScenePoolConfig:
    """``size`` scenes in the pool; each serves ``reuse`` episodes (1: every reset fresh)."""

    size: int = 8
    reuse: int = 4

    def __post_init__(self) -> None:
        for name in ("size", "reuse"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ValueError(f"scene pool {name} must be an int >= 1, got {value!r}")


class ScenePool(gymnasium.Wrapper):
    """Reuse perceived scenes across the unseeded resets of training (see the module doc)."""

    def __init__(self, env: gymnasium.Env, size: int = 8, reuse: int = 4) -> None:
        super().__init__(env)
        self.config = ScenePoolConfig(size, reuse)
        if not hasattr(env.unwrapped, "scene_snapshot"):
            raise ValueError(f"ScenePool needs an openad-gym env (scene_snapshot), got {type(env.unwrapped).__name__}")
        self._slots: list[list[Any]] = []  # [snapshot, episodes served]
        self._next = 0
        self.fresh_resets = 0
        self.replayed_resets = 0

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        if seed is not None or options:
            return self.env.reset(seed=seed, options=options)
        cfg = self.config
        if len(self._slots) < cfg.size:
            out = self._fresh()
            self._slots.append([self.env.unwrapped.scene_snapshot, 1])
            return out
        slot = self._slots[self._next]
        self._next = (self._next + 1) % cfg.size
        if slot[1] >= cfg.reuse:
            out = self._fresh()
            slot[0], slot[1] = self.env.unwrapped.scene_snapshot, 1
            return out
        slot[1] += 1
        self.replayed_resets += 1
        return self.env.reset(options={"scene": slot[0]})

    def _fresh(self):
        self.fresh_resets += 1
        return self.env.reset()
