"""Benchmark the data generator: shapes per second for a full shape + V partial views each.

    .venv/bin/python bench/bench_data.py [--shapes-per-category 6] [--views 4] [--workers 2]

First a per-stage profile in this process (object, full shape, partial views), then a real
``build_dataset`` run with the worker pool, and the time 10,000 shapes would take at that rate
(target: <= 10 minutes on 2 cores).
"""

from __future__ import annotations

import argparse
import os
import resource
import tempfile
import time
from pathlib import Path

import numpy as np

from openad_gym.data.build import DEFAULT_FACTORY, BuildConfig, build_dataset, load_factory, shape_seed
from openad_gym.data.clouds import full_shape_cloud, partial_view_clouds
from openad_gym.vocabulary import CATEGORIES


def profile(categories, per_category: int, views: int, factory: str) -> None:
    make_object = load_factory(factory)
    stages = {"object": 0.0, "full shape": 0.0, "partial views": 0.0}
    resampled = 0
    n = 0
    cpu = time.process_time()
    for cat in categories:
        for i in range(per_category):
            obj_seq, cloud_seq = shape_seed(0, cat, i).spawn(2)
            t0 = time.perf_counter()
            obj = make_object(cat, np.random.default_rng(obj_seq))
            t1 = time.perf_counter()
            rng = np.random.default_rng(cloud_seq)
            full_shape_cloud(obj, 2048, rng)
            t2 = time.perf_counter()
            vs = partial_view_clouds(obj, views, 2048, rng)
            t3 = time.perf_counter()
            resampled += sum(v.resampled for v in vs)
            stages["object"] += t1 - t0
            stages["full shape"] += t2 - t1
            stages["partial views"] += t3 - t2
            n += 1
    total = sum(stages.values())
    cpu = time.process_time() - cpu
    print(f"one process, {n} shapes: {n / total:.1f} shapes/s ({1e3 * cpu / n:.1f} ms CPU a shape: "
          f"less sensitive than wall time to other jobs on the machine)")
    for k, v in stages.items():
        print(f"  {k:14s} {1e3 * v / n:7.1f} ms/shape ({100 * v / total:4.1f}%)")
    print(f"  views resampled (fewer than 2048 visible): {resampled} of {n * views}")


def _cpu_with_children() -> float:
    """CPU seconds used by this process and its finished children (the pool's workers)."""
    own, kids = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + kids.ru_utime + kids.ru_stime


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--shapes-per-category", type=int, default=6)
    ap.add_argument("--views", type=int, default=4)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--factory", default=DEFAULT_FACTORY)
    ap.add_argument("--categories", nargs="+", default=list(CATEGORIES))
    args = ap.parse_args()
    cats = tuple(args.categories)
    load = ", ".join(f"{x:.2f}" for x in os.getloadavg())
    print(f"machine load average (1, 5, 15 min): {load} on {os.cpu_count()} cores")
    profile(cats, max(1, args.shapes_per_category // 3), args.views, args.factory)
    with tempfile.TemporaryDirectory() as tmp:
        cfg = BuildConfig(Path(tmp) / "ds", args.shapes_per_category, views=args.views, categories=cats,
                          workers=args.workers, factory=args.factory, progress=False)
        t = time.perf_counter()
        cpu = _cpu_with_children()
        build_dataset(cfg)
        dt = time.perf_counter() - t
        cpu = _cpu_with_children() - cpu
    n = args.shapes_per_category * len(cats)
    rate = n / dt
    print(f"build_dataset, {args.workers} workers, {n} shapes (full + {args.views} views, both formats written): "
          f"{rate:.1f} shapes/s; 10,000 shapes would take {10000 / rate / 60:.1f} min (target <= 10); "
          f"{1e3 * cpu / n:.1f} ms CPU a shape (workers and writer together), "
          f"so about {args.workers * n / cpu:.1f} shapes/s on {args.workers} otherwise idle cores")


if __name__ == "__main__":
    main()
