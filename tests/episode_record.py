"""Recorded episodes: a compact fingerprint of what an env returns for fixed seeds and actions.

    python tests/episode_record.py     # rewrite tests/data/recorded_episodes.json (only on purpose)

``tests/test_recorded_episodes.py`` replays the same seeds and actions and compares: a refactor
that is meant to keep behaviour must keep these. Per step it keeps each observation entry's sum,
absolute sum and first values, the reward and the flags, and the episode's draw.
"""

from __future__ import annotations

import json
from pathlib import Path

import gymnasium as gym
import numpy as np
import torch

import openad_gym  # noqa: F401

RECORD = Path(__file__).parent / "data" / "recorded_episodes.json"
STEPS = 25
CASES: tuple[tuple[str, dict, int], ...] = (
    ("OpenADTouch-v0", {"perception": "oracle", "obs_mode": "state"}, 0),
    ("OpenADTouch-v0", {"perception": "oracle", "obs_mode": "state"}, 7),
    ("OpenADTouch-v0", {"perception": "detector", "obs_mode": "pointcloud", "num_points": 512}, 3),
    ("OpenADTouch-v0", {"perception": "detector", "obs_mode": "depth", "goal_set": "synonyms"}, 11),
    ("OpenADGrasp-v0", {"perception": "oracle", "obs_mode": "state",
                        "control_mode": "pd_ee_delta_pos_yaw_grasp"}, 2),
    ("OpenADGrasp-v0", {"perception": "detector", "obs_mode": "pointcloud", "num_points": 512,
                        "control_mode": "pd_ee_delta_pos_yaw"}, 5),
)


def fingerprint(obs: dict) -> dict:
    out = {}
    for key in sorted(obs):
        v = np.asarray(obs[key], dtype=np.float64).ravel()
        out[key] = [float(v.sum()), float(np.abs(v).sum()), [float(x) for x in v[:6]]]
    return out


def play(env_id: str, kwargs: dict, seed: int, steps: int = STEPS) -> dict:
    """Reset with ``seed``, take ``steps`` seeded random actions (primitive grasps now and then)."""
    torch.set_num_threads(1)
    env = gym.make(env_id, **kwargs)
    obs, info = env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    record = {"draw": [info["category"], info["goal"], info["affordance"]], "reset": fingerprint(obs), "steps": []}
    for _ in range(steps):
        action = rng.uniform(-1, 1, env.action_space.shape).astype(np.float32)
        if kwargs.get("control_mode") == "pd_ee_delta_pos_yaw_grasp":
            action[-1] = 1.0 if rng.random() < 0.1 else -1.0
        obs, reward, terminated, truncated, info = env.step(action)
        record["steps"].append({"obs": fingerprint(obs), "reward": float(reward), "terminated": bool(terminated),
                                "truncated": bool(truncated), "success": bool(info["is_success"])})
        if terminated or truncated:
            break
    env.close()
    return record


def main() -> None:
    records = [{"env_id": e, "kwargs": k, "seed": s, **play(e, k, s)} for e, k, s in CASES]
    RECORD.parent.mkdir(parents=True, exist_ok=True)
    RECORD.write_text(json.dumps(records, indent=1) + "\n")
    print(f"wrote {RECORD} ({len(records)} episodes)")


if __name__ == "__main__":
    main()
