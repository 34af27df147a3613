"""What a checkpoint needs beyond the weights for a resumed run to go on exactly as an unbroken one.

A PPO checkpoint (``model.zip`` + ``vecnormalize.pkl``) is taken between updates. Resuming from
the weights alone starts the envs over (new episodes from a new seed) and draws new random
numbers, so the resumed run trains on other data than the unbroken run would have. The
:class:`TrainingState` of the same moment holds the rest: every training env as it stood (a
deep copy: the episode, the simulation, the env's random generator, the wrappers' counters and a
scene pool's snapshots), ``VecNormalize``'s running returns, the model's last observation and
episode starts, its episode-info buffers, ``VecNormalize``'s statistics of that moment (the
``vecnormalize.pkl`` of an interrupted run's checkpoint has also counted the dropped steps), and the torch, NumPy and Python random states. It is
written beside the weights as ``training_state.pkl`` (taken at every rollout start, so an
interrupted run's checkpoint at its last completed update has one too); ``openad-gym train --resume`` restores it,
so a run cut into stints ends with the same weights as one run of the same budget
(``tests/test_resume.py``). Only a ``DummyVecEnv`` run's envs can be kept (a ``SubprocVecEnv``
keeps its envs in its workers): a resumed subproc run starts its envs over, as it always did.
"""

from __future__ import annotations

import pickle
import random
from collections import deque
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from stable_baselines3.common.vec_env import DummyVecEnv, VecEnv, VecNormalize

STATE_FILE = "training_state.pkl"
STATE_VERSION = 1


@dataclass
class TrainingState:
    """The training loop's state between two updates (see the module doc)."""

    num_timesteps: int
    recipe: dict[str, Any]  # what the envs were made with (env id, keywords, count, scene pool)
    envs: list[Any]  # deep copies of the DummyVecEnv's envs (wrappers included)
    returns: np.ndarray | None  # VecNormalize's running discounted returns, one per env
    obs_rms: Any  # VecNormalize's statistics then (an interrupted rollout's steps have moved the live ones)
    ret_rms: Any
    last_obs: Any
    last_original_obs: Any
    last_episode_starts: np.ndarray
    ep_info_buffer: list
    ep_success_buffer: list
    torch_rng: torch.Tensor
    numpy_rng: tuple
    python_rng: tuple
    version: int = STATE_VERSION


def _dummy(venv: VecEnv) -> DummyVecEnv | None:
    inner = venv.venv if isinstance(venv, VecNormalize) else venv
    return inner if isinstance(inner, DummyVecEnv) else None


def capture(model: Any, recipe: dict[str, Any]) -> bytes | None:
    """The pickled :class:`TrainingState` of ``model``'s training loop now (call between
    updates); None when its envs cannot be kept (not a DummyVecEnv). Pickling reads the live
    objects without rebuilding anything (an env is rebuilt only when the state is loaded), so
    taking it at every rollout start costs milliseconds."""
    dummy = _dummy(model.get_env())
    if dummy is None or model._last_obs is None:
        return None
    norm = model.get_vec_normalize_env()
    state = TrainingState(
        num_timesteps=int(model.num_timesteps),
        recipe=recipe,
        envs=dummy.envs,
        returns=None if norm is None else norm.returns,
        obs_rms=None if norm is None else norm.obs_rms,
        ret_rms=None if norm is None else norm.ret_rms,
        last_obs=model._last_obs,
        last_original_obs=getattr(model, "_last_original_obs", None),
        last_episode_starts=model._last_episode_starts,
        ep_info_buffer=list(model.ep_info_buffer or []),
        ep_success_buffer=list(model.ep_success_buffer or []),
        torch_rng=torch.get_rng_state(),
        numpy_rng=np.random.get_state(),
        python_rng=random.getstate(),
    )
    return pickle.dumps(state, protocol=pickle.HIGHEST_PROTOCOL)


def load(folder: Path) -> TrainingState | None:
    """The training state saved in checkpoint ``folder`` (None if it has none). A file that does
    not hold one is a ValueError naming it."""
    path = Path(folder) / STATE_FILE
    if not path.is_file():
        return None
    try:
        with path.open("rb") as f:
            state = pickle.load(f)
    except Exception as err:  # noqa: BLE001 - any unreadable pickle is the same error to the user
        raise ValueError(f"{path} is not a readable training state ({type(err).__name__}: {err}); "
                         f"delete it to resume from the weights alone") from None
    if not isinstance(state, TrainingState) or state.version != STATE_VERSION:
        raise ValueError(f"{path} does not hold a training state of version {STATE_VERSION}")
    return state


RETIRED_RECIPE = {"pregrasp_starts": 0.0, "scene_pool": None}
"""Recipe entries of options since removed, at the value that trained on the envs a run makes now
(removed after commit 60b4da3: the Grasp start curriculum, where a share of 0 was no curriculum,
and the training-time scene pool, where None was no pool)."""


def mismatch(state: TrainingState, recipe: dict[str, Any]) -> str | None:
    """Why ``state``'s envs are not the envs a run of ``recipe`` would train on (None: they are).
    A resume with other env keywords or env count trains on new envs."""
    old = {k: v for k, v in state.recipe.items() if k not in RETIRED_RECIPE or RETIRED_RECIPE[k] != v}
    changed = [k for k in sorted(set(old) | set(recipe)) if old.get(k) != recipe.get(k)]
    if not changed:
        return None
    return ", ".join(f"{k} {old.get(k)!r} -> {recipe.get(k)!r}" for k in changed)


def restore(model: Any, state: TrainingState) -> None:
    """Put ``state`` back into a model loaded from the same checkpoint, before ``learn``."""
    if state.num_timesteps != int(model.num_timesteps):
        raise ValueError(f"the training state is of step {state.num_timesteps}, the weights of step "
                         f"{model.num_timesteps}: they come from different checkpoints")
    venv = model.get_env()
    dummy = _dummy(venv)
    if dummy is None or len(dummy.envs) != len(state.envs):
        have = "a SubprocVecEnv" if dummy is None else f"{len(dummy.envs)} envs"
        raise ValueError(f"the training state holds {len(state.envs)} DummyVecEnv envs; this run has {have} "
                         f"(resume with the checkpoint's own n_envs and --vec-env dummy)")
    for old in dummy.envs:
        old.close()
    dummy.envs = state.envs
    norm = model.get_vec_normalize_env()
    if norm is not None and state.returns is not None:
        norm.returns, norm.obs_rms, norm.ret_rms = state.returns, state.obs_rms, state.ret_rms
    model._last_obs = state.last_obs
    model._last_original_obs = state.last_original_obs
    model._last_episode_starts = state.last_episode_starts
    model.ep_info_buffer = deque(state.ep_info_buffer, maxlen=model._stats_window_size)
    model.ep_success_buffer = deque(state.ep_success_buffer, maxlen=model._stats_window_size)
    torch.set_rng_state(state.torch_rng)
    np.random.set_state(state.numpy_rng)
    random.setstate(state.python_rng)
