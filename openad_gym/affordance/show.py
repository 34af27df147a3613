"""Qualitative figures: predicted heat maps next to the ground truth (OpenAD's figures).

One procedural object of a category (from the objects registry, labelled by the project's one
labelling function) is scored for each phrase. Row 1: ground truth, then one heat map per
phrase (probability of that phrase with the whole list as the label set). Row 2 (``growing``):
the argmax segmentation as the label set grows one phrase at a time, as in the paper's
multi-affordance figure.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from openad_gym.affordance.detector import AffordanceDetector
from openad_gym.affordance.text import check_phrases
from openad_gym.vocabulary import CATEGORIES, NONE_INDEX, TRAIN_LABELS


def resolve_category(name: str) -> str:
    """The registry's spelling of a category given in any case ('mug' -> 'Mug')."""
    for c in CATEGORIES:
        if c.lower() == name.lower().replace(" ", "").replace("_", ""):
            return c
    raise ValueError(f"unknown category {name!r}; known: {', '.join(CATEGORIES)}")


def sample_object_cloud(category: str, seed: int = 0, n: int = 2048, partial: bool = False):
    """(points (n, 3), hard labels (n,)) of one procedural object, full shape or one partial view."""
    from openad_gym.data.clouds import full_shape_cloud, partial_view_clouds
    from openad_gym.objects.registry import make_object

    obj = make_object(resolve_category(category), seed)
    rng = np.random.default_rng(seed)
    cloud = partial_view_clouds(obj, 1, n, rng)[0] if partial else full_shape_cloud(obj, n, rng)
    return cloud.points, cloud.hard


def _scatter(ax, pts: np.ndarray, colors, title: str, **kw) -> None:
    ax.scatter(pts[:, 0], pts[:, 1], pts[:, 2], c=colors, s=2, depthshade=False, **kw)
    ax.set_title(title, fontsize=9)
    lo, hi = pts.min(0), pts.max(0)
    mid, half = (lo + hi) / 2, (hi - lo).max() / 2
    ax.set_xlim(mid[0] - half, mid[0] + half)
    ax.set_ylim(mid[1] - half, mid[1] + half)
    ax.set_zlim(mid[2] - half, mid[2] + half)
    ax.view_init(elev=25, azim=-60)
    ax.set_axis_off()


def render_heatmaps(det: AffordanceDetector, category: str, labels: str | list[str], out: str | Path,
                    seed: int = 0, n: int = 2048, partial: bool = False, growing: bool = True) -> Path:
    """Write the PNG figure; returns its path. ``labels``: a list, or one str for one phrase."""
    labels = check_phrases(labels)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    pts, hard = sample_object_cloud(category, seed, n, partial)
    probs = det.predict(pts, labels)
    rows = 2 if growing and len(labels) > 1 else 1
    cols = len(labels) + 1
    fig = plt.figure(figsize=(2.6 * cols, 2.8 * rows))
    cmap = plt.get_cmap("tab20")
    gt_colors = [cmap(c % 20) if c != NONE_INDEX else (0.8, 0.8, 0.8, 1.0) for c in hard]
    present = [TRAIN_LABELS[c] for c in np.unique(hard) if c != NONE_INDEX]
    ax = fig.add_subplot(rows, cols, 1, projection="3d")
    _scatter(ax, pts, gt_colors, "ground truth")
    from matplotlib.lines import Line2D

    handles = [Line2D([], [], marker="o", linestyle="", color=cmap(TRAIN_LABELS.index(n) % 20), label=n)
               for n in present]
    ax.legend(handles=handles, loc="lower left", fontsize=6, frameon=False)
    for j, label in enumerate(labels):
        ax = fig.add_subplot(rows, cols, j + 2, projection="3d")
        _scatter(ax, pts, probs[:, j], f'"{label}"', cmap="viridis", vmin=0.0, vmax=1.0)
    if rows == 2:
        for k in range(1, len(labels) + 1):
            seg = det.predict(pts, labels[:k]).argmax(1)
            ax = fig.add_subplot(rows, cols, cols + k + 1, projection="3d")
            _scatter(ax, pts, [cmap(s % 10 * 2) for s in seg], f"argmax over {k} label" + ("s" if k > 1 else ""))
            ax.legend(handles=[Line2D([], [], marker="o", linestyle="", color=cmap(i % 10 * 2), label=l)
                               for i, l in enumerate(labels[:k])], loc="lower left", fontsize=6, frameon=False)
    fig.suptitle(f"{resolve_category(category)} (seed {seed}, {'partial view' if partial else 'full shape'})")
    fig.tight_layout()
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(f".{out.stem}.tmp.png")
    fig.savefig(tmp, dpi=110)
    plt.close(fig)
    tmp.replace(out)
    return out
