"""Training callbacks: atomic checkpoints and per-goal success-rate evaluation that keeps the best model."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from stable_baselines3.common.callbacks import BaseCallback, EvalCallback
from stable_baselines3.common.vec_env import VecEnv

from openad_gym.agents import resume
from openad_gym.agents.policy_io import read_meta, save_policy

CHECKPOINT_PREFIX = "step_"


def checkpoint_dirs(checkpoints: Path | str) -> list[Path]:
    """The complete checkpoint folders under ``checkpoints``, oldest (fewest steps) first."""
    root = Path(checkpoints)
    if not root.is_dir():
        return []
    found = []
    for p in root.iterdir():
        if p.is_dir() and p.name.startswith(CHECKPOINT_PREFIX) and (p / "model.zip").is_file():
            try:
                found.append((int(p.name[len(CHECKPOINT_PREFIX):]), p))
            except ValueError:
                continue
    return [p for _, p in sorted(found)]


class AtomicCheckpointCallback(BaseCallback):
    """Every ``save_freq`` env steps, save model + ``VecNormalize`` as one policy folder.

    Checkpoints are taken between updates only (at the start of a rollout, and at the end of
    training), so a checkpoint's step count is the steps its weights were trained on: resuming
    from one ends where an uninterrupted run ends. With it goes the training loop's state of the
    same moment (``training_state.pkl``, agents/resume.py), so the resumed run also trains on the
    same data and random numbers, and ends with the same weights. Folders are named ``step_<num_timesteps>``;
    only the newest ``keep`` are kept. ``save_now`` writes one immediately (used when a run is
    interrupted; ``completed=True`` rewinds the step count to the last completed update first).
    """

    def __init__(self, directory: Path | str, save_freq: int, meta: dict[str, Any], keep: int = 3,
                 recipe: dict[str, Any] | None = None):
        super().__init__()
        self.recipe = recipe  # what the training envs were made with: the exact-resume state needs it (None: no state)
        if save_freq <= 0:
            raise ValueError(f"checkpoint save_freq must be positive, got {save_freq}")
        self.directory = Path(directory)
        self.save_freq = save_freq
        self.meta = meta
        self.keep = keep
        self._last_saved = 0
        self._state: tuple[int, bytes | None] | None = None  # (steps, pickled TrainingState) of the last update
        self.completed: int | None = None
        """``num_timesteps`` at the end of the last completed update (None before learn starts)."""

    def _init_callback(self) -> None:
        self._last_saved = self.model.num_timesteps
        self.completed = int(self.model.num_timesteps)

    def _on_rollout_start(self) -> None:
        # the previous rollout's update is done: every step counted so far has been trained on
        self.completed = int(self.model.num_timesteps)
        self._capture()  # what an exact resume needs (agents/resume.py)
        self._save_if_due()

    def _on_step(self) -> bool:
        return True

    def _on_training_end(self) -> None:
        self.completed = int(self.model.num_timesteps)
        self._capture()
        self._save_if_due()

    def _capture(self) -> None:
        if self.recipe is not None:
            self._state = (self.completed, resume.capture(self.model, self.recipe))

    def _save_if_due(self) -> None:
        if self.model.num_timesteps - self._last_saved >= self.save_freq:
            self.save_now()

    def save_now(self, completed: bool = False) -> Path:
        """Write a checkpoint of the current model now; returns its folder.

        With ``completed``, first set the model's step count back to the last completed update
        (the steps of a rollout cut off before its update are dropped, not counted untrained).
        """
        if completed and self.completed is not None and self.completed < self.model.num_timesteps:
            self.model.num_timesteps = self.completed
        steps = int(self.model.num_timesteps)
        path = self.directory / f"{CHECKPOINT_PREFIX}{steps}"
        vecnorm = self.model.get_vec_normalize_env()
        state = self._state[1] if self._state is not None and self._state[0] == steps else None
        save_policy(self.model, vecnorm, path, {**self.meta, "kind": "checkpoint"},
                    extra=None if state is None else {resume.STATE_FILE: state})
        self._last_saved = steps
        for old in checkpoint_dirs(self.directory)[: -self.keep]:
            _remove_tree(old)
        return path


def _remove_tree(path: Path) -> None:
    import shutil

    shutil.rmtree(path, ignore_errors=True)


class SaveBestCallback(BaseCallback):
    """Called by :class:`SuccessEvalCallback` on a new best: saves the policy folder ``best/``."""

    def __init__(self, directory: Path | str, meta: dict[str, Any]):
        super().__init__()
        self.directory = Path(directory)
        self.meta = meta

    def _on_step(self) -> bool:
        parent: SuccessEvalCallback = self.parent  # type: ignore[assignment]
        scores = {
            "eval_mean_reward": float(parent.last_mean_reward),
            "eval_success_rate": parent.last_success_rate,
            "eval_success_by_goal": parent.last_success_by_goal,
            "eval_episodes": parent.n_eval_episodes,
        }
        save_policy(self.model, self.model.get_vec_normalize_env(), self.directory,
                    {**self.meta, "kind": "best", "best_score": parent.best_score, **scores})
        return True


class SuccessEvalCallback(EvalCallback):
    """SB3's evaluation (logs ``eval/mean_reward`` and ``eval/success_rate``), ranking by success.

    Success is also logged per goal phrase (``info["goal"]`` at the end of each episode), as
    ``eval/success_rate/<goal>``, and kept in ``last_success_by_goal`` (and in ``best/policy.json``).

    The best model is the one with the highest success rate (ties broken by mean reward); it is
    saved through ``SaveBestCallback`` with its normalisation statistics. On resume, the best
    score so far is read back from ``best/policy.json`` so a worse model never replaces it.
    Before each evaluation SB3's ``EvalCallback`` copies the training env's ``VecNormalize``
    statistics into the eval env (``sync_envs_normalization``), so no extra syncing is needed.
    """

    def __init__(self, eval_env: VecEnv, best_dir: Path | str, meta: dict[str, Any],
                 eval_freq: int, n_eval_episodes: int, log_path: Path | str | None = None):
        self.best_dir = Path(best_dir)
        super().__init__(
            eval_env, callback_on_new_best=SaveBestCallback(best_dir, meta),
            n_eval_episodes=n_eval_episodes, eval_freq=eval_freq,
            log_path=str(log_path) if log_path else None, best_model_save_path=None,
            deterministic=True, verbose=1,
        )
        self.best_score = float(read_meta(self.best_dir).get("best_score", -float("inf")))
        self.last_success_rate: float | None = None
        self.last_success_by_goal: dict[str, float] = {}
        self._goal_success: dict[str, list[bool]] = {}

    def _log_success_callback(self, locals_: dict[str, Any], globals_: dict[str, Any]) -> None:
        super()._log_success_callback(locals_, globals_)
        info = locals_["info"]
        if locals_["done"] and info.get("is_success") is not None and info.get("goal") is not None:
            goal = str(info["goal"])
            results = self._goal_success.setdefault(goal, [])
            results.append(bool(info["is_success"]))
            # recorded at every episode end, so the value EvalCallback dumps is the whole evaluation's
            self.logger.record(f"eval/success_rate/{goal.replace('/', '_')}", sum(results) / len(results))

    def _on_step(self) -> bool:
        if not (self.eval_freq > 0 and self.n_calls % self.eval_freq == 0):
            return True
        # Rank by success rate: EvalCallback compares mean reward with best_mean_reward, so
        # give it a score that puts success first, and keep its reward logging as it is.
        self._is_success_buffer = []
        self._goal_success = {}
        best_before = self.best_score
        self.best_mean_reward = float("inf")  # stop the parent from triggering on reward
        cont = super()._on_step()
        success = float(sum(self._is_success_buffer) / len(self._is_success_buffer)) \
            if self._is_success_buffer else None
        self.last_success_rate = success
        self.last_success_by_goal = {g: sum(r) / len(r) for g, r in sorted(self._goal_success.items())}
        score = (success if success is not None else 0.0) * 1e6 + float(self.last_mean_reward)
        if score > best_before:
            self.best_score = score
            if self.callback_on_new_best is not None:
                cont = self.callback_on_new_best.on_step() and cont
        return cont
