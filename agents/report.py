"""Success-rate reports: Wilson intervals, grouping (goal phrase, category, seen / unseen), files.

Input is a list of per-episode records (``EpisodeRecord`` from ``evaluate``); output is a summary
dict, a JSON file (summary + every episode), a CSV of the grouped rates, a CSV of episodes, and
a bar chart PNG with 95% Wilson intervals. All files are written atomically.

A goal is a (phrase, affordance) pair: a goal file may score one phrase as two affordances, and
each gets its own ``goal`` row (its ``affordance`` column says which). A report of an interrupted
run says so: ``summary.json`` has ``"partial": true`` and the episodes done and planned.
"""

from __future__ import annotations

import csv
import io
from collections import defaultdict
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, Iterable

from scipy.stats import binomtest

from openad_gym.atomic import write_json, write_text, write_with


def wilson_interval(successes: int, n: int, confidence: float = 0.95) -> tuple[float, float]:
    """The Wilson score interval of a binomial proportion ``successes / n`` (scipy's
    ``binomtest(...).proportion_ci(method="wilson")``; ``(0, 1)`` if n = 0)."""
    if n < 0 or successes < 0 or successes > n:
        raise ValueError(f"need 0 <= successes <= n, got successes={successes}, n={n}")
    if n == 0:
        return 0.0, 1.0
    ci = binomtest(int(successes), int(n)).proportion_ci(confidence_level=confidence, method="wilson")
    return float(ci.low), float(ci.high)


@dataclass
class EpisodeRecord:
    """One evaluated episode."""

    episode: int
    seed: int
    policy: str
    perception: str
    goal: str
    affordance: str
    seen: bool
    category: str
    success: bool
    length: int
    ret: float
    failure: str = ""


@dataclass
class GroupStats:
    """Success rate (with its Wilson interval), mean episode length and return of a group."""

    policy: str
    perception: str
    group: str        # "overall", "goal", "category", "seen"
    key: str
    n: int
    successes: int
    rate: float
    ci_low: float
    ci_high: float
    mean_length: float
    mean_return: float
    affordance: str = ""  # group "goal": the affordance that scores the phrase (a goal is the pair)


def group_stats(records: list[EpisodeRecord], policy: str, perception: str, group: str, key: str,
                affordance: str = "") -> GroupStats:
    """Statistics of one group of episodes."""
    n = len(records)
    k = sum(r.success for r in records)
    lo, hi = wilson_interval(k, n)
    return GroupStats(
        policy, perception, group, key, n, k, k / n if n else 0.0, lo, hi,
        sum(r.length for r in records) / n if n else 0.0,
        sum(r.ret for r in records) / n if n else 0.0,
        affordance,
    )


def summarize(records: Iterable[EpisodeRecord]) -> list[GroupStats]:
    """Every group's statistics, per (policy, perception): overall, per goal (phrase and
    affordance), category, seen."""
    by_run: dict[tuple[str, str], list[EpisodeRecord]] = defaultdict(list)
    for r in records:
        by_run[(r.policy, r.perception)].append(r)
    rows: list[GroupStats] = []
    for (policy, perception), recs in by_run.items():
        rows.append(group_stats(recs, policy, perception, "overall", "all"))
        for group, keyfn in (("seen", lambda r: ("seen" if r.seen else "unseen", "")),
                             ("goal", lambda r: (r.goal, r.affordance)), ("category", lambda r: (r.category, ""))):
            buckets: dict[tuple[str, str], list[EpisodeRecord]] = defaultdict(list)
            for r in recs:
                buckets[keyfn(r)].append(r)
            for key, affordance in sorted(buckets):
                rows.append(group_stats(buckets[(key, affordance)], policy, perception, group, key, affordance))
    return rows


def partial_note(done: int, planned: int) -> str:
    """The line that marks a report of an interrupted run."""
    return (f"PARTIAL REPORT: the run was interrupted after {done} of {planned} episodes; "
            f"the rates cover those {done} only")


def format_table(rows: list[GroupStats], groups: tuple[str, ...] = ("overall", "seen")) -> str:
    """A plain-text success table (the rows of the given groups)."""
    w = max([len("policy")] + [len(r.policy) for r in rows])
    lines = [f"{'policy':<{w}} {'perception':<10} {'group':<8} {'key':<14} {'n':>5} "
             f"{'success':>8} {'95% CI':>15} {'len':>6} {'return':>8}"]
    for r in rows:
        if r.group not in groups:
            continue
        lines.append(
            f"{r.policy:<{w}} {r.perception:<10} {r.group:<8} {r.key[:14]:<14} {r.n:>5} "
            f"{100 * r.rate:>7.1f}% [{100 * r.ci_low:5.1f}, {100 * r.ci_high:5.1f}] "
            f"{r.mean_length:>6.1f} {r.mean_return:>8.2f}"
        )
    return "\n".join(lines)


def _csv_text(dicts: list[dict[str, Any]]) -> str:
    buf = io.StringIO()
    if dicts:
        writer = csv.DictWriter(buf, fieldnames=list(dicts[0]))
        writer.writeheader()
        writer.writerows(dicts)
    return buf.getvalue()


def write_report(records: list[EpisodeRecord], out: Path | str, meta: dict[str, Any] | None = None,
                 chart: bool = True, planned: int | None = None) -> dict[str, Path]:
    """Write ``summary.json``, ``success.csv``, ``episodes.csv`` (and ``success.png``) into ``out``.

    ``planned``: the episodes the run was to have when it was interrupted; the report is then
    marked partial (``summary.json``: ``"partial": true``, ``episodes_done``, ``episodes_planned``,
    ``note``). ``None``: a complete run (``"partial": false``).
    """
    out = Path(out)
    rows = summarize(records)
    state: dict[str, Any] = {"partial": planned is not None, "episodes_done": len(records)}
    if planned is not None:
        state.update(episodes_planned=planned, note=partial_note(len(records), planned))
    paths = {
        "json": write_json(out / "summary.json", {
            **state, "meta": meta or {}, "groups": [asdict(r) for r in rows],
            "episodes": [asdict(r) for r in records]}),
        "csv": write_text(out / "success.csv", _csv_text([asdict(r) for r in rows])),
        "episodes_csv": write_text(out / "episodes.csv", _csv_text([asdict(r) for r in records])),
    }
    if chart and rows:
        paths["chart"] = plot_success(rows, out / "success.png")
    return paths


def plot_success(rows: list[GroupStats], path: Path | str, group: str = "goal") -> Path:
    """A bar chart of success per ``group`` key (one bar per policy / perception), Wilson errors."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    path = Path(path)
    chosen = [r for r in rows if r.group == group] or [r for r in rows if r.group == "overall"]
    runs = list(dict.fromkeys((r.policy, r.perception) for r in chosen))
    pairs = list(dict.fromkeys((r.key, r.affordance) for r in chosen))
    lookup = {(r.policy, r.perception, r.key, r.affordance): r for r in chosen}
    several = {k for k, _ in pairs if sum(k == other for other, _ in pairs) > 1}  # a phrase of two affordances
    keys = [f"{k} ({a})" if k in several else k for k, a in pairs]
    width = 0.8 / max(len(runs), 1)
    fig, ax = plt.subplots(figsize=(max(6.0, 0.45 * len(keys) * max(len(runs), 1) + 2), 4.2))
    x = np.arange(len(keys))
    for i, run in enumerate(runs):
        vals, lo, hi = [], [], []
        for pair in pairs:
            r = lookup.get((*run, *pair))
            vals.append(r.rate if r else 0.0)
            lo.append(max(0.0, r.rate - r.ci_low) if r else 0.0)  # float rounding can dip below 0
            hi.append(max(0.0, r.ci_high - r.rate) if r else 0.0)
        ax.bar(x + (i - (len(runs) - 1) / 2) * width, vals, width, yerr=[lo, hi], capsize=2,
               label=f"{run[0]} / {run[1]}")
    ax.set_xticks(x)
    ax.set_xticklabels(keys, rotation=60, ha="right", fontsize=8)
    ax.set_ylim(0, 1.05)
    ax.set_ylabel("success rate (95% Wilson CI)")
    titles = {"seen": "success on seen vs unseen goal phrases", "goal": "success per goal phrase",
              "category": "success per object category", "overall": "overall success"}
    ax.set_title(titles.get(group, f"success per {group}"))
    ax.legend(fontsize=7, loc="upper right")
    fig.tight_layout()
    try:
        return write_with(path, lambda tmp: fig.savefig(tmp, dpi=110))
    finally:
        plt.close(fig)
