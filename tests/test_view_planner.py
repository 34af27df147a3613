"""plan_on_view: the one grasp planner of the env's proposal and the scripted policies."""

import numpy as np
import pytest

from openad_gym.control.view_planner import (PLAN_YAWS, RETRY_EXCLUSION, SIDE_RETRY_STEP, ScoredView, TriedGrasps,
                                             plan_on_view)


def cylinder(radius=0.02, height=0.15, n=4000, seed=0, front_only=True):
    """A standing cylinder's surface (world, on z = 0 at x = 0.6), the camera's half (x < 0.6) by default."""
    rng = np.random.default_rng(seed)
    a = rng.uniform(np.pi / 2, 3 * np.pi / 2, n) if front_only else rng.uniform(0, 2 * np.pi, n)
    z = rng.uniform(0, height, n)
    return np.column_stack([0.6 + radius * np.cos(a), radius * np.sin(a), z])


def view_of(points, scores):
    return ScoredView(points, scores, np.array([0.6, 0.0, 0.075]), np.array([0.0, 0.0, 0.5]), 0.0, np.zeros(2))


def test_tried_grasps_are_kept_apart_by_one_radius():
    tried = TriedGrasps()
    assert not tried.near(np.zeros(3)) and len(tried) == 0
    tried.add(np.zeros(3))
    assert tried.near(np.array([RETRY_EXCLUSION * 0.9, 0.0, 0.0]))
    assert not tried.near(np.array([RETRY_EXCLUSION * 1.1, 0.0, 0.0]))
    tried.clear()
    assert len(tried) == 0


def test_the_mirrored_back_is_planned_on_and_a_retry_keeps_away_from_the_tried_grasp():
    pts = cylinder()
    scores = (pts[:, 2] > 0.12).astype(float)  # the top 3 cm: a cap
    first = plan_on_view(view_of(pts, scores), 0.0, TriedGrasps())
    assert first.top is first.chosen and first.side is None and first.chosen.feasible
    assert len(first.cloud) == 2 * len(pts) and first.cloud[:, 0].max() > 0.615  # the back, mirrored
    tried = TriedGrasps()
    tried.add(first.chosen.centre)
    again = plan_on_view(view_of(pts, scores), 0.0, tried)
    gap = np.linalg.norm(again.chosen.centre[:2] - first.chosen.centre[:2])
    assert not again.chosen.feasible or gap >= RETRY_EXCLUSION


def test_without_a_yaw_rate_the_top_down_plan_keeps_the_tool_yaw():
    pts = cylinder()
    scores = (pts[:, 2] > 0.12).astype(float)
    fixed = plan_on_view(view_of(pts, scores), 0.3, TriedGrasps(), turn=False)
    assert fixed.chosen.yaw == pytest.approx(0.3)
    turned = plan_on_view(view_of(pts, scores), 0.3, TriedGrasps())
    steps = (turned.chosen.yaw - 0.3) / (np.pi / PLAN_YAWS)
    assert steps == pytest.approx(round(steps), abs=1e-9)  # one of the PLAN_YAWS yaws over half a turn


def test_a_body_is_taken_from_the_side_and_a_retry_at_the_same_place_goes_down_then_up():
    pts = cylinder(radius=0.025, front_only=True)
    scores = ((pts[:, 2] > 0.03) & (pts[:, 2] < 0.12)).astype(float)  # the body
    view = view_of(pts, scores)
    first = plan_on_view(view, 0.0, TriedGrasps(), approach="side")
    assert first.top is None and first.chosen is first.side and first.chosen.side
    tried = TriedGrasps()
    tried.add(first.chosen.centre)
    once = plan_on_view(view, 0.0, tried, approach="side").chosen
    assert once.centre[2] == pytest.approx(first.chosen.centre[2] - SIDE_RETRY_STEP)
    tried.add(once.centre + np.array([0.0, 0.0, 0.5]))  # far away: the count alone sets the direction
    twice = plan_on_view(view, 0.0, tried, approach="side").chosen
    assert twice.centre[2] == pytest.approx(first.chosen.centre[2] + SIDE_RETRY_STEP)
    auto = plan_on_view(view, 0.0, TriedGrasps(), approach="auto")
    assert auto.top is not None and auto.side is not None
    assert auto.chosen is auto.side  # a tall, round region where the side grasp meets more of it
