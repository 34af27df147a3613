"""Build the procedural affordance data set: splits by instance, both formats, meta and class weights.

Layout of a built folder::

    DIR/meta.json                 categories, label lists, counts, generator version, seed, config
    DIR/class_weights.json        w_j = (max_k c_k / c_j) ** (1/3) from train point counts
    DIR/affordancenet/full_shape_{split}_data.pkl, partial_{split}_data.pkl        (soft labels)
    DIR/openad/full_shape_{split}_data.pkl, partial_view_{split}_data.pkl          (hard labels)
    DIR/hf/README.md, DIR/hf/{full_shape,partial_view}/{split}-00000-of-00001.parquet
                                  (``hf=True`` / ``--hf`` only: a Hugging Face ``datasets`` folder)

Every shape gets its own seed from ``(seed, category, index)``, so the result does not depend on
how many workers run or in which order they finish: the same seed gives the same bytes. Shapes
are streamed to the files in a fixed order, so memory stays flat however large the build.
"""

from __future__ import annotations

import functools
import multiprocessing
import os
import pickle
import signal
import zlib
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from openad_gym.atomic import atomic_dir, write_json, write_text
from openad_gym.data.clouds import ViewConfig, full_shape_cloud, partial_view_clouds
from openad_gym.data.formats import (
    FORMATS,
    HF_DIR,
    PICKLE_PROTOCOL,
    SPLITS,
    ShapeClouds,
    affordancenet_records,
    data_file,
    hf_file,
    hf_rows,
    openad_records,
)
from openad_gym.vocabulary import AFFORDANCES, CATEGORIES, NUM_CLASSES, SYNONYM_LABELS, TRAIN_LABELS, check_category

GENERATOR_VERSION = "1"
SPLIT_FRACTIONS = {"train": 0.7, "val": 0.1, "test": 0.2}
MIN_POINTS = 16
"""Fewest points per cloud: what :data:`openad_gym.affordance.detector.MIN_POINTS` accepts."""
DEFAULT_FACTORY = "openad_gym.objects.registry:make_object"
"""``module:function`` called as ``function(category, rng)`` to make each object instance."""


@dataclass(frozen=True)
class BuildConfig:
    """What ``openad-gym data build`` makes. ``views=0`` writes full shapes only; ``hf=True`` also
    writes the clouds as a Hugging Face ``datasets`` folder (``DIR/hf``, Parquet; needs the
    ``datasets`` extra, and 3 shapes per category or more: an empty Parquet split does not load)."""

    out: Path
    shapes_per_category: int | None
    views: int = 4
    seed: int = 0
    categories: tuple[str, ...] = CATEGORIES
    overwrite: bool = False
    workers: int = 2
    points: int = 2048
    view: ViewConfig = field(default_factory=ViewConfig)
    progress: bool = True
    factory: str = DEFAULT_FACTORY
    hf: bool = False
    objects: Path | None = None

    def __post_init__(self) -> None:
        if self.objects is not None:
            if self.shapes_per_category is not None:
                raise ValueError(f"shapes per category ({self.shapes_per_category}) counts generated shapes; with "
                                 f"an object library ({self.objects}) the shapes are its objects: give one or the other")
            if self.factory != DEFAULT_FACTORY:
                raise ValueError(f"an object factory ({self.factory}) and an object library ({self.objects}) "
                                 f"both make the shapes: give one or the other")
        elif self.shapes_per_category is None:
            raise ValueError("give the shapes per category to generate (--shapes-per-category) or an object "
                             "library whose objects are the shapes (--objects)")
        elif int(self.shapes_per_category) <= 0:
            raise ValueError(f"shapes per category must be > 0, got {self.shapes_per_category}")
        if int(self.views) < 0:
            raise ValueError(f"views must be >= 0, got {self.views}")
        if int(self.points) < MIN_POINTS:
            raise ValueError(f"points must be >= {MIN_POINTS} (the fewest the detector and trainer take), "
                             f"got {self.points}")
        if int(self.seed) < 0:
            raise ValueError(f"seed must be >= 0, got {self.seed}")
        if int(self.workers) <= 0:
            raise ValueError(f"workers must be > 0, got {self.workers}")
        if not self.categories:
            raise ValueError("no categories given")
        for c in self.categories:
            check_category(c)
        if len(set(self.categories)) != len(self.categories):
            raise ValueError(f"categories repeat: {list(self.categories)}")
        if self.hf and self.objects is None:
            empty = [s for s, k in split_counts(int(self.shapes_per_category)).items() if k == 0]
            if empty:
                need = next(n for n in range(1, 100) if all(split_counts(n).values()))
                raise ValueError(
                    f"--hf needs at least {need} shapes per category (one each for train, val and test): "
                    f"with {self.shapes_per_category}, split(s) {', '.join(empty)} would be empty, and "
                    f"datasets.load_dataset cannot read an empty Parquet split")


def split_counts(n: int) -> dict[str, int]:
    """Instances per split for ``n`` shapes of a category (70/10/20; val and test get at least
    one shape each as soon as there are enough shapes for train to keep one)."""
    test = max(1, round(n * SPLIT_FRACTIONS["test"])) if n >= 2 else 0
    val = max(1, round(n * SPLIT_FRACTIONS["val"])) if n >= 3 else 0
    return {"train": n - val - test, "val": val, "test": test}


def split_of(index: int, n: int) -> str:
    """Split of instance ``index`` among ``n`` of its category: the first go to train, then val, test."""
    counts = split_counts(n)
    if index < counts["train"]:
        return "train"
    return "val" if index < counts["train"] + counts["val"] else "test"


def shape_seed(seed: int, category: str, index: int) -> np.random.SeedSequence:
    """The seed of one shape, from the build seed, the category's name and the instance index."""
    return np.random.SeedSequence([int(seed), zlib.crc32(category.encode()), int(index)])


def shape_id(category: str, index: int) -> str:
    """Stable id of a generated shape, e.g. ``Mug_0007``."""
    return f"{category}_{index:04d}"


@dataclass(frozen=True)
class _ShapeTask:
    category: str
    index: int
    seed: int
    views: int
    points: int
    view: ViewConfig
    factory: str
    total: int = 0            # shapes of the category (the split of ``index`` among them)
    objects: str | None = None  # the object library the shape is from, and its name there
    name: str | None = None


@functools.lru_cache(maxsize=4)
def _library(folder: str):
    """An object library, read and checked once per process (workers included)."""
    from openad_gym.objects.library import ObjectLibrary

    return ObjectLibrary(folder)


def load_factory(path: str):
    """The object factory named ``module:function``; a clear error when it cannot be found."""
    import importlib

    module_name, _, func = path.partition(":")
    if not module_name or not func:
        raise ValueError(f"object factory must be 'module:function', got {path!r}")
    try:
        return getattr(importlib.import_module(module_name), func)
    except (ImportError, AttributeError) as err:
        raise ValueError(f"cannot load object factory {path!r}: {err}") from None


def make_shape(task: _ShapeTask) -> tuple[ShapeClouds, int]:
    """Generate one shape's labelled clouds; returns them and how many views were resampled."""
    ss = shape_seed(task.seed, task.category, task.index)
    obj_seq, cloud_seq = ss.spawn(2)
    if task.objects is not None:
        obj = _library(task.objects).named(task.name).instance()
    else:
        obj = load_factory(task.factory)(task.category, np.random.default_rng(obj_seq))
    rng = np.random.default_rng(cloud_seq)
    full = full_shape_cloud(obj, task.points, rng)
    views = partial_view_clouds(obj, task.views, task.points, rng, task.view) if task.views else []
    clouds = ShapeClouds(
        task.name or shape_id(task.category, task.index), task.category,
        (full.points, full.soft, full.hard),
        {str(i): (v.points, v.soft, v.hard) for i, v in enumerate(views)},
    )
    return clouds, sum(v.resampled for v in views)


class PickledListWriter:
    """Writes one pickled list item by item (so the whole list never sits in memory).

    The stream is a normal pickle: ``pickle.load`` returns the list. Items are pickled without
    a memo so each is self-contained; the file appears at ``path`` only on :meth:`close`.
    """

    def __init__(self, path: Path) -> None:
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._tmp = self.path.with_name(self.path.name + ".part")
        self._f = open(self._tmp, "wb")
        self._f.write(pickle.PROTO + bytes([PICKLE_PROTOCOL]) + pickle.EMPTY_LIST)

    def append(self, item: object) -> None:
        pickler = pickle.Pickler(self._f, protocol=PICKLE_PROTOCOL)
        pickler.fast = True  # no memo: the item stands alone in the stream
        pickler.dump(item)
        self._f.seek(-1, os.SEEK_CUR)  # overwrite the item's STOP: append it to the list instead
        self._f.write(pickle.APPEND)

    def close(self) -> None:
        self._f.write(pickle.STOP)
        self._f.close()
        os.replace(self._tmp, self.path)


def class_weights(counts: np.ndarray) -> np.ndarray:
    """OpenAD's loss weights ``w_j = (max_k c_k / c_j) ** (1/3)`` from per-class point counts.

    A class with no training points gets weight 0: it never appears as a target, so its weight
    never enters the loss (and an infinite weight would poison any normalisation).
    """
    counts = np.asarray(counts, dtype=np.float64)
    weights = np.zeros_like(counts)
    seen = counts > 0
    if seen.any():
        weights[seen] = (counts.max() / counts[seen]) ** (1.0 / 3.0)
    return weights


def _ignore_sigint() -> None:
    """Pool initializer: Ctrl-C reaches the whole process group, but only the parent handles it
    (it then terminates the pool); a worker that raised ``KeyboardInterrupt`` would lose its task
    and leave ``Pool.join`` waiting for it forever."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _writers(root: Path, split: str, partial: bool) -> dict[str, PickledListWriter]:
    return {fmt: PickledListWriter(root / fmt / data_file(fmt, split, partial)) for fmt in FORMATS}


def _hf_writers(root: Path, partial: bool):
    """One Parquet writer per (split, partial) of the ``hf`` folder (partial views only if built)."""
    from openad_gym.data.formats import HFParquetWriter

    kinds = (False, True) if partial else (False,)
    return {(s, p): HFParquetWriter(root / HF_DIR / hf_file("partial_view" if p else "full_shape", s))
            for s in SPLITS for p in kinds}


def build_dataset(config: BuildConfig) -> dict:
    """Build the data set described by ``config`` into ``config.out``; returns the meta dict."""
    from tqdm import tqdm

    out = Path(config.out)
    if out.exists() and not config.overwrite:
        raise FileExistsError(f"output folder {out} exists; pass --overwrite to replace it")
    out.parent.mkdir(parents=True, exist_ok=True)
    with atomic_dir(out, overwrite=config.overwrite) as tmp:
        meta = _build_into(tmp, config, tqdm)
    return meta


def _shape_tasks(config: BuildConfig) -> tuple[tuple[str, ...], list[_ShapeTask]]:
    """The build's categories and one task per shape: ``shapes_per_category`` generated ones, or
    each object of the library (its categories, unless ``categories`` names some of them)."""
    common = (int(config.seed), int(config.views), int(config.points), config.view, config.factory)
    if config.objects is None:
        load_factory(config.factory)  # fail early, in this process
        n = int(config.shapes_per_category)
        return config.categories, [_ShapeTask(c, i, *common, total=n) for c in config.categories for i in range(n)]
    library = _library(str(config.objects))  # read and checked here, before any worker starts
    cats = library.categories if config.categories == CATEGORIES else config.categories
    missing = [c for c in cats if c not in library.categories]
    if missing:
        raise ValueError(f"categories {missing} have no object in the library {config.objects} "
                         f"(it has {list(library.categories)})")
    tasks = [_ShapeTask(c, i, *common, total=len(pool), objects=str(config.objects), name=obj.name)
             for c in cats for pool in [library.by_category[c]] for i, obj in enumerate(pool)]
    return tuple(cats), tasks


def _build_into(root: Path, config: BuildConfig, tqdm) -> dict:
    categories, tasks = _shape_tasks(config)
    writers = {s: {"full": _writers(root, s, False), "partial": _writers(root, s, True) if config.views else {}}
               for s in SPLITS}
    makers = {"affordancenet": affordancenet_records, "openad": openad_records}
    hf_writers = _hf_writers(root, bool(config.views)) if config.hf else {}
    counts = {s: {"full_shape": np.zeros(NUM_CLASSES, np.int64), "partial_view": np.zeros(NUM_CLASSES, np.int64)}
              for s in SPLITS}
    shapes = {s: {c: 0 for c in categories} for s in SPLITS}
    resampled = 0
    bar = tqdm(total=len(tasks), desc="shapes", unit="shape", disable=not config.progress)
    pool = None
    finished = False
    try:
        if config.workers > 1:
            pool = multiprocessing.get_context().Pool(int(config.workers), initializer=_ignore_sigint)
            results = pool.imap(make_shape, tasks, chunksize=2)
        else:
            results = map(make_shape, tasks)
        for task, (clouds, n_resampled) in zip(tasks, results):
            split = split_of(task.index, task.total)
            shapes[split][task.category] += 1
            resampled += n_resampled
            counts[split]["full_shape"] += np.bincount(clouds.full[2], minlength=NUM_CLASSES)
            for _, _, hard in clouds.views.values():
                counts[split]["partial_view"] += np.bincount(hard, minlength=NUM_CLASSES)
            for kind, is_partial in (("full", False), ("partial", True)):
                for fmt, writer in writers[split][kind].items():
                    writer.append(makers[fmt]([clouds], is_partial)[0])
            for (hf_split, is_partial), writer in hf_writers.items():
                if hf_split == split:
                    writer.append(hf_rows(clouds, is_partial, split))
            bar.update(1)
        finished = True
    finally:
        bar.close()
        if pool is not None:  # on an error or Ctrl-C, stop the workers rather than wait for their tasks
            if finished:
                pool.close()
            else:
                pool.terminate()
            pool.join()
    for split in SPLITS:
        for group in writers[split].values():
            for writer in group.values():
                writer.close()
    for writer in hf_writers.values():
        writer.close()

    weights = {kind: class_weights(counts["train"][kind]).round(6).tolist() for kind in ("full_shape", "partial_view")}
    write_json(root / "class_weights.json", {
        "formula": "w_j = (max_k c_k / c_j) ** (1/3), c_j = train point count of class j; 0 where c_j = 0",
        "labels": list(TRAIN_LABELS),
        **weights,
        "train_counts": {k: v.tolist() for k, v in counts["train"].items()},
    }, sort_keys=True)
    meta = {
        "generator": ("openad_gym procedural objects" if config.objects is None
                      else f"object library {config.objects}"),
        "generator_version": GENERATOR_VERSION,
        "seed": int(config.seed),
        "categories": list(categories),
        "affordances": list(AFFORDANCES),
        "labels": list(TRAIN_LABELS),
        "synonym_labels": list(SYNONYM_LABELS),
        "points_per_cloud": int(config.points),
        "views_per_shape": int(config.views),
        "shapes_per_category": (int(config.shapes_per_category) if config.objects is None
                                else {c: sum(t.category == c for t in tasks) for c in categories}),
        "split_fractions": SPLIT_FRACTIONS,
        "view_config": asdict(config.view),
        "formats": {fmt: {s: [data_file(fmt, s, False)] + ([data_file(fmt, s, True)] if config.views else [])
                          for s in SPLITS} for fmt in FORMATS},
        "counts": {
            s: {
                "shapes": sum(shapes[s].values()),
                "shapes_per_category": shapes[s],
                "partial_views": sum(shapes[s].values()) * int(config.views),
                "points_per_label": {k: dict(zip(TRAIN_LABELS, v.tolist())) for k, v in counts[s].items()},
            }
            for s in SPLITS
        },
        "resampled_views": int(resampled),
    }
    if config.hf:
        meta["formats"][HF_DIR] = {
            s: [hf_file("full_shape", s)] + ([hf_file("partial_view", s)] if config.views else []) for s in SPLITS}
        from openad_gym.data.formats import hf_card

        write_text(root / HF_DIR / "README.md",
                   hf_card(meta, configs=("full_shape", "partial_view") if config.views else ("full_shape",)))
    write_json(root / "meta.json", meta, sort_keys=True)
    return meta


