"""``openad-gym demo``, the main job: the shipped policies on both envs with the shipped detector.

For each env, the shipped policy (``assets/policies/<env id>/``) is evaluated on training
goals and synonyms with ``perception="detector"``; where no policy is shipped the demo says so
and runs the scripted baseline instead, labelled as such. It prints the success table and
writes, under ``--out``: each env's report, one combined ``success.png`` and ``demo_strip.png``.
"""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass, field, replace
from pathlib import Path

from openad_gym.agents.envs import OPENAD_ENV_IDS
from openad_gym.agents.evaluate import EvalSettings, evaluate
from openad_gym.agents.policies import how_trained, shipped_policy_dir
from openad_gym.agents.policy_io import MODEL_FILE, read_meta
from openad_gym.agents.report import format_table, plot_success, summarize, write_report


@dataclass
class DemoSettings:
    """What the demo runs: episodes per env, seed, output folder, envs."""

    episodes: int = 30
    seed: int = 0
    out: Path = Path("runs/demo")
    env_ids: tuple[str, ...] = OPENAD_ENV_IDS
    video: int = 1
    progress_bar: bool = True
    env_kwargs: dict = field(default_factory=dict)


def demo(s: DemoSettings) -> int:
    """Run the demo; returns 0 (a missing shipped policy is reported, not an error)."""
    start = time.time()
    if s.video > 0:
        from openad_gym.agents.video import VIDEO_EXTRA, VideoBackendMissing, require_mp4_writer

        try:
            require_mp4_writer()
        except VideoBackendMissing:
            print(f"[demo] no MP4 writer (imageio-ffmpeg) installed: running without videos; for them: "
                  f"{VIDEO_EXTRA}", file=sys.stderr)
            s = replace(s, video=0)
    records = []
    strips: list[Path] = []
    for env_id in s.env_ids:
        shipped = (shipped_policy_dir(env_id) / MODEL_FILE).is_file()
        spec = "default" if shipped else "scripted"
        if not shipped:
            print(f"[demo] no shipped policy for {env_id} (expected {shipped_policy_dir(env_id)}); "
                  f"running the SCRIPTED baseline instead", file=sys.stderr)
        settings = EvalSettings(
            env_id=env_id, policy=spec, goals="all", episodes=s.episodes, seed=s.seed,
            perceptions=("detector",), out=s.out / env_id, video=s.video, progress_bar=s.progress_bar,
            env_kwargs=dict(s.env_kwargs), overwrite=True,  # the demo owns its folders: a rerun replaces them
        )
        try:
            result = evaluate(settings)
        except FileNotFoundError as err:
            if "detector" not in str(err):
                raise
            print(f"[demo] {err}\n[demo] no shipped detector: running {env_id} with the ORACLE perception "
                  f"instead (ground-truth masks; the perception column says so)", file=sys.stderr)
            settings.perceptions = ("oracle",)
            result = evaluate(settings)
        label = (f"{env_id}: shipped {how_trained(read_meta(shipped_policy_dir(env_id)))}" if shipped
                 else f"{env_id}: scripted baseline (no shipped policy)")
        for r in result.records:
            r.policy = label
        records.extend(result.records)
        strips.extend(sorted((s.out / env_id / "videos").glob("*_strip.png")))
    rows = summarize(records)
    print()
    print(format_table(rows, groups=("overall", "seen")))
    paths = write_report(records, s.out, {"what": "openad-gym demo", "episodes_per_env": s.episodes,
                                          "seed": s.seed, "wall_s": time.time() - start})
    plot_success(rows, s.out / "success.png", group="seen")
    if strips:
        from openad_gym.agents.video import stack_strips

        paths["strip"] = stack_strips(strips, s.out / "demo_strip.png")
    print(f"\nwrote {', '.join(str(p) for p in paths.values())} in {time.time() - start:.0f} s")
    return 0
