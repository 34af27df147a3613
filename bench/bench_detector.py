"""Benchmark of the affordance detector on the CPU, against the OpenAD release's PointNet++.

    .venv/bin/python bench/bench_detector.py [--threads 2] [--release-step]

Measures, in one run on the same machine:

1. one 2048-point cloud through ``AffordanceDetector.predict`` (normalisation, FPS, network,
   similarity, softmax; label embeddings cached) with the shipped checkpoint, or the fast
   architecture with random weights when no checkpoint is shipped yet;
2. the same forward pass with the release's PointNet++ MSG configuration (CLIP-sized head);
3. one 16 x 2048 training step (forward, weighted NLL, backward, Adam, float32) of the shipped
   model's architecture (its backbone and text dimension; the fast net when none is shipped);
4. with ``--release-step``, the same training step of the release's configuration (slow).

Targets (issue 11): (1) <= 30 ms, (3) <= 3 s on 2 threads (issue 3 had 60 ms / 4 s); measured
before the code existed: release forward 356 ms, release step 25-30 s.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np
import torch

from openad_gym.affordance.detector import AffordanceDetector, default_checkpoint_path
from openad_gym.affordance.loss import weighted_nll
from openad_gym.affordance.model import ModelConfig, OpenADModel
from openad_gym.affordance.text import shared_text_encoder
from openad_gym.vocabulary import TRAIN_LABELS


def timed(fn, repeats: int, warmup: int = 2) -> float:
    """Median wall time of ``fn()`` in seconds."""
    for _ in range(warmup):
        fn()
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return statistics.median(times)


def train_step_time(cfg: ModelConfig, repeats: int) -> float:
    torch.manual_seed(0)
    model = OpenADModel(cfg).train()
    opt = torch.optim.Adam(model.parameters(), lr=1e-3, weight_decay=1e-4)
    text = torch.randn(len(TRAIN_LABELS), cfg.text_dim)
    xyz = torch.rand(16, 2048, 3) * 2 - 1
    target = torch.randint(0, len(TRAIN_LABELS), (16, 2048))

    def step():
        loss = weighted_nll(model(xyz, text), target)
        opt.zero_grad()
        loss.backward()
        opt.step()

    return timed(step, repeats, warmup=1)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--repeats", type=int, default=20)
    ap.add_argument("--release-step", action="store_true", help="also time a release training step (~30 s)")
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    labels = ["grasp", "contain", "pourable", "wrap_grasp", "none"]
    cloud = (np.random.default_rng(0).random((2048, 3)) * 0.2).astype(np.float32)

    if default_checkpoint_path().is_file():
        det = AffordanceDetector.load("default")
        c = det.model.cfg
        which = f"shipped checkpoint ({c.backbone}, {c.text_encoder} D={c.text_dim}, {len(c.prompts)} prompts)"
    else:
        torch.manual_seed(0)
        det = AffordanceDetector.from_model(OpenADModel(ModelConfig()).eval(), shared_text_encoder("minilm"))
        which = "fast architecture, random weights (no shipped checkpoint yet)"
    ours = timed(lambda: det.predict(cloud, labels), args.repeats)

    torch.manual_seed(0)
    release = OpenADModel(ModelConfig(backbone="pointnet2", text_encoder="clip", text_dim=512)).eval()
    text512 = torch.randn(len(labels), 512)
    xyz = torch.from_numpy(cloud)[None]
    with torch.no_grad():
        rel = timed(lambda: release(xyz, text512), max(3, args.repeats // 4))

    shipped = det.model.cfg
    step_fast = train_step_time(ModelConfig(backbone=shipped.backbone, text_encoder=shipped.text_encoder,
                                            text_dim=shipped.text_dim, npoints=2048), repeats=3)
    print(f"threads: {args.threads}")
    print(f"detector predict, 1 x 2048 points, {which}: {1000 * ours:.1f} ms  (target <= 30 ms)")
    print(f"release PointNet++ MSG forward, 1 x 2048 points: {1000 * rel:.1f} ms  -> {rel / ours:.1f}x slower")
    print(f"{shipped.backbone} net training step, 16 x 2048, D={shipped.text_dim} (fwd + bwd + Adam): "
          f"{step_fast:.2f} s  (target <= 3 s)")
    if args.release_step:
        step_rel = train_step_time(ModelConfig(backbone="pointnet2", text_encoder="clip", text_dim=512), repeats=1)
        print(f"release PointNet++ MSG training step, 16 x 2048: {step_rel:.2f} s  -> {step_rel / step_fast:.1f}x slower")


if __name__ == "__main__":
    main()
