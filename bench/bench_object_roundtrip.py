"""The round trip of the procedural objects through meshes (issue 26): labels, and scripted success.

    MUJOCO_GL=egl python bench/bench_object_roundtrip.py --library runs/roundtrip/library \\
        --out bench/results/object_roundtrip [--stage labels|pieces|touch|grasp|all] [--episodes 200] [--seed 1000]

1. The library: ``openad-gym objects export`` of one object per category (seed 0, the default
   settings: 100k labelled points, CoACD's default decomposition), written when ``--library``
   does not exist yet.
2. ``labels``: per category, the soft-label IoU (sum of minima over sum of maxima, over the
   category's affordances) of the mesh object's labels against the procedural object's, on
   20,000 fresh surface samples; with the samples' normals (``soft_labels(points, normals)``, as
   success and training clouds call it) and without (as the view's truth labels call it).
   Target: >= 0.95 in every category.
3. ``pieces``: per object (the tabletop ones, or all with ``--categories all``), how far its
   collision pieces stand outside the true solid (the procedural object's parts): the share of samples on the pieces' surfaces more than 2 mm
   outside, the 99th percentile and the largest distance. ``--decomposition JSON`` measures other
   CoACD settings (for a route; the first run decomposes, later ones read the cache).
4. ``touch`` / ``grasp``: the scripted baseline on the same planned episodes (the evaluator's
   plan, training words), with the shipped detector and with oracle masks, in the native env
   (each category's object fixed to the exported one through the reset option
   ``object_params``) and in the env drawing from the library, both on the envs' default
   (tabletop) categories, or with ``--categories all`` on all 23 (the furniture at model scale
   too). Target: success within 5 points.

Writes ``OUT/<stage>.json`` (labels, pieces, touch, grasp: the stage's figures and provenance; the
env stages and pieces also record the decomposition settings) and
``OUT/<env>_<side>_<perception>/`` (the evaluator's report files: summary.json with provenance,
success.csv, episodes.csv).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("MUJOCO_GL", "egl")

import gymnasium as gym  # noqa: E402
import numpy as np  # noqa: E402

TARGET_IOU = 0.95
TARGET_POINTS = 5.0
ENVS = {"touch": "OpenADTouch-v0", "grasp": "OpenADGrasp-v0"}


class FixedObjects(gym.Wrapper):
    """Draws each category's object with the given parameters (reset option ``object_params``)."""

    def __init__(self, env: gym.Env, params: dict[str, dict]) -> None:
        super().__init__(env)
        self.params = params

    def reset(self, *, seed=None, options=None):
        options = dict(options or {})
        options["object_params"] = self.params[options["category"]]
        return self.env.reset(seed=seed, options=options)


def soft_iou(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.minimum(a, b).sum() / max(float(np.maximum(a, b).sum()), 1e-12))


def label_stage(library) -> list[dict]:
    from openad_gym.objects.registry import make_object
    from openad_gym.vocabulary import AFFORDANCES

    rows = []
    for obj in library.objects:
        native = make_object(obj.source["category"], obj.source["seed"])
        points, normals = native.sample_surface(20_000, np.random.default_rng(7))
        cols = [AFFORDANCES.index(a) for a in native.affordances]
        truth = native.soft_labels(points, normals)[:, cols]
        mesh = obj.instance()
        rows.append({"category": obj.category, "object": obj.name,
                     "iou_with_normals": round(soft_iou(truth, mesh.soft_labels(points, normals)[:, cols]), 4),
                     "iou_without_normals": round(soft_iou(truth, mesh.soft_labels(points)[:, cols]), 4)})
        print(f"{obj.category:18s} IoU {rows[-1]['iou_with_normals']:.4f} (no normals {rows[-1]['iou_without_normals']:.4f})",
              flush=True)
    return rows


def piece_stage(library, override: dict, categories: tuple[str, ...]) -> list[dict]:
    """Per object of ``categories``: how far its collision pieces stand outside the true solid (the
    procedural object's parts): signed distances of 3,000 samples on each piece's surface."""
    import trimesh

    from openad_gym.objects.convex import DecompositionSettings, convex_pieces
    from openad_gym.objects.geometry import union_sdf
    from openad_gym.objects.registry import make_object
    rows = []
    for obj in library.objects:
        if obj.category not in categories:
            continue
        native = make_object(obj.category, params=obj.source["params"])
        pieces = convex_pieces(obj.shape.vertices, obj.shape.faces, DecompositionSettings(**{**obj.convex, **override}))
        d = np.concatenate([union_sdf(native.parts, trimesh.sample.sample_surface(trimesh.Trimesh(v, f).convex_hull,
                                                                                   3000, seed=0)[0])
                            for v, f in pieces])
        rows.append({"category": obj.category, "object": obj.name, "pieces": len(pieces),
                     "outside_2mm_percent": round(100 * float(np.mean(d > 0.002)), 1),
                     "p99_mm": round(1000 * float(np.percentile(d, 99)), 2), "max_mm": round(1000 * float(d.max()), 2)})
        print(json.dumps(rows[-1]), flush=True)
    return rows


def decomposition(library, override: dict | None = None) -> dict:
    """The collision settings the mesh side ran under: CoACD's defaults and each object's own."""
    from dataclasses import asdict

    from openad_gym.objects.convex import DecompositionSettings

    return {"defaults": asdict(DecompositionSettings(**(override or {}))),
            "objects": {o.name: dict(o.convex) for o in library.objects if o.convex}}


def run_side(env_id: str, library_path: Path, params: dict, side: str, perception: str, episodes: int, seed: int,
             out: Path) -> list:
    """The scripted baseline's episodes on one side (native with fixed objects, or the mesh library)."""
    from tqdm import tqdm

    from openad_gym.agents.evaluate import (env_categories, env_task_affordances, env_unreachable, load_goals,
                                            plan_episodes, run_episode)
    from openad_gym.agents.policies import make_policy
    from openad_gym.agents.report import write_report
    from openad_gym.agents.wrappers import RecoverEnvErrors
    from openad_gym.provenance import provenance

    kwargs = {"perception": perception, "categories": tuple(params)}
    if side == "mesh":
        kwargs["objects"] = str(library_path)
    env = gym.make(env_id, **kwargs)
    if side == "native":
        env = FixedObjects(env, params)
    env = RecoverEnvErrors(env)
    policy = make_policy("scripted", env, env_id, seed)
    plans = plan_episodes(load_goals("train"), env_categories(env), episodes, seed, env_task_affordances(env),
                          env_unreachable(env))
    start = time.time()
    records = [run_episode(env, policy, plan, perception)
               for plan in tqdm(plans, desc=f"{env_id} {out.name} {perception}", leave=False)]
    env.close()
    write_report(records, out, {"env_id": env_id, "policy": "scripted", "goals": "train", "episodes": episodes,
                                "seed": seed, "perceptions": [perception], "env_kwargs": {k: str(v) for k, v in kwargs.items()},
                                "wall_s": time.time() - start, "provenance": provenance()}, chart=False)
    return records


def env_stage(name: str, library, library_path: Path, perceptions: list[str], episodes: int, seed: int,
              out: Path, categories: tuple[str, ...], suffix: str) -> list[dict]:
    env_id = ENVS[name]
    # each category's object fixed to the library's
    params = {o.category: o.source["params"] for o in library.objects if o.category in categories}
    rows = []
    for perception in perceptions:
        native = run_side(env_id, library_path, params, "native", perception, episodes, seed,
                          out / f"{name}{suffix}_native_{perception}")
        mesh = run_side(env_id, library_path, params, "mesh", perception, episodes, seed,
                        out / f"{name}{suffix}_mesh_{perception}")
        same = [(a.category, a.goal) == (b.category, b.goal) for a, b in zip(native, mesh)]
        if not all(same):
            raise RuntimeError(f"{env_id}: the two sides drew different episodes (first at {same.index(False)})")
        n_ok, m_ok = np.array([r.success for r in native]), np.array([r.success for r in mesh])
        rows.append({"env": env_id, "perception": perception, "categories": len(params), "episodes": len(native),
                     "native_success": round(100 * float(n_ok.mean()), 1),
                     "mesh_success": round(100 * float(m_ok.mean()), 1),
                     "difference_points": round(100 * float(m_ok.mean() - n_ok.mean()), 1),
                     "both": int((n_ok & m_ok).sum()), "native_only": int((n_ok & ~m_ok).sum()),
                     "mesh_only": int((~n_ok & m_ok).sum()), "neither": int((~n_ok & ~m_ok).sum())})
        print(json.dumps(rows[-1]), flush=True)
    return rows


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--library", type=Path, default=Path("runs/roundtrip/library"))
    parser.add_argument("--out", type=Path, default=Path("bench/results/object_roundtrip"))
    parser.add_argument("--stage", choices=("labels", "pieces", "touch", "grasp", "all"), default="all")
    parser.add_argument("--episodes", type=int, default=200)
    parser.add_argument("--seed", type=int, default=1000)
    parser.add_argument("--perception", default="detector,oracle")
    parser.add_argument("--categories", choices=("tabletop", "all"), default="tabletop",
                        help="the envs' default (tabletop) categories, or all the library's (the furniture too, "
                             "at model scale); 'all' writes <stage>_all.json and <env>_all_<side>_<perception>/")
    parser.add_argument("--decomposition", type=json.loads, default={},
                        help='pieces stage only: CoACD settings over the defaults, e.g. \'{"threshold": 0.05}\'')
    args = parser.parse_args(argv)
    if args.decomposition and args.stage != "pieces":
        parser.error(f"--decomposition {json.dumps(args.decomposition)} is for --stage pieces (the envs decompose "
                     "with each object's own settings)")
    import torch

    torch.set_num_threads(1)
    from openad_gym.objects.export import export_library
    from openad_gym.objects.library import ObjectLibrary
    from openad_gym.provenance import provenance

    if not args.library.exists():
        export_library(args.library, progress=True)
    library = ObjectLibrary(args.library)
    from openad_gym.vocabulary import TABLETOP_CATEGORIES

    categories = TABLETOP_CATEGORIES if args.categories == "tabletop" else library.categories
    suffix = "" if args.categories == "tabletop" else "_all"
    if args.categories == "all" and args.stage not in ("pieces", "touch", "grasp"):
        parser.error(f"--categories all is for --stage pieces, touch or grasp, not --stage {args.stage}")
    args.out.mkdir(parents=True, exist_ok=True)
    results = {}
    if args.stage in ("labels", "all"):
        rows = label_stage(library)
        results["labels"] = {"rows": rows, "target": TARGET_IOU,
                             "min_with_normals": min(r["iou_with_normals"] for r in rows),
                             "min_without_normals": min(r["iou_without_normals"] for r in rows)}
    if args.stage in ("pieces", "all"):
        results["pieces" + suffix] = {"rows": piece_stage(library, args.decomposition, categories),
                             "decomposition": decomposition(library, args.decomposition)}
    for name in ("touch", "grasp"):
        if args.stage in (name, "all"):
            results[name + suffix] = {"rows": env_stage(name, library, args.library, args.perception.split(","),
                                                        args.episodes, args.seed, args.out, categories, suffix),
                                      "categories": list(categories), "target_points": TARGET_POINTS}
    for stage, result in results.items():  # one file a stage: stages may run side by side
        path = args.out / f"{stage}.json"
        env_stage_file = stage.removesuffix("_all") in ENVS
        if env_stage_file:
            result["decomposition"] = decomposition(library)
        if env_stage_file and path.is_file():  # keep the rows of the perceptions this run did not measure
            ran = {r["perception"] for r in result["rows"]}
            earlier = json.loads(path.read_text())
            kept = [r for r in earlier["rows"] if r["perception"] not in ran]
            if kept and earlier.get("decomposition") != result["decomposition"]:
                raise SystemExit(f"{path} holds rows ({', '.join(r['perception'] for r in kept)}) measured under other "
                                 f"decomposition settings ({earlier.get('decomposition')}); run every perception "
                                 f"(--perception detector,oracle) or move {path} aside")
            result["rows"] = sorted(kept + result["rows"], key=lambda r: r["perception"])
        tmp = path.with_name(path.name + ".part")
        tmp.write_text(json.dumps({**result, "library": str(args.library), "provenance": provenance()}, indent=1) + "\n")
        tmp.replace(path)
        print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
