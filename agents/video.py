"""Episode recordings: a GIF of the rendered frames and a short image strip (PNG) of key frames.

Frames come from ``env.render()`` (``render_mode="rgb_array"``; the openad-gym envs overlay the
affordance mask on the object there). Files are written atomically.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from openad_gym.atomic import write_with


class EpisodeRecorder:
    """Collects the frames of one episode; ``save`` writes ``<stem>.gif`` and ``<stem>_strip.png``."""

    def __init__(self, every: int = 2, max_frames: int = 120):
        self.every = max(1, every)
        self.max_frames = max_frames
        self.frames: list[np.ndarray] = []
        self._count = 0

    def add(self, frame: Any, info: dict[str, Any] | None = None) -> None:
        """Keep every ``every``-th RGB frame (ignores ``None`` frames)."""
        if frame is None:
            return
        if self._count % self.every == 0 and len(self.frames) < self.max_frames:
            arr = np.asarray(frame)
            if arr.ndim == 2:
                arr = np.repeat(arr[..., None], 3, axis=-1)
            if arr.dtype != np.uint8:
                arr = np.clip(arr * (255.0 if arr.max() <= 1.0 else 1.0), 0, 255).astype(np.uint8)
            self.frames.append(arr[..., :3])
        self._count += 1

    def strip(self, n: int = 5) -> np.ndarray:
        """``n`` frames spread over the episode, side by side (H x n*W x 3)."""
        if not self.frames:
            raise ValueError("no frames recorded (was the env made with render_mode='rgb_array'?)")
        idx = np.linspace(0, len(self.frames) - 1, min(n, len(self.frames))).round().astype(int)
        return np.concatenate([self.frames[i] for i in idx], axis=1)

    def save(self, stem: Path | str, title: str = "", n_strip: int = 5) -> dict[str, Path]:
        """Write the GIF and the strip next to ``stem``; returns their paths."""
        import imageio.v3 as iio

        stem = Path(stem)
        stem.parent.mkdir(parents=True, exist_ok=True)
        gif = write_with(stem.with_suffix(".gif"), lambda p: iio.imwrite(p, np.stack(self.frames), duration=80, loop=0))
        strip = self.strip(n_strip)
        if title:
            strip = _with_title(strip, title)
        png = write_with(stem.with_name(stem.name + "_strip.png"), lambda p: iio.imwrite(p, strip))
        return {"gif": gif, "strip": png}




def _with_title(image: np.ndarray, title: str) -> np.ndarray:
    """The image with a white title bar above it (PIL's default font)."""
    from PIL import Image, ImageDraw

    bar = Image.new("RGB", (image.shape[1], 16), "white")
    ImageDraw.Draw(bar).text((4, 2), title, fill="black")
    return np.concatenate([np.asarray(bar), image], axis=0)


def stack_strips(paths: list[Path], out: Path | str) -> Path:
    """Stack saved strips vertically into one PNG (padded to the widest); for the demo."""
    import imageio.v3 as iio

    images = [iio.imread(p)[..., :3] for p in paths]
    width = max(im.shape[1] for im in images)
    padded = [np.pad(im, ((0, 0), (0, width - im.shape[1]), (0, 0)), constant_values=255) for im in images]
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    return write_with(out, lambda p: iio.imwrite(p, np.concatenate(padded, axis=0)))
