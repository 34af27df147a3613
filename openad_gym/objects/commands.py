"""``openad-gym objects export`` and ``openad-gym objects show``: mesh object libraries."""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from openad_gym.cli import positive_int
from openad_gym.vocabulary import CATEGORIES, check_category


def add_commands(subparsers) -> None:
    """Add the ``objects`` command group."""
    group = subparsers.add_parser("objects", help="write or look at a mesh object library (docs/objects.md)")
    sub = group.add_subparsers(dest="objects_command", metavar="ACTION", required=True)

    e = sub.add_parser("export", help="write procedural objects as a mesh library (OBJ + labelled points)")
    e.add_argument("--out", type=Path, required=True, help="library folder (must not exist unless --overwrite)")
    e.add_argument("--categories", nargs="+", default=None, metavar="CAT", help=f"default: all {len(CATEGORIES)}")
    e.add_argument("--per-category", type=positive_int, default=1, help="objects per category (seeds SEED, SEED+1, ...)")
    e.add_argument("--seed", type=int, default=0)
    e.add_argument("--points", type=positive_int, default=None,
                   help="labelled surface points per object (default: ExportSettings.points, 100,000)")
    e.add_argument("--overwrite", action="store_true", help="replace an existing --out")
    e.add_argument("--no-progress", action="store_true")
    e.set_defaults(func=run_export)

    c = sub.add_parser("from-clouds", help="make a library from an OpenAD / 3D AffordanceNet pkl and the shapes' meshes")
    c.add_argument("--clouds", type=Path, required=True, help="a pkl file of full shapes (either format)")
    c.add_argument("--meshes", type=Path, required=True, help="a folder with <shape_id>.obj (.stl, .glb, ...) per shape")
    c.add_argument("--out", type=Path, required=True, help="library folder (must not exist unless --overwrite)")
    c.add_argument("--scale", type=float, default=1.0, help="metres per mesh-file unit (0.001 for millimetres)")
    c.add_argument("--up", choices=("x", "y", "z"), default="z", help="the mesh files' up axis")
    c.add_argument("--radius", type=float, default=0.01, help="the labels' reach (m, after scaling)")
    c.add_argument("--overwrite", action="store_true", help="replace an existing --out")
    c.set_defaults(func=run_from_clouds)

    s = sub.add_parser("show", help="write a PNG of a library's objects, surface points tinted by their labels")
    s.add_argument("--objects", type=Path, required=True, metavar="LIBRARY", help="an object library folder")
    s.add_argument("--out", type=Path, required=True, help="PNG to write")
    s.add_argument("--names", nargs="+", default=None, metavar="NAME", help="default: every object")
    s.add_argument("--points", type=positive_int, default=4000, help="surface samples per object")
    s.add_argument("--per-row", type=positive_int, default=6)
    s.set_defaults(func=run_show)


def run_export(args: argparse.Namespace) -> int:
    from openad_gym.objects.export import ExportSettings, export_library

    if args.seed < 0:
        raise ValueError(f"--seed must be >= 0, got {args.seed}")
    cats = tuple(check_category(c) for c in args.categories) if args.categories else CATEGORIES
    settings = ExportSettings() if args.points is None else ExportSettings(points=args.points)
    out = export_library(args.out, cats, args.per_category, args.seed, settings,
                         overwrite=args.overwrite, progress=not args.no_progress)
    print(f"wrote {out}: {len(cats) * args.per_category} objects of {len(cats)} categories")
    return 0


def run_from_clouds(args: argparse.Namespace) -> int:
    from openad_gym.objects.cloud_library import library_from_clouds
    from openad_gym.objects.mesh import MeshAlignment

    result = library_from_clouds(args.clouds, args.meshes, args.out, MeshAlignment(args.scale, args.up), args.radius,
                                 overwrite=args.overwrite)
    print(f"wrote {result.path}: {result.objects} objects")
    if result.without_mesh:
        shown = ", ".join(result.without_mesh[:5]) + (", ..." if len(result.without_mesh) > 5 else "")
        print(f"left out {len(result.without_mesh)} shapes with no mesh in {args.meshes}: {shown}")
    return 0


def run_show(args: argparse.Namespace) -> int:
    from openad_gym.data.show import plot_clouds
    from openad_gym.objects.library import ObjectLibrary

    library = ObjectLibrary(args.objects)
    chosen = [library.named(n) for n in args.names] if args.names else library.objects
    samples = []
    for obj in chosen:
        instance = obj.instance()
        points, normals = instance.sample_surface(args.points, np.random.default_rng(0))
        samples.append((f"{obj.name} ({obj.category})", points, instance.hard_labels(points, normals)))
    out = plot_clouds(samples, args.out, min(args.per_row, len(samples)), title=f"{args.objects}: the labels the envs read")
    print(f"wrote {out}")
    return 0
