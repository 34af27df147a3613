"""The model card's facts block, read from a checkpoint: rendering, update in place, --check."""

from __future__ import annotations

import pytest
import torch

from openad_gym.affordance import card
from openad_gym.affordance.checkpoint import save_checkpoint
from openad_gym.affordance.model import ModelConfig, OpenADModel
from openad_gym.affordance.text import PROMPT_SETS
from openad_gym.cli import main
from openad_gym.vocabulary import TRAIN_LABELS

torch.set_num_threads(1)


def _checkpoint(path, data, head="openad", temperature="raw", meta=None, train=None):
    """A best.pt as training writes it (model_config, state_dict, labels, meta), untrained."""
    cfg = ModelConfig(backbone="fast", text_encoder="bert", text_dim=32, head=head, temperature=temperature,
                      npoints=512, prompts=PROMPT_SETS["part"])
    torch.manual_seed(0)
    model = OpenADModel(cfg)
    if head == "openad":
        with torch.no_grad():
            model.logit_scale.fill_(3.304)
    train_config = {"data": str(data), "task": "full_shape", "batch_size": 4, "lr": 0.001, "weight_decay": 0.0001,
                    "seed": 0, "bf16": False, "exclude_categories": [], "max_minutes": None,
                    "max_steps_per_epoch": None, "epochs": 3, "lr_gamma": 0.5, "lr_step_epochs": 2,
                    "lr_min": 1e-05, **(train or {})}
    m = {"train_config": train_config, "data": str(data), "world_size": 1, "text_encoder_path": None,
         "epoch": 1, "val": {"closed_mIoU": 0.5, "closed_Acc": 0.75, "closed_mAcc": 0.6125, "open_mIoU": 0.25},
         "elapsed_s": 125.4, **(meta or {})}
    save_checkpoint(path, {"model_config": cfg.to_dict(), "state_dict": model.state_dict(),
                           "labels": list(TRAIN_LABELS), "meta": m})
    return path, model


def _facts(path, data=None):
    return {f.name: f.value for f in card.checkpoint_facts(path, data)}


def test_facts_from_a_checkpoint(tmp_path, toy_detector_data):
    data, _ = toy_detector_data
    path, model = _checkpoint(tmp_path / "best.pt", data)
    f = _facts(path)
    total = sum(p.numel() for p in model.parameters())
    trunk = sum(p.numel() for p in model.backbone.parameters())
    assert f["point network"] == "`fast`, 512 input points"
    assert f["parameters"] == f"{total:,} ({trunk:,} in the point network)"
    assert f["text encoder"] == "`bert` (D = 32), frozen"
    assert f["label prompts"] == "part: `the part of an object to {}`"
    assert f["head"] == "`openad`"
    assert f["temperature"] == "`raw`: logits = s x cos, learned s = 3.30"
    assert f["task"] == "`full_shape`" and f["training data"] == f"`{data}`"
    assert f["optimiser"] == "Adam, lr 0.001, weight decay 0.0001, batch 4"
    assert f["lr schedule"] == "x 0.5 every 2 epochs, floor 1e-05"
    assert f["epochs run"] == "2 (best.pt written after epoch index 1; budget --epochs 3)"
    # 6 training clouds in the toy data, batch 4: 2 steps an epoch
    assert f["steps"] == "4 (computed: 2 epochs x 2 steps, ceil(6 train clouds / 4))"
    assert f["validation, closed set"] == "mIoU 50.00, Acc 75.00, mAcc 61.25"
    assert f["validation, OpenAD synonyms"] == "mIoU 25.00"
    assert f["elapsed"] == "125 s (2.1 min), training and validation, up to best.pt"
    assert len(f["checkpoint SHA-256"]) == 18


def test_steps_recorded_capped_or_unknown(tmp_path, toy_detector_data):
    data, _ = toy_detector_data
    rec, _ = _checkpoint(tmp_path / "rec.pt", data, meta={"steps": 1514})
    assert _facts(rec)["steps"] == "1,514 (recorded in the checkpoint)"
    cap, _ = _checkpoint(tmp_path / "cap.pt", data, train={"max_steps_per_epoch": 1, "max_minutes": 5.0})
    assert _facts(cap)["steps"] == ("2 (computed: 2 epochs x 1 steps, --max-steps-per-epoch 1; at most, as a "
                                    "wall-time stop validates a partial epoch)")
    gone, _ = _checkpoint(tmp_path / "gone.pt", tmp_path / "moved")
    assert _facts(gone)["steps"].startswith("unknown (cannot read the train split of")
    assert _facts(gone, data)["steps"].startswith("4 (computed")  # --data points at the moved folder


def test_other_heads(tmp_path, toy_detector_data):
    data, _ = toy_detector_data
    z, _ = _checkpoint(tmp_path / "z.pt", data, head="zslpc")
    assert "temperature" not in _facts(z) and _facts(z)["head"] == "`zslpc`"
    lin, _ = _checkpoint(tmp_path / "l.pt", data, head="linear")
    f = _facts(lin)
    assert f["text encoder"] == "none (closed-set linear head)" and "label prompts" not in f
    e, _ = _checkpoint(tmp_path / "e.pt", data, temperature="exp")
    s = torch.tensor(3.304).exp().item()
    assert _facts(e)["temperature"] == f"`exp`: logits = exp(t) x cos, learned t = 3.30, s = {s:.2f}"


def test_update_in_place_and_check(tmp_path, toy_detector_data):
    data, _ = toy_detector_data
    path, _ = _checkpoint(tmp_path / "best.pt", data)
    md = tmp_path / "card.md"
    md.write_text(f"# Card\n\nintro\n\n{card.BEGIN}\n| fact | value |\n|---|---|\n| head | `old` |\n{card.END}\n\n"
                  "## Scores\n\nkept\n")
    diffs = card.check_card(md, path)
    assert "head: card says '`old`', checkpoint says '`openad`'" in diffs
    assert "temperature: missing from the card (checkpoint: `raw`: logits = s x cos, learned s = 3.30)" in diffs
    assert card.update_card(md, path) is True
    text = md.read_text()
    assert text.startswith("# Card\n\nintro\n\n" + card.BEGIN) and text.endswith(card.END + "\n\n## Scores\n\nkept\n")
    assert text.count(card.BEGIN) == 1 and "| steps | 4 (computed" in text
    assert card.check_card(md, path) == []
    assert card.update_card(md, path) is False  # nothing to change: the file is left alone
    assert sorted(p.name for p in tmp_path.iterdir()) == ["best.pt", "card.md"]  # no temporary left

    md.write_text(md.read_text().replace("learned s = 3.30", "learned s = 2.66").replace("| seed | 0 |\n", "")
                  .replace(card.END, "| colour | blue |\n" + card.END))
    assert card.check_card(md, path) == [
        "temperature: card says '`raw`: logits = s x cos, learned s = 2.66', checkpoint says "
        "'`raw`: logits = s x cos, learned s = 3.30'",
        "seed: missing from the card (checkpoint: 0)",
        "colour: in the card but not a checkpoint fact (blue)",
    ]


def test_card_without_markers_and_bad_markers(tmp_path, toy_detector_data):
    data, _ = toy_detector_data
    path, _ = _checkpoint(tmp_path / "best.pt", data)
    md = tmp_path / "card.md"
    md.write_text("# Card\n")
    assert card.check_card(md, path) == [f"{md} has no facts block ({card.BEGIN} ... {card.END})"]
    assert card.check_card(tmp_path / "none.md", path) == [f"no card at {tmp_path / 'none.md'}"]
    card.update_card(md, path)
    assert md.read_text().startswith("# Card\n\n" + card.BEGIN) and card.check_card(md, path) == []
    md.write_text(f"{card.BEGIN}\n| head | x |\n")
    with pytest.raises(ValueError, match="no <!-- facts:end -->"):
        card.check_card(md, path)


def test_card_command(tmp_path, toy_detector_data, capsys):
    data, _ = toy_detector_data
    path, _ = _checkpoint(tmp_path / "best.pt", data)
    md = tmp_path / "card.md"
    md.write_text(f"# Card\n\n{card.BEGIN}\n{card.END}\n")
    assert main(["detector", "card", str(path), "--card", str(md), "--check"]) == 1
    out = capsys.readouterr().out
    assert f"{md} does not match {path}:" in out and "  head: missing from the card" in out
    assert main(["detector", "card", str(path), "--card", str(md)]) == 0
    assert f"updated {md}" in capsys.readouterr().out
    assert main(["detector", "card", str(path), "--card", str(md), "--check", "--data", str(data)]) == 0
    assert f"{md} matches {path}" in capsys.readouterr().out
    assert main(["detector", "card", str(tmp_path / "missing.pt"), "--card", str(md)]) == 2
    assert "no detector checkpoint" in capsys.readouterr().err


def test_shipped_card_matches_the_shipped_checkpoint():
    """The model card's facts block says what assets/detector/detector.pt holds (temperature,
    steps, prompts...): regenerate it with `openad-gym detector card default --card ...`."""
    from openad_gym.affordance.detector import default_checkpoint_path

    ckpt = default_checkpoint_path()
    assert card.check_card(ckpt.parent / "model_card.md", ckpt) == []
