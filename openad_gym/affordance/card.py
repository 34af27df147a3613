"""The model card's facts, read from the detector checkpoint itself, so the card cannot drift.

:func:`checkpoint_facts` reads what a checkpoint says about itself: network, parameter count,
text encoder and prompts, head and temperature (with the learned multiplier ``s``), the
training settings, how long it trained, its validation scores. :func:`render_facts` writes them
as a Markdown table between two marker lines::

    <!-- facts:begin -->
    | fact | value |
    ...
    <!-- facts:end -->

:func:`update_card` replaces that block of a card in place (a card without the markers gets the
block appended), :func:`check_card` lists how a card's block differs from the checkpoint
(nothing when they agree)::

    openad-gym detector card assets/detector/detector.pt --card assets/detector/model_card.md [--check]

Steps: a checkpoint that records its step count (``meta["steps"]``) is taken at its word.
Otherwise the steps are computed as epochs run x steps per epoch, with steps per epoch
``ceil(n_train / (world_size x batch_size))`` (capped by ``max_steps_per_epoch``) and ``n_train``
the number of clouds in the data folder's train split; the row says which. ``best.pt`` is
written after a validation, and a run stopped by ``--max-minutes`` validates its last, partial
epoch too, so the computed count then is an upper bound (the row says so).
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path

from openad_gym.affordance.checkpoint import model_from_checkpoint, read_checkpoint
from openad_gym.affordance.text import PROMPT_SETS, sha256_file
from openad_gym.atomic import write_text

BEGIN = "<!-- facts:begin -->"
END = "<!-- facts:end -->"
HEADER = ("| fact | value |", "|---|---|")


@dataclass(frozen=True)
class Fact:
    name: str
    value: str


def _int(n: int) -> str:
    return f"{n:,}"


def _prompts(prompts: tuple[str, ...]) -> str:
    names = [n for n, t in PROMPT_SETS.items() if tuple(t) == tuple(prompts)]
    listed = ", ".join(f"`{t}`" for t in prompts)
    return f"{names[0]}: {listed}" if names else listed


def count_train_clouds(data: str | os.PathLike, task: str, exclude: tuple[str, ...] = ()) -> int:
    """Clouds in the train split of ``data`` for ``task``, as training reads it."""
    from openad_gym.affordance.dataset import load_split

    return len(load_split(data, "train", task, exclude=list(exclude) or None, soft=False))


def _steps(meta: dict, tc: dict, epochs: int | None, data: str | os.PathLike | None) -> str:
    if meta.get("steps") is not None:
        return f"{_int(int(meta['steps']))} (recorded in the checkpoint)"
    if epochs is None:
        return "unknown (the checkpoint records neither steps nor epoch)"
    batch, world = tc.get("batch_size"), int(meta.get("world_size") or 1)
    folder = data if data is not None else meta.get("data") or tc.get("data")
    if not batch or not folder:
        return "unknown (the checkpoint records no batch size or data folder)"
    task = tc.get("task", "full_shape")
    try:
        n = count_train_clouds(folder, task, tuple(tc.get("exclude_categories") or ()))
    except (FileNotFoundError, ValueError, OSError) as err:
        return f"unknown (cannot read the train split of {folder}: {err}; pass --data)"
    per_epoch = max(1, math.ceil(n / (world * batch)))
    how = f"ceil({_int(n)} train clouds / {batch}" + (f" x {world} ranks" if world > 1 else "") + ")"
    if tc.get("max_steps_per_epoch") and int(tc["max_steps_per_epoch"]) < per_epoch:
        per_epoch = int(tc["max_steps_per_epoch"])
        how = f"--max-steps-per-epoch {per_epoch}"
    bound = "; at most, as a wall-time stop validates a partial epoch" if tc.get("max_minutes") else ""
    return (f"{_int(epochs * per_epoch)} (computed: {epochs} epochs x {_int(per_epoch)} steps, {how}{bound})")


def checkpoint_facts(checkpoint: str | os.PathLike, data: str | os.PathLike | None = None) -> list[Fact]:
    """The card's facts read from ``checkpoint``; ``data`` overrides the data folder recorded in
    it (used only to count the training clouds when the checkpoint records no step count)."""
    path = Path(checkpoint)
    ckpt = read_checkpoint(path)
    model = model_from_checkpoint(ckpt, path)
    cfg = model.cfg
    meta = dict(ckpt.get("meta") or {})
    tc = dict(meta.get("train_config") or {})
    total = sum(p.numel() for p in model.parameters())
    trunk = sum(p.numel() for p in model.backbone.parameters())
    facts = [
        Fact("checkpoint SHA-256", f"`{sha256_file(path)[:16]}`"),
        Fact("point network", f"`{cfg.backbone}`, {_int(cfg.npoints)} input points"),
        Fact("parameters", f"{_int(total)} ({_int(trunk)} in the point network)"),
    ]
    if cfg.head == "linear":
        facts.append(Fact("text encoder", "none (closed-set linear head)"))
    else:
        enc = f"`{cfg.text_encoder}` (D = {cfg.text_dim}), frozen"
        if meta.get("text_encoder_path"):
            enc += f", weights from `{meta['text_encoder_path']}`"
        facts += [Fact("text encoder", enc), Fact("label prompts", _prompts(cfg.prompts))]
    facts.append(Fact("head", f"`{cfg.head}`"))
    if cfg.head == "openad":
        s = float(model.scale().detach())
        if cfg.temperature == "exp":
            temp = f"`exp`: logits = exp(t) x cos, learned t = {float(model.logit_scale.detach()):.2f}, s = {s:.2f}"
        else:
            temp = f"`raw`: logits = s x cos, learned s = {s:.2f}"
        facts.append(Fact("temperature", temp))
    epochs = int(meta["epoch"]) + 1 if meta.get("epoch") is not None else None
    facts += [
        Fact("training data", f"`{meta.get('data') or tc.get('data') or 'unknown'}`"),
        Fact("task", f"`{tc.get('task', 'unknown')}`"),
        Fact("optimiser", f"Adam, lr {tc.get('lr', 'unknown')}, weight decay {tc.get('weight_decay', 'unknown')}, "
                          f"batch {tc.get('batch_size', 'unknown')}" + (", bf16 autocast" if tc.get("bf16") else "")),
        Fact("lr schedule", f"x {tc['lr_gamma']} every {tc['lr_step_epochs']} epochs, floor {tc['lr_min']}"
             if all(k in tc for k in ("lr_gamma", "lr_step_epochs", "lr_min")) else "unknown"),
        Fact("seed", str(tc.get("seed", "unknown"))),
        Fact("epochs run", (f"{epochs} (best.pt written after epoch index {epochs - 1}"
                            + (f"; budget --epochs {tc['epochs']})" if "epochs" in tc else ")"))
             if epochs is not None else "unknown"),
        Fact("steps", _steps(meta, tc, epochs, data)),
    ]
    val = meta.get("val") or {}
    for prefix, name in (("closed", "closed set"), ("open", "OpenAD synonyms")):
        keys = [k for k in ("mIoU", "Acc", "mAcc") if f"{prefix}_{k}" in val]
        if keys:
            facts.append(Fact(f"validation, {name}", ", ".join(f"{k} {100 * float(val[f'{prefix}_{k}']):.2f}"
                                                              for k in keys)))
    if meta.get("elapsed_s") is not None:
        sec = float(meta["elapsed_s"])
        facts.append(Fact("elapsed", f"{_int(round(sec))} s ({sec / 60:.1f} min), training and validation, "
                                     f"up to best.pt"))
    return facts


def _cell(text: str) -> str:
    return text.replace("|", "\\|").replace("\n", " ")


def render_facts(facts: list[Fact]) -> str:
    """The marker-delimited Markdown block (no trailing newline)."""
    rows = [f"| {_cell(f.name)} | {_cell(f.value)} |" for f in facts]
    return "\n".join([BEGIN, *HEADER, *rows, END])


def _find_block(text: str) -> tuple[int, int] | None:
    """(start, end) character span of the facts block, markers included; ``None`` if absent."""
    start = text.find(BEGIN)
    if start < 0:
        return None
    end = text.find(END, start)
    if end < 0:
        raise ValueError(f"the card has {BEGIN} but no {END} after it")
    if text.find(BEGIN, start + len(BEGIN)) >= 0:
        raise ValueError(f"the card has more than one {BEGIN}")
    return start, end + len(END)


def _parse_rows(block: str) -> dict[str, str]:
    rows: dict[str, str] = {}
    for line in block.splitlines():
        line = line.strip()
        if not line.startswith("|") or line in HEADER:
            continue
        cells = [c.strip() for c in line.strip("|").replace("\\|", "\0").split("|")]
        if len(cells) >= 2:
            rows[cells[0].replace("\0", "|")] = " | ".join(cells[1:]).replace("\0", "|")
    return rows


def update_card(card_path: str | os.PathLike, checkpoint: str | os.PathLike,
                data: str | os.PathLike | None = None) -> bool:
    """Replace the card's facts block with the checkpoint's facts (atomically); a card without
    the markers gets the block appended, a missing card is created. True when the file changed."""
    card = Path(card_path)
    block = render_facts(checkpoint_facts(checkpoint, data))
    old = card.read_text(encoding="utf-8") if card.is_file() else ""
    span = _find_block(old)
    if span is None:
        new = (old.rstrip("\n") + "\n\n" if old.strip() else "") + block + "\n"
    else:
        new = old[:span[0]] + block + old[span[1]:]
    if new == old:
        return False
    write_text(card, new)
    return True


def check_card(card_path: str | os.PathLike, checkpoint: str | os.PathLike,
               data: str | os.PathLike | None = None) -> list[str]:
    """How the card's facts block differs from the checkpoint's facts, one line each; empty
    when they agree."""
    card = Path(card_path)
    if not card.is_file():
        return [f"no card at {card}"]
    span = _find_block(card.read_text(encoding="utf-8"))
    if span is None:
        return [f"{card} has no facts block ({BEGIN} ... {END})"]
    have = _parse_rows(card.read_text(encoding="utf-8")[span[0]:span[1]])
    want = {f.name: f.value.replace("\n", " ") for f in checkpoint_facts(checkpoint, data)}
    diffs = []
    for name, value in want.items():
        if name not in have:
            diffs.append(f"{name}: missing from the card (checkpoint: {value})")
        elif have[name] != value:
            diffs.append(f"{name}: card says {have[name]!r}, checkpoint says {value!r}")
    diffs += [f"{name}: in the card but not a checkpoint fact ({have[name]})" for name in have if name not in want]
    return diffs
