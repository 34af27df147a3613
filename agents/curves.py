"""Learning curves: success on the same validation episodes at fixed step intervals, over seeds.

:class:`CurveCallback` (an SB3 callback) evaluates the policy being trained at step 0 and then
at the first rollout start past every ``every`` env steps, on the evaluator's own plan
(``agents/evaluate.py``: the same ``episodes`` goals, categories and reset seeds from ``seed``,
validation seeds 5000+ by default), so every point of every seed scores the same episodes. Each
evaluation appends one row to the run's ``curves.csv`` (:data:`CURVE_COLUMNS`). The evaluation
runs between updates and acts deterministically, so it changes nothing in the training itself.

Resuming a run keeps the rows up to the checkpoint's step count and drops any later one (they
came from steps the resumed run trains again), so a resumed run's file is an uninterrupted one's.

:func:`collect_curves` gathers the rows of several runs into one ``curves.csv`` and draws
``curves.png``: success against env steps, per route the mean over seeds and the min-max band.
This is how a learnability claim is shown: a curve over seeds, not one run's number.
"""

from __future__ import annotations

import csv
import io
from collections import defaultdict
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback

from openad_gym.atomic import write_text, write_with

CURVES_FILE = "curves.csv"
CURVES_PLOT = "curves.png"
CURVE_COLUMNS = ("route", "seed", "timesteps", "success_rate", "goals", "perception", "episodes", "successes")
VALIDATION_SEED = 5000
"""First reset seed of the validation episodes (the evaluator's plan; test reports use 1000+ and 2000+)."""


@dataclass(frozen=True)
class CurveSettings:
    """What one run's curve evaluates: every ``every`` env steps, ``episodes`` planned episodes from ``seed``."""

    route: str = "ppo_scratch"
    every: int = 100_000
    episodes: int = 50
    seed: int = VALIDATION_SEED
    goals: str = "train"
    perception: str = "detector"

    def __post_init__(self) -> None:
        if not isinstance(self.route, str) or not self.route or "," in self.route or "\n" in self.route:
            raise ValueError(f"curve route must be a non-empty name without commas, got {self.route!r}")
        for name in ("every", "episodes"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ValueError(f"curve {name} must be an integer >= 1, got {value!r}")


class _TrainingPolicy:
    """The policy being trained, in the evaluator's protocol: normalised obs, deterministic actions."""

    name = "training"

    def __init__(self, model: Any) -> None:
        self.model = model

    def reset(self, env: Any, obs: Any, info: dict[str, Any]) -> None:
        pass

    def act(self, obs: Any) -> np.ndarray:
        vecnorm = self.model.get_vec_normalize_env()
        if vecnorm is not None:
            obs = vecnorm.normalize_obs(obs)
        action, _ = self.model.predict(obs, deterministic=True)
        return np.asarray(action)


def read_curve_rows(path: Path | str) -> list[dict[str, Any]]:
    """The rows of a ``curves.csv`` (typed); a file with other columns is a ValueError naming it."""
    path = Path(path)
    with path.open(newline="", encoding="utf-8") as f:
        reader = csv.DictReader(f)
        if tuple(reader.fieldnames or ()) != CURVE_COLUMNS:
            raise ValueError(f"{path} has columns {reader.fieldnames}, expected {list(CURVE_COLUMNS)}")
        rows = []
        for line, row in enumerate(reader, start=2):
            try:
                rows.append({**row, "seed": int(row["seed"]), "timesteps": int(row["timesteps"]),
                             "success_rate": float(row["success_rate"]), "episodes": int(row["episodes"]),
                             "successes": int(row["successes"])})
            except (TypeError, ValueError) as err:
                raise ValueError(f"{path}, line {line}: {err}") from None
    return rows


def write_curve_rows(path: Path | str, rows: list[dict[str, Any]]) -> Path:
    """Write ``rows`` as a whole ``curves.csv`` (atomically: a reader never sees half a file)."""
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=CURVE_COLUMNS, lineterminator="\n")
    writer.writeheader()
    for row in rows:
        writer.writerow({k: (f"{row[k]:.4f}" if k == "success_rate" else row[k]) for k in CURVE_COLUMNS})
    return write_text(path, buf.getvalue())


class CurveCallback(BaseCallback):
    """Evaluate the training policy on fixed validation episodes; one ``curves.csv`` row each time."""

    def __init__(self, path: Path | str, settings: CurveSettings, env_id: str, env_kwargs: dict[str, Any],
                 run_seed: int) -> None:
        super().__init__()
        self.path = Path(path)
        self.settings = settings
        self.env_id = env_id
        self.env_kwargs = {k: v for k, v in env_kwargs.items() if k != "perception"}
        self.run_seed = int(run_seed)
        self.rows: list[dict[str, Any]] = read_curve_rows(self.path) if self.path.is_file() else []
        for r in self.rows:  # a resumed run goes on with its own curve
            if (r["route"], r["seed"]) != (settings.route, self.run_seed):
                raise ValueError(f"{self.path} is the curve of route {r['route']!r} seed {r['seed']}, not of route "
                                 f"{settings.route!r} seed {self.run_seed} (pass --route {r['route']} to resume it)")
        self._env: Any = None
        self._plans: list[Any] = []
        self._next = 0

    def _init_callback(self) -> None:
        import gymnasium as gym

        from openad_gym.agents.evaluate import (env_categories, env_task_affordances, env_unreachable, load_goals,
                                                plan_episodes)

        s, done = self.settings, int(self.model.num_timesteps)
        self.rows = [r for r in self.rows if r["timesteps"] <= done]  # rows past a resumed checkpoint are trained again
        self._next = (self.rows[-1]["timesteps"] // s.every + 1) * s.every if self.rows else 0
        self._env = gym.make(self.env_id, **self.env_kwargs, perception=s.perception)
        self._plans = plan_episodes(load_goals(s.goals), env_categories(self._env), s.episodes, s.seed,
                                    env_task_affordances(self._env), env_unreachable(self._env))

    def _on_rollout_start(self) -> None:
        done = int(self.model.num_timesteps)
        if done >= self._next:
            self.evaluate_now()
            self._next = (done // self.settings.every + 1) * self.settings.every

    def _on_step(self) -> bool:
        return True

    def _on_training_end(self) -> None:
        if not self.rows or self.rows[-1]["timesteps"] < int(self.model.num_timesteps):
            self.evaluate_now()  # the run's last policy is a point of its curve too
        if self._env is not None:
            self._env.close()
            self._env = None

    def evaluate_now(self) -> dict[str, Any]:
        """Score the current policy on the validation plan; append and write its row."""
        from openad_gym.agents.evaluate import run_episode

        s = self.settings
        policy = _TrainingPolicy(self.model)
        wins = sum(run_episode(self._env, policy, plan, s.perception).success for plan in self._plans)
        row = {"route": s.route, "seed": self.run_seed, "timesteps": int(self.model.num_timesteps),
               "success_rate": wins / len(self._plans), "goals": s.goals, "perception": s.perception,
               "episodes": len(self._plans), "successes": int(wins)}
        self.rows.append(row)
        write_curve_rows(self.path, self.rows)
        self.logger.record("curve/success_rate", row["success_rate"])
        return row


def collect_curves(runs: list[Path], out: Path) -> tuple[Path, Path]:
    """Gather the ``curves.csv`` of ``runs`` (run folders or files) into ``out``/curves.csv and draw
    ``out``/curves.png; a run without one, or two runs of the same route and seed, is a ValueError."""
    rows: list[dict[str, Any]] = []
    seen: dict[tuple[str, int], Path] = {}
    for run in runs:
        path = Path(run) / CURVES_FILE if Path(run).is_dir() else Path(run)
        if not path.is_file():
            raise FileNotFoundError(f"no {CURVES_FILE} in {run} (train writes one with --curve-every)")
        mine = read_curve_rows(path)
        for key in sorted({(r["route"], r["seed"]) for r in mine}):
            if key in seen:
                raise ValueError(f"route {key[0]!r} seed {key[1]} is in both {seen[key]} and {path}")
            seen[key] = path
        rows.extend(mine)
    if not rows:
        raise ValueError(f"the curves of {', '.join(map(str, runs))} hold no row")
    rows.sort(key=lambda r: (r["route"], r["seed"], r["timesteps"]))
    out.mkdir(parents=True, exist_ok=True)
    csv_path = write_curve_rows(out / CURVES_FILE, rows)
    return csv_path, plot_curves(rows, out / CURVES_PLOT)


def curve_bands(rows: list[dict[str, Any]]) -> dict[str, list[tuple[int, float, float, float, int]]]:
    """Per route: (timesteps, mean, min, max, seeds) at each step count its seeds were evaluated at."""
    by: dict[str, dict[int, list[float]]] = defaultdict(lambda: defaultdict(list))
    for r in rows:
        by[r["route"]][r["timesteps"]].append(r["success_rate"])
    return {route: [(t, float(np.mean(v)), float(np.min(v)), float(np.max(v)), len(v)) for t, v in sorted(pts.items())]
            for route, pts in sorted(by.items())}


def plot_curves(rows: list[dict[str, Any]], path: Path) -> Path:
    """Success against env steps: per route the mean over seeds, and the min-max band."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4.2))
    for route, pts in curve_bands(rows).items():
        t = np.array([p[0] for p in pts], dtype=float)
        seeds = max(p[4] for p in pts)
        line, = ax.plot(t, [p[1] for p in pts], marker="o", ms=3, label=f"{route} ({seeds} seed{'s' * (seeds > 1)})")
        ax.fill_between(t, [p[2] for p in pts], [p[3] for p in pts], color=line.get_color(), alpha=0.2, lw=0)
    first = rows[0]
    ax.set(xlabel="env steps", ylabel="success rate", ylim=(0, 1),
           title=f"validation: {first['episodes']} episodes, goals {first['goals']}, {first['perception']} masks")
    ax.grid(alpha=0.3)
    ax.legend(loc="upper left", fontsize=8)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    write_with(path, lambda tmp: fig.savefig(tmp, dpi=110, format="png"))
    plt.close(fig)
    return path
