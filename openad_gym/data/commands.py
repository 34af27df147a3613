"""``openad-gym data build`` and ``openad-gym data show``."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from openad_gym.cli import positive_int
from openad_gym.vocabulary import CATEGORIES, check_category


def add_commands(subparsers) -> None:
    """Add the ``data`` command group."""
    data = subparsers.add_parser("data", help="build or look at the procedural affordance data set")
    sub = data.add_subparsers(dest="data_command", metavar="ACTION", required=True)

    b = sub.add_parser("build", help="write train/val/test splits in the 3D AffordanceNet and OpenAD formats")
    b.add_argument("--out", type=Path, required=True, help="output folder (must not exist unless --overwrite)")
    b.add_argument("--shapes-per-category", type=int, default=None,
                   help="generated instances per category (> 0; not with --objects)")
    b.add_argument("--objects", type=Path, default=None, metavar="LIBRARY",
                   help="an object library folder (docs/objects.md): its objects are the shapes")
    b.add_argument("--views", type=int, default=4, help="partial views per shape (0: full shapes only)")
    b.add_argument("--seed", type=int, default=0)
    b.add_argument("--categories", nargs="+", default=None, metavar="CAT", help=f"default: all {len(CATEGORIES)}")
    b.add_argument("--points", type=int, default=2048, help="points per cloud (>= 16)")
    b.add_argument("--overwrite", action="store_true", help="replace an existing --out")
    b.add_argument("--workers", type=positive_int, default=2, help="worker processes")
    b.add_argument("--hf", action="store_true",
                   help="also write OUT/hf, a Hugging Face datasets folder (Parquet; needs "
                        "pip install 'openad-gym[datasets]' and --shapes-per-category >= 3)")
    b.add_argument("--no-progress", action="store_true")
    b.set_defaults(func=run_build)

    s = sub.add_parser("show", help="write a PNG of a few shapes per category, coloured by affordance")
    s.add_argument("--data", type=Path, default=None, help="a built data folder (default: generate afresh)")
    s.add_argument("--out", type=Path, required=True, help="PNG to write")
    s.add_argument("--split", default="train")
    s.add_argument("--partial", action="store_true", help="show partial views instead of full shapes")
    s.add_argument("--per-category", type=positive_int, default=3)
    s.add_argument("--categories", nargs="+", default=None, metavar="CAT")
    s.add_argument("--seed", type=int, default=0, help="seed when generating afresh")
    s.set_defaults(func=run_show)


def _categories(names: list[str] | None) -> tuple[str, ...]:
    return tuple(check_category(c) for c in names) if names else CATEGORIES


def run_build(args: argparse.Namespace) -> int:
    from openad_gym.data.build import BuildConfig, build_dataset

    config = BuildConfig(
        out=args.out, shapes_per_category=args.shapes_per_category, views=args.views, seed=args.seed,
        categories=_categories(args.categories), overwrite=args.overwrite, workers=args.workers,
        points=args.points, progress=not args.no_progress, hf=args.hf, objects=args.objects,
    )
    try:
        meta = build_dataset(config)
    except KeyboardInterrupt:  # the build removed its temporary folder; say so in one line, no traceback
        print(f"openad-gym: data build interrupted; {args.out} "
              f"{'left as it was' if args.out.exists() else 'not written'}", file=sys.stderr)
        return 130
    c = meta["counts"]
    print(f"wrote {args.out}: " + ", ".join(f"{s} {c[s]['shapes']} shapes" for s in ("train", "val", "test"))
          + f", {meta['views_per_shape']} views each, {meta['resampled_views']} views resampled"
          + (f"; Hugging Face datasets folder {args.out / 'hf'}" if args.hf else ""))
    return 0


def run_show(args: argparse.Namespace) -> int:
    from openad_gym.data.show import plot_clouds

    if args.seed < 0:
        raise ValueError(f"--seed must be >= 0, got {args.seed}")
    cats = _categories(args.categories)
    samples: list[tuple[str, np.ndarray, np.ndarray]] = []
    if args.data is not None:
        from openad_gym.data.formats import OpenADDataset

        ds = OpenADDataset(args.data, args.split, partial=args.partial, normalize=False)
        taken: dict[str, int] = {}
        for i in range(len(ds)):
            item = ds[i]
            if item["category"] in cats and taken.get(item["category"], 0) < args.per_category:
                taken[item["category"]] = taken.get(item["category"], 0) + 1
                caption = item["shape_id"] + (f" v{item['view_id']}" if item["view_id"] is not None else "")
                samples.append((caption, item["coords"], item["labels"]))
        title = f"{args.data} ({args.split}, {'partial' if args.partial else 'full shape'})"
    else:
        from openad_gym.data.build import DEFAULT_FACTORY, load_factory, shape_seed
        from openad_gym.data.clouds import full_shape_cloud, partial_view_clouds

        make_object = load_factory(DEFAULT_FACTORY)
        for cat in cats:
            for i in range(args.per_category):
                obj_seq, cloud_seq = shape_seed(args.seed, cat, i).spawn(2)
                obj = make_object(cat, np.random.default_rng(obj_seq))
                rng = np.random.default_rng(cloud_seq)
                cloud = partial_view_clouds(obj, 1, rng=rng)[0] if args.partial else full_shape_cloud(obj, rng=rng)
                samples.append((f"{cat}_{i:04d}", cloud.points, cloud.hard))
        title = f"generated, seed {args.seed} ({'partial' if args.partial else 'full shape'})"
    if not samples:
        raise ValueError(f"no shapes of {list(cats)} found to show")
    per_row = min(len(samples), max(6, args.per_category * (2 if len(cats) > 4 else 1)))
    plot_clouds(samples, args.out, per_row, title)
    print(f"wrote {args.out} ({len(samples)} clouds)")
    return 0
