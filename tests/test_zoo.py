"""RL Zoo integration: the shipped hyperparameter files are zoo files that both trainers read,
``python -m rl_zoo3.train`` trains an openad-gym env with our callback, ``rl_zoo3.enjoy``
replays it, and the zoo behaviours that keep ``openad-gym train`` on its own loop are pinned."""

from __future__ import annotations

import copy
import importlib
import importlib.resources
import inspect
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest
import torch
import yaml

pytest.importorskip("rl_zoo3")

from openad_gym.agents.callbacks import checkpoint_dirs
from openad_gym.agents.config import (ALGOS, HYPERPARAMS_DIR, RUN_CALLBACK, RUN_CALLBACK_KEYS, algo_class,
                                      load_algo_config)
from openad_gym.agents.policy_io import read_meta
from openad_gym.agents.zoo import OpenADRunCallback

torch.set_num_threads(1)

pytestmark = pytest.mark.xdist_group("zoo")  # its module fixture is built once, on one worker


ENVS = ("OpenADTouch-v0", "OpenADGrasp-v0")
ZOO_KEYS = {"policy", "n_envs", "n_timesteps", "normalize", "env_kwargs", "env_wrapper", "callback"}
# tiny budget for the real env: 2 x 64-step rollouts, per-goal evaluation of 2 episodes every 128 steps
TINY = ["n_steps:64", "batch_size:32", "n_epochs:1", "env_kwargs:dict(obs_mode='state', perception='oracle')",
        f"callback:[{{'{RUN_CALLBACK}': dict(eval_freq=128, eval_episodes=2, checkpoint_freq=128)}}]"]


def _env() -> dict[str, str]:
    return {**os.environ, "OMP_NUM_THREADS": "1", "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl"),
            "HF_HUB_OFFLINE": "1", "TRANSFORMERS_OFFLINE": "1"}


def _python_m(module: str, *args: str, cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", module, *args], cwd=cwd, env=_env(), capture_output=True,
                          text=True, timeout=300)


def _zoo_in_process(monkeypatch, module: str, *args: str) -> None:
    """``python -m rl_zoo3.<module> args`` in this process (the toy env is registered only here)."""
    mod = importlib.import_module(f"rl_zoo3.{module}")
    monkeypatch.setattr(sys, "argv", [f"rl_zoo3.{module}", *args])
    getattr(mod, module)()


# --- the files ------------------------------------------------------------------------------------

@pytest.mark.parametrize("algo", ALGOS)
def test_shipped_files_are_zoo_files_that_both_trainers_read_alike(algo):
    from rl_zoo3.exp_manager import ExperimentManager
    from rl_zoo3.utils import get_callback_list, get_wrapper_class

    path = importlib.resources.files("openad_gym.agents") / "hyperparams" / f"{algo}.yaml"
    assert path.is_file()  # shipped in the package (package-data hyperparams/*.yaml)
    data = yaml.safe_load(path.read_text())
    assert set(data) == set(ENVS)  # keyed by env id, as the zoo reads -conf files
    accepted = set(inspect.signature(algo_class(algo).__init__).parameters)
    for env_id, section in data.items():
        # the zoo hands every key but its own to the algorithm: each must be a keyword it takes
        assert set(section) - ZOO_KEYS <= accepted, set(section) - ZOO_KEYS - accepted
        zoo = copy.deepcopy(section)
        callbacks = get_callback_list(zoo)
        assert [type(c) for c in callbacks] == [OpenADRunCallback]
        assert get_wrapper_class(zoo) is not None
        schedules = ExperimentManager._preprocess_schedules(zoo)
        ours = load_algo_config(env_id, algo)
        # one source of truth: the callback the zoo builds carries the run settings our trainer uses
        assert (callbacks[0].eval_freq, callbacks[0].eval_episodes, callbacks[0].checkpoint_freq) == \
            (ours.eval_freq, ours.eval_episodes, ours.checkpoint_freq)
        assert (ours.n_envs, ours.n_timesteps, ours.env_kwargs, ours.policy) == \
            (section["n_envs"], section["n_timesteps"], section["env_kwargs"], section["policy"])
        lr = ours.sb3_kwargs()["learning_rate"]
        for progress in (1.0, 0.25):
            assert (lr(progress) if callable(lr) else lr) == pytest.approx(schedules["learning_rate"](progress))


def test_run_settings_come_from_the_callback_keywords(tmp_path):
    (tmp_path / "ppo.yaml").write_text(yaml.safe_dump({"OpenADTouch-v0": {
        "policy": "MultiInputPolicy", "n_timesteps": 1000, "n_steps": 64,
        "callback": [{RUN_CALLBACK: {"eval_freq": 321, "eval_episodes": 7, "checkpoint_freq": 654}}]}}))
    cfg = load_algo_config("OpenADTouch-v0", "ppo", tmp_path)
    assert (cfg.eval_freq, cfg.eval_episodes, cfg.checkpoint_freq) == (321, 7, 654)
    assert cfg.algo_kwargs == {"n_steps": 64}  # the callback is no algorithm keyword
    assert load_algo_config("OpenADTouch-v0", "ppo", tmp_path / "ppo.yaml").eval_freq == 321  # a file works too
    assert set(RUN_CALLBACK_KEYS) == set(inspect.signature(OpenADRunCallback).parameters) - {"verbose"}


# --- bad files: clear errors that name the value --------------------------------------------------

def _write(tmp_path: Path, data: dict) -> Path:
    path = tmp_path / "ppo.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def test_a_zoo_yaml_for_another_env_is_refused_naming_both_env_ids(tmp_path, toy_env_id, capsys):
    from openad_gym.cli import main

    path = _write(tmp_path, {"CartPole-v1": {"policy": "MlpPolicy", "n_timesteps": 1000}})
    with pytest.raises(ValueError, match=r"has no section for env id 'OpenADTouch-v0'; it has: CartPole-v1 "
                                         r"\(a zoo YAML for another env\?\)"):
        load_algo_config("OpenADTouch-v0", "ppo", path)
    out = tmp_path / "run"
    assert main(["train", "--env", toy_env_id, "--hyperparams", str(path), "--out", str(out), "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert f"no section for env id '{toy_env_id}'; it has: CartPole-v1" in err and "Traceback" not in err
    assert not out.exists()


@pytest.mark.slow  # a fresh process; CI runs it (.ci/run: -m slow)
def test_the_zoo_itself_refuses_another_envs_yaml_with_a_traceback(tmp_path):
    path = _write(tmp_path, {"CartPole-v1": {"policy": "MlpPolicy", "n_timesteps": 1000}})
    res = _python_m("rl_zoo3.train", "--algo", "ppo", "--env", "OpenADTouch-v0", "--gym-packages", "openad_gym",
                    "-conf", str(path), "-n", "64", "-f", str(tmp_path / "logs"), cwd=tmp_path)
    assert res.returncode == 1
    assert f"ValueError: Hyperparameters not found for ppo-OpenADTouch-v0 in {path}" in res.stderr
    assert not (tmp_path / "logs").exists()


@pytest.mark.parametrize("section,message", [
    ({"eval_freq": 100}, "'eval_freq' is not a zoo key (the zoo would pass it to the algorithm"),
    ({"vec_env": "dummy"}, "it is a command-line option (--vec-env, in both openad-gym train and rl_zoo3.train)"),
    ({"frame_stack": 4}, "the zoo key 'frame_stack' is not taken by openad-gym train"),
    ({"env_wrapper": "gymnasium.wrappers.FlattenObservation"}, "env_wrapper 'gymnasium.wrappers.FlattenObservation'"),
    ({"callback": "stable_baselines3.common.callbacks.CheckpointCallback"},
     "callback 'stable_baselines3.common.callbacks.CheckpointCallback' is not run by openad-gym train"),
    ({"callback": [{RUN_CALLBACK: {"eval_every": 5}}]}, f"unknown {RUN_CALLBACK} keyword 'eval_every'"),
    ({"policy_kwargs": "dict(net_arch=[64])"}, "give policy_kwargs as a mapping"),
    ({"normalize": "dict(norm_obs=False)"}, "normalize must be true, false or a mapping"),
], ids=["run-key", "vec_env", "zoo-only", "wrapper", "callback", "callback-kw", "policy_kwargs", "normalize"])
def test_sections_our_trainer_cannot_honour_are_refused(tmp_path, section, message):
    path = _write(tmp_path, {"OpenADTouch-v0": {"policy": "MultiInputPolicy", "n_timesteps": 1000, **section}})
    with pytest.raises(ValueError, match=f"ppo.yaml: OpenADTouch-v0: .*{re.escape(message)}"):
        load_algo_config("OpenADTouch-v0", "ppo", path)


def test_pre_zoo_layouts_get_a_hint(tmp_path):
    (tmp_path / "OpenADTouch-v0.yaml").write_text("ppo: {policy: MultiInputPolicy}\n")
    with pytest.raises(ValueError, match="pre-zoo layout .* move its 'ppo' section to ppo.yaml under the key"):
        load_algo_config("OpenADTouch-v0", "ppo", tmp_path)
    _write(tmp_path, {"ppo": {"policy": "MultiInputPolicy"}})
    with pytest.raises(ValueError, match="its keys ppo are algos: the pre-zoo layout"):
        load_algo_config("OpenADTouch-v0", "ppo", tmp_path)


def test_a_default_section_is_used_as_the_zoo_uses_it(tmp_path):
    _write(tmp_path, {"CartPole-v1": {"n_timesteps": 5}, "default": {"policy": "MultiInputPolicy", "n_timesteps": 777}})
    assert load_algo_config("OpenADTouch-v0", "ppo", tmp_path).n_timesteps == 777


# --- the zoo trains and replays an openad-gym env --------------------------------------------------

@pytest.fixture(scope="module")
def zoo_run(tmp_path_factory) -> tuple[Path, Path]:
    """``python -m rl_zoo3.train`` on OpenADTouch-v0 (state obs, oracle masks) for 256 steps: (logs, run)."""
    root = tmp_path_factory.mktemp("zoo")
    res = _python_m("rl_zoo3.train", "--algo", "ppo", "--env", "OpenADTouch-v0", "--gym-packages", "openad_gym",
                    "-conf", str(HYPERPARAMS_DIR / "ppo.yaml"), "-n", "256", "-f", str(root / "logs"),
                    "--seed", "0", "--num-threads", "1", "--eval-freq", "-1", "--hyperparams", *TINY, cwd=root)
    assert res.returncode == 0, res.stderr[-3000:]
    return root / "logs", root / "logs" / "ppo" / "OpenADTouch-v0_1"


@pytest.mark.slow  # on a real Zoo training run; CI runs it (.ci/run: -m slow)
def test_zoo_train_saves_a_model_that_loads_and_our_policy_folders(zoo_run):
    from stable_baselines3 import PPO

    _, run = zoo_run
    model = PPO.load(run / "OpenADTouch-v0.zip", device="cpu")
    assert model.num_timesteps == 256 and model.n_steps == 64
    assert (run / "OpenADTouch-v0" / "vecnormalize.pkl").is_file()
    # OpenADRunCallback: checkpoints between updates, best/ ranked by per-goal success, final/
    assert [p.name for p in checkpoint_dirs(run / "checkpoints")] == ["step_128", "step_256"]
    final, best = read_meta(run / "final"), read_meta(run / "best")
    assert final["env_id"] == best["env_id"] == "OpenADTouch-v0" and final["num_timesteps"] == 256
    assert final["env_kwargs"] == {"obs_mode": "state", "perception": "oracle"} and final["algo"] == "ppo"
    by_goal = best["eval_success_by_goal"]
    assert by_goal and all(isinstance(g, str) and 0.0 <= r <= 1.0 for g, r in by_goal.items())
    assert best["eval_episodes"] == 2 and (run / "eval" / "evaluations.npz").is_file()
    info = yaml.safe_load((run / "run.json").read_text())  # what cards show: command, wall time, machine
    assert "rl_zoo3.train" in info["command"] and info["num_timesteps"] == 256 and info["wall_s"] > 0


@pytest.mark.slow  # on a real Zoo training run; CI runs it (.ci/run: -m slow)
def test_openad_gym_evaluate_takes_the_zoo_runs_policy_folder(zoo_run, tmp_path):
    import json

    from openad_gym.agents.evaluate import EvalSettings, evaluate

    _, run = zoo_run
    evaluate(EvalSettings(env_id="OpenADTouch-v0", policy=str(run / "best"), episodes=2, perceptions=("oracle",),
                          out=tmp_path / "ev", progress_bar=False))
    summary = json.loads((tmp_path / "ev" / "summary.json").read_text())
    overall = next(g for g in summary["groups"] if g["group"] == "overall")
    assert summary["meta"]["env_id"] == "OpenADTouch-v0" and overall["policy"].startswith("ppo:")
    assert overall["n"] == 2 and overall["mean_length"] > 0


@pytest.mark.slow  # a fresh process; CI runs it (.ci/run: -m slow)
def test_zoo_enjoy_replays_the_trained_agent(zoo_run, tmp_path):
    logs, _ = zoo_run
    res = _python_m("rl_zoo3.enjoy", "--algo", "ppo", "--env", "OpenADTouch-v0", "--gym-packages", "openad_gym",
                    "-f", str(logs), "-n", "250", "--no-render", "--deterministic", "--num-threads", "1",
                    "--reward-log", str(tmp_path / "rewards"), cwd=tmp_path)
    assert res.returncode == 0, res.stderr[-3000:]
    assert "Loading running average" in res.stdout  # the VecNormalize statistics were used
    rows = (tmp_path / "rewards" / "0.monitor.csv").read_text().strip().splitlines()[2:]
    lengths = [int(r.split(",")[1]) for r in rows]
    # 250 steps of a 100-step task: at least two whole episodes, none longer than the time limit
    assert len(lengths) >= 2 and all(1 <= n <= 100 for n in lengths) and sum(lengths) <= 250
    assert re.search(rf"^{len(lengths)} Episodes$", res.stdout, re.M)


@pytest.mark.slow  # on a real Zoo training run; CI runs it (.ci/run: -m slow)
def test_openad_gym_train_resumes_a_zoo_run_exactly(zoo_run, tmp_path):
    import shutil

    from openad_gym.agents.train import TrainSettings, train

    _, run = zoo_run
    copy_ = shutil.copytree(run, tmp_path / "run")
    res = train(TrainSettings(env_id="OpenADTouch-v0", timesteps=512, resume=copy_, eval_freq=128, eval_episodes=1,
                              progress_bar=False))
    assert res.out == copy_ and res.num_timesteps == 512 and not res.interrupted
    assert read_meta(copy_ / "final")["num_timesteps"] == 512


# --- why openad-gym train keeps its own loop (docs/zoo.md) ------------------------------------------

def test_zoo_continuation_restarts_the_step_count(toy_env_id, toy_hp, tmp_path, monkeypatch):
    from stable_baselines3 import PPO

    args = ["--algo", "ppo", "--env", toy_env_id, "-conf", str(toy_hp / "ppo.yaml"), "-n", "256", "--seed", "3",
            "--num-threads", "1", "--eval-freq", "-1", "--verbose", "0", "--hyperparams", "callback:None"]
    _zoo_in_process(monkeypatch, "train", *args, "-f", str(tmp_path / "a"))
    first = tmp_path / "a" / "ppo" / f"{toy_env_id}_1" / f"{toy_env_id}.zip"
    assert PPO.load(first, device="cpu").num_timesteps == 256
    _zoo_in_process(monkeypatch, "train", *args, "-f", str(tmp_path / "b"), "-i", str(first))
    # 256 + 256 steps trained, but the counter (and the lin_ schedule with it) started again at 0
    assert PPO.load(tmp_path / "b" / "ppo" / f"{toy_env_id}_1" / f"{toy_env_id}.zip",
                    device="cpu").num_timesteps == 256


def test_zoo_ctrl_c_returns_normally_and_counts_untrained_steps(toy_env_id, toy_hp, tmp_path, monkeypatch,
                                                                  sigint_raises):
    import signal

    from stable_baselines3 import PPO

    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler  # a real Ctrl-C below
    # the toy env sends this process SIGINT at its 150th step: mid-way through the second rollout
    _zoo_in_process(monkeypatch, "train", "--algo", "ppo", "--env", toy_env_id, "-conf", str(toy_hp / "ppo.yaml"),
                    "-n", "512", "--seed", "3", "--num-threads", "1", "--eval-freq", "-1", "--verbose", "0",
                    "-f", str(tmp_path), "--env-kwargs", "sigint_at:150", "--hyperparams", "callback:None")
    saved = PPO.load(tmp_path / "ppo" / f"{toy_env_id}_1" / f"{toy_env_id}.zip", device="cpu")
    rollout = saved.n_steps * saved.n_envs  # 2 x 128
    # no exit code 130 (the call returned), and a step count that is no completed update
    assert 256 < saved.num_timesteps < 512 and saved.num_timesteps % rollout != 0
