"""Top-down grasp and touch planning on synthetic scored clouds."""

import numpy as np

from openad_gym.agents.grasp_planner import evaluate_grasp, plan_grasp, plan_touch
from openad_gym.transforms import closing_axis


def box_cloud(half=(0.015, 0.05, 0.04), centre=(0.0, 0.0, 0.04), n=3000, seed=0):
    """Points and outward normals on the surface of a box standing on z = 0."""
    rng = np.random.default_rng(seed)
    h, c = np.array(half), np.array(centre)
    pts, nrm = [], []
    for _ in range(n):
        axis, sign = rng.integers(3), rng.choice([-1.0, 1.0])
        p = rng.uniform(-h, h)
        p[axis] = sign * h[axis]
        nv = np.zeros(3)
        nv[axis] = sign
        pts.append(p + c)
        nrm.append(nv)
    return np.array(pts), np.array(nrm)


def test_closing_axis_turns_with_yaw():
    np.testing.assert_allclose(closing_axis(0.0), [0, 1, 0], atol=1e-12)
    np.testing.assert_allclose(closing_axis(np.pi / 2), [-1, 0, 0], atol=1e-12)


def test_grasp_goes_across_the_narrow_side_of_the_region():
    pts, _ = box_cloud()
    scores = (pts[:, 2] > 0.05).astype(float)  # the top 3 cm are the goal region
    plan = plan_grasp(pts, scores, table_z=0.0, yaws=np.array([0.0, np.pi / 2]))
    assert plan.feasible and plan.region_score == 1.0
    assert abs(abs(plan.yaw) - np.pi / 2) < 1e-9       # 3 cm across x, not 10 cm across y
    assert 0.025 < plan.width < 0.032
    assert 0.05 < plan.centre[2] < 0.08                 # pads on the region, above the table
    assert abs(plan.centre[0]) < 0.005                  # centred on the part


def test_a_retry_plans_away_from_the_grasps_already_tried():
    pts, _ = box_cloud()
    scores = (pts[:, 2] > 0.05).astype(float)
    first = plan_grasp(pts, scores, table_z=0.0, yaws=np.array([0.0, np.pi / 2]))
    second = plan_grasp(pts, scores, table_z=0.0, yaws=np.array([0.0, np.pi / 2]), exclude=[first.centre],
                        exclusion=0.02)
    assert second.feasible and second.region_score == 1.0
    assert np.linalg.norm(second.centre[:2] - first.centre[:2]) > 0.01  # another place on the part


def test_too_wide_or_blocked_grasps_are_infeasible():
    pts, _ = box_cloud(half=(0.06, 0.06, 0.04))           # 12 cm: wider than the 8.5 cm stroke
    scores = np.ones(len(pts))
    plan = evaluate_grasp(pts, scores, np.array([0.0, 0.0, 0.07]), 0.0, table_z=0.0)
    assert not plan.feasible
    # a grasp whose pads would go below the table is refused
    small, _ = box_cloud(half=(0.01, 0.01, 0.005), centre=(0, 0, 0.005))
    low = evaluate_grasp(small, np.ones(len(small)), np.array([0.0, 0.0, 0.005]), 0.0, table_z=0.0)
    assert not low.feasible


def test_touch_picks_a_region_point_with_a_clear_way_in():
    pts, nrm = box_cloud()
    scores = (nrm[:, 0] > 0.5).astype(float)  # the +x side face is the region
    p, n = plan_touch(pts, scores, nrm)
    assert scores[np.argmin(np.linalg.norm(pts - p, axis=1))] == 1.0
    np.testing.assert_allclose(n, [1, 0, 0])
