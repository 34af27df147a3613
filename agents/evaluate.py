"""``openad-gym evaluate``: language-conditioned success rates of a policy on an openad-gym env.

Episodes cycle through the goal phrases (each with a category that carries the phrase's
affordance, drawn from the evaluation seed), so every phrase gets about ``episodes / n_goals``
episodes. Episode ``i`` resets with ``seed + i`` and the same goal and category under every
perception mode, so detector and oracle runs are paired. Results: see :mod:`report`.

A trained policy folder is evaluated on the env it was trained on (its ``policy.json``'s env id)
and under its env keywords; see :func:`check_policy_env` for which keywords ``--env-kwargs`` may
change. ``--force`` runs it anyway (the observation-space check still applies).

``--out`` is checked before any episode runs (:func:`check_out`): a folder that already holds
files is refused unless ``--overwrite``; the report (recordings included) is built in a temporary
folder beside it and takes its place whole at the end, so no file of an earlier report survives.
Ctrl-C (or SIGTERM) drops the episode in progress and stops the run: the episodes done so far are
written as a report marked partial (``summary.json``: ``"partial": true``), and ``evaluate``
returns with ``interrupted=True`` (the command line exits 130).
"""

from __future__ import annotations

import os
import sys
import time
from contextlib import nullcontext
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import gymnasium as gym
import numpy as np
from tqdm import tqdm

from openad_gym.agents.config import check_int
from openad_gym.agents.envs import REQUIRED, check_env_id, env_keywords, make_env
from openad_gym.agents.interrupt import Terminated, sigterm_raises
from openad_gym.agents.policies import BASELINE_SPECS, make_policy, shipped_policy_dir
from openad_gym.agents.policy_io import EVALUATION_KEYWORDS, read_meta, resolve_policy_dir, same_value
from openad_gym.agents.wrappers import RecoverEnvErrors
from openad_gym.agents.report import EpisodeRecord, format_table, partial_note, summarize, write_report
from openad_gym.atomic import atomic_dir
from openad_gym.envs.goals import UNREACHABLE, Goal, is_seen, resolve_goal_set
from openad_gym.envs.sampler import EpisodePlan, EpisodeSampler, plan_options
from openad_gym.vocabulary import CATEGORIES

PERCEPTIONS = ("detector", "oracle")


@dataclass
class EvalSettings:
    """What one ``evaluate`` call does."""

    env_id: str
    policy: str = "default"
    goals: str | list[Goal] = "train"
    episodes: int = 100
    seed: int = 0
    perceptions: tuple[str, ...] = ("detector",)
    out: Path | None = None
    video: int = 0
    env_kwargs: dict[str, Any] = field(default_factory=dict)
    progress_bar: bool = True
    force: bool = False  # run a policy on another env id / keywords than it was trained with
    ray: str | None = None  # run the episodes on Ray: "local", "auto" or HOST:PORT (agents/ray_eval.py)
    ray_workers: int | None = None  # Ray actors (default: one per cluster CPU)
    overwrite: bool = False  # replace an --out folder that already holds files (an earlier report)

    def __post_init__(self) -> None:
        self.check()

    def check(self) -> None:
        """Raise a ValueError naming the first bad setting."""
        check_int(self.episodes, "episodes (--episodes)")
        check_int(self.seed, "seed (--seed)", low=0)
        check_int(self.video, "video (--video)", low=0)
        if self.ray_workers is not None:
            check_int(self.ray_workers, "ray_workers (--ray-workers)", low=1)
        if not self.perceptions:
            raise ValueError(f"no perception mode given (--perception); use one or more of {', '.join(PERCEPTIONS)}")
        for p in self.perceptions:
            if p not in PERCEPTIONS:
                raise ValueError(f"unknown perception {p!r}; use one or more of {', '.join(PERCEPTIONS)}")
        for p in dict.fromkeys(self.perceptions):
            if self.perceptions.count(p) > 1:
                raise ValueError(f"perception {p!r} is given {self.perceptions.count(p)} times "
                                 f"(--perception {','.join(self.perceptions)}); name each mode once")
        if not isinstance(self.env_kwargs, dict):
            raise ValueError(f"env_kwargs (--env-kwargs) must be a dict, got {self.env_kwargs!r}")
        if "perception" in self.env_kwargs:
            raise ValueError(f"--env-kwargs sets perception={self.env_kwargs['perception']!r}; "
                             f"choose the perception with --perception instead")


def load_goals(goals: str | list[Goal]) -> list[Goal]:
    """The goal list of ``--goals``: ``train``, ``synonyms``, ``all``, a goal file, or a list."""
    if isinstance(goals, str) and goals not in ("train", "synonyms", "all"):
        path = Path(goals)
        if not path.exists():
            raise FileNotFoundError(f"goal file not found: {goals} (or use train, synonyms, all)")
        from openad_gym.envs.goals import load_goal_file

        return load_goal_file(path)
    return resolve_goal_set(goals)


def check_out(out: Path | str, overwrite: bool = False) -> None:
    """Refuse an ``--out`` the report cannot go to, naming it, before any episode runs.

    ``out`` must be a folder or not exist yet, under folders (not files) this process can write
    in; a folder that already holds files (an earlier report) needs ``overwrite``.
    """
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise FileExistsError(f"--out {out} is a file, not a folder; give a folder for the report")
    if out.is_dir() and any(out.iterdir()) and not overwrite:
        raise FileExistsError(f"--out {out} already holds files (an earlier report?); pass --overwrite to "
                              f"replace it as a whole, or give another --out")
    parent = out.absolute().parent
    while not parent.exists():
        parent = parent.parent
    if not parent.is_dir():
        raise NotADirectoryError(f"--out {out}: {parent} is a file, not a folder")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise PermissionError(f"--out {out}: cannot write in {parent}")


def env_categories(env: gym.Env) -> tuple[str, ...]:
    """The categories the env draws objects from (its sampler's: an object library's when it
    draws from one; all categories if it does not say)."""
    u = env.unwrapped
    cats = (getattr(getattr(u, "sampler", None), "categories", None)
            or getattr(getattr(u, "cfg", None), "categories", None) or getattr(u, "categories", None))
    return tuple(cats) if cats else CATEGORIES


def env_task_affordances(env: gym.Env) -> tuple[str, ...] | None:
    """The affordances the env's task can be scored on (``None``: all of them)."""
    return getattr(env.unwrapped, "task_affordances", None)


def env_unreachable(env: gym.Env) -> frozenset[tuple[str, str]]:
    """The (category, affordance) pairs the env's task never draws (envs/goals.py)."""
    return getattr(env.unwrapped, "unreachable", UNREACHABLE)


def plan_episodes(goals: list[Goal], categories: tuple[str, ...], episodes: int, seed: int,
                  task_affordances: tuple[str, ...] | None = None,
                  unreachable: frozenset[tuple[str, str]] = UNREACHABLE) -> list[EpisodePlan]:
    """Cycle through the goals the task can draw; a random category that carries each reachably.

    Goals of affordances outside ``task_affordances``, or carried by no category where a gripper
    can reach them (envs/goals.py ``UNREACHABLE``), are left out of the plan. The draw rules are
    the env's own (:class:`~openad_gym.envs.sampler.EpisodeSampler`).
    """
    sampler = EpisodeSampler(goals, tuple(categories), task_affordances, "this env", require_drawable=False,
                             unreachable=unreachable)
    return sampler.plan(episodes, seed)


def run_episode(env: gym.Env, policy: Any, plan: EpisodePlan, perception: str,
                on_frame: Callable[[np.ndarray, dict[str, Any]], None] | None = None,
                on_info: Callable[[dict[str, Any]], None] | None = None) -> EpisodeRecord:
    """Run one planned episode to termination or truncation; ``on_frame`` gets rendered frames,
    ``on_info`` the ``info`` of every step."""
    obs, info = env.reset(seed=plan.seed, options=plan_options(plan))
    policy.reset(env, obs, info)
    if on_frame is not None:
        on_frame(env.render(), info)
    total, length, success = 0.0, 0, False
    while True:
        obs, reward, terminated, truncated, info = env.step(policy.act(obs))
        total += float(reward)
        length += 1
        success = success or bool(info.get("is_success", False))
        if on_info is not None:
            on_info(info)
        if on_frame is not None:
            on_frame(env.render(), info)
        if terminated or truncated:
            break
    goal, affordance = str(info.get("goal", plan.goal.phrase)), str(info.get("affordance", plan.goal.affordance))
    return EpisodeRecord(
        episode=plan.index, seed=plan.seed, policy=policy.name, perception=perception,
        goal=goal, affordance=affordance, seen=is_seen(goal, affordance),  # seen for that affordance
        category=str(info.get("category", plan.category)),
        success=success, length=length, ret=total, failure=str(info.get("failure") or ""),
    )


@dataclass
class EvalResult:
    """Every episode, the grouped statistics, and where the files went; ``interrupted``: Ctrl-C /
    SIGTERM stopped the run after ``len(records)`` of ``planned`` episodes (a partial report)."""

    records: list[EpisodeRecord]
    table: str
    paths: dict[str, Path]
    wall_s: float
    interrupted: bool = False
    planned: int = 0


def evaluate(s: EvalSettings, policy_factory: Callable[[gym.Env], Any] | None = None) -> EvalResult:
    """Evaluate ``s.policy`` under each perception mode in ``s.perceptions``; write the report.

    A trained policy is refused (ValueError) on another env id than its ``policy.json``'s, or
    with ``s.env_kwargs`` that change a keyword outside :data:`EVALUATION_KEYWORDS`, unless
    ``s.force``. ``s.out`` is checked first (:func:`check_out`). Interrupted (Ctrl-C, SIGTERM)
    after at least one episode: the report of those is written, marked partial, and the result
    says ``interrupted``; before any: nothing is written and the interrupt goes on up.
    """
    s.check()
    if s.out is not None:
        check_out(s.out, s.overwrite)
    if s.video > 0 and s.out is None:
        raise ValueError("--video needs --out (the folder the recordings go to)")
    if s.video > 0:
        from openad_gym.agents.video import require_mp4_writer

        require_mp4_writer()  # a missing imageio-ffmpeg fails here, before any episode runs
    check_env_id(s.env_id)
    goals = load_goals(s.goals)
    trained_kwargs: dict[str, Any] = {}
    if policy_factory is None:
        trained_kwargs = policy_env_kwargs(s.policy, s.env_id)
        meta = policy_meta(s.policy, s.env_id)
        if meta is not None:
            where = shipped_policy_dir(s.env_id) if s.policy == "default" else s.policy
            check_policy_env(meta, s.env_id, s.env_kwargs, where=where, force=s.force)
    planned = s.episodes * len(s.perceptions)
    start = time.time()
    records: list[EpisodeRecord] = []
    interrupted = False
    paths: dict[str, Path] = {}
    # the report is built in a temporary folder beside --out that replaces it whole at the end
    # (check_out refused a non-empty one without --overwrite); a failure leaves --out as it was
    with sigterm_raises(), (atomic_dir(s.out) if s.out is not None else nullcontext()) as folder:
        frames_dir = Path(folder) / "videos" if (folder is not None and s.video > 0) else None
        try:
            if s.ray is not None:  # the same episodes and records, run by Ray workers
                from openad_gym.agents.ray_eval import run_on_ray

                records = run_on_ray(s, goals, trained_kwargs, policy_factory, frames_dir)
            else:
                _run_locally(s, goals, trained_kwargs, policy_factory, frames_dir, records)
        except (KeyboardInterrupt, Terminated) as err:
            records = list(getattr(err, "records", records))  # Ray's: the episodes its workers finished
            if not records:
                raise  # nothing to report: --out is left as it was
            interrupted = True
        wall = time.time() - start
        if folder is not None:
            meta = {"env_id": s.env_id, "policy": s.policy, "goals": s.goals if isinstance(s.goals, str) else "list",
                    "episodes": s.episodes, "seed": s.seed, "perceptions": list(s.perceptions),
                    "env_kwargs": s.env_kwargs, "wall_s": wall, "ray": s.ray,
                    "provenance": report_provenance(s)}
            written = write_report(records, folder, meta, planned=planned if interrupted else None)
            paths = {k: Path(s.out) / Path(p).relative_to(folder) for k, p in written.items()}
    table = format_table(summarize(records))
    if interrupted:
        table = partial_note(len(records), planned) + "\n" + table
    return EvalResult(records, table, paths, wall, interrupted, planned)


def _run_locally(s: EvalSettings, goals: list[Goal], trained_kwargs: dict[str, Any],
                 policy_factory: Callable[[gym.Env], Any] | None, frames_dir: Path | None,
                 records: list[EpisodeRecord]) -> None:
    """Run every perception mode's episodes here, appending each finished one to ``records``
    (so an interrupt keeps them); the first ``s.video`` of each are recorded into ``frames_dir``."""
    for perception in s.perceptions:
        kwargs = {**trained_kwargs, **s.env_kwargs, "perception": perception}
        if s.video > 0:
            kwargs["render_mode"] = "rgb_array"
        # an env error ends that episode as a failure (info["failure"] says "env_error: ...")
        env = RecoverEnvErrors(make_env(s.env_id, kwargs))
        try:
            policy = (policy_factory(env) if policy_factory
                      else make_policy(s.policy, env, s.env_id, s.seed, force=s.force))
            plans = plan_episodes(goals, env_categories(env), s.episodes, s.seed, env_task_affordances(env),
                                  env_unreachable(env))
            with tqdm(plans, desc=f"{s.env_id} {policy.name[:30]} / {perception}",
                      disable=not s.progress_bar) as bar:
                for plan in bar:
                    recorder = None
                    if frames_dir is not None and plan.index < s.video:
                        from openad_gym.agents.video import EpisodeRecorder

                        recorder = EpisodeRecorder(render_fps=float(env.metadata.get("render_fps", 20)))
                    rec = run_episode(env, policy, plan, perception, recorder.add if recorder else None)
                    if recorder is not None:
                        save_recording(recorder, rec, frames_dir)
                    records.append(rec)
                    bar.set_postfix(
                        success=f"{np.mean([r.success for r in records if r.perception == perception]):.2f}")
        finally:
            env.close()


def report_provenance(s: EvalSettings) -> dict[str, Any]:
    """The commit, versions and checkpoints a report was measured with: the detector the envs
    load (``checkpoint`` keyword, else the shipped one) and the policy's ``model.zip``."""
    from openad_gym.provenance import provenance

    ckpt = {**policy_env_kwargs(s.policy, s.env_id), **s.env_kwargs}.get("checkpoint", "default")
    files = {}
    if s.policy not in BASELINE_SPECS:
        path = shipped_policy_dir(s.env_id) if s.policy == "default" else Path(s.policy)
        files["policy"] = (path if path.suffix == ".zip" else path / "model.zip")
    return provenance(None if ckpt == "default" else ckpt, files)


def policy_meta(spec: str, env_id: str) -> dict[str, Any] | None:
    """The ``policy.json`` of a trained policy spec (``default`` or a folder); ``None`` for the
    scripted, ground-truth and random baselines and for a folder that is missing (make_policy reports that)."""
    if spec in BASELINE_SPECS:
        return None
    path = shipped_policy_dir(env_id) if spec == "default" else Path(spec)
    try:
        return read_meta(resolve_policy_dir(path))
    except FileNotFoundError:
        return None


def check_policy_env(meta: dict[str, Any], env_id: str, env_kwargs: dict[str, Any], where: Any = "",
                     force: bool = False) -> None:
    """Refuse to run a policy (its ``policy.json`` ``meta``) where it was not trained.

    The rule: the env id must be the policy's; every keyword of ``env_kwargs`` outside
    :data:`EVALUATION_KEYWORDS` (perception, detector, goal and category sets, rendering) must
    equal the policy's value for it (a keyword its ``policy.json`` does not list was the env's
    default when it trained). ``force`` turns the refusals into warnings on stderr.
    """
    problems: list[str] = []
    trained_id = meta.get("env_id")
    if trained_id is not None and trained_id != env_id:
        problems.append(f"policy {where} was trained on {trained_id}, not {env_id}; evaluate it with "
                        f"--env {trained_id}")
    trained = dict(meta.get("env_kwargs") or {})
    defaults = None
    for key in sorted(set(env_kwargs) - EVALUATION_KEYWORDS):
        if key in trained:
            was, how = trained[key], ""
        else:
            if defaults is None:
                defaults = env_keywords(env_id) or {}
            was, how = defaults.get(key, REQUIRED), " (the env's default)"
        if was is REQUIRED or not same_value(was, env_kwargs[key]):
            told = "without it" if was is REQUIRED else f"with {key}={was!r}{how}"
            problems.append(
                f"policy {where} was trained {told}, but --env-kwargs sets {key}={env_kwargs[key]!r}; "
                f"{key} must match the policy's policy.json (only {', '.join(sorted(EVALUATION_KEYWORDS))} "
                f"may differ)")
    if not problems:
        return
    if not force:
        raise ValueError(problems[0] + " (or pass --force to run it anyway)")
    for problem in problems:
        print(f"warning: {problem}; running it anyway (--force)", file=sys.stderr)


def policy_env_kwargs(spec: str, env_id: str) -> dict[str, Any]:
    """The env keywords a trained policy was made with (its ``policy.json``), minus perception;
    for the scripted baseline, the control mode it plans for (a yaw-enabled one for Grasp).

    Evaluating under the same ``obs_mode`` / ``control_mode`` / ``reward_mode`` is what makes the
    policy's observation space match; perception is the evaluator's choice.
    """
    if spec == "scripted":
        from openad_gym.agents.scripted import scripted_env_kwargs

        return scripted_env_kwargs(env_id)
    if spec == "random":
        return {}
    path = shipped_policy_dir(env_id) if spec == "default" else Path(spec)
    try:
        meta = read_meta(resolve_policy_dir(path))
    except FileNotFoundError:
        return {}  # make_policy reports the missing policy with the full message
    kwargs = dict(meta.get("env_kwargs", {}))
    kwargs.pop("perception", None)
    return kwargs


def save_recording(recorder: Any, rec: EpisodeRecord, frames_dir: Path) -> None:
    """Write one episode's recording as ``<perception>_ep<NNN>_<goal>`` (.mp4, _strip.png) with its title
    (the local and the Ray path alike)."""
    slug = "".join(c if c.isalnum() else "_" for c in rec.goal)[:24]
    recorder.save(frames_dir / f"{rec.perception}_ep{rec.episode:03d}_{slug}",
                  title=f"{rec.goal} / {rec.category} / {rec.perception} mask / {'success' if rec.success else 'fail'}")
