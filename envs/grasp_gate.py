"""The grasp trigger's gate: a close is tried only where the open pads would meet the object.

Under the grasp primitive (``control_mode="pd_ee_delta_pos_yaw_grasp"``) the last action entry
> 0 closes, lifts and holds. Without a gate, PPO's initial policy (a Gaussian with std 1) fires
that trigger about half the time, so the episode's grasp attempts were spent in the first few
steps, far from the object, and no later grasp could ever be rewarded. The gate honours the
trigger only when perceived object points lie between the open pads: inside the stroke along the
closing axis (tool y), within the pads' width (tool x) and height (tool z). Elsewhere a trigger
is an ordinary move: no attempt is spent, nothing is charged.

The test reads the perceived cloud (what the policy sees), never the ground truth, and it is the
same whether the grasp is top-down or from the side: it works in the tool frame.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from openad_gym.control.grasp_planner import GripperGeometry


@dataclass(frozen=True)
class TriggerGate:
    """When a trigger is honoured: at least ``min_points`` perceived points between the open pads.

    ``width_margin`` and ``height_margin`` (m) widen the pads' box along tool x and z: the
    perceived cloud is sparse (2,048 points over the object, a few millimetres apart) and a thin
    rim's top is barely sampled, so its nearest perceived points can lie on the wall below it.
    Shipped Grasp clone, detector, the first 20 validation episodes from seed 1000: no gate 9,
    ``height_margin`` 5 mm 9, 15 mm 10, 30 mm 10 successes; 30 random steps in 20 episodes spent 60
    attempts without the gate and 2 with it at 15 or 30 mm."""

    min_points: int = 3
    width_margin: float = 0.005
    height_margin: float = 0.015
    geometry: GripperGeometry = GripperGeometry()

    def __post_init__(self) -> None:
        if self.min_points < 1:
            raise ValueError(f"TriggerGate.min_points must be >= 1, got {self.min_points}")
        for name in ("width_margin", "height_margin"):
            if not getattr(self, name) >= 0.0:
                raise ValueError(f"TriggerGate.{name} must be >= 0 m, got {getattr(self, name)}")

    def points_between_pads(self, points: np.ndarray, tcp_pos: np.ndarray, tcp_mat: np.ndarray,
                            opening: float) -> int:
        """How many of ``points`` (N, 3, world) lie between pads ``opening`` m apart at the tool pose."""
        g = self.geometry
        local = (np.asarray(points, dtype=float) - np.asarray(tcp_pos, dtype=float)) @ np.asarray(tcp_mat, dtype=float)
        inside = ((np.abs(local[:, 1]) < 0.5 * opening)
                  & (np.abs(local[:, 0]) < g.pad_half_width + self.width_margin)
                  & (np.abs(local[:, 2]) < g.pad_half_height + self.height_margin))
        return int(np.count_nonzero(inside))

    def open(self, points: np.ndarray, tcp_pos: np.ndarray, tcp_mat: np.ndarray, opening: float) -> bool:
        """Whether a trigger at this tool pose is honoured."""
        return self.points_between_pads(points, tcp_pos, tcp_mat, opening) >= self.min_points
