"""The grasp trigger's gate (envs/grasp_gate.py): a trigger counts only where perceived object
points lie between the open pads, so exploration cannot spend the Grasp task; and no state PPO's
initial policy reaches leaves the scripted planner (Grasp) or the toucher (Touch) unable to finish."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
import torch

import openad_gym  # noqa: F401
from openad_gym.agents.policies import make_policy
from openad_gym.envs.grasp_gate import TriggerGate
from openad_gym.envs.scripted import tip_action

torch.set_num_threads(1)


def tool_mat(yaw: float) -> np.ndarray:
    """A top-down tool frame at ``yaw``: x, y (closing axis) horizontal, z (tool axis) down."""
    c, s = np.cos(yaw), np.sin(yaw)
    x, y = np.array([c, s, 0.0]), np.array([-s, c, 0.0])
    return np.column_stack([x, y, np.cross(x, y)])


def test_gate_counts_the_points_between_the_pads_in_the_tool_frame():
    gate = TriggerGate(min_points=2, width_margin=0.0, height_margin=0.0)
    tcp = np.array([0.6, 0.1, 0.2])
    mat = tool_mat(np.pi / 2)  # closing axis along world -x
    between = tcp + np.array([[0.03, 0.0, 0.0], [-0.03, 0.005, 0.01]])  # 3 cm along the stroke, inside the pads
    beyond_stroke = tcp + np.array([[0.05, 0.0, 0.0]])  # outside 8.5 cm / 2
    beside_pads = tcp + np.array([[0.0, 0.02, 0.0]])  # past the 1.1 cm half width (tool x is world y here)
    below_pads = tcp + np.array([[0.0, 0.0, -0.02]])  # past the 1.75 cm half height
    cloud = np.concatenate([between, beyond_stroke, beside_pads, below_pads])
    assert gate.points_between_pads(cloud, tcp, mat, opening=0.085) == 2
    assert gate.open(cloud, tcp, mat, opening=0.085)
    assert gate.points_between_pads(cloud, tcp, mat, opening=0.05) == 0  # a narrower stroke misses them
    assert not gate.open(cloud[2:], tcp, mat, opening=0.085)
    assert gate.points_between_pads(cloud, tcp, tool_mat(0.0), opening=0.085) == 1  # turned 90 deg: only beside_pads
    assert TriggerGate(min_points=2, height_margin=0.005).points_between_pads(below_pads, tcp, mat, 0.085) == 1


@pytest.mark.parametrize("bad, match", [({"min_points": 0}, "min_points"), ({"width_margin": -0.001}, "width_margin"),
                                        ({"height_margin": -1.0}, "height_margin")])
def test_gate_refuses_bad_settings_by_name(bad, match):
    with pytest.raises(ValueError, match=match):
        TriggerGate(**bad)


def bottle_env():
    env = gym.make("OpenADGrasp-v0", perception="oracle", grasp_approach="top")  # a top-down tool over the cap
    env.reset(seed=3, options={"category": "Bottle", "goal": "grab", "object_pose": (0.6, 0.0, 0.0)})
    return env


def move_to(env, target: np.ndarray, max_moves: int = 120) -> None:
    base = env.unwrapped
    for _ in range(max_moves):
        a = tip_action(base, base.scene.tcp_pos, target, 0.0)
        env.step(np.array([*a[:3], 0.0, -1.0], dtype=np.float32))
        if np.linalg.norm(base.scene.tcp_pos - target) < 0.002:
            return
    raise AssertionError(f"the tool did not reach {target}")


def test_a_trigger_with_nothing_between_the_pads_is_a_plain_move():
    env = bottle_env()
    for _ in range(4):  # high above the bottle: the pads straddle nothing
        distance = env.unwrapped.tcp_distance()
        obs, r, term, trunc, info = env.step(np.array([0, 0, 0, 0, 1.0], dtype=np.float32))
        assert info["grasp_attempts"] == 0 and not term and not trunc
        assert r == pytest.approx(-distance, abs=0.002)  # no failed-grasp charge
        assert obs["gripper"][0] > 0.9
    env.close()


def test_failed_grasps_with_the_object_between_the_pads_cost_and_are_spent_after_three():
    env = bottle_env()
    base = env.unwrapped
    pos, mat = base.object_pose()
    cloud = pos + base.view.points @ mat.T  # the perceived cloud, world frame
    top = cloud[np.argmax(cloud[:, 2])]
    # the tool centre 1.9 cm above the perceived top: the top lies within the gate's margin, but the
    # pads (1.75 cm half height) close over it
    over_cap = top + np.array([0.0, 0.0, 0.019])
    for k in range(4):
        move_to(env, over_cap)
        assert base._trigger_open()
        distance = base.tcp_distance()
        obs, r, term, trunc, info = env.step(np.array([0, 0, 0, 0, 1.0], dtype=np.float32))
        assert not info["is_success"] and not term and not trunc
        assert info["grasp_attempts"] == min(k + 1, 3)
        assert obs["gripper"][0] > 0.9  # opened again
        if k < 3:
            assert r == pytest.approx(-distance - 0.5, abs=0.01)
        else:  # spent: a plain move step that pays minus the distance
            assert -0.5 < r < 0.0
    env.close()


def random_then(env_id: str, teacher: str | None, seeds: range, random_steps: int) -> tuple[int, int]:
    """Successes of ``teacher`` over ``seeds`` in the default env (oracle masks: the gate reads the
    same perceived cloud either way), taking over after ``random_steps`` of PPO's initial policy (a
    Gaussian with std 1, clipped to the action box); and the grasp attempts those random steps
    spent in all (``teacher=None``: the random steps only)."""
    env = gym.make(env_id, perception="oracle")
    policy = None if teacher is None else make_policy(teacher, env, env_id)
    rng = np.random.default_rng(0)
    wins = spent = 0
    for seed in seeds:
        obs, info = env.reset(seed=seed)
        done = False
        for _ in range(random_steps):
            a = np.clip(rng.normal(0.0, 1.0, env.action_space.shape), -1.0, 1.0).astype(np.float32)
            obs, _, term, trunc, info = env.step(a)
            done = term or trunc
            if done:
                break
        spent += info.get("grasp_attempts", 0)
        if policy is not None and not done:
            policy.reset(env, obs, info)
            while not done:
                obs, _, term, trunc, info = env.step(policy.act(obs))
                done = term or trunc
        wins += bool(info["is_success"])
    env.close()
    return wins, spent


def test_random_exploration_spends_almost_no_grasp_attempt():
    # 30 steps of PPO's initial policy in 20 default episodes: without the gate every episode's
    # three attempts went in the first 3-8 steps (60 in all)
    _, spent = random_then("OpenADGrasp-v0", None, range(3000, 3020), random_steps=30)
    assert spent <= 2


@pytest.mark.parametrize("env_id, teacher, seeds", [
    pytest.param("OpenADGrasp-v0", "scripted", range(3000, 3008), marks=pytest.mark.slow),
    ("OpenADTouch-v0", "ground-truth", range(3000, 3012))])
def test_the_teacher_still_finishes_after_random_exploration(env_id, teacher, seeds):
    fresh, _ = random_then(env_id, teacher, seeds, random_steps=0)
    after, _ = random_then(env_id, teacher, seeds, random_steps=30)
    assert fresh >= len(seeds) // 2  # the teacher does the task here at all
    assert after >= 0.8 * fresh, (after, fresh)


@pytest.mark.slow
@pytest.mark.parametrize("env_id, teacher", [("OpenADGrasp-v0", "scripted"), ("OpenADTouch-v0", "ground-truth")])
def test_the_teacher_still_finishes_after_random_exploration_50_episodes(env_id, teacher):
    seeds = range(3000, 3050)
    fresh, _ = random_then(env_id, teacher, seeds, random_steps=0)
    after, _ = random_then(env_id, teacher, seeds, random_steps=30)
    print(f"{env_id} {teacher}: {fresh}/50 from the start, {after}/50 after 30 random steps")  # -s shows it
    assert after >= 0.8 * fresh, (after, fresh)
