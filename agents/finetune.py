"""Fine-tuning a cloned policy with PPO: the levers that keep RL from undoing what the clone knows.

A behaviour clone's critic was fitted to the demonstrations' returns, not to its own: PPO's first
updates then follow advantages that are mostly the critic's error, and the actor drifts off the
clone before any reward signal arrives. Two callbacks address it, both as SB3 seams:

- :class:`CriticWarmup`: the actor is frozen (no gradient reaches it) until ``steps`` env steps,
  so the first updates fit only the critic to the policy's own returns;
- :class:`CloneAnchor`: after each PPO update, gradient steps on ``coef * KL(clone || policy)``
  over that update's observations pull the actor back toward the clone (an auxiliary phase, as
  in phasic policy gradient), so RL may move it only where the reward pays for it.

Both count absolute env steps and read the clone from its folder, so a run resumed in stints
behaves as an unbroken one. ``train --resume CLONE --critic-warmup N --anchor CLONE
--anchor-coef C --learning-rate LR`` sets them (agents/train.py).
"""

from __future__ import annotations

import random
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from stable_baselines3.common.callbacks import BaseCallback


@dataclass(frozen=True)
class FineTuneConfig:
    """The fine-tuning levers of one run (all off by default)."""

    critic_warmup: int = 0          # env steps with the actor frozen
    anchor: Path | None = None      # the clone's policy folder to stay near
    anchor_coef: float = 1.0        # weight of KL(clone || policy)
    anchor_epochs: int = 1          # passes over each update's observations
    learning_rate: float | None = None  # PPO's learning rate for the run (None: the checkpoint's)

    def __post_init__(self) -> None:
        if not isinstance(self.critic_warmup, int) or self.critic_warmup < 0:
            raise ValueError(f"critic_warmup (--critic-warmup) must be a whole number of env steps >= 0, "
                             f"got {self.critic_warmup!r}")
        if not (isinstance(self.anchor_coef, (int, float)) and np.isfinite(self.anchor_coef) and self.anchor_coef > 0):
            raise ValueError(f"anchor_coef (--anchor-coef) must be a positive number, got {self.anchor_coef!r}")
        if not isinstance(self.anchor_epochs, int) or self.anchor_epochs < 1:
            raise ValueError(f"anchor_epochs must be a whole number >= 1, got {self.anchor_epochs!r}")
        if self.learning_rate is not None and not (np.isfinite(self.learning_rate) and 0 < self.learning_rate < 1):
            raise ValueError(f"learning_rate (--learning-rate) must lie in (0, 1), got {self.learning_rate!r}")
        if self.anchor is not None and not (Path(self.anchor) / "model.zip").is_file():
            raise FileNotFoundError(f"anchor (--anchor) {self.anchor} is not a policy folder with a model.zip")

    @property
    def active(self) -> bool:
        return self.critic_warmup > 0 or self.anchor is not None or self.learning_rate is not None

    def callbacks(self) -> list[BaseCallback]:
        out: list[BaseCallback] = []
        if self.critic_warmup > 0:
            out.append(CriticWarmup(self.critic_warmup))
        if self.anchor is not None:
            out.append(CloneAnchor(self.anchor, self.anchor_coef, self.anchor_epochs))
        return out


@contextmanager
def kept_random_state():
    """Python's, NumPy's and torch's global random states as they were on entry, restored on exit."""
    states = random.getstate(), np.random.get_state(), torch.get_rng_state()
    try:
        yield
    finally:
        random.setstate(states[0])
        np.random.set_state(states[1])
        torch.set_rng_state(states[2])


def actor_parameters(policy) -> list[torch.nn.Parameter]:
    """The parameters only the action distribution uses (not the critic's, not shared ones)."""
    params = list(policy.mlp_extractor.policy_net.parameters()) + list(policy.action_net.parameters())
    if isinstance(getattr(policy, "log_std", None), torch.nn.Parameter):
        params.append(policy.log_std)
    if not policy.share_features_extractor:
        params += list(policy.pi_features_extractor.parameters())
    return params


class CriticWarmup(BaseCallback):
    """No gradient reaches the actor while ``model.num_timesteps < steps`` (checked at each rollout)."""

    def __init__(self, steps: int):
        super().__init__()
        self.steps = int(steps)
        self.frozen = False

    def _set_frozen(self, frozen: bool) -> None:
        for p in actor_parameters(self.model.policy):
            p.requires_grad_(not frozen)
        self.frozen = frozen

    def _on_training_start(self) -> None:
        self._set_frozen(self.model.num_timesteps < self.steps)

    def _on_rollout_start(self) -> None:
        if self.frozen and self.model.num_timesteps >= self.steps:
            self._set_frozen(False)

    def _on_step(self) -> bool:
        return True

    def _on_training_end(self) -> None:
        self._set_frozen(False)


class CloneAnchor(BaseCallback):
    """After each PPO update, ``epochs`` passes of minibatch steps on ``coef * KL(clone || policy)``
    over the observations of that update (kept from the end of its rollout)."""

    def __init__(self, clone: Path | str, coef: float = 1.0, epochs: int = 1, batch_size: int = 256):
        super().__init__()
        self.clone_path = Path(clone)
        self.coef, self.epochs, self.batch_size = float(coef), int(epochs), int(batch_size)
        self.last_kl: float | None = None
        self._obs: dict[str, np.ndarray] | np.ndarray | None = None

    def _on_training_start(self) -> None:
        algo = type(self.model)
        with kept_random_state():  # SB3's load seeds the global generators with the clone's seed
            self.clone = algo.load(str(self.clone_path / "model.zip"), device="cpu").policy
        self.clone.set_training_mode(False)
        for p in self.clone.parameters():
            p.requires_grad_(False)

    def _on_rollout_end(self) -> None:
        obs = self.model.rollout_buffer.observations  # (n_steps, n_envs, ...) per key
        flat = lambda a: a.reshape(-1, *a.shape[2:]).copy()  # noqa: E731
        self._obs = {k: flat(v) for k, v in obs.items()} if isinstance(obs, dict) else flat(obs)

    def _on_rollout_start(self) -> None:  # the previous rollout's update has just run
        self._anchor_phase()

    def _on_training_end(self) -> None:  # after the last update
        self._anchor_phase()

    def _anchor_phase(self) -> None:
        if self._obs is None:
            return
        policy = self.model.policy
        if not any(p.requires_grad for p in actor_parameters(policy)):  # the actor is frozen (CriticWarmup)
            self._obs = None
            return
        # a fresh optimizer each phase: nothing outside the model's weights carries over, so a run
        # resumed from a checkpoint (taken after this phase) goes on exactly as an unbroken one
        lr = float(self.model.lr_schedule(self.model._current_progress_remaining))
        optimizer = torch.optim.Adam(actor_parameters(policy), lr=lr)
        n = len(next(iter(self._obs.values()))) if isinstance(self._obs, dict) else len(self._obs)
        kls = []
        for _ in range(self.epochs):
            for idx in np.array_split(np.random.permutation(n), max(1, n // self.batch_size)):
                batch = ({k: v[idx] for k, v in self._obs.items()} if isinstance(self._obs, dict)
                         else self._obs[idx])
                obs_t, _ = policy.obs_to_tensor(batch)
                with torch.no_grad():
                    target = self.clone.get_distribution(obs_t).distribution
                kl = torch.distributions.kl_divergence(target, policy.get_distribution(obs_t).distribution)
                loss = self.coef * kl.sum(-1).mean()
                optimizer.zero_grad()
                loss.backward()
                optimizer.step()
                kls.append(float(loss.detach()) / self.coef)
        self.last_kl = float(np.mean(kls))
        self.logger.record("finetune/kl_to_clone", self.last_kl)
        self._obs = None

    def _on_step(self) -> bool:
        return True
