"""Episode videos and the viewer: ``evaluate --video`` MP4s (frame count, size, content), the mask
overlay drawn from the perceived region, a clear error without imageio-ffmpeg, and
``render_mode="human"`` refused with a clear error where there is no display."""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import csv
import dataclasses
import math
import sys

import gymnasium
import numpy as np
import pytest
import torch

import openad_gym  # noqa: F401  (registers the env ids)
from openad_gym.agents.evaluate import (EvalSettings, env_categories, env_task_affordances, evaluate,
                                        load_goals, plan_episodes)
from openad_gym.agents.video import EpisodeRecorder, VideoBackendMissing, write_mp4
from openad_gym.cli import main
from openad_gym.envs.rendering import NoDisplayError, check_display
from openad_gym.envs.sampler import plan_options
from conftest import TOY_ID, register_toy

torch.set_num_threads(1)
register_toy()


def _read_mp4(path) -> tuple[np.ndarray, dict]:
    import imageio.v2 as iio2

    with iio2.get_reader(path, format="FFMPEG") as reader:
        meta = reader.get_meta_data()
        frames = np.stack([np.asarray(f) for f in reader])
    return frames, meta


@pytest.mark.slow  # heavy; CI runs it (.ci/run: -m slow)
def test_evaluate_video_writes_one_mp4_per_selected_episode(tmp_path):
    out = tmp_path / "ev"
    args = ["evaluate", "--env", "OpenADTouch-v0", "--policy", "default", "--episodes", "3", "--seed", "4",
            "--perception", "oracle", "--out", str(out), "--video", "2", "--no-progress"]
    assert main(args) == 0
    with open(out / "episodes.csv") as f:
        episodes = {int(r["episode"]): r for r in csv.DictReader(f)}
    videos = sorted((out / "videos").glob("*.mp4"))
    assert [v.name[:12] for v in videos] == ["oracle_ep000", "oracle_ep001"]  # the first K=2 of 3
    env = gymnasium.make("OpenADTouch-v0", perception="oracle", obs_mode="state", reward_mode="dense",
                         render_mode="rgb_array")
    try:
        plans = plan_episodes(load_goals("train"), env_categories(env), 3, 4, env_task_affordances(env))
        for i, video in enumerate(videos):
            frames, meta = _read_mp4(video)
            length = int(episodes[i]["length"])
            # one frame after reset and one a step, every 2nd kept, at 20 / 2 frames a second
            assert frames.shape == (math.ceil((length + 1) / 2), 240, 320, 3), (video, length)
            assert meta["fps"] == pytest.approx(10.0)
            assert (out / "videos" / (video.stem + "_strip.png")).is_file()
            # the first frame is the rendered reset of that planned episode (H.264 is lossy: close, not equal)
            env.reset(seed=plans[i].seed, options=plan_options(plans[i]))
            first = env.render().astype(np.float64)
            assert np.abs(frames[0].astype(np.float64) - first).mean() < 4.0
    finally:
        env.close()


def test_write_mp4_round_trip_odd_size_and_refusals(tmp_path):
    rng = np.random.default_rng(0)
    base = np.linspace(0, 255, 33 * 21 * 3).reshape(21, 33, 3)
    frames = [np.clip(base + 10 * k + rng.normal(0, 1, base.shape), 0, 255).astype(np.uint8) for k in range(7)]
    path = write_mp4(tmp_path / "a.mp4", frames, fps=5)
    back, meta = _read_mp4(path)
    assert back.shape == (7, 22, 34, 3)  # one repeated row and column: yuv420p needs even sizes
    assert meta["fps"] == pytest.approx(5.0)
    assert np.abs(back[:, :21, :33].astype(float) - np.stack(frames)).mean() < 6.0
    with pytest.raises(ValueError, match="frame 1 is 10x10, frame 0 is 33x21"):
        write_mp4(tmp_path / "b.mp4", [frames[0], np.zeros((10, 10, 3), np.uint8)], fps=5)
    with pytest.raises(ValueError, match="fps must be > 0, got 0"):
        write_mp4(tmp_path / "c.mp4", frames, fps=0)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.mp4"]  # nothing half-written left behind


def test_recorder_keeps_every_other_frame_and_plays_in_real_time(tmp_path):
    rec = EpisodeRecorder(every=2, render_fps=20)
    for k in range(9):
        rec.add(np.full((16, 16, 3), 20 * k, np.uint8))
    paths = rec.save(tmp_path / "ep", title="grab / Mug")
    back, meta = _read_mp4(paths["mp4"])
    assert back.shape[0] == 5 and meta["fps"] == pytest.approx(10.0)
    assert [int(round(f.mean())) for f in back] == pytest.approx([0, 40, 80, 120, 160], abs=3)
    assert paths["strip"].is_file()
    with pytest.raises(ValueError, match="no frames recorded"):
        EpisodeRecorder().save(tmp_path / "empty")


def test_missing_ffmpeg_plugin_is_a_clear_error_before_any_episode(tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "imageio_ffmpeg", None)  # as if the video extra were not installed
    with pytest.raises(VideoBackendMissing, match=r"imageio-ffmpeg.*pip install 'openad-gym\[video\]'"):
        evaluate(EvalSettings(env_id=TOY_ID, policy="random", episodes=2, out=tmp_path / "ev", video=1,
                              progress_bar=False))
    assert not (tmp_path / "ev").exists()


def test_overlay_tints_the_perceived_region_and_nothing_else():
    env = gymnasium.make("OpenADTouch-v0", perception="oracle", render_mode="rgb_array")
    try:
        env.reset(seed=3, options={"category": "Mug", "goal": "grasp"})
        u = env.unwrapped
        tinted = env.render().astype(int)
        u.renderer.mask = False
        plain = env.render().astype(int)
        u.renderer.mask = True
        changed = np.abs(tinted - plain).sum(-1) > 0
        assert changed.sum() > 100
        # toward red: red never drops, green and blue never rise
        assert (tinted[changed, 0] >= plain[changed, 0]).all()
        assert (tinted[changed, 1:] <= plain[changed, 1:]).all()
        # the tint is the view the policy perceives: a view scoring nothing tints nothing
        blank = dataclasses.replace(u.view, scores=np.zeros_like(u.view.scores))
        assert np.array_equal(u.renderer.render(u.scene, blank), plain.astype(np.uint8))
    finally:
        env.close()


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="the DISPLAY rule is Linux's")
def test_human_mode_without_a_display_fails_at_make(monkeypatch):
    for name in ("DISPLAY", "WAYLAND_DISPLAY"):
        monkeypatch.delenv(name, raising=False)
    with pytest.raises(NoDisplayError, match=r"neither DISPLAY nor WAYLAND_DISPLAY is set.*rgb_array"):
        gymnasium.make("OpenADTouch-v0", perception="oracle", render_mode="human")
    monkeypatch.setenv("DISPLAY", ":0")  # a display is named: making the env goes ahead (the viewer opens at render)
    env = gymnasium.make("OpenADTouch-v0", perception="oracle", render_mode="human")
    assert env.unwrapped.render_mode == "human"
    env.close()


def test_display_check_rule():
    with pytest.raises(NoDisplayError, match="render_mode='rgb_array'"):
        check_display({}, "linux")
    with pytest.raises(NoDisplayError):
        check_display({"DISPLAY": ""}, "linux")  # set but empty is no display
    check_display({"DISPLAY": ":0"}, "linux")
    check_display({"WAYLAND_DISPLAY": "wayland-0"}, "linux")
    check_display({}, "darwin")  # no such variable there: the viewer reports for itself
