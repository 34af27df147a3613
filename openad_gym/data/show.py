"""A picture of labelled clouds: a few shapes per category, points coloured by affordance."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from openad_gym.vocabulary import NONE_INDEX, TRAIN_LABELS


def label_colors() -> np.ndarray:
    """(19, 4) RGBA colours, one per class of ``TRAIN_LABELS``; ``none`` is light grey."""
    import matplotlib

    cmap = matplotlib.colormaps["tab20"]
    # tab20 without its grey pair (14, 15), so no affordance looks like ``none``; dark shades first.
    order = [0, 2, 4, 6, 8, 10, 12, 16, 18, 1, 3, 5, 7, 9, 11, 13, 17, 19, 15]
    colors = np.array([cmap(k) for k in order])
    colors[NONE_INDEX] = (0.82, 0.82, 0.82, 1.0)
    return colors


def plot_clouds(samples: list[tuple[str, np.ndarray, np.ndarray]], out: Path, per_row: int, title: str = "") -> Path:
    """Write a PNG grid of ``(caption, points (N, 3), labels (N,))``, ``per_row`` panels a row."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Patch

    if not samples:
        raise ValueError("nothing to plot: no clouds")
    colors = label_colors()
    rows = int(np.ceil(len(samples) / per_row))
    fig = plt.figure(figsize=(2.2 * per_row, 2.2 * rows + 0.8), dpi=90)
    used: set[int] = set()
    for k, (caption, pts, labels) in enumerate(samples):
        ax = fig.add_subplot(rows, per_row, k + 1, projection="3d")
        ax.scatter(pts[:, 0], pts[:, 1], pts[:, 2], c=colors[labels], s=0.6, depthshade=False, linewidths=0)
        lo, hi = pts.min(axis=0), pts.max(axis=0)
        mid, half = (lo + hi) / 2, float((hi - lo).max()) / 2 + 1e-6
        ax.set_xlim(mid[0] - half, mid[0] + half)
        ax.set_ylim(mid[1] - half, mid[1] + half)
        ax.set_zlim(mid[2] - half, mid[2] + half)
        ax.view_init(elev=25, azim=-60)
        ax.set_axis_off()
        ax.set_title(caption, fontsize=7)
        used.update(np.unique(labels).tolist())
    handles = [Patch(color=colors[i], label=TRAIN_LABELS[i]) for i in sorted(used)]
    fig.legend(handles=handles, loc="lower center", ncol=max(1, min(len(handles), 2 * per_row)), fontsize=7, frameon=False)
    if title:
        fig.suptitle(title, fontsize=9)
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(out.name + ".part.png")
    fig.savefig(tmp)
    plt.close(fig)
    tmp.replace(out)
    return out
