"""``openad-gym demos bc``: behaviour cloning of a demos dataset into the PPO policy, for fine-tuning.

The cloned policy is the one PPO trains: the PPO section of the hyperparameter file for the
dataset's env id gives the policy class (``MultiInputPolicy``), ``policy_kwargs`` (``net_arch``),
the normalisation keywords and every PPO keyword, and the model is built exactly as
``openad-gym train`` builds it (:func:`agents.train.build_vec_env`, the same features
extractors). Its ``VecNormalize`` statistics come from the demos: the observation mean and
variance of every normalised key over the training episodes' observations, and the return
statistics from the demos' rewards run through the discounted sum ``VecNormalize`` keeps. So the
saved folder is a policy folder like any checkpoint (``model.zip``, ``vecnormalize.pkl``,
``policy.json`` with ``num_timesteps`` 0), and

- ``openad-gym evaluate --env ENV --policy DIR`` evaluates it;
- ``openad-gym train --env ENV --resume DIR --out RUN --timesteps N`` fine-tunes it with PPO
  (weights and normalisation statistics carry over; PPO's optimiser starts fresh).

The loss is the negative log-likelihood of the demo actions under the policy's diagonal Gaussian
(mean from the actor network, state-independent ``log_std``): maximum likelihood fits the mean
(for a fixed spread it is a per-dimension weighted MSE on the mean) *and* the spread, and that
spread is the exploration noise PPO starts fine-tuning with. A plain MSE on the mean would leave
``log_std`` at SB3's initial 0 (std 1 on actions in [-1, 1]), and PPO's first rollouts would
drown the cloned behaviour in noise. The scripted planner is nearly deterministic, so left alone
the likelihood would shrink the spread towards 0 and leave PPO nothing to explore with:
``log_std`` is kept at or above ``log_std_floor``. The critic is fitted to the demos' discounted,
normalised returns (``value_coef``; 0 turns it off), so PPO's first advantages are not those of
a random value net. Everything is seeded (torch, the minibatch order) and runs on one torch
thread: the same settings and dataset give the same weights.
"""

from __future__ import annotations

import argparse
import copy
import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from openad_gym.agents.config import HYPERPARAMS_DIR, check_int

_NOT_POLICY_KEYWORDS = ("perception", "detector", "render_mode")
"""Dataset env keywords a trained policy does not carry (perception is the evaluator's choice)."""
DEFAULT_HOLDOUT = 0.1
"""The share of episodes held out when ``--holdout`` is not given (none below :data:`DEFAULT_HOLDOUT_MIN`)."""
DEFAULT_HOLDOUT_MIN = 5
"""Below this many episodes the default holds none out (one held-out episode says little)."""


@dataclass
class BCSettings:
    """What one ``demos bc`` call does."""

    dataset: str | list[str]     # a dataset id (in root) or a dataset folder; several: their episodes together
    out: Path                    # the policy folder to write
    root: Path | None = None     # folder of datasets (default $MINARI_DATASETS_PATH or runs/minari)
    steps: int = 2000            # gradient steps
    batch_size: int = 256
    learning_rate: float = 1e-3  # Adam
    value_coef: float = 0.5      # weight of the critic's return regression (0: critic untouched)
    log_std_floor: float = math.log(0.2)
    holdout: float | None = None  # share of episodes held out for the reported error (None: see holdout_episodes)
    max_grad_norm: float = 0.5
    seed: int = 0
    hyperparams_dir: Path = HYPERPARAMS_DIR
    torch_threads: int = 1
    overwrite: bool = False
    progress_bar: bool = True

    def __post_init__(self) -> None:
        check_int(self.steps, "steps (--steps)")
        check_int(self.batch_size, "batch_size (--batch-size)")
        check_int(self.seed, "seed (--seed)", low=0)
        check_int(self.torch_threads, "torch_threads (--threads)")
        for name, low in (("learning_rate", 0.0), ("max_grad_norm", 0.0)):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not value > low:
                raise ValueError(f"{name} must be a number > {low}, got {value!r}")
        if isinstance(self.value_coef, bool) or not isinstance(self.value_coef, (int, float)) or self.value_coef < 0:
            raise ValueError(f"value_coef (--value-coef) must be a number >= 0, got {self.value_coef!r}")
        if self.holdout is not None and (isinstance(self.holdout, bool) or not isinstance(self.holdout, (int, float))
                                         or not 0.0 <= self.holdout < 1.0):
            raise ValueError(f"holdout (--holdout) must be a fraction in [0, 1), got {self.holdout!r}")
        if not isinstance(self.log_std_floor, (int, float)) or not math.isfinite(self.log_std_floor):
            raise ValueError(f"log_std_floor (--log-std-floor) must be a finite number, got {self.log_std_floor!r}")


@dataclass
class DemoArrays:
    """A dataset's steps as arrays: the observation each action was taken in, the action, the
    discounted return from that step on (raw rewards), and the episode each step came from."""

    observations: dict[str, np.ndarray] | np.ndarray
    actions: np.ndarray
    rewards: np.ndarray
    episode: np.ndarray
    episodes: int

    def take(self, mask: np.ndarray) -> "DemoArrays":
        obs = ({k: v[mask] for k, v in self.observations.items()} if isinstance(self.observations, dict)
               else self.observations[mask])
        return DemoArrays(obs, self.actions[mask], self.rewards[mask], self.episode[mask],
                          int(len(np.unique(self.episode[mask]))))


def demo_arrays(*datasets: Any) -> DemoArrays:
    """Every step of ``datasets`` (MinariDatasets; several: one after the other, episodes numbered
    on across them): obs ``t`` (of ``T + 1``), action, reward ``t``. Each episode is read and
    checked against its metadata (:func:`agents.demos.read_episodes`: a damaged one is a
    ValueError naming it)."""
    from openad_gym.agents.demos import read_episodes

    obs_parts: list[Any] = []
    actions, rewards, episode = [], [], []
    episodes = (ep for d in datasets for ep in read_episodes(d))
    for i, ep in enumerate(episodes):
        n = len(ep.rewards)
        if isinstance(ep.observations, dict):
            obs_parts.append({k: np.asarray(v)[:n] for k, v in ep.observations.items()})
        else:
            obs_parts.append(np.asarray(ep.observations)[:n])
        actions.append(np.asarray(ep.actions, dtype=np.float32))
        rewards.append(np.asarray(ep.rewards, dtype=np.float64))
        episode.append(np.full(n, i))
    if not actions:
        raise ValueError(f"dataset {', '.join(d.id for d in datasets)} has no episodes to clone")
    if isinstance(obs_parts[0], dict):
        obs: Any = {k: np.concatenate([p[k] for p in obs_parts]) for k in obs_parts[0]}
    else:
        obs = np.concatenate(obs_parts)
    return DemoArrays(obs, np.concatenate(actions), np.concatenate(rewards), np.concatenate(episode), len(actions))


def discounted_returns(rewards: np.ndarray, episode: np.ndarray, gamma: float) -> np.ndarray:
    """Per step, the discounted sum of the rewards from that step to its episode's end."""
    out = np.zeros(len(rewards), dtype=np.float64)
    running = 0.0
    for t in range(len(rewards) - 1, -1, -1):
        if t == len(rewards) - 1 or episode[t + 1] != episode[t]:
            running = 0.0
        running = rewards[t] + gamma * running
        out[t] = running
    return out


def running_returns(rewards: np.ndarray, episode: np.ndarray, gamma: float) -> np.ndarray:
    """The discounted running sum ``VecNormalize`` feeds its return statistics, step by step."""
    out = np.zeros(len(rewards), dtype=np.float64)
    running = 0.0
    for t in range(len(rewards)):
        if t > 0 and episode[t] != episode[t - 1]:
            running = 0.0
        running = running * gamma + rewards[t]
        out[t] = running
    return out


def fit_normalization(venv: Any, demos: DemoArrays, gamma: float) -> None:
    """Set ``venv``'s (a VecNormalize) observation and return statistics from ``demos``."""
    from stable_baselines3.common.running_mean_std import RunningMeanStd

    if isinstance(venv.obs_rms, dict):
        for key in venv.obs_rms:
            rms = RunningMeanStd(shape=venv.obs_rms[key].mean.shape)
            rms.update(np.asarray(demos.observations[key], dtype=np.float64))
            venv.obs_rms[key] = rms
    else:
        rms = RunningMeanStd(shape=venv.obs_rms.mean.shape)
        rms.update(np.asarray(demos.observations, dtype=np.float64))
        venv.obs_rms = rms
    ret = RunningMeanStd(shape=())
    ret.update(running_returns(demos.rewards, demos.episode, gamma))
    venv.ret_rms = ret


@dataclass
class BCResult:
    """Where the cloned policy went and what behaviour cloning measured (before -> after)."""

    out: Path
    env_id: str
    metrics: dict[str, Any] = field(default_factory=dict)
    wall_s: float = 0.0


def _policy_env_kwargs(env_id: str, dataset_kwargs: dict[str, Any], yaml_kwargs: dict[str, Any]) -> dict[str, Any]:
    """The env keywords of the cloned policy: the dataset's, minus perception and the like; a
    keyword the PPO section sets that the dataset's spec does not is the env's default there."""
    from openad_gym.agents.envs import env_keywords

    defaults = env_keywords(env_id) or {}
    kwargs = {k: defaults[k] for k in yaml_kwargs if k in defaults}
    kwargs.update({k: v for k, v in dataset_kwargs.items() if k not in _NOT_POLICY_KEYWORDS})
    return kwargs


def holdout_episodes(holdout: float | None, episodes: int) -> int:
    """How many of ``episodes`` whole episodes ``holdout`` holds out.

    ``None`` (no ``--holdout``): :data:`DEFAULT_HOLDOUT` of them, none below
    :data:`DEFAULT_HOLDOUT_MIN` episodes. A share given holds out ``round(holdout * episodes)``
    at any count (0: none), and it must hold out at least one episode and leave at least one to
    train on: else a ValueError naming the share and the counts, before any training.
    """
    if holdout is None:
        return int(round(DEFAULT_HOLDOUT * episodes)) if episodes >= DEFAULT_HOLDOUT_MIN else 0
    if holdout == 0:
        return 0
    n_hold = int(round(holdout * episodes))
    if n_hold == 0:
        raise ValueError(f"--holdout {holdout} of {episodes} episode{'s' * (episodes != 1)} holds out "
                         f"round({holdout} x {episodes}) = 0, so there would be no held-out error to report: "
                         f"give a larger share, or --holdout 0 to hold out none")
    if n_hold >= episodes:
        raise ValueError(f"--holdout {holdout} holds out {n_hold} of the {episodes} episodes, leaving none to "
                         f"train on: give a smaller share, or --holdout 0 to hold out none")
    return n_hold


def _split(demos: DemoArrays, n_hold: int, seed: int) -> tuple[DemoArrays, DemoArrays | None]:
    """Hold out ``n_hold`` whole episodes, drawn from ``seed`` (:func:`holdout_episodes`)."""
    if n_hold == 0:
        return demos, None
    held = np.random.default_rng(seed).choice(demos.episodes, size=n_hold, replace=False)
    mask = np.isin(demos.episode, held)
    return demos.take(~mask), demos.take(mask)


def behaviour_clone(s: BCSettings) -> BCResult:
    """Clone the dataset ``s.dataset`` into the PPO policy of its env id; save it to ``s.out``.

    Refused before any training: a bad setting (ValueError), an ``s.out`` that is a file or under
    one, or that exists without ``s.overwrite`` (FileExistsError, NotADirectoryError), a damaged
    dataset (FileNotFoundError, ValueError: :func:`agents.demos.load_demos`, :func:`demo_arrays`),
    a ``s.holdout`` that leaves no episode on one side (ValueError: :func:`holdout_episodes`), a
    dataset whose observation or action space is not the env's under the dataset's keywords
    (ValueError).
    """
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecNormalize
    from tqdm import tqdm

    from openad_gym.agents.demos import check_folder_path, dataset_env, load_demos
    from openad_gym.agents.extractors import default_policy_kwargs
    from openad_gym.agents.policies import check_same_space
    from openad_gym.agents.policy_io import save_policy
    from openad_gym.agents.train import TrainSettings, build_vec_env, machine_description, resolve_config

    out = Path(s.out)
    check_folder_path(out, "--out")
    if out.exists() and not s.overwrite:
        raise FileExistsError(f"--out {out} already exists; pass --overwrite to replace it, or another --out")
    names = [s.dataset] if isinstance(s.dataset, (str, Path)) else list(s.dataset)
    if not names:
        raise ValueError("no dataset given (--dataset)")
    datasets = [load_demos(name, s.root) for name in names]
    n_hold = holdout_episodes(s.holdout, sum(len(d.episode_indices) for d in datasets))
    dataset = datasets[0]
    env_id, dataset_kwargs = dataset_env(dataset)
    for other in datasets[1:]:  # one env configuration: the clone is made for one
        if dataset_env(other) != (env_id, dataset_kwargs):
            raise ValueError(f"dataset {other.id} was collected on {dataset_env(other)}, dataset {dataset.id} on "
                             f"{(env_id, dataset_kwargs)}: clone datasets of one env id and keywords together")
    yaml_cfg = resolve_config(TrainSettings(env_id=env_id, algo="ppo", hyperparams_dir=s.hyperparams_dir))
    env_kwargs = _policy_env_kwargs(env_id, dataset_kwargs, yaml_cfg.env_kwargs)
    cfg = resolve_config(TrainSettings(env_id=env_id, algo="ppo", env_kwargs=env_kwargs,
                                       hyperparams_dir=s.hyperparams_dir))
    cfg.env_kwargs = env_kwargs
    gamma = float(cfg.algo_kwargs.get("gamma", 0.99))
    demos = demo_arrays(*datasets)
    train_part, held_part = _split(demos, n_hold, s.seed)

    threads_before = torch.get_num_threads()
    torch.set_num_threads(s.torch_threads)
    start = time.time()
    build_cfg = copy.deepcopy(cfg)  # the env is only needed for its spaces: the oracle is cheap
    build_cfg.env_kwargs = {**env_kwargs, "perception": "oracle"}
    venv = build_vec_env(build_cfg, 1, s.seed, training=True)
    try:
        for d in datasets:
            check_same_space(d.observation_space, venv.observation_space, f"dataset {d.id}")
        if dataset.action_space.shape != venv.action_space.shape:
            raise ValueError(f"dataset {dataset.id} has actions of shape {dataset.action_space.shape}, "
                             f"{env_id} under {env_kwargs} takes {venv.action_space.shape}")
        if isinstance(venv, VecNormalize):
            fit_normalization(venv, train_part, gamma)
        torch.manual_seed(s.seed)
        kwargs = cfg.sb3_kwargs()
        kwargs["policy_kwargs"] = default_policy_kwargs(venv.observation_space, kwargs.get("policy_kwargs"))
        model = PPO(cfg.policy, venv, seed=s.seed, device="cpu", verbose=0, **kwargs)
        policy = model.policy

        def tensors(part: DemoArrays) -> tuple[Any, Any, Any]:
            obs = venv.normalize_obs(part.observations) if isinstance(venv, VecNormalize) else part.observations
            obs_t, _ = policy.obs_to_tensor(dict(obs) if isinstance(obs, dict) else obs)
            rewards = part.rewards
            if isinstance(venv, VecNormalize) and venv.norm_reward:
                rewards = np.asarray(venv.normalize_reward(rewards), dtype=np.float64)
            ret = discounted_returns(rewards, part.episode, gamma)
            return (obs_t, torch.as_tensor(part.actions, dtype=torch.float32),
                    torch.as_tensor(ret, dtype=torch.float32))

        def index(obs_t: Any, idx: Any) -> Any:
            return {k: v[idx] for k, v in obs_t.items()} if isinstance(obs_t, dict) else obs_t[idx]

        train_t = tensors(train_part)
        held_t = tensors(held_part) if held_part is not None else None
        low = torch.as_tensor(venv.action_space.low, dtype=torch.float32)
        high = torch.as_tensor(venv.action_space.high, dtype=torch.float32)

        def measure(t: tuple[Any, Any, Any]) -> dict[str, float]:
            obs_t, act_t, ret_t = t
            policy.set_training_mode(False)
            with torch.no_grad():
                values, log_prob, _ = policy.evaluate_actions(obs_t, act_t)
                mean = policy.get_distribution(obs_t).mode()
            return {"nll": float(-log_prob.mean()),
                    "action_mse": float(((torch.clamp(mean, low, high) - act_t) ** 2).mean()),
                    "value_mse": float(((values.flatten() - ret_t) ** 2).mean())}

        before = {"train": measure(train_t), **({"held_out": measure(held_t)} if held_t else {})}
        optimizer = torch.optim.Adam(policy.parameters(), lr=s.learning_rate)
        rng = np.random.default_rng(s.seed)
        n = len(train_part.actions)
        order, cursor = rng.permutation(n), 0
        bar = tqdm(range(s.steps), desc=f"bc {env_id}", disable=not s.progress_bar)
        policy.set_training_mode(True)
        for _ in bar:
            if cursor + min(s.batch_size, n) > n:
                order, cursor = rng.permutation(n), 0
            idx = torch.as_tensor(order[cursor:cursor + s.batch_size])
            cursor += s.batch_size
            obs_b, act_b, ret_b = index(train_t[0], idx), train_t[1][idx], train_t[2][idx]
            values, log_prob, _ = policy.evaluate_actions(obs_b, act_b)
            nll = -log_prob.mean()
            loss = nll + s.value_coef * ((values.flatten() - ret_b) ** 2).mean()
            optimizer.zero_grad()
            loss.backward()
            torch.nn.utils.clip_grad_norm_(policy.parameters(), s.max_grad_norm)
            optimizer.step()
            with torch.no_grad():
                policy.log_std.clamp_(min=s.log_std_floor)
            bar.set_postfix(nll=f"{nll.item():.3f}")
        after = {"train": measure(train_t), **({"held_out": measure(held_t)} if held_t else {})}
        policy.set_training_mode(False)
        wall = time.time() - start
        metrics = {
            "dataset": dataset.id if len(datasets) == 1 else [d.id for d in datasets],
            "dataset_path": (str(dataset.storage.data_path) if len(datasets) == 1
                             else [str(d.storage.data_path) for d in datasets]),
            "dataset_perception": dataset_kwargs.get("perception"),
            "episodes": demos.episodes, "holdout": s.holdout, "train_episodes": train_part.episodes,
            "held_out_episodes": held_part.episodes if held_part is not None else 0,
            "train_steps": int(n), "steps": s.steps, "batch_size": s.batch_size, "learning_rate": s.learning_rate,
            "value_coef": s.value_coef, "log_std_floor": s.log_std_floor, "seed": s.seed,
            "log_std": [float(x) for x in policy.log_std.detach()],
            "before": before, "after": after, "wall_s": wall,
        }
        meta = {"env_id": env_id, "algo": "ppo", "env_kwargs": env_kwargs, "seed": s.seed,
                "normalize": cfg.normalize, "budget_timesteps": cfg.n_timesteps, "kind": "bc",
                "bc": metrics, "machine": machine_description()}
        save_policy(model, venv if isinstance(venv, VecNormalize) else None, out, meta)
    finally:
        venv.close()
        torch.set_num_threads(threads_before)
    return BCResult(out, env_id, metrics, wall)


# Command line ------------------------------------------------------------------------------------

def add_bc_command(gsub: argparse._SubParsersAction) -> None:
    """Add ``demos bc`` to the ``demos`` group."""
    b = gsub.add_parser("bc", help="behaviour cloning of a demos dataset into the PPO policy (a policy folder)")
    b.add_argument("--dataset", required=True, nargs="+",
                   help="dataset id (in --root) or dataset folder; several: their episodes cloned together")
    b.add_argument("--root", type=Path, default=None, help="folder of datasets (default $MINARI_DATASETS_PATH or runs/minari)")
    b.add_argument("--out", type=Path, required=True, help="policy folder to write")
    b.add_argument("--steps", type=int, default=2000, help="gradient steps")
    b.add_argument("--batch-size", type=int, default=256)
    b.add_argument("--lr", type=float, default=1e-3, help="Adam learning rate")
    b.add_argument("--value-coef", type=float, default=0.5, help="weight of the critic's return fit (0: off)")
    b.add_argument("--log-std-floor", type=float, default=math.log(0.2), help="lower bound of the policy's log std")
    b.add_argument("--holdout", type=float, default=None,
                   help=f"share of episodes held out for the reported error (default {DEFAULT_HOLDOUT}, none "
                        f"below {DEFAULT_HOLDOUT_MIN} episodes; 0: none)")
    b.add_argument("--seed", type=int, default=0)
    b.add_argument("--hyperparams", type=Path, default=None, help="zoo hyperparameter file or folder (default: shipped)")
    b.add_argument("--threads", type=int, default=1, help="torch threads (default 1)")
    b.add_argument("--overwrite", action="store_true", help="replace an existing --out")
    b.add_argument("--no-progress", action="store_true")
    b.set_defaults(func=_bc)


def _bc(args: argparse.Namespace) -> int:
    result = behaviour_clone(BCSettings(
        dataset=args.dataset, out=args.out, root=args.root, steps=args.steps, batch_size=args.batch_size,
        learning_rate=args.lr, value_coef=args.value_coef, log_std_floor=args.log_std_floor,
        holdout=args.holdout, seed=args.seed, hyperparams_dir=args.hyperparams or HYPERPARAMS_DIR,
        torch_threads=args.threads, overwrite=args.overwrite, progress_bar=not args.no_progress,
    ))
    m = result.metrics
    for part in ("train", "held_out"):
        if part in m["after"]:
            b, a = m["before"][part], m["after"][part]
            print(f"{part}: nll {b['nll']:.3f} -> {a['nll']:.3f}, action MSE {b['action_mse']:.4f} -> "
                  f"{a['action_mse']:.4f}, value MSE {b['value_mse']:.3f} -> {a['value_mse']:.3f}")
    if not m["held_out_episodes"] and args.holdout is None:
        print(f"held_out: none ({m['episodes']} episodes; without --holdout none are held out below "
              f"{DEFAULT_HOLDOUT_MIN})")
    print(f"cloned {m['train_steps']} steps of {m['train_episodes']} episodes in {result.wall_s:.0f} s; "
          f"policy {result.out} (evaluate: openad-gym evaluate --env {result.env_id} --policy {result.out}; "
          f"fine-tune: openad-gym train --env {result.env_id} --resume {result.out} --out RUN)")
    return 0
