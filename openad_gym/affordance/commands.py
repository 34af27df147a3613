"""``openad-gym detector train | eval | show | table | text-compare | card``."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from openad_gym.affordance.augment import ROTATIONS, AugmentConfig
from openad_gym.affordance.backbones import BACKBONES
from openad_gym.affordance.dataset import TASKS
from openad_gym.affordance.model import HEADS, TEMPERATURES
from openad_gym.affordance.text import PROMPT_SETS, TEXT_ENCODERS

INTERRUPTED = 130
"""Exit code of a training stopped by SIGINT / SIGTERM (its last.pt resumes it), as ``openad-gym train``."""


def _csv(value: str) -> list[str]:
    return [v.strip() for v in value.split(",") if v.strip()]


def _add_train_options(p: argparse.ArgumentParser) -> None:
    d = p.add_argument
    d("--data", required=True, help="data folder (openad-gym data build --out DIR, or OpenAD's release)")
    d("--out", required=True, help="run folder: last.pt, best.pt, log.csv, tb/")
    d("--task", choices=TASKS, default="full_shape")
    d("--backbone", choices=BACKBONES, default="fast")
    d("--text-encoder", choices=TEXT_ENCODERS, default="minilm")
    d("--text-encoder-path", default=None, help="local folder of the text encoder's weights")
    d("--prompts", default="plain",
      help=f"label templates: a set name ({', '.join(PROMPT_SETS)}) or one template with {{}}")
    d("--temperature", choices=TEMPERATURES, default="raw")
    d("--epochs", type=int, default=200)
    d("--batch-size", type=int, default=16)
    d("--lr", type=float, default=1e-3)
    d("--weight-decay", type=float, default=1e-4)
    d("--lr-step-epochs", type=int, default=20)
    d("--npoints", type=int, default=2048)
    d("--rotation", choices=ROTATIONS, default="z", help="training rotation augmentation")
    d("--no-augment", action="store_true", help="no rotation, scale or jitter")
    d("--seed", type=int, default=0)
    d("--exclude-categories", type=_csv, default=[], help="comma list held out of training (and val)")
    d("--max-minutes", type=float, default=None, help="stop (resumably) after this wall time")
    d("--max-steps-per-epoch", type=int, default=None)
    d("--checkpoint-every", type=int, default=100, help="steps between mid-epoch checkpoints")
    d("--threads", type=int, default=None, help="torch CPU threads (>= 1; default: torch's choice)")
    d("--device", default="auto")
    d("--bf16", action="store_true", help="bfloat16 autocast for training steps")
    d("--no-val-open", action="store_true", help="skip the synonym score during validation")
    d("--no-progress", action="store_true")


def _train_config(args: argparse.Namespace, head: str = "openad"):
    from openad_gym.affordance.train import TrainConfig

    aug = AugmentConfig(rotation="none", scale=(1.0, 1.0), jitter_sigma=0.0) if args.no_augment \
        else AugmentConfig(rotation=args.rotation)
    return TrainConfig(
        data=args.data, out=args.out, task=args.task, backbone=args.backbone, text_encoder=args.text_encoder,
        text_encoder_path=args.text_encoder_path, prompts=args.prompts, head=getattr(args, "head", head), temperature=args.temperature,
        epochs=args.epochs, batch_size=args.batch_size, lr=args.lr, weight_decay=args.weight_decay,
        lr_step_epochs=args.lr_step_epochs, npoints=args.npoints, augment=aug, seed=args.seed,
        exclude_categories=tuple(args.exclude_categories), max_minutes=args.max_minutes,
        max_steps_per_epoch=args.max_steps_per_epoch, checkpoint_every=args.checkpoint_every,
        threads=args.threads, device=args.device, bf16=args.bf16, val_open=not args.no_val_open,
        progress=not args.no_progress,
    )


def add_commands(subparsers) -> None:
    """Add the ``detector`` command group."""
    det = subparsers.add_parser("detector", help="train, evaluate and look at the OpenAD affordance detector")
    sub = det.add_subparsers(dest="detector_command", metavar="ACTION", required=True)

    t = sub.add_parser("train", help="train a detector (DDP: torchrun --nproc_per_node N -m openad_gym.cli ...)")
    _add_train_options(t)
    t.add_argument("--head", choices=HEADS, default="openad", help="openad, or a baseline: zslpc, linear")
    t.add_argument("--resume", action="store_true", help="continue the run in --out from last.pt")
    t.set_defaults(func=run_train)

    e = sub.add_parser("eval", help="mIoU / Acc / mAcc, per-class IoU and aIoU / AP on a split")
    e.add_argument("--checkpoint", required=True, help="a .pt file, or 'default'")
    e.add_argument("--data", required=True)
    e.add_argument("--split", default="test")
    e.add_argument("--task", choices=TASKS, default="full_shape")
    e.add_argument("--labels", default="closed",
                   help="closed | open (OpenAD synonyms) | dev (our paraphrases) | FILE (json or 'class: phrase' lines)")
    e.add_argument("--rotation", choices=ROTATIONS, default="none", help="random test-time rotation")
    e.add_argument("--categories", type=_csv, default=[], help="comma list: evaluate only these (held-out protocol)")
    e.add_argument("--seed", type=int, default=0)
    e.add_argument("--batch-size", type=int, default=16)
    e.add_argument("--out", default=None, help="path prefix of the .json / .md (default: beside the checkpoint)")
    e.add_argument("--no-progress", action="store_true")
    e.set_defaults(func=run_eval)

    s = sub.add_parser("show", help="PNG of predicted heat maps next to the ground truth")
    s.add_argument("--checkpoint", default="default")
    s.add_argument("--category", required=True, help="e.g. mug, knife, chair")
    s.add_argument("--labels", type=_csv, required=True, help='comma list, e.g. "grasp,pour,grab"')
    s.add_argument("--seed", type=int, default=0, help="which procedural instance")
    s.add_argument("--partial", action="store_true", help="a partial view instead of the full shape")
    s.add_argument("--no-growing", action="store_true", help="skip the growing-label-set row")
    s.add_argument("--out", default=None, help="PNG path (default: detector_<category>.png)")
    s.set_defaults(func=run_show)

    tb = sub.add_parser("table", help="train + evaluate the comparison (ours vs ZSLPC vs linear, backbones)")
    _add_train_options(tb)
    from openad_gym.affordance.table import VARIANTS

    tb.add_argument("--variants", type=_csv, default=list(VARIANTS), help=f"comma list of {', '.join(VARIANTS)}")
    tb.add_argument("--split", default="test")
    tb.set_defaults(func=run_table_cmd)

    tc = sub.add_parser("text-compare", help="text encoders x label prompts on label retrieval (text side only)")
    tc.add_argument("--encoders", type=_csv, default=list(TEXT_ENCODERS),
                    help=f"comma list of {', '.join(TEXT_ENCODERS)} (those whose weights are not found are skipped)")
    tc.add_argument("--prompt-sets", type=_csv, default=list(PROMPT_SETS),
                    help=f"comma list of {', '.join(PROMPT_SETS)}")
    tc.add_argument("--out", default="assets/detector/text", help="folder of text_compare.json / text_compare.md")
    tc.add_argument("--threads", type=int, default=None, help="torch CPU threads (default: torch's choice)")
    tc.set_defaults(func=run_text_compare)

    cd = sub.add_parser("card", help="write (or --check) the model card's facts block from a checkpoint")
    cd.add_argument("checkpoint", metavar="CHECKPOINT", help="a detector .pt file, or 'default'")
    cd.add_argument("--card", required=True, help="the model card (Markdown); the block between "
                                                  "<!-- facts:begin --> and <!-- facts:end --> is replaced")
    cd.add_argument("--check", action="store_true", help="change nothing; exit 1 listing the differences")
    cd.add_argument("--data", default=None, help="data folder to count training clouds in (default: the "
                                                 "checkpoint's own)")
    cd.set_defaults(func=run_card)


def run_train(args: argparse.Namespace) -> int:
    from openad_gym.affordance.train import train

    cfg = _train_config(args)
    last = Path(cfg.out) / "last.pt"
    if last.is_file() and not args.resume:
        raise FileExistsError(f"{last} exists: pass --resume to continue that run, or choose another --out")
    if args.resume and not last.is_file():
        raise FileNotFoundError(f"--resume: no {last} to continue from")
    try:
        summary = train(cfg)
    except KeyboardInterrupt:  # outside the training steps (they save and return instead)
        print("openad-gym: interrupted", file=sys.stderr)
        return INTERRUPTED
    print(json.dumps(summary, indent=2))
    return INTERRUPTED if summary.get("interrupted") else 0


def run_eval(args: argparse.Namespace) -> int:
    from openad_gym.affordance.detector import AffordanceDetector, default_checkpoint_path
    from openad_gym.affordance.evaluate import EvalConfig, evaluate, write_results

    cfg = EvalConfig(data=args.data, split=args.split, task=args.task, labels=args.labels, rotation=args.rotation,
                     categories=tuple(args.categories), seed=args.seed, batch_size=args.batch_size)
    det = AffordanceDetector.load(args.checkpoint)
    result, md = evaluate(det, cfg, progress=not args.no_progress)
    ckpt = default_checkpoint_path() if args.checkpoint == "default" else Path(args.checkpoint)
    tag = Path(args.labels).stem if args.labels not in ("closed", "open") else args.labels
    name = f"eval_{args.task}_{args.split}_{tag}" + ("" if args.rotation == "none" else f"_rot{args.rotation}")
    out = args.out or str(ckpt.parent / name)
    js, mdp = write_results(result, md, out)
    print(md)
    print(f"wrote {js} and {mdp}")
    return 0


def run_show(args: argparse.Namespace) -> int:
    from openad_gym.affordance.detector import AffordanceDetector
    from openad_gym.affordance.show import render_heatmaps, resolve_category

    category = resolve_category(args.category)
    if args.seed < 0:
        raise ValueError(f"--seed must be >= 0, got {args.seed}")
    det = AffordanceDetector.load(args.checkpoint)
    out = args.out or f"detector_{category.lower()}.png"
    path = render_heatmaps(det, category, args.labels, out, seed=args.seed, partial=args.partial,
                           growing=not args.no_growing)
    print(f"wrote {path}")
    return 0


def run_table_cmd(args: argparse.Namespace) -> int:
    from openad_gym.affordance.table import run_table

    try:
        md = run_table(_train_config(args), args.variants, split=args.split, progress=not args.no_progress)
    except KeyboardInterrupt as err:
        print(f"openad-gym: interrupted{': ' + str(err) if str(err) else ''}", file=sys.stderr)
        return INTERRUPTED
    print(md)
    return 0


def run_text_compare(args: argparse.Namespace) -> int:
    import torch

    from openad_gym.affordance.text_compare import compare_text_encoders, render_markdown, write_results

    if args.threads is not None:
        if args.threads < 1:
            raise ValueError(f"--threads must be >= 1, got {args.threads}")
        torch.set_num_threads(args.threads)
    result = compare_text_encoders(args.encoders, args.prompt_sets)
    if not result.rows:
        raise FileNotFoundError("no text encoder could be loaded: " + "; ".join(f"{n}: {r}" for n, r in
                                                                               result.skipped.items()))
    js, md = write_results(result, args.out)
    print(render_markdown(result))
    print(f"wrote {js} and {md}")
    return 0


def run_card(args: argparse.Namespace) -> int:
    from openad_gym.affordance.card import check_card, update_card
    from openad_gym.affordance.detector import default_checkpoint_path

    ckpt = default_checkpoint_path() if args.checkpoint == "default" else Path(args.checkpoint)
    if args.check:
        diffs = check_card(args.card, ckpt, args.data)
        if diffs:
            print(f"{args.card} does not match {ckpt}:")
            for d in diffs:
                print(f"  {d}")
            return 1
        print(f"{args.card} matches {ckpt}")
        return 0
    changed = update_card(args.card, ckpt, args.data)
    print(f"{'updated' if changed else 'already up to date:'} {args.card}")
    return 0
