"""Training of OpenAD models: one readable loop, a config dataclass, exact resume, DDP.

    python -m openad_gym.cli detector train --data data/procedural --out runs/det
    torchrun --nproc_per_node 2 -m openad_gym.cli detector train ...   # DDP (gloo CPU, nccl CUDA)

Every random draw is derived from ``(seed, epoch, sample)``: the epoch's shuffle, each cloud's
augmentation and resampling. A run is therefore repeatable, and resuming from a checkpoint
(written atomically every ``checkpoint_every`` steps and at each epoch end) replays exactly the
batches that were left, so an interrupted run loses nothing. Files in ``out``:

- ``last.pt`` full training state (model, Adam, epoch/step, best score);
- ``best.pt`` the model with the best validation mIoU (closed set), a detector checkpoint;
- ``log.csv`` one row per epoch (``train_loss`` is the mean over the whole epoch, steps before a
  resume included); ``tb/`` TensorBoard scalars.

Nothing is written to ``out`` until the data, text encoder and device are checked. SIGINT /
SIGTERM save ``last.pt`` at the current step and return (``openad-gym detector train`` then
exits 130).
"""

from __future__ import annotations

import csv
import math
import os
import signal
import threading
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
import torch
from torch import nn
from torch import distributed as dist
from tqdm import tqdm

from openad_gym.affordance.augment import AugmentConfig, augment
from openad_gym.affordance.checkpoint import read_checkpoint, save_checkpoint
from openad_gym.affordance.dataset import Split, load_split
from openad_gym.affordance.detector import MIN_POINTS, AffordanceDetector
from openad_gym.affordance.evaluate import evaluate_split
from openad_gym.affordance.labelsets import CLOSED, OPEN
from openad_gym.affordance.loss import class_weights, embedding_regression, weighted_nll
from openad_gym.affordance.model import TEXT_DIMS, ModelConfig, OpenADModel
from openad_gym.affordance.text import check_prompts, embed_labels, shared_text_encoder
from openad_gym.vocabulary import TRAIN_LABELS


@dataclass
class TrainConfig:
    """Paper defaults (OpenAD): Adam 1e-3, weight decay 1e-4, lr x0.5 every 20 epochs down to
    1e-5, batch 16, 2048 points, 200 epochs. Augmentation on: rotation about z, scale, jitter."""

    data: str
    out: str
    task: str = "full_shape"
    backbone: str = "fast"
    text_encoder: str = "minilm"
    text_encoder_path: str | None = None
    prompts: tuple[str, ...] = ("{}",)
    head: str = "openad"
    temperature: str = "raw"
    epochs: int = 200
    batch_size: int = 16
    lr: float = 1e-3
    weight_decay: float = 1e-4
    lr_step_epochs: int = 20
    lr_gamma: float = 0.5
    lr_min: float = 1e-5
    npoints: int = 2048
    augment: AugmentConfig = field(default_factory=AugmentConfig)
    seed: int = 0
    exclude_categories: tuple[str, ...] = ()
    val_split: str = "val"
    val_open: bool = True
    checkpoint_every: int = 100
    max_minutes: float | None = None
    max_steps_per_epoch: int | None = None
    threads: int | None = None
    device: str = "auto"
    bf16: bool = False
    progress: bool = True

    def __post_init__(self) -> None:
        if isinstance(self.augment, dict):
            self.augment = AugmentConfig(**self.augment)
        self.exclude_categories = tuple(self.exclude_categories)
        self.prompts = check_prompts(self.prompts)
        for name in ("epochs", "batch_size", "lr_step_epochs", "checkpoint_every"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be >= 1, got {getattr(self, name)}")
        for name in ("max_steps_per_epoch", "threads"):  # None means "no limit" / "torch's default"
            value = getattr(self, name)
            if value is not None and value < 1:
                raise ValueError(f"{name} must be >= 1 (or left unset), got {value}")
        if self.max_minutes is not None and not self.max_minutes > 0:
            raise ValueError(f"max_minutes must be > 0 (or left unset), got {self.max_minutes}")
        if self.npoints < MIN_POINTS:
            raise ValueError(f"npoints must be >= {MIN_POINTS} (the detector's minimum), got {self.npoints}")
        if self.seed < 0:
            raise ValueError(f"seed must be >= 0, got {self.seed}")
        if not self.lr > 0 or not self.weight_decay >= 0:
            raise ValueError(f"bad lr {self.lr} or weight_decay {self.weight_decay}: need lr > 0, weight_decay >= 0")
        if not 0 < self.lr_gamma <= 1 or not self.lr_min >= 0:
            raise ValueError(f"bad lr_gamma {self.lr_gamma} or lr_min {self.lr_min}: need 0 < lr_gamma <= 1, "
                             f"lr_min >= 0")
        if self.device != "auto":
            try:
                torch.device(self.device)
            except (RuntimeError, TypeError):
                raise ValueError(f"unknown device {self.device!r}; use auto, cpu, cuda or cuda:N") from None
        self.model_config()  # validates backbone / head / encoder names

    def model_config(self) -> ModelConfig:
        return ModelConfig(backbone=self.backbone, text_encoder=self.text_encoder,
                           text_dim=TEXT_DIMS[self.text_encoder] if self.text_encoder in TEXT_DIMS else 1,
                           head=self.head, temperature=self.temperature, npoints=self.npoints,
                           prompts=self.prompts)

    def lr_at(self, epoch: int) -> float:
        """Step schedule: lr * gamma^(epoch // step), floored at lr_min."""
        return max(self.lr * self.lr_gamma ** (epoch // self.lr_step_epochs), self.lr_min)


class TrainingObjective(nn.Module):
    """Model + its loss in one module, so DDP sees every forward: ``(xyz, target) -> loss``."""

    def __init__(self, model: OpenADModel, text: torch.Tensor, weights: torch.Tensor) -> None:
        super().__init__()
        self.model = model
        self.register_buffer("text", text)
        self.register_buffer("weights", weights)

    def forward(self, xyz: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
        if self.model.cfg.head == "zslpc":
            return embedding_regression(self.model.point_embeddings(xyz).float(), self.text, target, self.weights)
        return weighted_nll(self.model(xyz, self.text).float(), target, self.weights)


def _dist_info() -> tuple[int, int, int]:
    """(rank, world size, local rank) from torchrun's environment (0, 1, 0 without it)."""
    world = int(os.environ.get("WORLD_SIZE", "1"))
    return int(os.environ.get("RANK", "0")), world, int(os.environ.get("LOCAL_RANK", "0"))


def _device(cfg: TrainConfig, local_rank: int) -> torch.device:
    if cfg.device != "auto":
        device = torch.device(cfg.device)
        if device.type == "cuda" and not torch.cuda.is_available():
            raise ValueError(f"device {cfg.device!r}: CUDA is not available here; use --device cpu or auto")
        return device
    return torch.device(f"cuda:{local_rank}") if torch.cuda.is_available() else torch.device("cpu")


def epoch_batches(n: int, cfg: TrainConfig, epoch: int, rank: int, world: int) -> list[np.ndarray]:
    """This rank's batches of sample indices for ``epoch`` (same count on every rank)."""
    perm = np.random.default_rng([cfg.seed, epoch]).permutation(n)
    steps = max(1, math.ceil(n / (world * cfg.batch_size)))
    if cfg.max_steps_per_epoch:
        steps = min(steps, cfg.max_steps_per_epoch)
    perm = np.resize(perm, steps * world * cfg.batch_size)[rank::world]
    return [perm[s * cfg.batch_size:(s + 1) * cfg.batch_size] for s in range(steps)]


def make_batch(split: Split, idx: np.ndarray, cfg: TrainConfig, epoch: int) -> tuple[torch.Tensor, torch.Tensor]:
    """Augmented (B, npoints, 3) clouds and (B, npoints) targets, seeded by (seed, epoch, sample)."""
    xs, ys = [], []
    for i in idx:
        rng = np.random.default_rng([cfg.seed, epoch, int(i), 1])
        pts, lab = split.coords[i], split.labels[i]
        if len(pts) != cfg.npoints:
            pick = rng.choice(len(pts), cfg.npoints, replace=len(pts) < cfg.npoints)
            pts, lab = pts[pick], lab[pick]
        xs.append(augment(pts, cfg.augment, rng))
        ys.append(lab)
    return torch.from_numpy(np.stack(xs)), torch.from_numpy(np.stack(ys))


def validate(model: OpenADModel, encoder, split: Split, cfg: TrainConfig, device: torch.device) -> dict[str, float]:
    """Closed-set (and, for text heads, synonym) mIoU / Acc / mAcc on the validation split."""
    det = AffordanceDetector.from_model(model, encoder if cfg.head != "linear" else None, device=device)
    out = {}
    sets = [CLOSED] + ([OPEN] if cfg.val_open and cfg.head != "linear" else [])
    for ls in sets:
        res, _ = evaluate_split(det, split, ls, batch_size=cfg.batch_size, progress=False, soft_scores=False)
        for k in ("mIoU", "Acc", "mAcc"):
            out[f"{ls.name}_{k}"] = res[k]
    model.train()
    return out


def _slim(model: OpenADModel, cfg: TrainConfig, meta: dict) -> dict:
    return {"model_config": model.cfg.to_dict(), "state_dict": model.state_dict(),
            "labels": list(TRAIN_LABELS), "meta": meta}


def train(cfg: TrainConfig) -> dict:
    """Train (or resume, when ``out/last.pt`` exists) and return a summary dict.

    Everything that can refuse the run (data, text encoder, device, a checkpoint of another run)
    is checked before ``out`` is touched, so a refused run leaves ``out`` as it found it. On
    SIGINT / SIGTERM the step's state goes to ``last.pt`` and the summary says ``interrupted``.
    """
    rank, world, local_rank = _dist_info()
    device = _device(cfg, local_rank)
    if world > 1 and not dist.is_initialized():
        dist.init_process_group("nccl" if torch.cuda.is_available() and cfg.device != "cpu" else "gloo")
    if cfg.threads is not None:
        torch.set_num_threads(cfg.threads)
    out = Path(cfg.out)
    main = rank == 0

    train_split = load_split(cfg.data, "train", cfg.task, exclude=cfg.exclude_categories, soft=False)
    val_split = load_split(cfg.data, cfg.val_split, cfg.task, exclude=cfg.exclude_categories, soft=False) \
        if main else None
    counts = train_split.class_counts()

    mcfg = cfg.model_config()
    encoder = None
    text = torch.zeros(len(TRAIN_LABELS), 1)
    if cfg.head != "linear":
        encoder = shared_text_encoder(cfg.text_encoder, cfg.text_encoder_path)
        mcfg.text_dim = encoder.dim
        text = embed_labels(encoder, list(TRAIN_LABELS), cfg.prompts)
    torch.manual_seed(cfg.seed)
    model = OpenADModel(mcfg).to(device)
    objective = TrainingObjective(model, text.to(device), class_weights(counts).to(device)).to(device)
    opt = torch.optim.Adam(model.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)

    start_epoch, start_step, best, best_epoch, elapsed = 0, 0, -1.0, -1, 0.0
    loss_sum, loss_count = 0.0, 0  # this epoch's loss so far (a resume carries it on)
    last = out / "last.pt"
    if last.is_file():
        state = read_checkpoint(last)
        saved = state["train_config"]
        for key in ("backbone", "text_encoder", "head", "task", "seed", "batch_size", "npoints", "prompts"):
            mine = list(cfg.prompts) if key == "prompts" else getattr(cfg, key)
            if saved.get(key, ["{}"] if key == "prompts" else None) != mine:
                raise ValueError(f"cannot resume {last}: it was trained with {key}={saved.get(key)!r}, "
                                 f"this run asks for {getattr(cfg, key)!r} (use another --out)")
        model.load_state_dict(state["state_dict"])
        opt.load_state_dict(state["optimizer"])
        start_epoch, start_step = state["epoch"], state["step"]
        best, best_epoch, elapsed = state["best_mIoU"], state["best_epoch"], state["elapsed_s"]
        if start_step > 0:
            loss_sum, loss_count = float(state.get("epoch_loss_sum", 0.0)), int(state.get("epoch_loss_count", 0))
        if main:
            print(f"resuming {last} at epoch {start_epoch} step {start_step}")

    ddp = nn.parallel.DistributedDataParallel(objective) if world > 1 else objective
    writer = None
    if main:  # the run is accepted: only now create anything in out
        out.mkdir(parents=True, exist_ok=True)
        from torch.utils.tensorboard import SummaryWriter

        writer = SummaryWriter(str(out / "tb"))
    log_path = out / "log.csv"
    fields = ["epoch", "lr", "train_loss", "closed_mIoU", "closed_Acc", "closed_mAcc",
              "open_mIoU", "open_Acc", "open_mAcc", "elapsed_s"]
    meta_base = {"train_config": _jsonable(asdict(cfg)), "data": str(cfg.data), "world_size": world,
                 "text_encoder_path": cfg.text_encoder_path,
                 "class_counts": counts.tolist()}
    t0 = time.time() - elapsed
    deadline = t0 + cfg.max_minutes * 60 if cfg.max_minutes else None

    def full_state(epoch: int, step: int, loss_sum: float = 0.0, loss_count: int = 0) -> dict:
        return {**_slim(model, cfg, meta_base), "optimizer": opt.state_dict(), "epoch": epoch, "step": step,
                "best_mIoU": best, "best_epoch": best_epoch, "elapsed_s": time.time() - t0,
                "epoch_loss_sum": float(loss_sum), "epoch_loss_count": int(loss_count),
                "train_config": _jsonable(asdict(cfg))}

    stop = False
    epoch = start_epoch
    signals = _StopSignals()
    model.train()
    while epoch < cfg.epochs and not stop:
        for g in opt.param_groups:
            g["lr"] = cfg.lr_at(epoch)
        batches = epoch_batches(len(train_split), cfg, epoch, rank, world)
        done_steps = start_step
        bar = tqdm(range(start_step, len(batches)), desc=f"epoch {epoch}", disable=not (main and cfg.progress),
                   leave=False)
        for step in bar:
            xyz, target = make_batch(train_split, batches[step], cfg, epoch)
            with torch.autocast(device.type, dtype=torch.bfloat16, enabled=cfg.bf16):
                loss = ddp(xyz.to(device), target.to(device))
            opt.zero_grad(set_to_none=True)
            loss.backward()
            opt.step()
            done_steps = step + 1
            last_loss = loss.item()
            loss_sum, loss_count = loss_sum + last_loss, loss_count + 1
            bar.set_postfix(loss=f"{last_loss:.3f}")
            if writer is not None:
                writer.add_scalar("train/loss", last_loss, epoch * len(batches) + step)
            if deadline is not None and _any_rank(time.time() > deadline, world, device):
                stop = True
            if _any_rank(signals.received, world, device):  # Ctrl-C / SIGTERM: save, skip validation
                if main:
                    save_checkpoint(last, full_state(epoch, done_steps, loss_sum, loss_count))
                    print(f"interrupted: {last} holds epoch {epoch} step {done_steps}; rerun with --resume",
                          flush=True)
                signals.restore()
                if writer is not None:
                    writer.close()
                return {"best_mIoU": best, "best_epoch": best_epoch, "epochs_done": epoch,
                        "wall_s": time.time() - t0, "out": str(out), "stopped_early": True, "interrupted": True,
                        "signal": signals.signum}
            if main and not stop and done_steps < len(batches) and done_steps % cfg.checkpoint_every == 0:
                save_checkpoint(last, full_state(epoch, done_steps, loss_sum, loss_count))
            if stop:
                break
        start_step = 0
        finished = done_steps >= len(batches)
        # a partial epoch is validated too; a resume finishes it
        epoch_done = epoch + 1 if finished else epoch
        if main:
            scores = validate(model, encoder, val_split, cfg, device)
            if scores["closed_mIoU"] > best:
                best, best_epoch = scores["closed_mIoU"], epoch
                save_checkpoint(out / "best.pt", _slim(model, cfg, {**meta_base, "epoch": epoch, "val": scores,
                                                                     "steps": epoch * len(batches) + done_steps,
                                                                     "elapsed_s": time.time() - t0}))
            # the mean over the whole epoch, steps before a resume included (as an unbroken run logs it)
            row = {"epoch": epoch, "lr": cfg.lr_at(epoch), "train_loss": loss_sum / loss_count if loss_count else "",
                   **scores, "elapsed_s": round(time.time() - t0, 1)}
            _append_csv(log_path, fields, row)
            for k, v in scores.items():
                writer.add_scalar(f"val/{k}", v, epoch)
            save_checkpoint(last, full_state(epoch_done, 0, 0.0, 0) if finished
                            else full_state(epoch, done_steps, loss_sum, loss_count))
            loss_text = f"{row['train_loss']:.4f}" if loss_count else "-"
            print(f"epoch {epoch}: loss {loss_text} val closed mIoU {100 * scores['closed_mIoU']:.2f}"
                  + (f" open {100 * scores['open_mIoU']:.2f}" if "open_mIoU" in scores else "")
                  + f" ({row['elapsed_s']:.0f} s)", flush=True)
        if world > 1:
            dist.barrier()
        epoch = epoch_done
        loss_sum, loss_count = 0.0, 0
        if not finished:
            break
    signals.restore()
    if writer is not None:
        writer.close()
    summary = {"best_mIoU": best, "best_epoch": best_epoch, "epochs_done": epoch, "wall_s": time.time() - t0,
               "out": str(out), "stopped_early": stop}
    if world > 1:
        dist.barrier()
        dist.destroy_process_group()
    return summary


class _StopSignals:
    """Turns SIGINT / SIGTERM into a flag the loop checks after each step, so a stop loses nothing."""

    def __init__(self) -> None:
        self.received = False
        self.signum: int | None = None
        self._saved: dict = {}
        if threading.current_thread() is threading.main_thread():
            for sig in (signal.SIGINT, signal.SIGTERM):
                self._saved[sig] = signal.signal(sig, self._handle)

    def _handle(self, signum, frame) -> None:
        self.received = True
        self.signum = int(signum)

    def restore(self) -> None:
        for sig, handler in self._saved.items():
            signal.signal(sig, handler)
        self._saved = {}


def _any_rank(flag: bool, world: int, device: torch.device) -> bool:
    """True on every rank when ``flag`` is true on any (so all ranks stop on the same step)."""
    if world == 1:
        return flag
    t = torch.tensor([1.0 if flag else 0.0], device=device)
    dist.all_reduce(t, op=dist.ReduceOp.MAX)
    return bool(t.item() > 0)


def _append_csv(path: Path, fields: list[str], row: dict) -> None:
    new = not path.is_file()
    with open(path, "a", newline="") as f:
        w = csv.DictWriter(f, fieldnames=fields, extrasaction="ignore")
        if new:
            w.writeheader()
        w.writerow(row)


def _jsonable(d: dict) -> dict:
    """Tuples to lists, recursively (checkpoints hold plain values only)."""
    out = {}
    for k, v in d.items():
        if isinstance(v, dict):
            out[k] = _jsonable(v)
        elif isinstance(v, tuple):
            out[k] = list(v)
        else:
            out[k] = v
    return out
