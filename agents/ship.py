"""Shipping a trained policy: copy its folder into ``assets/policies/<env id>/`` with a card.

The card (``card.md``, plus the same facts in ``policy.json``) records how the policy was made
and how it scores: the training command, seed, timesteps, wall time, machine, and the
evaluation table (success with 95% Wilson intervals, over the episodes evaluated), between the
markers ``openad-gym policy card FOLDER --check`` compares with the folder's ``eval/`` files.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path
from typing import Any

from openad_gym.agents.policies import how_trained, shipped_policy_dir
from openad_gym.agents.policy_io import META_FILE, check_policy_folder, resolve_policy_dir
from openad_gym.agents.tables import SCORES_BLOCK, begin_marker, end_marker
from openad_gym.atomic import atomic_dir, write_json, write_text


def card_text(env_id: str, meta: dict[str, Any], run: dict[str, Any], evals: list[dict[str, Any]],
              notes: str = "", policy: str = "default") -> str:
    """The markdown card of a shipped policy (``policy``: how ``--policy`` names it)."""
    lines = [
        f"# Shipped policy: {env_id} ({how_trained(meta)})", "",
        "| what | value |", "|---|---|",
        f"| training command | `{run.get('command', '?')}` |",
        f"| seed | {meta.get('seed', '?')} |",
        f"| timesteps (this checkpoint) | {meta.get('num_timesteps', '?')} |",
        f"| checkpoint kind | {meta.get('kind', '?')} |",
        f"| training wall time | {float(run.get('wall_s', 0.0)) / 60:.1f} min |",
        f"| machine | {run.get('machine', '?')} |",
        f"| env keywords | `{json.dumps(meta.get('env_kwargs', {}))}` |", "",
        "## Scores", "", begin_marker(SCORES_BLOCK),
        "| goals | perception | episodes | success | 95% Wilson CI | mean length |", "|---|---|---|---|---|---|",
    ]
    for e in evals:
        lines.append(f"| {e['goals']} | {e['perception']} | {e['n']} | {100 * e['rate']:.1f}% | "
                     f"[{100 * e['ci_low']:.1f}, {100 * e['ci_high']:.1f}] | {e['mean_length']:.1f} |")
    lines += [end_marker(SCORES_BLOCK), "", "Evaluation command: `" + " ".join(str(e.get("command", "")) for e in evals[:1]) + "` (and the "
              "same with the other goal sets / perception modes).", ""]
    lines += ["## Use it", "", f"`openad-gym evaluate --env {env_id} --policy {policy}`, or in your own loop "
              f'`load_policy("{policy}", {make_line(env_id, meta.get("env_kwargs", {}))})` '
              "(`openad_gym.agents.policies`; an env whose keywords differ from `policy.json` is refused by name).",
              ""]
    if notes:
        lines += ["## Notes", "", notes, ""]
    return "\n".join(lines)


def make_line(env_id: str, env_kwargs: dict[str, Any]) -> str:
    """``gymnasium.make(...)`` of the env a policy trained with these ``env_kwargs`` runs in: the
    keywords that differ from the id's defaults (none for a shipped policy), evaluation keywords apart."""
    from openad_gym.agents.envs import env_keywords
    from openad_gym.agents.policy_io import EVALUATION_KEYWORDS, same_value

    defaults = env_keywords(env_id) or {}
    extra = [f", {k}={v!r}" for k, v in sorted(env_kwargs.items())
             if k not in EVALUATION_KEYWORDS and not (k in defaults and same_value(defaults[k], v))]
    return f'gymnasium.make("{env_id}"{"".join(extra)})'


def overall_rows(summary_path: Path | str, goals: str, command: str = "") -> list[dict[str, Any]]:
    """The ``overall`` rows of an evaluation's ``summary.json``, tagged with the goal set."""
    data = json.loads(Path(summary_path).read_text())
    return [{**g, "goals": goals, "command": command} for g in data["groups"] if g["group"] == "overall"]


def ship_policy(policy: Path | str, env_id: str, run_dir: Path | str, evals: list[dict[str, Any]],
                notes: str = "", dest: Path | None = None) -> Path:
    """Copy ``policy`` to the shipped location of ``env_id`` with its card, atomically.

    The folder must load as it was trained (``policy_io.check_policy_folder``: a ``policy.json``
    with env id and env keywords, the ``vecnormalize.pkl`` it needs) and be a policy of ``env_id``.
    """
    src = resolve_policy_dir(policy)
    meta = check_policy_folder(src)
    if meta["env_id"] != env_id:
        raise ValueError(f"policy {src} was trained on {meta['env_id']} (its {META_FILE}), not {env_id}: "
                         f"ship it as {meta['env_id']}")
    dest = Path(dest) if dest is not None else shipped_policy_dir(env_id)
    run_path = Path(run_dir) / "run.json"
    run = json.loads(run_path.read_text()) if run_path.is_file() else {}
    with atomic_dir(dest) as tmp:
        for f in src.iterdir():
            if f.is_file():
                shutil.copy2(f, tmp / f.name)
        card = {"command": run.get("command"), "wall_s": run.get("wall_s"), "machine": run.get("machine"),
                "scores": [{k: e[k] for k in ("goals", "perception", "n", "successes", "rate", "ci_low", "ci_high")}
                           for e in evals]}
        write_json(tmp / META_FILE, {**meta, "card": card})
        write_text(tmp / "card.md", card_text(env_id, meta, run, evals, notes,
                                              policy="default" if dest == shipped_policy_dir(env_id) else str(dest)))
    return dest
