"""Training loop: repeatable runs, exact resume (epoch and mid-epoch), files, DDP on 2 CPU processes."""

from __future__ import annotations

import os
import socket

import numpy as np
import pytest
import torch
import torch.multiprocessing as mp

from openad_gym.affordance.augment import AugmentConfig, augment, random_rotation
from openad_gym.affordance.checkpoint import read_checkpoint
from openad_gym.affordance.detector import AffordanceDetector
from openad_gym.affordance.train import TrainConfig, epoch_batches, train

torch.set_num_threads(1)


@pytest.fixture
def toy(toy_detector_data):
    return toy_detector_data  # conftest.py: the shared toy data set and tiny BERT


def _cfg(toy, out, **kw) -> TrainConfig:
    root, bert = toy
    base = dict(data=str(root), out=str(out), epochs=2, batch_size=4, npoints=512, text_encoder="bert",
                text_encoder_path=str(bert), progress=False, val_open=False)
    return TrainConfig(**(base | kw))


def _weights(path):
    return read_checkpoint(path)["state_dict"]


def _same(a, b) -> bool:
    return a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a)


def test_lr_schedule_paper_defaults(tmp_path):
    cfg = TrainConfig(data="x", out=str(tmp_path))
    assert (cfg.lr, cfg.weight_decay, cfg.batch_size, cfg.npoints) == (1e-3, 1e-4, 16, 2048)
    assert cfg.lr_at(0) == 1e-3 and cfg.lr_at(19) == 1e-3 and cfg.lr_at(20) == 5e-4 and cfg.lr_at(40) == 2.5e-4
    assert cfg.lr_at(1000) == 1e-5
    assert cfg.augment.rotation == "z"


def test_bad_config(tmp_path):
    with pytest.raises(ValueError, match="unknown backbone"):
        TrainConfig(data="x", out=str(tmp_path), backbone="vit")
    with pytest.raises(ValueError, match="batch_size"):
        TrainConfig(data="x", out=str(tmp_path), batch_size=0)
    with pytest.raises(ValueError, match="unknown rotation"):
        AugmentConfig(rotation="xy")


def test_augment_rotations_and_normalisation():
    rng = np.random.default_rng(0)
    pts = rng.random((100, 3))
    out = augment(pts, AugmentConfig(), np.random.default_rng(1))
    assert np.allclose(out.mean(0), 0, atol=1e-5)
    assert np.isclose(np.linalg.norm(out, axis=1).max(), 1.0, atol=1e-5)
    rz = random_rotation(np.random.default_rng(2), "z")
    assert np.allclose(rz[2], [0, 0, 1]) and np.allclose(rz @ rz.T, np.eye(3))
    r3 = random_rotation(np.random.default_rng(2), "so3")
    assert np.allclose(r3 @ r3.T, np.eye(3)) and np.isclose(np.linalg.det(r3), 1.0)
    same = augment(pts, AugmentConfig(), np.random.default_rng(1))
    assert np.array_equal(out, same)


def test_batches_split_ranks_evenly():
    cfg = TrainConfig(data="x", out="y", batch_size=4)
    r0, r1 = epoch_batches(10, cfg, 0, 0, 2), epoch_batches(10, cfg, 0, 1, 2)
    assert len(r0) == len(r1) == 2
    assert set(np.concatenate(r0 + r1)) == set(range(10))
    assert not np.array_equal(epoch_batches(10, cfg, 1, 0, 1)[0], epoch_batches(10, cfg, 0, 0, 1)[0])


def test_run_writes_files_and_is_repeatable(toy, tmp_path):
    a = train(_cfg(toy, tmp_path / "a"))
    train(_cfg(toy, tmp_path / "b"))
    for name in ("last.pt", "best.pt", "log.csv"):
        assert (tmp_path / "a" / name).is_file()
    assert (tmp_path / "a" / "tb").is_dir()
    assert a["epochs_done"] == 2 and 0 <= a["best_mIoU"] <= 1
    assert _same(_weights(tmp_path / "a" / "last.pt"), _weights(tmp_path / "b" / "last.pt"))
    rows = (tmp_path / "a" / "log.csv").read_text().strip().splitlines()
    assert rows[0].startswith("epoch,lr,train_loss,closed_mIoU") and len(rows) == 3
    # best.pt is a detector checkpoint
    det = AffordanceDetector.load(tmp_path / "a" / "best.pt")
    pts = np.random.default_rng(0).random((600, 3))
    assert det.predict(pts, ["grasp", "cut"]).shape == (600, 2)


def test_resume_after_epoch_and_mid_epoch_is_exact(toy, tmp_path):
    train(_cfg(toy, tmp_path / "straight", epochs=3, checkpoint_every=1))
    # stop after one epoch, then resume to three
    train(_cfg(toy, tmp_path / "epoch", epochs=1))
    s = train(_cfg(toy, tmp_path / "epoch", epochs=3))
    assert s["epochs_done"] == 3
    # stop after the first step (deadline already passed), then resume
    first = train(_cfg(toy, tmp_path / "mid", epochs=3, max_minutes=1e-9))
    assert first["stopped_early"] and read_checkpoint(tmp_path / "mid" / "last.pt")["step"] == 1
    train(_cfg(toy, tmp_path / "mid", epochs=3))
    ref = _weights(tmp_path / "straight" / "last.pt")
    assert _same(ref, _weights(tmp_path / "epoch" / "last.pt"))
    assert _same(ref, _weights(tmp_path / "mid" / "last.pt"))


def test_sigterm_saves_the_step_and_resume_is_exact(toy, tmp_path, monkeypatch):
    """A SIGTERM mid-epoch writes last.pt at that step (no validation) and a resume loses nothing."""
    import signal

    import openad_gym.affordance.train as train_mod

    train(_cfg(toy, tmp_path / "straight", epochs=2))
    real_step = torch.optim.Adam.step
    calls = {"n": 0}

    def step_then_signal(self, *a, **kw):
        out = real_step(self, *a, **kw)
        calls["n"] += 1
        if calls["n"] == 2:
            os.kill(os.getpid(), signal.SIGTERM)
        return out

    monkeypatch.setattr(torch.optim.Adam, "step", step_then_signal)
    s = train_mod.train(_cfg(toy, tmp_path / "cut", epochs=2))
    monkeypatch.setattr(torch.optim.Adam, "step", real_step)
    assert s["interrupted"] and read_checkpoint(tmp_path / "cut" / "last.pt")["step"] == 2
    assert not (tmp_path / "cut" / "log.csv").exists()  # no partial-epoch validation on a signal
    train(_cfg(toy, tmp_path / "cut", epochs=2))
    assert _same(_weights(tmp_path / "straight" / "last.pt"), _weights(tmp_path / "cut" / "last.pt"))


def test_resume_refuses_a_different_run(toy, tmp_path):
    train(_cfg(toy, tmp_path / "r", epochs=1))
    with pytest.raises(ValueError, match="seed=0"):
        train(_cfg(toy, tmp_path / "r", epochs=2, seed=1))


def test_training_lowers_the_loss_and_learns(toy, tmp_path):
    cfg = _cfg(toy, tmp_path / "learn", epochs=12, lr=3e-3, batch_size=3, text_encoder="minilm",
               text_encoder_path=None)
    train(cfg)
    rows = [l.split(",") for l in (tmp_path / "learn" / "log.csv").read_text().strip().splitlines()[1:]]
    losses = [float(r[2]) for r in rows]
    assert losses[-1] < 0.7 * losses[0]


def test_heldout_categories_are_excluded(toy, tmp_path):
    s = train(_cfg(toy, tmp_path / "held", epochs=1, exclude_categories=("Knife",)))
    counts = read_checkpoint(tmp_path / "held" / "best.pt")["meta"]["class_counts"]
    from openad_gym.vocabulary import affordance_index

    assert counts[affordance_index("cut")] == 0 and counts[affordance_index("sittable")] > 0
    with pytest.raises(ValueError, match="not in"):
        train(_cfg(toy, tmp_path / "held2", epochs=1, exclude_categories=("Dragon",)))


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _ddp_worker(rank: int, world: int, port: int, cfg: TrainConfig, out_dir: str) -> None:
    os.environ.update(MASTER_ADDR="127.0.0.1", MASTER_PORT=str(port), RANK=str(rank),
                      WORLD_SIZE=str(world), LOCAL_RANK=str(rank))
    torch.set_num_threads(1)
    summary = train(cfg)
    torch.save({"summary": summary}, os.path.join(out_dir, f"rank{rank}.pt"))


@pytest.mark.slow  # heavy; CI runs it (.ci/run: -m slow)
def test_ddp_two_cpu_processes(toy, tmp_path):
    cfg = _cfg(toy, tmp_path / "ddp", epochs=2, batch_size=2)
    mp.start_processes(_ddp_worker, args=(2, _free_port(), cfg, str(tmp_path)), nprocs=2, join=True,
                       start_method="spawn")
    s0 = torch.load(tmp_path / "rank0.pt")["summary"]
    s1 = torch.load(tmp_path / "rank1.pt")["summary"]
    assert s0["epochs_done"] == s1["epochs_done"] == 2
    state = read_checkpoint(tmp_path / "ddp" / "last.pt")
    assert state["meta"]["world_size"] == 2 and state["epoch"] == 2
    assert all(torch.isfinite(v).all() for v in state["state_dict"].values() if v.is_floating_point())
