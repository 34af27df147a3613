"""The training-speed table of docs/training_speed.md, generated from bench/results/bench_train_loop.jsonl.

    python bench/speed_table.py            # rewrite the table between the markers
    python bench/speed_table.py --check    # exit 1 if the doc's table is not what the rows give

Only rows that record their provenance (commit, versions: ``bench_train_loop.py`` writes it) are
shown, grouped by commit (rows of one commit were timed in one session, on one machine: compare
within a group only).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
ROWS = REPO / "bench" / "results" / "bench_train_loop.jsonl"
DOC = REPO / "docs" / "training_speed.md"
BEGIN = "<!-- speed table: python bench/speed_table.py -->"
END = "<!-- end of speed table -->"


def table(rows: list[dict]) -> str:
    """The markdown table of the rows that record their provenance."""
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
            f"| {_ms(r.get('env_reset_ms_median'))} | {r['learn_steps_per_s']:.0f} "
            f"| {r['learn_wall_steps_per_s']:.0f} | {ms['env']:.2f} | {ms['wrappers']:.2f} "
            f"| {ms['policy+buffer+callbacks']:.2f} | {ms['update']:.2f} |")
    return "\n".join(lines)


def _ms(value: float | None) -> str:
    return "-" if value is None else f"{value:.0f}"


def render(doc: str, rows: list[dict]) -> str:
    if BEGIN not in doc or END not in doc:
        raise ValueError(f"{DOC} has no table markers {BEGIN!r} ... {END!r}")
    before, rest = doc.split(BEGIN, 1)
    _, after = rest.split(END, 1)
    return f"{before}{BEGIN}\n{table(rows)}\n{END}{after}"


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--check", action="store_true", help="exit 1 if the doc's table is stale")
    args = p.parse_args()
    rows = [json.loads(line) for line in ROWS.read_text().splitlines() if line.strip()]
    doc = DOC.read_text()
    new = render(doc, rows)
    if args.check:
        if new != doc:
            print(f"{DOC.relative_to(REPO)}: the speed table is stale; run python bench/speed_table.py",
                  file=sys.stderr)
            return 1
        return 0
    DOC.write_text(new)
    return 0


if __name__ == "__main__":
    sys.exit(main())
