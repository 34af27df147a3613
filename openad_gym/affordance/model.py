"""The OpenAD model: a point backbone, a projection into the text space, and a similarity head.

``OpenADModel(xyz, text)`` returns per-point logits over the given label embeddings,
``(B, m, N)``. Three heads share the trunk:

- ``openad`` (the method): 1x1 conv to the text dimension D + BatchNorm, cosine similarity to
  each label embedding T_j, times a learnable temperature; softmax over the label set.
- ``zslpc`` (zero-shot baseline in the spirit of ZSLPC): the same projection, trained by
  regressing each point's feature onto its label's (unit) text embedding; at test time each
  point takes the label of highest cosine similarity.
- ``linear`` (closed-set baseline): a 1x1 conv to the fixed training classes; text is ignored and
  the label set must be the training classes.

Temperature: ``raw`` (default) multiplies the cosines by a learnable scalar initialised at
ln(1/0.07) = 2.66, as the OpenAD release does; ``exp`` multiplies by exp of it (the paper's
1/tau, CLIP-style, 14.3 at start). Our CPU probe (a short toy-data run) scored 0.55 synonym mIoU
with ``raw`` and 0.40-0.46 with ``exp`` at equal closed-set score: the flatter start keeps
unseen phrases from being pushed hard towards the nearest seen label, so ``raw`` is the default.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import torch
from torch import nn
from torch.nn import functional as F

from openad_gym.affordance.backbones import BACKBONES, build_backbone
from openad_gym.affordance.text import TEXT_ENCODERS, check_prompts
from openad_gym.vocabulary import NUM_CLASSES

HEADS: tuple[str, ...] = ("openad", "zslpc", "linear")
TEMPERATURES: tuple[str, ...] = ("raw", "exp")
TEXT_DIMS: dict[str, int] = {"minilm": 384, "mpnet": 768, "clip": 512, "bert": 768}


@dataclass
class ModelConfig:
    """Everything needed to rebuild a model (stored in every checkpoint)."""

    backbone: str = "fast"
    text_encoder: str = "minilm"
    text_dim: int = 384
    head: str = "openad"
    temperature: str = "raw"
    num_classes: int = NUM_CLASSES
    npoints: int = 2048
    prompts: tuple[str, ...] = ("{}",)
    """Label templates: every label is read through each and the unit embeddings averaged."""

    def __post_init__(self) -> None:
        self.prompts = check_prompts(self.prompts)
        if self.backbone not in BACKBONES:
            raise ValueError(f"unknown backbone {self.backbone!r}; choose one of {', '.join(BACKBONES)}")
        if self.text_encoder not in TEXT_ENCODERS:
            raise ValueError(f"unknown text encoder {self.text_encoder!r}; choose one of {', '.join(TEXT_ENCODERS)}")
        if self.head not in HEADS:
            raise ValueError(f"unknown head {self.head!r}; choose one of {', '.join(HEADS)}")
        if self.temperature not in TEMPERATURES:
            raise ValueError(f"unknown temperature mode {self.temperature!r}; use raw or exp")
        if self.text_dim <= 0 or self.npoints < 16:
            raise ValueError(f"bad text_dim {self.text_dim} or npoints {self.npoints}")

    def to_dict(self) -> dict:
        return asdict(self)


class OpenADModel(nn.Module):
    """Backbone + head; ``forward(xyz (B, N, 3), text (m, D)) -> logits (B, m, N)``."""

    def __init__(self, cfg: ModelConfig) -> None:
        super().__init__()
        self.cfg = cfg
        self.backbone = build_backbone(cfg.backbone, cfg.npoints)
        c = self.backbone.out_channels
        if cfg.head == "linear":
            self.classifier = nn.Conv1d(c, cfg.num_classes, 1)
        else:
            self.project = nn.Sequential(nn.Conv1d(c, cfg.text_dim, 1), nn.BatchNorm1d(cfg.text_dim))
            if cfg.head == "openad":
                self.logit_scale = nn.Parameter(torch.tensor(math.log(1.0 / 0.07)))

    def point_embeddings(self, xyz: torch.Tensor) -> torch.Tensor:
        """(B, D, N) point features in the text space (not normalised)."""
        if self.cfg.head == "linear":
            raise ValueError("the linear head has no text-space point embeddings")
        return self.project(self.backbone(xyz))

    def scale(self) -> torch.Tensor:
        """The multiplier applied to the cosine similarities."""
        if self.cfg.temperature == "exp":
            return self.logit_scale.exp()
        return self.logit_scale

    def forward(self, xyz: torch.Tensor, text: torch.Tensor | None = None) -> torch.Tensor:
        return self.head_logits(self.backbone(xyz), text)

    def head_logits(self, feats: torch.Tensor, text: torch.Tensor | None = None) -> torch.Tensor:
        """Logits (B, m, N) from backbone features ``feats`` (B, C, N): ``forward`` after the
        backbone (the detector runs the backbone once on a batch, then each cloud's own labels)."""
        if self.cfg.head == "linear":
            return self.classifier(feats)
        if text is None:
            raise ValueError(f"the {self.cfg.head} head needs label embeddings")
        if text.ndim != 2 or text.shape[1] != self.cfg.text_dim:
            raise ValueError(f"label embeddings must be (m, {self.cfg.text_dim}), got {tuple(text.shape)}")
        p = F.normalize(self.project(feats), dim=1)
        t = F.normalize(text.to(p.dtype), dim=1)
        cos = torch.einsum("bdn,md->bmn", p, t)
        if self.cfg.head == "openad":
            return cos * self.scale()
        return cos
