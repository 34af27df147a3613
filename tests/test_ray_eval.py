"""``openad-gym evaluate --ray``: the same episodes, records and report files as the local path.

Runs on a local Ray (``ray.init(num_cpus=2)``) with the real ``OpenADTouch-v0`` (state
observation, oracle perception, a few episodes), so the workers build real envs and policies.
"""

import json
import os
import shutil
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

ray = pytest.importorskip("ray", reason="the ray extra is not installed (pip install 'openad-gym[ray]')")
pytestmark = pytest.mark.xdist_group("ray")  # one local Ray per module: its tests share a worker

from openad_gym.agents import ray_eval  # noqa: E402
from openad_gym.agents.envs import make_env  # noqa: E402
from openad_gym.agents.evaluate import (EvalSettings, env_categories, env_task_affordances, evaluate,  # noqa: E402
                                        load_goals, plan_episodes, run_episode)
from openad_gym.agents.policies import RandomPolicy, shipped_policy_dir  # noqa: E402
from openad_gym.agents.wrappers import RecoverEnvErrors  # noqa: E402

ENV = "OpenADTouch-v0"
COMMON = dict(env_id=ENV, goals="train", episodes=4, seed=3, perceptions=("oracle",),
              env_kwargs={"obs_mode": "state", "max_episode_steps": 30}, progress_bar=False)
"""Short episodes (30 steps): what is compared is the records, not the policies' success."""


@pytest.fixture(scope="module", autouse=True)
def local_ray():
    ray.init(address="local", num_cpus=2, include_dashboard=False, log_to_driver=False)
    yield
    ray.shutdown()


def _report(folder: Path) -> dict:
    """The report files' contents, less what says how (and how fast) the run went."""
    summary = json.loads((folder / "summary.json").read_text())
    summary["meta"] = {k: v for k, v in summary.get("meta", {}).items() if k not in ("wall_s", "ray", "provenance")}
    csvs = {p.name: p.read_text() for p in sorted(folder.glob("*.csv"))}
    return {"summary": summary, "csv": csvs, "png": sorted(p.name for p in folder.glob("*.png"))}


@pytest.mark.slow  # Ray workers: CI runs it (.ci/run: -m slow)
@pytest.mark.parametrize("policy", ["scripted", "random"])
def test_ray_records_and_report_match_the_local_run_per_seed(policy, tmp_path):
    video = int(policy == "scripted" and _has_video())  # videos too: recorded on the workers, written here
    local = evaluate(EvalSettings(policy=policy, out=tmp_path / "local", video=video, **COMMON))
    spread = evaluate(EvalSettings(policy=policy, out=tmp_path / "ray", ray="local", ray_workers=2, video=video,
                                   **COMMON))
    assert [r.seed for r in spread.records] == [3, 4, 5, 6]
    assert spread.records == local.records  # every field of every episode, in the same order
    assert len({r.goal for r in local.records}) > 1
    assert _report(tmp_path / "ray") == _report(tmp_path / "local")
    assert json.loads((tmp_path / "ray" / "summary.json").read_text())["meta"]["ray"] == "local"
    if video:
        local_videos = sorted(p.name for p in (tmp_path / "local" / "videos").iterdir())
        assert sorted(p.name for p in (tmp_path / "ray" / "videos").iterdir()) == local_videos
        assert len(local_videos) >= 2  # one episode: its video and its strip
        import imageio.v3 as iio

        strip = next(p for p in local_videos if p.endswith("_strip.png"))
        assert (iio.imread(tmp_path / "ray" / "videos" / strip) == iio.imread(tmp_path / "local" / "videos" / strip)).all()


def _has_video() -> bool:
    try:
        import imageio_ffmpeg  # noqa: F401
    except ImportError:
        return False
    return True


def test_random_episodes_do_not_depend_on_the_ones_before():
    """Why a split evaluation can match: the third episode, run alone by a fresh random policy,
    is the third episode of the whole run."""
    whole = evaluate(EvalSettings(policy="random", **COMMON))
    env = RecoverEnvErrors(make_env(ENV, {**COMMON["env_kwargs"], "perception": "oracle"}))
    try:
        plans = plan_episodes(load_goals("train"), env_categories(env), 4, COMMON["seed"], env_task_affordances(env))
        alone = run_episode(env, RandomPolicy(env.action_space, seed=COMMON["seed"]), plans[2], "oracle")
    finally:
        env.close()
    assert alone == whole.records[2]


def _copy_shipped_policy(tmp_path: Path) -> Path:
    policy = tmp_path / "touch_policy"
    shutil.copytree(shipped_policy_dir(ENV), policy, ignore=shutil.ignore_patterns("eval", "*.png"))
    return policy


@pytest.mark.slow  # heavy; CI runs it (.ci/run: -m slow)
def test_policy_folder_and_more_workers_than_cpus(tmp_path, capsys):
    policy = _copy_shipped_policy(tmp_path)
    s = {**COMMON, "env_kwargs": {"obs_mode": "state"}, "episodes": 2}  # its own time limit: policy.json's
    local = evaluate(EvalSettings(policy=str(policy), **s))
    spread = evaluate(EvalSettings(policy=str(policy), ray="local", ray_workers=8, **s))
    assert spread.records == local.records
    assert spread.records[0].policy == f"ppo:{policy}"  # named by the driver's path, as locally
    err = capsys.readouterr().err
    assert "--ray-workers 8 is more than the cluster's 2 CPUs; using 2" in err
    assert "Ray: 2 workers on 1 node(s)" in err


@pytest.mark.slow
def test_two_perceptions_come_back_in_the_local_order(tmp_path):
    """Covered faster by the per-seed tests (one perception); here the detector runs on workers too."""
    s = {**COMMON, "episodes": 2, "perceptions": ("oracle", "detector")}
    local = evaluate(EvalSettings(policy="scripted", **s))
    spread = evaluate(EvalSettings(policy="scripted", ray="local", **s))
    assert spread.records == local.records
    assert [r.perception for r in spread.records] == ["oracle"] * 2 + ["detector"] * 2


def test_a_worker_on_another_node_unpacks_the_policy_ray_carried(tmp_path):
    """On another node the folder's path may be missing or hold something else: a worker there
    loads the copy Ray carried; on the driver's node it uses the folder itself."""
    policy = _copy_shipped_policy(tmp_path)
    blob = ray.put(ray_eval.pack_folder(policy))
    kwargs = {"oracle": {"obs_mode": "state", "reward_mode": "dense", "perception": "oracle"}}
    node = ray.get_runtime_context().get_node_id()
    here = ray_eval.EpisodeWorker(ray_eval.WorkerSpec(ENV, str(policy), 0, kwargs, str(policy), blob, node))
    away = ray_eval.EpisodeWorker(ray_eval.WorkerSpec(ENV, str(policy), 0, kwargs, str(policy), blob, "another node"))
    plans = here.plan("oracle", load_goals("train"), 2, 0)
    try:
        got_here = [r for r, _ in here.run("oracle", plans, video=0)]
        got_away = [r for r, _ in away.run("oracle", plans, video=0)]
        assert here._policy_path is None  # the driver's node: the folder itself
        assert away._policy_path is not None and Path(away._policy_path).is_dir()
        assert Path(away._policy_path) != policy
        assert got_away == got_here  # same weights, same name (the driver's path)
    finally:
        here.close()
        away.close()
    assert not Path(away._policy_path).exists()  # the unpacked copy is removed on close


def test_batches_cover_the_plan_in_order():
    plans = list(range(10))
    cut = ray_eval.batches(plans, workers=2, per_worker=2)
    assert [x for b in cut for x in b] == plans and len(cut) == 4
    assert ray_eval.batches([], 3) == []


@pytest.mark.parametrize("address", ["nohost", "host:", "host:0", "host:99999", ":6379"])
def test_malformed_addresses_are_named(address):
    with pytest.raises(ValueError, match=f"bad Ray address '{address}'"):
        ray_eval.split_address(address)


def _closed_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _cli_evaluate_on(address: str, cwd: Path) -> tuple[subprocess.CompletedProcess, float]:
    """``openad-gym evaluate --ray address`` in a fresh process; its result and wall time."""
    env = {**os.environ, "MUJOCO_GL": "egl", "OMP_NUM_THREADS": "1"}
    env.pop("RAY_ADDRESS", None)
    start = time.time()
    proc = subprocess.run([sys.executable, "-m", "openad_gym.cli", "evaluate", "--env", ENV, "--policy", "scripted",
                           "--episodes", "2", "--perception", "oracle", "--ray", address, "--no-progress"],
                          capture_output=True, text=True, timeout=180, env=env, cwd=cwd)
    return proc, time.time() - start


@pytest.mark.slow  # a fresh process; CI runs it (.ci/run: -m slow)
def test_unreachable_address_fails_fast_naming_it(tmp_path):
    """The command line, in a fresh process (no Ray running there), against a port nobody serves."""
    address = f"127.0.0.1:{_closed_port()}"
    proc, took = _cli_evaluate_on(address, tmp_path)
    assert proc.returncode == 2
    assert address in proc.stderr and "cannot reach the Ray cluster" in proc.stderr
    assert "Traceback" not in proc.stderr
    assert took < 60, took  # imports plus a refused connection (Ray alone retries for ~20 s)


@pytest.mark.slow  # heavy; CI runs it (.ci/run: -m slow)
def test_an_address_that_accepts_but_never_answers_fails_fast_naming_it(tmp_path):
    """Something accepts TCP there but never speaks (no Ray head): Ray alone waits on it for minutes."""
    server = socket.socket()
    server.bind(("127.0.0.1", 0))
    server.listen(8)
    address = f"127.0.0.1:{server.getsockname()[1]}"
    try:
        proc, took = _cli_evaluate_on(address, tmp_path)
    finally:
        server.close()
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    assert address in proc.stderr and "does not answer as Ray does" in proc.stderr
    assert took < 60, took  # imports plus the 5 s probe


@pytest.mark.slow  # heavy; CI runs it (.ci/run: -m slow)
def test_ctrl_c_on_ray_keeps_the_finished_batches_as_a_partial_report(tmp_path, monkeypatch, sigint_raises):
    import signal

    whole = evaluate(EvalSettings(policy="random", **COMMON))

    class SigintOnFirstBatch(ray_eval.tqdm):
        """The progress bar of the driver: a real Ctrl-C as the first batch comes back."""

        def update(self, n=1):
            super().update(n)
            os.kill(os.getpid(), signal.SIGINT)

    monkeypatch.setattr(ray_eval, "tqdm", SigintOnFirstBatch)
    res = evaluate(EvalSettings(policy="random", out=tmp_path / "ev", ray="local", ray_workers=2, **COMMON))
    assert res.interrupted and 1 <= len(res.records) < 4
    assert res.records == [r for r in whole.records if r.episode in {x.episode for x in res.records}]
    data = json.loads((tmp_path / "ev" / "summary.json").read_text())
    assert data["partial"] is True and (data["episodes_done"], data["episodes_planned"]) == (len(res.records), 4)
