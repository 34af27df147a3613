"""``openad-gym detector`` / ``data`` refusals and interruptions: bad numbers are named, a refused
run leaves ``--out`` as it found it, SIGINT exits 130, and a resumed epoch logs its whole loss."""

from __future__ import annotations

import csv
import os
import shutil
import signal

import pytest
import torch

from openad_gym.affordance.checkpoint import read_checkpoint
from openad_gym.affordance.toy import write_toy_dataset
from openad_gym.affordance.train import TrainConfig, train
from openad_gym.cli import main

torch.set_num_threads(1)


@pytest.fixture
def setup(toy_detector_data):
    return toy_detector_data  # conftest.py: the shared toy data set and tiny BERT


def _train_args(setup, out, *extra, data=None):
    root, bert = setup
    return ["detector", "train", "--data", str(data or root), "--out", str(out), "--epochs", "1",
            "--batch-size", "4", "--npoints", "512", "--text-encoder", "bert", "--text-encoder-path", str(bert),
            "--no-progress", "--no-val-open", *extra]


def _rows(out):
    with open(out / "log.csv") as f:
        return list(csv.DictReader(f))


# 4. numbers the commands refuse ------------------------------------------------------------------
@pytest.mark.parametrize("extra,msg", [
    (["--threads", "0"], "threads must be >= 1 (or left unset), got 0"),
    (["--threads", "-2"], "threads must be >= 1 (or left unset), got -2"),
    (["--epochs", "-1"], "epochs must be >= 1, got -1"),
    (["--batch-size", "0"], "batch_size must be >= 1, got 0"),
    (["--checkpoint-every", "0"], "checkpoint_every must be >= 1, got 0"),
    (["--npoints", "8"], "npoints must be >= 16 (the detector's minimum), got 8"),
    (["--max-minutes", "0"], "max_minutes must be > 0 (or left unset), got 0.0"),
    (["--max-steps-per-epoch", "0"], "max_steps_per_epoch must be >= 1 (or left unset), got 0"),
    (["--seed", "-1"], "seed must be >= 0, got -1"),
    (["--lr", "-0.1"], "bad lr -0.1"),
    (["--device", "gpu0"], "unknown device 'gpu0'"),
])
def test_train_refuses_bad_numbers(setup, tmp_path, capsys, extra, msg):
    out = tmp_path / "run"
    assert main(_train_args(setup, out, *extra)) == 2
    assert msg in capsys.readouterr().err
    assert not out.exists()


@pytest.mark.parametrize("extra,msg", [
    (["--batch-size", "0"], "batch_size must be an integer >= 1, got 0"),
    (["--batch-size", "-3"], "batch_size must be an integer >= 1, got -3"),
    (["--seed", "-1"], "seed must be >= 0, got -1"),
])
def test_eval_refuses_bad_numbers(setup, tmp_path, capsys, extra, msg):
    root, _ = setup
    # the numbers are checked before the checkpoint is even opened
    assert main(["detector", "eval", "--checkpoint", str(tmp_path / "none.pt"), "--data", str(root),
                 "--no-progress", *extra]) == 2
    assert msg in capsys.readouterr().err


def test_data_build_refuses_too_few_points(tmp_path, capsys):
    out = tmp_path / "ds"
    assert main(["data", "build", "--out", str(out), "--shapes-per-category", "1", "--points", "5",
                 "--categories", "Mug", "--no-progress"]) == 2
    assert "points must be >= 16 (the fewest the detector and trainer take), got 5" in capsys.readouterr().err
    assert main(["data", "build", "--out", str(out), "--shapes-per-category", "1", "--seed", "-4",
                 "--categories", "Mug", "--no-progress"]) == 2
    assert "seed must be >= 0, got -4" in capsys.readouterr().err
    assert main(["data", "show", "--out", str(tmp_path / "s.png"), "--seed", "-1", "--categories", "Mug"]) == 2
    assert "--seed must be >= 0, got -1" in capsys.readouterr().err
    assert not out.exists() and not (tmp_path / "s.png").exists()
    from openad_gym.affordance.detector import MIN_POINTS
    from openad_gym.data.build import MIN_POINTS as BUILD_MIN

    assert BUILD_MIN == MIN_POINTS


def test_data_with_too_small_clouds_is_refused_before_training(tmp_path, setup, capsys):
    data = write_toy_dataset(tmp_path / "small", {"train": 3, "val": 3}, n=8, views=1)
    out = tmp_path / "run"
    assert main(_train_args(setup, out, data=data)) == 2
    assert "has 8 points; the detector needs at least 16" in capsys.readouterr().err
    assert not out.exists()


# 6. a refused run leaves --out as it found it --------------------------------------------------
def _bad_data(setup, tmp_path):
    root, _ = setup
    bad = tmp_path / "bad"
    shutil.copytree(root, bad)
    (bad / "openad" / "full_shape_train_data.pkl").write_bytes(b"not a pickle")
    return bad


@pytest.mark.parametrize("case", ["missing", "bad file", "bad encoder"])
@pytest.mark.parametrize("existed", [False, True])
def test_refused_run_leaves_out_as_it_was(setup, tmp_path, capsys, case, existed):
    out = tmp_path / "run"
    if existed:
        out.mkdir()
        (out / "notes.txt").write_text("mine")
    data = {"missing": tmp_path / "nowhere", "bad file": _bad_data(setup, tmp_path)}.get(case)
    args = _train_args(setup, out, data=data)
    if case == "bad encoder":
        args[args.index("--text-encoder-path") + 1] = str(tmp_path / "no_model")
    assert main(args) == 2
    assert "openad-gym: error:" in capsys.readouterr().err
    if existed:
        assert sorted(p.name for p in out.iterdir()) == ["notes.txt"]
    else:
        assert not out.exists()


# 5. SIGINT exits 130 after saving; a resumed epoch logs the loss of the whole epoch -------------
def _signal_at_step(monkeypatch, n: int, signum=signal.SIGINT):
    real_step = torch.optim.Adam.step
    calls = {"n": 0}

    def step_then_signal(self, *a, **kw):
        out = real_step(self, *a, **kw)
        calls["n"] += 1
        if calls["n"] == n:
            os.kill(os.getpid(), signum)
        return out

    monkeypatch.setattr(torch.optim.Adam, "step", step_then_signal)
    return lambda: monkeypatch.setattr(torch.optim.Adam, "step", real_step)


def test_sigint_exits_130_and_the_resumed_epoch_logs_its_whole_loss(setup, tmp_path, monkeypatch, capsys):
    straight = tmp_path / "straight"
    assert main(_train_args(setup, straight)) == 0
    cut = tmp_path / "cut"
    undo = _signal_at_step(monkeypatch, 1)
    assert main(_train_args(setup, cut)) == 130
    undo()
    state = read_checkpoint(cut / "last.pt")
    assert state["step"] == 1 and state["epoch_loss_count"] == 1 and state["epoch_loss_sum"] > 0
    assert not (cut / "log.csv").exists()
    assert main(_train_args(setup, cut, "--resume")) == 0
    want, got = _rows(straight), _rows(cut)
    assert len(want) == len(got) == 1
    assert float(got[0]["train_loss"]) == pytest.approx(float(want[0]["train_loss"]), rel=1e-6)


def test_sigterm_also_exits_130(setup, tmp_path, monkeypatch):
    undo = _signal_at_step(monkeypatch, 1, signal.SIGTERM)
    assert main(_train_args(setup, tmp_path / "t")) == 130
    undo()
    assert read_checkpoint(tmp_path / "t" / "last.pt")["step"] == 1


def test_keyboard_interrupt_outside_the_steps_exits_130(setup, tmp_path, monkeypatch, capsys):
    import openad_gym.affordance.train as train_mod

    def interrupted(cfg):
        raise KeyboardInterrupt

    monkeypatch.setattr(train_mod, "train", interrupted)
    assert main(_train_args(setup, tmp_path / "k")) == 130
    assert "interrupted" in capsys.readouterr().err


def test_deadline_stop_then_resume_logs_the_whole_epoch_loss(setup, tmp_path):
    root, bert = setup
    base = dict(data=str(root), epochs=1, batch_size=4, npoints=512, text_encoder="bert",
                text_encoder_path=str(bert), progress=False, val_open=False)
    train(TrainConfig(out=str(tmp_path / "a"), **base))
    first = train(TrainConfig(out=str(tmp_path / "b"), max_minutes=1e-9, **base))  # stops after step 1 of 2
    assert first["stopped_early"]
    train(TrainConfig(out=str(tmp_path / "b"), **base))
    want, got = _rows(tmp_path / "a"), _rows(tmp_path / "b")
    assert len(got) == 2  # the partial epoch's row, then the finished epoch's
    assert float(got[-1]["train_loss"]) == pytest.approx(float(want[0]["train_loss"]), rel=1e-6)
