"""``openad-gym demos collect | info | bc``: the scripted planner's episodes as a Minari dataset.

Minari (Farama) is the standard offline-RL dataset format of the Gymnasium ecosystem. A dataset
``openad/touch-scripted-v0`` lives in a local folder of datasets (``MINARI_DATASETS_PATH``-style:
``--root``, else ``$MINARI_DATASETS_PATH``, else ``runs/minari``) as::

    <root>/openad/namespace_metadata.json
    <root>/openad/touch-scripted-v0/data/metadata.json        dataset metadata (spaces, env spec, ...)
    <root>/openad/touch-scripted-v0/data/<i>/part-0.arrow     one episode (Arrow or Parquet files)
    <root>/openad/touch-scripted-v0/data/<i>/metadata.json    its seed, reset options, goal, success

Each episode holds the observations exactly as the env returned them (every key of the obs dict:
the region summary in ``state`` mode; the depth image and affordance mask in ``depth`` mode;
the cloud and its scores in ``pointcloud`` mode; images stored losslessly), the actions, rewards,
terminations and truncations, and a per-step ``is_success`` info. Its metadata carries the goal
phrase, the affordance it names, the category, the reset seed and options, and whether the
episode succeeded. Episodes follow the evaluation plan (:func:`agents.evaluate.plan_episodes`):
episode ``i`` resets with ``seed + i`` on the plan's goal and category, so a dataset is
reproducible and comparable with ``openad-gym evaluate --policy scripted``. The default first
seed, :data:`DEMO_SEED`, keeps demonstrations off the evaluation seeds this project reports on
(1000+, 2000+, 5000+): an evaluation episode is the same scene as the demo episode of the same
reset seed whenever the two plans draw the same goal and category there (59 of the 200 training
word episodes from seed 1000 were, for a 1,200-episode dataset from seed 0).

The recorded actions are the scripted planner's (:func:`~openad_gym.agents.scripted.scripted_policy`,
which plans on the env's perceived view). Only successful episodes are kept unless ``keep_all``. The dataset is written to a hidden temporary folder beside its final place and moved there
at the end: an interrupted or failed collection leaves no dataset (and an existing one, with
``overwrite``, is left as it was). Nothing here opens a network connection (no Minari remote).

Read one back with Minari itself: ``MINARI_DATASETS_PATH=<root>`` and
``minari.load_dataset("openad/touch-scripted-v0")``, or :func:`load_demos` (an id or a path).
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterator

import gymnasium as gym
import numpy as np
from tqdm import tqdm

from openad_gym.agents.config import HYPERPARAMS_DIR, check_int, load_algo_config
from openad_gym.agents.envs import OPENAD_ENV_IDS, check_env_kwargs, make_env
from openad_gym.agents.evaluate import (PERCEPTIONS, env_categories, env_task_affordances, env_unreachable, load_goals,
                                        plan_episodes)
from openad_gym.agents.interrupt import Terminated, sigterm_raises
from openad_gym.agents.wrappers import RecoverEnvErrors
from openad_gym.atomic import atomic_dir, write_json
from openad_gym.envs.sampler import plan_options

DEFAULT_ROOT = Path("runs/minari")
"""Where datasets go when neither ``--root`` nor ``$MINARI_DATASETS_PATH`` says."""
DATA_FORMATS = ("arrow", "parquet", "hdf5")
"""Minari's storage formats: Arrow IPC (the default here), Parquet (smaller), HDF5 (needs h5py)."""
DEMO_SEED = 10_000
"""Default first reset seed of a collection: above every evaluation seed range used here."""
ALGORITHM_NAME = "openad-gym scripted planner (openad_gym.agents.scripted.scripted_policy)"


def require_minari() -> Any:
    """Import Minari, or an ImportError saying how to install it (the ``demos`` extra)."""
    try:
        import minari
    except ImportError as err:
        raise ImportError(f"openad-gym demos needs Minari ({err}); install it with "
                          f"pip install -e '.[demos]' (minari[arrow]==0.5.4)") from None
    return minari


def default_root() -> Path:
    """The dataset folder: ``$MINARI_DATASETS_PATH`` if set, else :data:`DEFAULT_ROOT`."""
    env = os.environ.get("MINARI_DATASETS_PATH")
    return Path(env) if env else DEFAULT_ROOT


def default_dataset_id(env_id: str) -> str:
    """``openad/touch-scripted-v0`` for OpenADTouch-v0, ``openad/grasp-scripted-v0`` for Grasp."""
    task = "grasp" if "grasp" in env_id.lower() else "touch"
    return f"openad/{task}-scripted-v0"


def check_dataset_id(dataset_id: str) -> str:
    """Return ``dataset_id`` if Minari takes it (``(namespace/)name-v<version>``), else a ValueError."""
    from minari.dataset.minari_dataset import parse_dataset_id

    if not isinstance(dataset_id, str) or not dataset_id:
        raise ValueError(f"dataset id (--dataset-id) must be a string like openad/grasp-scripted-v0, "
                         f"got {dataset_id!r}")
    try:
        parse_dataset_id(dataset_id)  # a TypeError when the version is missing
    except (ValueError, TypeError):
        raise ValueError(f"bad dataset id {dataset_id!r} (--dataset-id): Minari ids read "
                         f"(namespace/)name-v<version>, e.g. openad/grasp-scripted-v0") from None
    return dataset_id


def demo_env_kwargs(env_id: str, env_kwargs: dict[str, Any] | None = None,
                    hyperparams_dir: Path = HYPERPARAMS_DIR) -> dict[str, Any]:
    """The env keywords demos are collected with (``perception`` apart).

    The PPO section's ``env_kwargs`` (so BC and PPO fine-tuning see the observation PPO trains
    on), then the control mode the scripted planner works best with (``pd_ee_delta_pos_yaw`` for
    Grasp: it turns the wrist), then the caller's ``env_kwargs``.
    """
    from openad_gym.agents.scripted import scripted_env_kwargs

    try:
        base = dict(load_algo_config(env_id, "ppo", hyperparams_dir).env_kwargs)
    except ValueError:
        base = {}  # no PPO section for this env id: the env's own defaults
    return {**base, **scripted_env_kwargs(env_id), **(env_kwargs or {})}


@dataclass
class CollectSettings:
    """What one ``demos collect`` call does."""

    env_id: str
    episodes: int = 100
    goals: str = "train"
    seed: int = DEMO_SEED
    perception: str = "detector"
    dataset_id: str | None = None  # default: openad/<task>-scripted-v0
    root: Path | None = None       # default: $MINARI_DATASETS_PATH or runs/minari
    env_kwargs: dict[str, Any] = field(default_factory=dict)
    keep_all: bool = False         # keep failed episodes too (their metadata says success=False)
    overwrite: bool = False
    data_format: str = "arrow"
    progress_bar: bool = True
    hyperparams_dir: Path = HYPERPARAMS_DIR

    def __post_init__(self) -> None:
        self.check()

    def check(self) -> None:
        """Raise a ValueError naming the first bad setting."""
        if self.env_id not in OPENAD_ENV_IDS:
            raise ValueError(f"env id {self.env_id!r} (--env) is not an openad-gym env; "
                             f"demos are collected on {', '.join(OPENAD_ENV_IDS)}")
        check_int(self.episodes, "episodes (--episodes)")
        check_int(self.seed, "seed (--seed)", low=0)
        if self.perception not in PERCEPTIONS:
            raise ValueError(f"unknown perception {self.perception!r} (--perception); use one of "
                             f"{', '.join(PERCEPTIONS)}")
        if not isinstance(self.env_kwargs, dict):
            raise ValueError(f"env_kwargs (--env-kwargs) must be a dict, got {self.env_kwargs!r}")
        if "perception" in self.env_kwargs:
            raise ValueError(f"--env-kwargs sets perception={self.env_kwargs['perception']!r}; "
                             f"choose the perception with --perception instead")
        if self.data_format not in DATA_FORMATS:
            raise ValueError(f"unknown data format {self.data_format!r} (--data-format); "
                             f"use one of {', '.join(DATA_FORMATS)}")
        require_minari()
        check_dataset_id(self.resolved_id)

    @property
    def resolved_id(self) -> str:
        """The dataset id (the default one when none was given)."""
        return self.dataset_id or default_dataset_id(self.env_id)

    @property
    def resolved_root(self) -> Path:
        """The folder of datasets, absolute (Minari's storage joins a relative one onto itself)."""
        return (Path(self.root) if self.root is not None else default_root()).absolute()


@dataclass
class CollectResult:
    """What a collection did; ``path`` is ``None`` when nothing was written (interrupted)."""

    dataset_id: str
    path: Path | None
    tried: int
    kept: int
    successes: int
    steps: int
    wall_s: float
    interrupted: bool = False


@dataclass
class _Episode:
    """One recorded episode, ready for Minari."""

    observations: dict[str, np.ndarray] | np.ndarray
    actions: np.ndarray
    rewards: np.ndarray
    terminations: np.ndarray
    truncations: np.ndarray
    successes: np.ndarray  # per step, info["is_success"] (reset included)
    info: dict[str, Any]   # the last step's info


def _stack(items: list[Any]) -> Any:
    """A list of observations (dicts of arrays, or arrays) as one (T, ...) array per key."""
    if isinstance(items[0], dict):
        return {k: np.stack([np.asarray(o[k]) for o in items]) for k in items[0]}
    return np.stack([np.asarray(o) for o in items])


def record_episode(env: gym.Env, policy: Any, seed: int, options: dict[str, Any]) -> _Episode:
    """Reset ``env`` with ``seed`` / ``options`` and run ``policy`` to the episode's end."""
    obs, info = env.reset(seed=seed, options=options)
    policy.reset(env, obs, info)
    observations, actions, rewards, terms, truncs = [obs], [], [], [], []
    successes = [bool(info.get("is_success", False))]
    while True:
        action = np.asarray(policy.act(obs))
        obs, reward, terminated, truncated, info = env.step(action)
        observations.append(obs)
        actions.append(action)
        rewards.append(float(reward))
        terms.append(bool(terminated))
        truncs.append(bool(truncated))
        successes.append(bool(info.get("is_success", False)))
        if terminated or truncated:
            break
    return _Episode(_stack(observations), np.stack(actions), np.asarray(rewards), np.asarray(terms),
                    np.asarray(truncs), np.asarray(successes), info)


def _ensure_namespaces(root: Path, dataset_id: str) -> None:
    """Mark each namespace folder of ``dataset_id`` as a Minari namespace (if not yet one)."""
    from minari.namespace import NAMESPACE_METADATA_FILENAME

    parts = dataset_id.split("/")[:-1]
    for i in range(1, len(parts) + 1):
        marker = root.joinpath(*parts[:i]) / NAMESPACE_METADATA_FILENAME
        if not marker.exists():
            write_json(marker, {})


def check_folder_path(path: Path | str, what: str) -> None:
    """Refuse, naming it, a folder that cannot be made at ``path`` (``what`` says which argument):
    ``path`` is a file (FileExistsError), or the nearest of its parents that exists is one
    (NotADirectoryError). Called before any episode runs or any training starts."""
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise FileExistsError(f"{what} {path} is a file, not a folder")
    parent = path.absolute().parent
    while not parent.exists():
        parent = parent.parent
    if not parent.is_dir():
        raise NotADirectoryError(f"{what} {path}: {parent} is a file, not a folder")


def _requirements() -> list[str]:
    from importlib.metadata import PackageNotFoundError, version

    found = []
    for name in ("openad-gym", "gymnasium", "mujoco", "minari"):
        try:
            found.append(f"{name}=={version(name)}")
        except PackageNotFoundError:
            pass
    return found


def collect(s: CollectSettings, policy_factory: Callable[[gym.Env], Any] | None = None) -> CollectResult:
    """Run the scripted planner on ``s.episodes`` planned episodes and write the Minari dataset.

    ``policy_factory(env)`` replaces the scripted planner (the default) with another policy of
    the evaluator's protocol. Refused before anything runs: a bad setting (ValueError), an
    existing dataset without ``s.overwrite`` (FileExistsError). No episode kept: ValueError, and
    nothing written. Interrupted (Ctrl-C, SIGTERM): nothing written, ``interrupted=True``.
    """
    s.check()
    minari = require_minari()
    from minari.data_collector.episode_buffer import EpisodeBuffer
    from minari.dataset.minari_storage import MinariStorage

    if s.data_format == "hdf5":
        try:
            import h5py  # noqa: F401
        except ImportError:
            raise ImportError("--data-format hdf5 needs h5py (pip install 'minari[hdf5]'); "
                              "or use arrow / parquet") from None
    dataset_id, root = s.resolved_id, s.resolved_root
    final = root / dataset_id
    check_folder_path(root, "--root")
    check_folder_path(final, f"dataset {dataset_id} (--dataset-id) at")
    if final.exists() and not s.overwrite:
        raise FileExistsError(f"dataset {dataset_id} already exists at {final}; pass --overwrite to "
                              f"replace it, or another --dataset-id")
    goals = load_goals(s.goals)
    kwargs = demo_env_kwargs(s.env_id, s.env_kwargs, s.hyperparams_dir)
    check_env_kwargs(s.env_id, kwargs)
    base = make_env(s.env_id, {**kwargs, "perception": s.perception})
    env = RecoverEnvErrors(base)  # an env error ends that episode as a failure (never kept)
    tried = kept = successes = steps = 0
    start = time.time()
    with sigterm_raises():
        try:
            from openad_gym.agents.policies import make_policy

            policy = policy_factory(env) if policy_factory is not None else make_policy("scripted", env, s.env_id, s.seed)
            keep_all = s.keep_all
            plans = plan_episodes(goals, env_categories(env), s.episodes, s.seed, env_task_affordances(env),
                                  env_unreachable(env))
            with atomic_dir(final) as tmp:
                storage = MinariStorage.new(
                    tmp / "data", observation_space=base.observation_space, action_space=base.action_space,
                    env_spec=base.spec, data_format=s.data_format, jpeg_encoding=False)
                storage.update_metadata({
                    "dataset_id": dataset_id, "minari_version": minari.__version__,
                    "algorithm_name": ALGORITHM_NAME, "author": {"openad-gym"},
                    "description": (f"{'All' if keep_all else 'Successful'} episodes of the scripted planner "
                                    f"({getattr(policy, 'name', 'policy')}) on {s.env_id} with {s.perception} "
                                    f"perception, goals {s.goals!r}, episodes planned from seed {s.seed} "
                                    f"(openad-gym demos collect)"),
                    "requirements": _requirements(),
                })
                bar = tqdm(plans, desc=f"demos {s.env_id} / {s.perception}", disable=not s.progress_bar)
                for plan in bar:
                    options = plan_options(plan)
                    errors_before = env.errors
                    ep = record_episode(env, policy, plan.seed, options)
                    tried += 1
                    success = bool(ep.successes.any())
                    successes += success
                    if success or keep_all:
                        storage.update_episodes([EpisodeBuffer(
                            seed=plan.seed, options=options, observations=ep.observations, actions=ep.actions,
                            rewards=ep.rewards, terminations=ep.terminations, truncations=ep.truncations,
                            infos={"is_success": [bool(x) for x in ep.successes]})])
                        storage.update_episode_metadata([{
                            "plan_index": plan.index, "goal": plan.goal.phrase, "affordance": plan.goal.affordance,
                            "goal_seen": plan.goal.seen, "category": str(ep.info.get("category", plan.category)),
                            "success": success, "length": int(len(ep.rewards)), "return": float(ep.rewards.sum()),
                            "failure": str(ep.info.get("failure") or ""), "env_errors": env.errors - errors_before,
                            "perception": s.perception,
                        }], [kept])
                        kept += 1
                        steps += len(ep.rewards)
                    bar.set_postfix(kept=kept, success=f"{successes / tried:.2f}")
                if kept == 0:
                    raise ValueError(f"none of the {tried} episodes succeeded, so there is nothing to keep; "
                                     f"nothing written (collect more --episodes, or keep failures with --all)")
                storage.update_metadata({"openad_gym": {
                    "env_id": s.env_id, "env_kwargs": kwargs, "perception": s.perception, "goals": s.goals,
                    "seed": s.seed, "teacher": getattr(policy, "name", "scripted"),
                    "episodes_tried": tried, "episodes_kept": kept, "successes": successes,
                    "success_rate": successes / tried, "keep_all": keep_all,
                    "wall_s": time.time() - start,
                }})
            _ensure_namespaces(root, dataset_id)
        except (KeyboardInterrupt, Terminated):
            print(f"interrupted after {tried} of {s.episodes} episodes; no dataset written "
                  f"({final} {'left as it was' if final.exists() else 'does not exist'})", file=sys.stderr)
            return CollectResult(dataset_id, None, tried, kept, successes, steps, time.time() - start, True)
        finally:
            env.close()
    return CollectResult(dataset_id, final, tried, kept, successes, steps, time.time() - start)


def dataset_data_path(dataset: str | Path, root: Path | None = None) -> Path:
    """The ``data`` folder of a dataset given as an id (in ``root``) or as a path.

    A path may name the dataset folder (holding ``data/``) or its ``data/`` folder itself.
    """
    path = Path(dataset)
    for candidate in (path / "data", path):
        if (candidate / "metadata.json").is_file():
            return candidate
    where = Path(root) if root is not None else default_root()
    if where.exists() and not where.is_dir():
        raise NotADirectoryError(f"--root {where} is a file, not a folder of datasets (looking for dataset "
                                 f"{str(dataset)!r})")
    by_id = where / str(dataset) / "data"
    if (by_id / "metadata.json").is_file():
        return by_id
    raise FileNotFoundError(f"no Minari dataset {dataset!r}: not a dataset folder, and no dataset of that id "
                            f"in {where} (--root, or $MINARI_DATASETS_PATH)")


def load_demos(dataset: str | Path, root: Path | None = None) -> Any:
    """The :class:`minari.MinariDataset` of an id (in ``root``) or a path (no download, ever).

    Its metadata must parse and every episode it counts must have its files
    (:func:`check_episode_files`); the episodes' data is read later (:func:`read_episodes`).
    """
    require_minari()
    from minari import MinariDataset

    data = dataset_data_path(dataset, root)
    try:
        ds = MinariDataset(data)
    except (ValueError, KeyError, TypeError, AssertionError) as err:  # a JSONDecodeError is a ValueError
        raise ValueError(f"dataset {str(dataset)!r}: cannot read its metadata {data / 'metadata.json'} "
                         f"({type(err).__name__}: {err})") from err
    check_episode_files(ds)
    return ds


def _data_format(dataset: Any) -> str:
    return str(getattr(dataset.storage, "FORMAT", "") or dataset.storage.metadata.get("data_format", ""))


def check_episode_files(dataset: Any) -> None:
    """Every episode ``dataset``'s metadata counts has its folder, ``metadata.json`` and a data
    file (Arrow / Parquet; HDF5: the one data file), else a FileNotFoundError naming the dataset,
    the episode and the missing file. Only looks for the files (:func:`read_episodes` reads them)."""
    data, fmt, n = Path(dataset.storage.data_path), _data_format(dataset), len(dataset.episode_indices)
    if fmt == "hdf5":
        from minari.dataset._storages.hdf5_storage import _MAIN_FILE_NAME

        if not (data / _MAIN_FILE_NAME).is_file():
            raise FileNotFoundError(f"dataset {dataset.id} ({data}) is damaged: its data file "
                                    f"{data / _MAIN_FILE_NAME} is missing")
        return
    for i in dataset.episode_indices:
        folder = data / str(i)
        if not folder.is_dir():
            missing = f"its folder {folder} is missing"
        elif not (folder / "metadata.json").is_file():
            missing = f"its metadata file {folder / 'metadata.json'} is missing"
        elif not any(folder.glob(f"*.{fmt}")):
            missing = f"its folder {folder} holds no .{fmt} data file"
        else:
            continue
        raise FileNotFoundError(f"dataset {dataset.id} ({data}) is damaged: episode {i} (of the {n} its "
                                f"metadata counts) is missing: {missing}")


def read_episodes(dataset: Any) -> Iterator[Any]:
    """Each episode of ``dataset`` (a :class:`minari.EpisodeData`), read one at a time and checked.

    An episode whose data does not read (a truncated or corrupt file) or disagrees with its
    metadata (``T`` rewards, actions, terminations, truncations, ``T + 1`` observations) is a
    ValueError naming the dataset, the episode and its files: a damaged dataset never passes
    for a smaller one.
    """
    data, fmt = Path(dataset.storage.data_path), _data_format(dataset)
    for i, meta in zip(dataset.episode_indices, episode_metadata(dataset)):
        where = data / str(i) if fmt != "hdf5" else data
        try:
            ep = next(iter(dataset.iterate_episodes([i])))
        except Exception as err:  # pyarrow / h5py / Minari's decoding: the file is not what the metadata says
            raise ValueError(f"dataset {dataset.id}: episode {i} cannot be read ({where}): "
                             f"{type(err).__name__}: {err}") from err
        steps = meta.get("total_steps")
        obs = ep.observations if isinstance(ep.observations, dict) else {"": ep.observations}
        found = {"rewards": len(ep.rewards), "actions": len(ep.actions), "terminations": len(ep.terminations),
                 "truncations": len(ep.truncations),
                 **{f"observations{'.' + k if k else ''}": len(v) for k, v in obs.items()}}
        expected = {k: steps + 1 if k.startswith("observations") else steps for k in found} if isinstance(
            steps, int) else {}
        wrong = [f"{n} {k} (expected {expected.get(k)})" for k, n in found.items() if n != expected.get(k)]
        if wrong:
            raise ValueError(f"dataset {dataset.id}: episode {i} ({where}) is damaged: its metadata says "
                             f"total_steps={steps!r}, its data holds {', '.join(wrong)}")
        yield ep


def episode_metadata(dataset: Any) -> list[dict[str, Any]]:
    """Per episode of ``dataset``: seed, reset options, goal, affordance, category, success, ...

    An episode metadata file that does not parse is a ValueError naming the dataset and episode.
    """
    out = []
    for i in dataset.episode_indices:
        try:
            out.extend(dataset.storage.get_episode_metadata([i]))
        except (OSError, ValueError, KeyError) as err:  # a JSONDecodeError is a ValueError
            raise ValueError(f"dataset {dataset.id}: the metadata of episode {i} cannot be read "
                             f"({dataset.storage.data_path}): {type(err).__name__}: {err}") from err
    return out


def dataset_env(dataset: Any) -> tuple[str, dict[str, Any]]:
    """The env id and ``gymnasium.make`` keywords the dataset was collected with."""
    spec = dataset.env_spec
    if spec is None:
        raise ValueError(f"dataset {dataset.id} records no env spec; it was not written by openad-gym demos")
    return spec.id, dict(spec.kwargs or {})


# Command line ------------------------------------------------------------------------------------

def add_commands(sub: argparse._SubParsersAction) -> None:
    """Add the ``demos`` group (``collect``, ``info``, ``bc``) to the top-level parser."""
    from openad_gym.agents.commands import _json_dict

    g = sub.add_parser("demos", help="scripted demonstrations as a Minari dataset; behaviour cloning from them")
    gsub = g.add_subparsers(dest="demos_command", metavar="SUBCOMMAND", required=True)

    c = gsub.add_parser("collect", help="run the scripted planner, write its successful episodes as a Minari dataset")
    c.add_argument("--env", required=True, help=f"env id: {' or '.join(OPENAD_ENV_IDS)}")
    c.add_argument("--episodes", type=int, required=True, help="episodes to run (the plan of openad-gym evaluate)")
    c.add_argument("--goals", default="train", help="train | synonyms | all | goal file")
    c.add_argument("--seed", type=int, default=DEMO_SEED,
                   help=f"episode i resets with seed + i (default {DEMO_SEED}: off the evaluation seeds)")
    c.add_argument("--perception", default="detector", help="detector (default) or oracle")
    c.add_argument("--dataset-id", default=None, help="Minari id (default openad/<task>-scripted-v0)")
    c.add_argument("--root", type=Path, default=None,
                   help=f"folder of datasets (default $MINARI_DATASETS_PATH, else {DEFAULT_ROOT})")
    c.add_argument("--all", action="store_true", help="keep failed episodes too (metadata success=False)")
    c.add_argument("--overwrite", action="store_true", help="replace an existing dataset of that id")
    c.add_argument("--env-kwargs", type=_json_dict, default={}, help="JSON object of gymnasium.make keywords")
    c.add_argument("--data-format", default="arrow", choices=DATA_FORMATS)
    c.add_argument("--no-progress", action="store_true")
    c.set_defaults(func=_collect)

    i = gsub.add_parser("info", help="summarise a demos dataset (episodes, steps, goals, success)")
    i.add_argument("--dataset", required=True, help="dataset id (in --root) or folder")
    i.add_argument("--root", type=Path, default=None)
    i.set_defaults(func=_info)

    from openad_gym.agents.bc import add_bc_command

    add_bc_command(gsub)


def _collect(args: argparse.Namespace) -> int:
    result = collect(CollectSettings(
        env_id=args.env, episodes=args.episodes, goals=args.goals, seed=args.seed, perception=args.perception,
        dataset_id=args.dataset_id, root=args.root, env_kwargs=args.env_kwargs, keep_all=args.all,
        overwrite=args.overwrite,
        data_format=args.data_format, progress_bar=not args.no_progress,
    ))
    if result.interrupted:
        return 130
    print(f"kept {result.kept} of {result.tried} episodes ({result.successes} successful, "
          f"{result.steps} steps) in {result.wall_s:.0f} s; dataset {result.dataset_id} at {result.path}")
    return 0


def _info(args: argparse.Namespace) -> int:
    ds = load_demos(args.dataset, args.root)
    metas = episode_metadata(ds)
    env_id, kwargs = dataset_env(ds)
    steps = sum(len(ep) for ep in read_episodes(ds))  # every episode read: a damaged one is an error
    if steps != ds.storage.total_steps:
        raise ValueError(f"dataset {ds.id} ({ds.storage.data_path}): its metadata says {ds.storage.total_steps} "
                         f"steps, its {ds.total_episodes} episodes hold {steps}")
    goals: dict[str, int] = {}
    for m in metas:
        goals[m.get("goal", "?")] = goals.get(m.get("goal", "?"), 0) + 1
    ok = sum(bool(m.get("success")) for m in metas)
    print(f"{ds.id}: {ds.total_episodes} episodes, {steps} steps, {ok} successful; env {env_id} {kwargs}")
    print("goals: " + ", ".join(f"{g} {n}" for g, n in sorted(goals.items())))
    print(f"data: {ds.storage.data_path}")
    return 0
