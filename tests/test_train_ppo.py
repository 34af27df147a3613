"""PPO training on the toy env: a run folder with checkpoints, best and final; resume; errors."""

import json

import pytest
import torch

from openad_gym.agents.callbacks import checkpoint_dirs
from openad_gym.agents.policy_io import read_meta
from openad_gym.agents.train import TrainSettings, train

torch.set_num_threads(1)


@pytest.fixture
def settings(toy_settings):
    """``settings(out, **kw)``: the toy env's TrainSettings."""
    return lambda out, **kw: toy_settings(out, **kw)


def test_train_writes_checkpoints_best_final_and_tensorboard(settings, toy_env_id, tmp_path):
    out = tmp_path / "run"
    res = train(settings(out))
    assert res.num_timesteps == 512 and not res.interrupted
    for folder in (out / "final", out / "best"):
        assert (folder / "model.zip").is_file() and (folder / "vecnormalize.pkl").is_file()
    meta = read_meta(out / "final")
    assert meta["env_id"] == toy_env_id and meta["num_timesteps"] == 512 and meta["seed"] == 3
    best = read_meta(out / "best")
    assert best["eval_success_by_goal"] == {"grasp": best["eval_success_rate"]}  # per goal: the toy's one goal
    assert [p.name for p in checkpoint_dirs(out / "checkpoints")][-1] == "step_512"
    events = list((out / "tb").rglob("events.out.tfevents*"))
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    tags = EventAccumulator(str(events[0].parent)).Reload().Tags()["scalars"]
    assert {"eval/success_rate", "eval/success_rate/grasp"} <= set(tags)
    run = json.loads((out / "run.json").read_text())
    assert run["num_timesteps"] == 512 and run["wall_s"] > 0
    with pytest.raises(FileExistsError, match="finished run"):
        train(settings(out))


def test_resume_continues_the_step_count(settings, tmp_path):
    out = tmp_path / "run"
    train(settings(out, timesteps=256))
    ckpt = checkpoint_dirs(out / "checkpoints")[-1]
    assert ckpt.name == "step_256"
    res = train(settings(tmp_path / "run2", timesteps=768, resume=ckpt))
    assert res.num_timesteps == 768
    assert read_meta(tmp_path / "run2" / "final")["num_timesteps"] == 768
    # resuming a run folder picks its newest checkpoint
    res = train(settings(tmp_path / "run3", timesteps=1024, resume=tmp_path / "run2"))
    assert res.num_timesteps == 1024


def test_bad_env_algo_and_resume_path(settings, toy_env_id, toy_hp, tmp_path):
    with pytest.raises(ValueError, match="unknown env id 'Nope-v0'"):
        train(TrainSettings(env_id="Nope-v0", hyperparams_dir=toy_hp, out=tmp_path / "x"))
    with pytest.raises(ValueError, match="unknown algo 'a2c'"):
        train(TrainSettings(env_id=toy_env_id, algo="a2c", hyperparams_dir=toy_hp, out=tmp_path / "x"))
    with pytest.raises(FileNotFoundError, match="missing_ckpt"):
        train(settings(tmp_path / "x", resume=tmp_path / "missing_ckpt"))


def test_cli_reports_bad_env_kwargs_and_env(toy_env_id, capsys):
    from openad_gym.cli import main

    assert main(["train", "--env", "Nope-v0"]) == 2
    assert "unknown env id 'Nope-v0'" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["train", "--env", toy_env_id, "--env-kwargs", "{bad"])
    assert "not valid JSON" in capsys.readouterr().err


def test_interrupted_run_saves_a_checkpoint_and_resumes_to_the_total(settings, tmp_path):
    out = tmp_path / "run"
    res = train(settings(out, env_kwargs={"interrupt_at": 150}))
    assert res.interrupted and not (out / "final").exists()
    ckpt = checkpoint_dirs(out / "checkpoints")[-1]
    steps = read_meta(ckpt)["num_timesteps"]
    # one rollout of 2 x 128 done and trained on; the second, cut off at ~298 steps, is dropped
    assert steps == res.num_timesteps == 256 and ckpt.name == "step_256"
    res = train(settings(out, env_kwargs={"interrupt_at": 0}, resume=out))
    assert not res.interrupted and res.num_timesteps == 512
    assert read_meta(out / "final")["num_timesteps"] == res.num_timesteps


def test_ship_copies_the_policy_with_a_card(settings, toy_env_id, tmp_path):
    from openad_gym.agents.evaluate import EvalSettings, evaluate
    from openad_gym.agents.ship import overall_rows, ship_policy

    out = tmp_path / "run"
    train(settings(out, timesteps=256))
    evaluate(EvalSettings(env_id=toy_env_id, policy=str(out / "final"), episodes=4, out=tmp_path / "ev",
                          progress_bar=False))
    rows = overall_rows(tmp_path / "ev" / "summary.json", "train", "openad-gym evaluate ...")
    dest = ship_policy(out / "final", toy_env_id, out, rows, dest=tmp_path / "shipped" / toy_env_id)
    card = (dest / "card.md").read_text()
    assert "| seed | 3 |" in card and "| train | detector | 4 |" in card
    # the card's one-liner: the env is made with the keywords that differ from the id's defaults
    assert f'load_policy("{dest}", gymnasium.make("{toy_env_id}"))' in card, card
    assert read_meta(dest)["card"]["scores"][0]["n"] == 4
    assert (dest / "model.zip").is_file() and (dest / "vecnormalize.pkl").is_file()


def test_env_errors_during_training_and_evaluation_do_not_stop_the_run(settings, tmp_path):
    # the toy env raises a RuntimeError at its 30th step: an episode is cut short in training,
    # and the eval env's episodes still count (Monitor sees the truncation)
    res = train(settings(tmp_path / "run", env_kwargs={"crash_at": 30}))
    assert res.num_timesteps == 512 and (tmp_path / "run" / "final" / "model.zip").is_file()


@pytest.mark.parametrize("budget", [600, 512])
def test_resumed_run_ends_at_the_same_step_count_as_an_uninterrupted_one(settings, tmp_path, budget):
    # 600 is not a multiple of the 256-step rollout: SB3 stops after the rollout that crosses it
    straight = train(settings(tmp_path / "straight", timesteps=budget))
    assert straight.num_timesteps == 768 if budget == 600 else 512
    out = tmp_path / "cut"
    cut = train(settings(out, timesteps=budget, env_kwargs={"interrupt_at": 150}))
    assert cut.interrupted and cut.num_timesteps == 256  # the last completed update, not ~298
    assert json.loads((out / "run.json").read_text())["num_timesteps"] == 256
    # without --timesteps a resume trains to the checkpoint's own budget
    res = train(settings(out, env_kwargs={"interrupt_at": 0}, resume=out))
    assert res.num_timesteps == straight.num_timesteps
    assert read_meta(out / "final")["num_timesteps"] == straight.num_timesteps
    # and with the budget given again, from a periodic checkpoint, the same
    res = train(settings(tmp_path / "again", timesteps=budget, env_kwargs={"interrupt_at": 0},
                          resume=tmp_path / "straight" / "checkpoints" / "step_256"))
    assert res.num_timesteps == straight.num_timesteps


def test_periodic_checkpoints_are_taken_between_updates(settings, tmp_path):
    # checkpoint_freq 100 is due mid-rollout; the checkpoint waits for the update to finish
    out = tmp_path / "run"
    train(settings(out, checkpoint_freq=100))
    assert [p.name for p in checkpoint_dirs(out / "checkpoints")] == ["step_256", "step_512"]


def test_resume_with_a_budget_below_the_steps_done_is_refused(settings, tmp_path):
    train(settings(tmp_path / "run", timesteps=256))
    ckpt = checkpoint_dirs(tmp_path / "run" / "checkpoints")[-1]
    new = tmp_path / "resumed"
    with pytest.raises(ValueError, match=r"already trained 256 steps, more than the budget of 100.*256 or more"):
        train(settings(new, timesteps=100, resume=ckpt))
    assert not new.exists()
    before = sorted(p.relative_to(tmp_path) for p in (tmp_path / "run").rglob("*"))
    with pytest.raises(ValueError, match="more than the budget of 100"):
        train(settings(None, timesteps=100, resume=tmp_path / "run"))
    assert sorted(p.relative_to(tmp_path) for p in (tmp_path / "run").rglob("*")) == before


def test_sigint_stops_the_cli_with_exit_code_130_and_a_resumable_checkpoint(toy_env_id, toy_hp, tmp_path,
                                                                             capsys, sigint_raises):
    import signal

    from openad_gym.cli import main

    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler  # a real Ctrl-C below
    out = tmp_path / "run"
    args = ["train", "--env", toy_env_id, "--hyperparams", str(toy_hp), "--out", str(out), "--seed", "3",
            "--no-progress", "--curve-every", "0"]  # no curve: its eval env would take the SIGINT first
    assert main(args + ["--env-kwargs", '{"sigint_at": 150}']) == 130
    captured = capsys.readouterr()
    assert "interrupted at" in captured.err and "interrupted: 256 steps" in captured.out
    assert not (out / "final").exists()
    assert main(args + ["--resume", str(out), "--env-kwargs", '{"sigint_at": 0}']) == 0
    assert read_meta(out / "final")["num_timesteps"] == 512


def test_a_resumed_run_keeps_updating_the_normalisation_statistics(settings, tmp_path):
    import pickle

    import numpy as np

    out = tmp_path / "run"
    train(settings(out, timesteps=256))
    ckpt = checkpoint_dirs(out / "checkpoints")[-1]

    def obs_stats(folder):
        with open(folder / "vecnormalize.pkl", "rb") as f:
            vn = pickle.load(f)
        return {k: (rms.mean.copy(), rms.count) for k, rms in vn.obs_rms.items()}, vn.ret_rms.count

    before, _ = obs_stats(ckpt)
    train(settings(tmp_path / "moving", timesteps=768, resume=ckpt))
    moving, _ = obs_stats(tmp_path / "moving" / "final")
    assert any(moving[k][1] > before[k][1] for k in before)  # a resumed run's statistics keep updating
