"""Features extractors for the observation modes SB3's default ``CombinedExtractor`` handles poorly.

``state`` and ``depth`` work with SB3's own ``CombinedExtractor`` (flattened vectors; ``NatureCNN``
on the uint8 ``depth`` and ``affordance_mask`` images). For ``pointcloud``, flattening 2048 x 3
coordinates throws the structure away, so :class:`PointCloudExtractor` runs a small shared
per-point MLP on (x, y, z, score) and max-pools it (a PointNet without transforms), and
concatenates the flattened ``state`` entries.
"""

from __future__ import annotations

import torch
from gymnasium import spaces
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
from torch import nn

POINT_KEYS = ("points", "point_scores")


class PointCloudExtractor(BaseFeaturesExtractor):
    """PointNet-style features of ``points`` + ``point_scores``, plus the other entries flattened."""

    def __init__(self, observation_space: spaces.Dict, point_features: int = 128, hidden: int = 64):
        if not all(k in observation_space.spaces for k in POINT_KEYS):
            raise ValueError(f"PointCloudExtractor needs the observation keys {POINT_KEYS}; "
                             f"got {sorted(observation_space.spaces)}")
        self.other_keys = sorted(k for k in observation_space.spaces if k not in POINT_KEYS)
        other = sum(int(torch.tensor(observation_space.spaces[k].shape).prod()) for k in self.other_keys)
        super().__init__(observation_space, features_dim=point_features + other)
        self.point_mlp = nn.Sequential(
            nn.Linear(4, hidden), nn.ReLU(), nn.Linear(hidden, point_features), nn.ReLU(),
        )

    def forward(self, obs: dict[str, torch.Tensor]) -> torch.Tensor:
        pts = torch.cat([obs["points"], obs["point_scores"].unsqueeze(-1)], dim=-1)  # (B, N, 4)
        pooled = self.point_mlp(pts).max(dim=1).values
        rest = [obs[k].flatten(start_dim=1) for k in self.other_keys]
        return torch.cat([pooled, *rest], dim=1)


def normalized_keys(space: spaces.Space) -> list[str] | None:
    """The Dict keys ``VecNormalize`` should scale: float vectors, not images or point clouds."""
    if not isinstance(space, spaces.Dict):
        return None
    return [k for k, s in space.spaces.items()
            if isinstance(s, spaces.Box) and s.dtype != "uint8" and k not in POINT_KEYS]


def default_policy_kwargs(space: spaces.Space, policy_kwargs: dict | None) -> dict:
    """``policy_kwargs`` with the point-cloud extractor filled in when the obs carries a cloud."""
    kwargs = dict(policy_kwargs or {})
    if isinstance(space, spaces.Dict) and all(k in space.spaces for k in POINT_KEYS):
        kwargs.setdefault("features_extractor_class", PointCloudExtractor)
    return kwargs
