"""Results tables generated from the raw evaluation files, so the text cannot drift from them.

Every results table in the README, ``docs/``, ``bench/README.md`` and the policy cards sits between two
markers, ``<!-- generated: NAME -->`` and ``<!-- end generated: NAME -->``, and is written from
the files it quotes: an evaluation's ``summary.json`` (``openad-gym evaluate --out``) or a detector
evaluation's JSON (``openad-gym detector eval --out``).

    openad-gym tables            # rewrite every generated table in README.md and docs/
    openad-gym tables --check    # exit 1, naming each table, where the text and the files disagree
    openad-gym policy card assets/policies/OpenADTouch-v0 [--check]   # one policy card's scores

The rows of each doc table are listed here (:data:`DOC_TABLES`), each with its file; a row's
numbers come only from that file.
"""

from __future__ import annotations

import argparse
import json
import re
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

from openad_gym.atomic import write_json, write_text

REPO = Path(__file__).resolve().parents[1]
PERCEPTIONS = ("detector", "oracle")
GOAL_NAMES = {"train": "training words", "synonyms": "OpenAD synonyms"}
SCORES_BLOCK = "scores"
"""The name of a policy card's generated block (its score table)."""
ROUTES_BLOCK = "routes"
"""The name of a policy card's generated appendix (every route folder's results)."""


def begin_marker(name: str) -> str:
    return f"<!-- generated: {name} -->"


def end_marker(name: str) -> str:
    return f"<!-- end generated: {name} -->"


@dataclass(frozen=True)
class PolicyRow:
    """One row of a success table: a policy (markdown label) on one goal set, from one ``summary.json``."""

    label: str
    summary: str  # repo-relative path of the evaluation's summary.json


@dataclass(frozen=True)
class DetectorRow:
    """One row of the detector table: a task and label set, from one ``detector eval`` JSON."""

    task: str
    labels: str
    result: str  # repo-relative path of the evaluation's JSON


def _results_text(path: Path) -> str:
    if not path.is_file():
        raise FileNotFoundError(f"results file {path} does not exist (a generated table quotes it)")
    return path.read_text()


def read_json(path: Path) -> dict[str, Any]:
    return json.loads(_results_text(path))


def read_rows(path: Path) -> list[dict[str, Any]]:
    """The JSON rows of a bench's JSONL output (other lines, such as a run's header, skipped)."""
    return [json.loads(line) for line in _results_text(path).splitlines() if line.startswith("{")]


def overall(summary: dict[str, Any], perception: str) -> dict[str, Any] | None:
    """The ``overall`` group of ``perception`` in an evaluation summary (None: not evaluated)."""
    rows = [g for g in summary["groups"] if g["group"] == "overall" and g["perception"] == perception]
    return rows[0] if rows else None


def rate_ci(group: dict[str, Any] | None) -> str:
    if group is None:
        return "not run"
    return f"{100 * group['rate']:.1f}% [{100 * group['ci_low']:.1f}, {100 * group['ci_high']:.1f}]"


def goals_name(goals: str) -> str:
    return GOAL_NAMES.get(goals, f"`{Path(goals).name}`")


def policy_table(rows: list[PolicyRow], root: Path = REPO) -> str:
    """Success with 95% Wilson intervals, shipped detector and oracle masks, per row's summary."""
    lines = ["| policy | goals | shipped detector | oracle masks | episodes | seeds from | file |",
             "|---|---|---:|---:|---:|---:|---|"]
    for row in rows:
        s = read_json(root / row.summary)
        groups = [overall(s, p) for p in PERCEPTIONS]
        counts = sorted({g["n"] for g in groups if g is not None})
        if not counts:
            raise ValueError(f"{row.summary} has no overall result for {' or '.join(PERCEPTIONS)}")
        folder = str(Path(row.summary).parent)
        lines.append(f"| {row.label} | {goals_name(s['meta']['goals'])} | {rate_ci(groups[0])} | {rate_ci(groups[1])} "
                     f"| {' / '.join(map(str, counts))} | {s['meta']['seed']} | `{folder}/` |")
    return "\n".join(lines)


def detector_table(rows: list[DetectorRow], root: Path = REPO) -> str:
    """OpenAD's metrics (percent) per task and label set, per row's detector evaluation."""
    lines = ["| task | labels | mIoU | Acc | mAcc | clouds | file |", "|---|---|---:|---:|---:|---:|---|"]
    for row in rows:
        r = read_json(root / row.result)
        lines.append(f"| {row.task} | {row.labels} | {100 * r['mIoU']:.2f} | {100 * r['Acc']:.2f} "
                     f"| {100 * r['mAcc']:.2f} | {r['clouds']:,} | `{row.result}` |")
    return "\n".join(lines)


def heads_table(root: Path = REPO) -> str:
    """The OpenAD head against the ZSLPC-style one in one harness (synonym mIoU, percent)."""
    lines = ["| head | full-shape synonym mIoU | partial-view synonym mIoU | files |", "|---|---:|---:|---|"]
    for head, label in (("openad", "OpenAD"), ("zslpc", "ZSLPC-style (`--head zslpc`, class-weighted)")):
        files = [f"{HEAD_RESULTS}/{head}_step755_{task}_open.json" for task in ("full_shape", "partial_view")]
        full, partial = (100 * read_json(root / f)["mIoU"] for f in files)
        lines.append(f"| {label} | {full:.2f} | {partial:.2f} | `{HEAD_RESULTS}/{head}_step755_*_open.json` |")
    return "\n".join(lines)


def mask_table(rows_file: str = "bench/results/mask_quality_np2048.jsonl", root: Path = REPO) -> str:
    """IoU of the env's predicted goal region with the truth, per goal set and label set."""
    lines = ["| goals | detector labels | points | resets | mean IoU per episode | pooled IoU |",
             "|---|---|---:|---:|---:|---:|"]
    for r in read_rows(root / rows_file):
        lines.append(f"| {goals_name(r['goal_set'])} | `{r['label_set']}` | {r['num_points']:,} | {r['resets']} "
                     f"| {r['mean_iou']:.2f} | {r['pooled_iou']:.2f} |")
    return "\n".join(lines)


def speed_rows_table(rows: list[dict]) -> str:
    """The training-loop speed table: the rows of ``bench/bench_train_loop.py`` that record their
    provenance (commit, versions), in file order. Rows of one commit were timed in one session:
    compare within a commit only."""
    head = ("| commit | env | n_envs x n_steps | vec env | scene pool | env alone, steps/s (no resets) | "
            "fresh reset, ms | train loop, steps/s (CPU) | wall steps/s | env | wrappers | policy | update |\n"
            "|---|---|---|---|---|---:|---:|---:|---:|---:|---:|---:|---:|")
    lines = [head]
    for r in rows:
        prov = r.get("provenance")
        if not prov:
            continue
        ms = r["ms_per_step"]
        lines.append(
            f"| {str(prov.get('commit'))[:7]} | {r['env']} | {r['n_envs']} x {r['n_steps']} | {r.get('vec_env', 'dummy')} "
            f"| {r.get('scene_pool') or 'off'} | {r['env_steps_per_s_with_resets']:.0f} ({r['env_steps_per_s']:.0f}) "
            f"| {_speed_ms(r.get('env_reset_ms_median'))} | {r['learn_steps_per_s']:.0f} "
            f"| {r['learn_wall_steps_per_s']:.0f} | {ms['env']:.2f} | {ms['wrappers']:.2f} "
            f"| {ms['policy+buffer+callbacks']:.2f} | {ms['update']:.2f} |")
    return "\n".join(lines)


def _speed_ms(value: float | None) -> str:
    return "-" if value is None else f"{value:.0f}"


def speed_table(root: Path = REPO, rows_file: str = "bench/results/bench_train_loop.jsonl") -> str:
    return speed_rows_table(read_rows(root / rows_file))


def env_speed_table(root: Path = REPO, rows_file: str = "bench/results/bench_env.jsonl") -> str:
    """Env steps/s per obs mode, detector and oracle, against Fetch timed in the same run: the last
    run of ``bench/bench_env.py`` per perception (a run is a Fetch row, then its obs modes)."""
    runs: dict[str, tuple[dict, dict[str, dict]]] = {}
    fetch: dict | None = None
    for r in read_rows(root / rows_file):
        if r["obs_mode"] == "fetch":
            fetch = r
        elif fetch is not None:
            if runs.get(r["perception"], (None,))[0] is not fetch:
                runs[r["perception"]] = (fetch, {})
            runs[r["perception"]][1][r["obs_mode"]] = r
    if not all(p in runs for p in PERCEPTIONS):
        raise ValueError(f"{rows_file} needs a run of each perception ({', '.join(PERCEPTIONS)}) after a Fetch row")
    lines = ["| obs mode | detector steps/s (x Fetch) | reset median, detector | oracle steps/s (x Fetch) "
             "| reset median, oracle |", "|---|---:|---:|---:|---:|"]
    for mode in runs["detector"][1]:
        cells = []
        for p in PERCEPTIONS:
            r = runs[p][1][mode]
            cells.append(f"{r['steps_per_s']:,.0f} ({r['x_fetch']['steps_per_s']:.2f}x) | {r['reset_ms_median']:.1f} ms")
        lines.append(f"| {mode} | " + " | ".join(cells) + " |")
    fetch_cells = " | ".join(f"{runs[p][0]['steps_per_s']:,.0f} | {runs[p][0]['reset_ms_median']:.1f} ms" for p in PERCEPTIONS)
    lines.append(f"| `FetchPickAndPlace-v4`, timed in each run | {fetch_cells} |")
    return "\n".join(lines)


ROUNDTRIP = "bench/results/object_roundtrip"


def object_labels_table(root: Path = REPO, folder: str = ROUNDTRIP) -> str:
    """Per category: the soft-label IoU of the exported mesh object's labels against the
    procedural object's (``bench/bench_object_roundtrip.py --stage labels``)."""
    rows = read_json(root / folder / "labels.json")["rows"]
    lines = ["| category | IoU, with normals | IoU, without normals |", "|---|---:|---:|"]
    lines += [f"| {r['category']} | {r['iou_with_normals']:.3f} | {r['iou_without_normals']:.3f} |" for r in rows]
    lines.append(f"| **lowest** | **{min(r['iou_with_normals'] for r in rows):.3f}** "
                 f"| **{min(r['iou_without_normals'] for r in rows):.3f}** |")
    return "\n".join(lines)


def object_roundtrip_table(root: Path = REPO, folder: str = ROUNDTRIP,
                           reset_file: str = "bench/results/object_reset.json") -> str:
    """Scripted success on native objects and on their mesh twins, the same planned episodes
    (``--stage touch`` / ``grasp``), and the reset times (``bench/bench_env.py --objects``)."""
    lines = ["| env | categories | masks | episodes | native objects | mesh twins | difference "
             "| both / native only / mesh only / neither |", "|---|---|---|---:|---:|---:|---:|---|"]
    for stage in ("touch", "grasp", "touch_all", "grasp_all"):
        path = root / folder / f"{stage}.json"
        if stage.endswith("_all") and not path.is_file():
            continue  # the all-category run (--categories all) is optional
        result = read_json(path)
        cats = f"all {len(result['categories'])}" if stage.endswith("_all") else "tabletop"
        for r in result["rows"]:
            lines.append(f"| `{r['env']}` scripted | {cats} | {r['perception']} | {r['episodes']} | {r['native_success']:.1f}% "
                         f"| {r['mesh_success']:.1f}% | {r['difference_points']:+.1f} points "
                         f"| {r['both']} / {r['native_only']} / {r['mesh_only']} / {r['neither']} |")
    reset = read_json(root / reset_file)
    lines.append(f"| `{reset['env']}` reset, median of {reset['resets']} | tabletop | oracle | | "
                 f"{reset['procedural_reset_ms_median']:.0f} ms | {reset['mesh_reset_ms_median']:.0f} ms "
                 f"| {reset['x_procedural']:.2f}x | |")
    return "\n".join(lines)


def _decomposition_text(d: dict) -> str:
    pieces = "no piece limit" if d["max_convex_hull"] == -1 else f"at most {d['max_convex_hull']} pieces (merged)"
    return f"threshold {d['threshold']}, {pieces}, remeshing {d['preprocess']}"


def _roundtrip_cells(folder: Path) -> list[str]:
    """Touch and Grasp, detector and oracle: "native vs mesh (difference)", or "not measured"."""
    cells = []
    for stage in ("touch", "grasp"):
        path = folder / f"{stage}.json"
        rows = {r["perception"]: r for r in read_json(path)["rows"]} if path.is_file() else {}
        for perception in PERCEPTIONS:
            r = rows.get(perception)
            cells.append(f"{r['native_success']:.1f} vs {r['mesh_success']:.1f} ({r['difference_points']:+.1f})"
                         if r else "not measured")
    return cells


def _worst_pieces(folder: Path) -> str:
    """The object whose collision pieces stand most outside its solid (``pieces.json``)."""
    path = folder / "pieces.json"
    if not path.is_file():
        return "not measured"
    worst = max(read_json(path)["rows"], key=lambda r: r["outside_2mm_percent"])
    return f"{worst['category']} {worst['outside_2mm_percent']:.1f}%"


def _commits(folder: Path) -> str:
    commits = sorted({read_json(p)["provenance"]["commit"][:7] for p in sorted(folder.glob("*.json"))
                      if p.name in ("touch.json", "grasp.json")})
    return ", ".join(f"`{c}`" for c in commits)


def object_routes_table(root: Path = REPO, folder: str = ROUNDTRIP) -> str:
    """The round trip under each collision route: the default (``folder``'s stage files, whose
    ``decomposition`` records its settings) and the routes that lost (``routes/*/``, each with a
    ``route.json``). Cells: the worst object's piece excess (``--stage pieces``), then native vs
    mesh success and the difference in points."""
    lines = ["| collision pieces (CoACD) | measured at | piece surface > 2 mm outside, worst object | Touch, detector "
             "| Touch, oracle | Grasp, detector | Grasp, oracle | why it lost |", "|---|---|---|---:|---:|---:|---:|---|"]
    base = root / folder
    settings = {json.dumps(read_json(base / f"{s}.json").get("decomposition"), sort_keys=True) for s in ("touch", "grasp")}
    if len(settings) != 1 or "null" in settings:
        raise ValueError(f"{folder}/touch.json and grasp.json must record the same decomposition settings "
                         f"(bench/bench_object_roundtrip.py writes them), got {sorted(settings)}")
    current = json.loads(settings.pop())
    own = f"; own settings: {', '.join(current['objects'])}" if current["objects"] else ""
    lines.append(f"| **{_decomposition_text(current['defaults'])}** (the default{own}) | {_commits(base)} "
                 f"| {_worst_pieces(base)} | " + " | ".join(_roundtrip_cells(base)) + " | |")
    for route in sorted(p for p in (base / "routes").glob("*") if p.is_dir()):
        info = read_json(route / "route.json")
        lines.append(f"| {_decomposition_text(info['decomposition'])} (`routes/{route.name}/`) | {_commits(route)} "
                     f"| {_worst_pieces(route)} | " + " | ".join(_roundtrip_cells(route)) + f" | {info['why_it_lost']} |")
    return "\n".join(lines)


HEAD_RESULTS = "assets/detector/baseline"


def _summary_of(folder: str, goals: str) -> str:
    return f"{folder}/{goals}/summary.json"


TOUCH, GRASP = "assets/policies/OpenADTouch-v0/eval", "assets/policies/OpenADGrasp-v0/eval"
HEADLINE = [
    PolicyRow("Touch PPO (shipped)", _summary_of(TOUCH, "train")),
    PolicyRow("Touch PPO (shipped)", _summary_of(TOUCH, "synonyms")),
    PolicyRow("Grasp BC (shipped)", _summary_of(GRASP, "train")),
    PolicyRow("Grasp BC (shipped)", _summary_of(GRASP, "synonyms")),
    PolicyRow("Touch scripted planner", "assets/baselines/OpenADTouch-v0_scripted_train/summary.json"),
    PolicyRow("Grasp scripted planner", "assets/baselines/OpenADGrasp-v0_scripted_train/summary.json"),
]
BASELINES = [
    PolicyRow("Touch ground-truth toucher (privileged: plans on the true region)",
              "assets/baselines/OpenADTouch-v0_ground_truth_train/summary.json"),
    PolicyRow("Grasp scripted planner under the grasp primitive (the clone's teacher; top-down only, "
              "before the trigger gate; measured at commit `242ad3f`)",
              "assets/baselines/OpenADGrasp-v0_scripted_primitive_train/summary.json"),
    PolicyRow("Grasp scripted planner, horizontal only (`grasp_approach=\"side\"`, bodies only; measured at "
              "commit `799b9ae`)",
              "assets/baselines/OpenADGrasp-v0_scripted_wrap_grasp_side/summary.json"),
]
DETECTOR = [
    DetectorRow("full shape", "closed (19 training names)", "assets/detector/eval/full_shape_closed.json"),
    DetectorRow("full shape", "open (OpenAD synonyms, test only)", "assets/detector/eval/full_shape_open.json"),
    DetectorRow("full shape", "closed, random z-rotation", "assets/detector/eval/full_shape_closed_rotz.json"),
    DetectorRow("partial view", "closed (19 training names)", "assets/detector/eval/partial_view_closed.json"),
    DetectorRow("partial view", "open (OpenAD synonyms, test only)", "assets/detector/eval/partial_view_open.json"),
    DetectorRow("partial view", "closed, random z-rotation", "assets/detector/eval/partial_view_closed_rotz.json"),
    DetectorRow("full shape, val split", "dev paraphrases (selection list)", "assets/detector/eval/val_full_shape_dev.json"),
    DetectorRow("partial view, val split", "dev paraphrases (selection list)",
                "assets/detector/eval/val_partial_view_dev.json"),
]
TABLES: dict[str, Callable[[Path], str]] = {
    "headline": lambda root: policy_table(HEADLINE, root),
    "baselines": lambda root: policy_table(BASELINES, root),
    "detector": lambda root: detector_table(DETECTOR, root),
    "heads": heads_table,
    "mask_quality": lambda root: mask_table(root=root),
    "training_speed": speed_table,
    "env_speed": env_speed_table,
    "object_labels": object_labels_table,
    "object_roundtrip": object_roundtrip_table,
    "object_routes": object_routes_table,
}
DOC_TABLES: dict[str, tuple[str, ...]] = {
    "README.md": ("headline",),
    "docs/results.md": ("headline", "baselines", "detector", "heads", "mask_quality"),
    "docs/training_speed.md": ("training_speed",),
    "bench/README.md": ("env_speed",),
    "docs/objects.md": ("object_labels", "object_roundtrip", "object_routes"),
}
"""Which generated tables each doc holds (repo-relative paths)."""


def replace_block(text: str, name: str, body: str, where: str) -> str:
    """``text`` with the block ``name`` (between its markers) set to ``body``; a ValueError naming
    ``where`` when the markers are missing or out of order."""
    begin, end = begin_marker(name), end_marker(name)
    pattern = re.compile(re.escape(begin) + r"\n.*?" + re.escape(end), re.S)
    if len(pattern.findall(text)) != 1:
        raise ValueError(f"{where} needs exactly one block {begin} ... {end} for its {name!r} table")
    return pattern.sub(lambda _: f"{begin}\n{body}\n{end}", text)


def sync(path: Path, blocks: dict[str, str], check: bool, rel: str) -> list[str]:
    """Write ``blocks`` into ``path`` (or, with ``check``, only compare): the names of the stale blocks."""
    text = path.read_text() if path.is_file() else ""
    if not text:
        raise FileNotFoundError(f"{rel} does not exist (it should hold the tables {', '.join(blocks)})")
    new, stale = text, []
    for name, body in blocks.items():
        updated = replace_block(new, name, body, rel)
        if updated != new:
            stale.append(name)
        new = updated
    if stale and not check:
        write_text(path, new)
    return stale


def sync_docs(check: bool, root: Path = REPO) -> list[str]:
    """Every doc table of :data:`DOC_TABLES`: ``"<doc>: <table>"`` for each one stale (or rewritten)."""
    out = []
    for rel, names in DOC_TABLES.items():
        stale = sync(root / rel, {n: TABLES[n](root) for n in names}, check, rel)
        out += [f"{rel}: {n}" for n in stale]
    return out


# Policy cards -----------------------------------------------------------------------------------
def card_scores(folder: Path) -> tuple[str, list[dict[str, Any]]]:
    """A policy folder's score table (markdown) and rows, from its ``eval/<goals>/summary.json``
    (training words, then synonyms, then any other goal set by name)."""
    summaries = sorted(Path(folder).glob("eval/*/summary.json"),
                       key=lambda p: (list(GOAL_NAMES).index(p.parent.name) if p.parent.name in GOAL_NAMES
                                      else len(GOAL_NAMES), p.parent.name))
    if not summaries:
        raise FileNotFoundError(f"policy folder {folder} has no eval/<goals>/summary.json to make its card's "
                                f"scores from (openad-gym evaluate --out {folder}/eval/train ...)")
    lines = ["| goals | perception | episodes | success | 95% Wilson CI | mean length |", "|---|---|---|---|---|---|"]
    rows = []
    for path in summaries:
        s = read_json(path)
        for p in s["meta"]["perceptions"]:
            g = overall(s, p)
            if g is None:
                raise ValueError(f"{path} lists perception {p!r} but has no overall result for it")
            lines.append(f"| {s['meta']['goals']} | {p} | {g['n']} | {100 * g['rate']:.1f}% "
                         f"| [{100 * g['ci_low']:.1f}, {100 * g['ci_high']:.1f}] | {g['mean_length']:.1f} |")
            rows.append({"goals": s["meta"]["goals"], "perception": p,
                         **{k: g[k] for k in ("n", "successes", "rate", "ci_low", "ci_high")}})
    return "\n".join(lines), rows


def _route_commit(route: Path, run: str) -> str:
    """The commit a route's run was made at, as its files record it (or "not recorded")."""
    for name in ("run.json", "route.json"):
        path = route / name
        if path.is_file():
            info = json.loads(path.read_text())
            sub = info.get("routes", {}).get(run, {}) if isinstance(info.get("routes"), dict) else {}
            commit = sub.get("commit") or info.get("commit") or info.get("commit_trained")
            if commit:
                return f"`{str(commit).split()[0][:7]}`"
    return "not recorded"


def route_appendix(folder: Path) -> str:
    """Every result a policy folder's ``routes/`` hold: each evaluation summary (a row per
    perception) and each learning curve (its last point per seed), with the commit of its run."""
    from openad_gym.agents.curves import read_curve_rows  # imported here: it brings SB3 with it
    lines = ["| route folder | run | commit | goals | perception | success | episodes | seeds from |",
             "|---|---|---|---|---|---:|---:|---:|"]
    for route in sorted(p for p in (Path(folder) / "routes").glob("*") if p.is_dir()):
        for path in sorted(route.rglob("summary.json")):
            run = str(path.parent.relative_to(route)) if path.parent != route else "."
            s = read_json(path)
            top = run.split("/")[0]
            commit = (f"`{s['meta']['provenance']['commit'][:7]}`" if "provenance" in s["meta"]
                      else _route_commit(route, top))
            for p in s["meta"]["perceptions"]:
                g = overall(s, p)
                if g is not None:
                    lines.append(f"| `routes/{route.name}/` | {run} | {commit} | {goals_name(s['meta']['goals'])} | {p} "
                                 f"| {rate_ci(g)} | {g['n']} | {s['meta']['seed']} |")
        for path in sorted(route.rglob("curves.csv")):
            last: dict[tuple[str, int], dict[str, Any]] = {}
            for r in read_curve_rows(path):
                key = (r["route"], r["seed"])
                if key not in last or r["timesteps"] >= last[key]["timesteps"]:
                    last[key] = r
            for (name, seed), r in sorted(last.items()):
                lines.append(f"| `routes/{route.name}/` | curve {name}, seed {seed}, at {r['timesteps']:,} steps "
                             f"| {_route_commit(route, name)} | {goals_name(r['goals'])} | {r['perception']} "
                             f"| {100 * r['success_rate']:.1f}% | {r['episodes']} | 5000 |")
    return "\n".join(lines)


def sync_card(folder: Path, check: bool) -> list[str]:
    """The card's score block and ``policy.json``'s ``card.scores`` from the folder's evaluations:
    the names of those that were stale (and, without ``check``, were rewritten)."""
    folder = Path(folder)
    table, rows = card_scores(folder)
    blocks = {SCORES_BLOCK: table}
    if (folder / "routes").is_dir():
        blocks[ROUTES_BLOCK] = route_appendix(folder)
    stale = [f"{folder}/card.md: {n}" for n in sync(folder / "card.md", blocks, check, f"{folder}/card.md")]
    meta_path = folder / "policy.json"
    meta = read_json(meta_path)
    if meta.get("card", {}).get("scores") != rows:
        stale.append(f"{meta_path}: card.scores")
        if not check:
            write_json(meta_path, {**meta, "card": {**meta.get("card", {}), "scores": rows}})
    return stale


# Command line -----------------------------------------------------------------------------------
def _report(stale: list[str], check: bool, what: str) -> int:
    if check:
        if stale:
            print(f"out of date with their files ({what}): " + "; ".join(stale), file=sys.stderr)
            return 1
        print(f"{what}: every generated table matches its files")
        return 0
    print(f"{what}: rewrote " + ("; ".join(stale) if stale else "nothing (all up to date)"))
    return 0


def _tables(args: argparse.Namespace) -> int:
    return _report(sync_docs(args.check), args.check, "README.md, docs/ and bench/README.md")


def _card(args: argparse.Namespace) -> int:
    return _report(sync_card(args.folder, args.check), args.check, str(args.folder))


def add_commands(sub: Any, policy_actions: Any) -> None:
    """``openad-gym tables [--check]`` and ``openad-gym policy card FOLDER [--check]``."""
    t = sub.add_parser("tables", help="write the results tables of README.md, docs/ and bench/README.md from their raw files")
    t.add_argument("--check", action="store_true", help="write nothing; exit 1 if a table differs from its files")
    t.set_defaults(func=_tables)
    c = policy_actions.add_parser("card", help="write a policy card's score table from the folder's eval/ files")
    c.add_argument("folder", type=Path, help="policy folder (card.md, policy.json, eval/<goals>/summary.json)")
    c.add_argument("--check", action="store_true", help="write nothing; exit 1 if the card differs from its files")
    c.set_defaults(func=_card)
