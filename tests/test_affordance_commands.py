"""The ``openad-gym detector`` commands end to end on toy data and a tiny text encoder."""

from __future__ import annotations

import json

import pytest
import torch

from openad_gym.affordance.toy import write_tiny_text_model, write_toy_dataset
from openad_gym.cli import main

torch.set_num_threads(1)


pytestmark = pytest.mark.xdist_group("affordance_commands")  # its module fixture is built once, on one worker


@pytest.fixture(scope="module")
def setup(tmp_path_factory):
    root = tmp_path_factory.mktemp("toy")
    write_toy_dataset(root, {"train": 4, "val": 3, "test": 3}, n=512, views=1)
    bert = write_tiny_text_model(tmp_path_factory.mktemp("bert"), "bert")
    return root, bert


def _train_args(setup, out, *extra):
    root, bert = setup
    return ["detector", "train", "--data", str(root), "--out", str(out), "--epochs", "1", "--batch-size", "4",
            "--npoints", "512", "--text-encoder", "bert", "--text-encoder-path", str(bert), "--no-progress",
            "--no-val-open", *extra]


def test_train_eval_show(setup, tmp_path, capsys):
    root, _ = setup
    run = tmp_path / "run"
    assert main(_train_args(setup, run)) == 0
    assert (run / "best.pt").is_file()
    # a second train into the same folder must be explicit
    assert main(_train_args(setup, run)) == 2
    assert "pass --resume" in capsys.readouterr().err
    assert main(_train_args(setup, run, "--resume", "--epochs", "2")) == 0
    assert main(_train_args(setup, tmp_path / "fresh", "--resume")) == 2

    assert main(["detector", "eval", "--checkpoint", str(run / "best.pt"), "--data", str(root),
                 "--labels", "open", "--no-progress"]) == 0
    res = json.loads((run / "eval_full_shape_test_open.json").read_text())
    assert res["label_set"] == "open" and (run / "eval_full_shape_test_open.md").is_file()
    assert main(["detector", "eval", "--checkpoint", str(run / "best.pt"), "--data", str(root),
                 "--rotation", "z", "--task", "partial_view", "--out", str(tmp_path / "e"), "--no-progress"]) == 0
    assert (tmp_path / "e.json").is_file()

    png = tmp_path / "mug.png"
    assert main(["detector", "show", "--checkpoint", str(run / "best.pt"), "--category", "mug",
                 "--labels", "grasp,pour,grab", "--out", str(png)]) == 0
    assert png.read_bytes()[:4] == b"\x89PNG"
    assert main(["detector", "show", "--checkpoint", str(run / "best.pt"), "--category", "dragon",
                 "--labels", "grasp", "--out", str(png)]) == 2


def test_table_with_baselines(setup, tmp_path):
    root, bert = setup
    out = tmp_path / "table"
    args = ["detector", "table", "--data", str(root), "--out", str(out), "--epochs", "1", "--batch-size", "4",
            "--npoints", "512", "--text-encoder", "bert", "--text-encoder-path", str(bert), "--no-progress",
            "--variants", "zslpc-fast,linear-fast"]
    assert main(args) == 0
    md = (out / "table.md").read_text()
    assert "| ZSLPC-style | fast | bert |" in md and "| closed-set linear | fast | bert |" in md
    assert "n/a" in md.split("closed-set linear")[1]  # no open-vocabulary score for the linear head
    # a rerun reuses the finished runs and their evaluations (newer than the checkpoints) ...
    evals = sorted((out / "zslpc-fast").glob("eval_*.json"))
    assert len(evals) == 3
    stamps = [e.stat().st_mtime_ns for e in evals]
    assert main(args) == 0
    assert [e.stat().st_mtime_ns for e in evals] == stamps
    assert (out / "table.md").read_text() == md
    # ... and evaluates again once the checkpoint is newer than an evaluation
    import os

    os.utime(evals[0], ns=(stamps[0] - 10**10, stamps[0] - 10**10))
    assert main(args) == 0
    assert evals[0].stat().st_mtime_ns > stamps[0]
    assert main(args[:-1] + ["openad-vit"]) == 2
