"""The open-vocabulary comparison table, produced by one command in one harness.

Each variant is trained with :func:`train` in ``out/<variant>`` (a finished run is reused, an
interrupted one resumed; an evaluation newer than the checkpoint is reused too, so variants can
be trained in separate processes and gathered by one final run), then its best checkpoint is
evaluated on the test split with the
closed set, OpenAD's synonyms, and the closed set under random rotation about z. Variants:
OpenAD (ours) with the fast net, the release's PointNet++ and DGCNN; the ZSLPC-style baseline;
the closed-set linear head (no open-vocabulary score by construction).
"""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

from openad_gym.affordance.detector import AffordanceDetector
from openad_gym.affordance.evaluate import EvalConfig, evaluate, write_results
from openad_gym.atomic import write_text
from openad_gym.affordance.train import TrainConfig, train

VARIANTS: dict[str, dict[str, str]] = {
    "openad-fast": {"head": "openad", "backbone": "fast"},
    "openad-pointnet2": {"head": "openad", "backbone": "pointnet2"},
    "openad-dgcnn": {"head": "openad", "backbone": "dgcnn"},
    "zslpc-fast": {"head": "zslpc", "backbone": "fast"},
    "linear-fast": {"head": "linear", "backbone": "fast"},
}
_METHOD = {"openad": "OpenAD (ours)", "zslpc": "ZSLPC-style", "linear": "closed-set linear"}


def check_variants(names: list[str]) -> list[str]:
    """The variant names, or a ValueError listing the known ones."""
    bad = [n for n in names if n not in VARIANTS]
    if bad or not names:
        raise ValueError(f"unknown variants {bad}; choose from {', '.join(VARIANTS)}")
    return names


def _reuse(stem: Path, checkpoint: Path) -> dict | None:
    """An evaluation already written for this very checkpoint (newer than it), else ``None``."""
    path = stem.with_suffix(".json")
    if path.is_file() and path.stat().st_mtime >= checkpoint.stat().st_mtime:
        try:
            return json.loads(path.read_text())
        except json.JSONDecodeError:
            return None
    return None


def _fmt(res: dict | None) -> str:
    if res is None:
        return "n/a | n/a | n/a"
    return " | ".join(f"{100 * res[k]:.2f}" for k in ("mIoU", "Acc", "mAcc"))


def run_table(base: TrainConfig, variants: list[str], split: str = "test", progress: bool = True) -> str:
    """Train (or reuse) and evaluate every variant; writes ``table.md`` / ``table.json`` in
    ``base.out`` and returns the markdown."""
    out = Path(base.out)
    rows, results = [], {}
    for name in check_variants(variants):
        cfg = replace(base, out=str(out / name), **VARIANTS[name])
        summary = train(cfg)
        if summary.get("interrupted"):  # a signal stopped training: keep the checkpoint, evaluate nothing
            raise KeyboardInterrupt(f"{name}: training interrupted; rerun the same command to resume")
        best = out / name / "best.pt"
        det = AffordanceDetector.load(best)
        res = {"train": summary}
        label_sets = ["closed"] + ([] if cfg.head == "linear" else ["open"])
        for labels in label_sets + ["closed_rotz"]:
            stem = out / name / f"eval_{cfg.task}_{split}_{labels}"
            res[labels] = _reuse(stem, best)
            if res[labels] is None:
                e = EvalConfig(data=cfg.data, split=split, task=cfg.task, labels=labels.removesuffix("_rotz"),
                               rotation="z" if labels.endswith("_rotz") else "none")
                r, md = evaluate(det, e, progress)
                write_results(r, md, stem)
                res[labels] = r
        results[name] = res
        rows.append(f"| {_METHOD[cfg.head]} | {cfg.backbone} | {cfg.text_encoder} | {_fmt(res['closed'])} | "
                    f"{_fmt(res.get('open'))} | {100 * res['closed_rotz']['mIoU']:.2f} | "
                    f"{summary['epochs_done']} | {summary['wall_s'] / 60:.1f} |")
    md = "\n".join([
        f"# Open-vocabulary comparison: {base.task}, {split} split of {base.data}",
        "",
        "mIoU / Acc / mAcc in percent, OpenAD's definitions. Open = OpenAD's synonym list in place",
        "of the training labels. Rot-z = closed-set mIoU with each test cloud rotated at random",
        "about the vertical axis.",
        "",
        "| method | backbone | text | closed mIoU | closed Acc | closed mAcc | open mIoU | open Acc | open mAcc "
        "| rot-z mIoU | epochs | train min |",
        "|---|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
        *rows,
    ]) + "\n"
    write_text(out / "table.md", md)
    write_text(out / "table.json", json.dumps(results, indent=2, default=str))
    return md
