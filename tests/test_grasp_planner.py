"""Top-down grasp and touch planning on synthetic scored clouds."""

import numpy as np

from openad_gym.control.grasp_planner import evaluate_grasp, grasp_reach, plan_grasp, plan_touch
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
    assert 0.05 < plan.centre[2] < 0.08 + 0.007         # pads on the region, above the table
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


def cylinder_cloud(radius=0.03, height=0.15, centre=(0.6, 0.05), n=4000, seed=0, arc=np.pi):
    """Points on a vertical cylinder's wall; only an ``arc`` of it (a camera's view) when < 2 pi."""
    rng = np.random.default_rng(seed)
    phi = rng.uniform(-arc / 2, arc / 2, n) + np.pi  # the side facing -x (toward a robot at the origin)
    z = rng.uniform(0.0, height, n)
    return np.column_stack([centre[0] + radius * np.cos(phi), centre[1] + radius * np.sin(phi), z])


def test_fit_circle_finds_a_bodys_axis_from_the_seen_half():
    from openad_gym.control.grasp_planner import fit_circle

    pts = cylinder_cloud(radius=0.035, centre=(0.62, -0.04))
    centre, r = fit_circle(pts[:, :2])
    np.testing.assert_allclose(centre, [0.62, -0.04], atol=1e-6)
    assert abs(r - 0.035) < 1e-6
    assert fit_circle(np.array([[0.0, 0.0], [0.01, 0.0], [0.02, 0.0], [0.03, 0.0], [0.04, 0.0], [0.05, 0.0]])) is None


def test_side_grasp_straddles_a_body_at_its_axis_from_an_angle():
    from openad_gym.control.grasp_planner import SIDE_MIN_HEIGHT, plan_side_grasp

    pts = cylinder_cloud(radius=0.03, height=0.15, centre=(0.6, 0.05))
    scores = np.where(pts[:, 2] < 0.12, 1.0, 0.0)  # the body, not the shoulder
    plan = plan_side_grasp(pts, scores, table_z=0.0, base_xy=np.zeros(2))
    assert plan.feasible and plan.side and plan.region_score == 1.0
    np.testing.assert_allclose(plan.centre[:2], [0.6, 0.05], atol=2e-3)  # the tool centre on the body's axis
    assert SIDE_MIN_HEIGHT <= plan.centre[2] <= 0.12
    assert abs(plan.width - 0.06) < 0.005
    radial = np.arctan2(0.05, 0.6)
    assert np.isclose(abs(plan.yaw - radial), np.pi / 4, atol=0.02)  # 45 degrees off the line from the base


def test_side_grasp_of_a_body_wider_than_the_stroke_is_infeasible():
    from openad_gym.control.grasp_planner import evaluate_side_grasp, plan_side_grasp

    wide = cylinder_cloud(radius=0.06, height=0.08)
    assert not plan_side_grasp(wide, np.ones(len(wide)), 0.0, np.zeros(2)).feasible  # a bowl's 12 cm body
    pts = cylinder_cloud(radius=0.03, height=0.15, centre=(0.6, 0.0))
    handle = np.column_stack([np.full(60, 0.545), np.linspace(-0.01, 0.01, 60), np.full(60, 0.07)])
    cloud = np.concatenate([pts, handle])  # something sticking out toward the palm at grasp height
    scores = np.concatenate([np.ones(len(pts)), np.zeros(len(handle))])
    assert evaluate_side_grasp(pts, np.ones(len(pts)), 0.07, 0.0).feasible
    assert not evaluate_side_grasp(cloud, scores, 0.07, 0.0).feasible


def profile_cloud(radius_at, height=0.22, centre=(0.6, 0.05), n=8000, seed=0):
    """Points on a round body whose radius at height z is ``radius_at(z)`` (a vase's profile)."""
    rng = np.random.default_rng(seed)
    phi = rng.uniform(0, 2 * np.pi, n)
    z = rng.uniform(0.0, height, n)
    r = radius_at(z)
    return np.column_stack([centre[0] + r * np.cos(phi), centre[1] + r * np.sin(phi), z])


def vase_radius(z):
    """A 10 cm belly up to 15 cm, tapering to a 5 cm neck at 18 cm: only the neck fits the stroke."""
    return np.where(z < 0.15, 0.05, np.maximum(0.025, 0.05 - (z - 0.15) * 0.025 / 0.03))


def test_side_grasp_finds_the_narrow_neck_above_a_body_too_wide_for_the_stroke():
    from openad_gym.control.grasp_planner import plan_side_grasp

    pts = profile_cloud(vase_radius)
    plan = plan_side_grasp(pts, np.ones(len(pts)), table_z=0.0, base_xy=np.zeros(2))
    assert plan.feasible and plan.side
    assert plan.centre[2] > 0.16  # above the belly, where the body narrows
    assert plan.width < 0.085 - 0.01  # room to spare in the stroke
    np.testing.assert_allclose(plan.centre[:2], [0.6, 0.05], atol=3e-3)


def test_body_fits_only_where_some_reachable_slice_is_narrower_than_the_stroke():
    from openad_gym.control.grasp_planner import SIDE_MIN_HEIGHT, body_fits

    assert body_fits(profile_cloud(vase_radius), table_z=0.0)
    assert not body_fits(profile_cloud(lambda z: np.full_like(z, 0.05)), table_z=0.0)  # 10 cm all the way up
    low_waist = profile_cloud(lambda z: np.where(z < SIDE_MIN_HEIGHT - 0.02, 0.03, 0.05))
    assert not body_fits(low_waist, table_z=0.0)  # narrow only below where a horizontal tool can go
    assert body_fits(low_waist + [0.0, 0.0, 0.0], table_z=-0.03)  # the same body on a lower table


def test_side_clearance_is_the_widest_reach_of_what_the_tool_sweeps_past():
    from openad_gym.control.grasp_planner import SIDE_WRIST_DROP, side_clearance

    pts = profile_cloud(vase_radius)
    centre = np.array([0.6, 0.05, 0.18])
    assert abs(side_clearance(pts, centre) - 0.05) < 2e-3  # the belly's top (15 cm) is within the sweep
    assert side_clearance(pts, centre + [0.0, 0.0, 0.03]) < 0.045  # above it only the taper is
    high = centre + [0.0, 0.0, 0.22 - 0.18 + SIDE_WRIST_DROP]
    assert side_clearance(pts, high) == 0.0  # nothing at or below the sweep


def ring_cloud(radius=0.05, wall=0.004, height=0.10, n=6000, seed=0):
    """Points on a thin-walled open cylinder (a rim's container) standing on z = 0."""
    rng = np.random.default_rng(seed)
    a = rng.uniform(0, 2 * np.pi, n)
    r = np.where(rng.random(n) < 0.5, radius, radius - wall)
    z = rng.uniform(0, height, n)
    top = rng.random(n) < 0.1  # the rim's top face
    r[top] = rng.uniform(radius - wall, radius, top.sum())
    z[top] = height
    return np.column_stack([r * np.cos(a), r * np.sin(a), z])


def test_a_rim_is_pinched_across_its_wall_high_on_it():
    pts = ring_cloud()
    scores = (pts[:, 2] > 0.07).astype(float)  # the top 3 cm: the rim
    yaws = np.linspace(-np.pi / 2, np.pi / 2, 8, endpoint=False)
    plan = plan_grasp(pts, scores, table_z=0.0, yaws=yaws)
    assert plan.feasible and plan.region_score == 1.0
    assert plan.width < 0.01                                   # the wall between the pads, not a span
    radial = plan.centre[:2] / np.linalg.norm(plan.centre[:2])
    assert abs(closing_axis(plan.yaw)[:2] @ radial) > 0.9      # closing across the wall
    assert abs(plan.centre[2] - (0.10 + 0.006)) < 0.002        # the highest height: pads on the rim alone
    deep = plan_grasp(pts, scores, table_z=0.0, yaws=yaws, depths=(0.024,))
    assert abs(deep.centre[2] - (0.10 - 0.024)) < 0.002


def bowl_cloud(rim=0.08, base=0.045, height=0.06, wall=0.004, n=8000, seed=0):
    """Points on a flared bowl's sloped wall (radius ``base`` at z = 0 to ``rim`` at ``height``)."""
    rng = np.random.default_rng(seed)
    a = rng.uniform(0, 2 * np.pi, n)
    z = rng.uniform(0, height, n)
    r = base + (rim - base) * z / height - np.where(rng.random(n) < 0.5, 0.0, wall)
    return np.column_stack([r * np.cos(a), r * np.sin(a), z])


def test_a_flared_rim_is_pinched_from_above_its_top_so_both_pads_meet_the_rim_band():
    pts = bowl_cloud()
    scores = (pts[:, 2] > 0.06 - 0.012).astype(float)  # the rim band: the top 12 mm
    yaws = np.linspace(-np.pi / 2, np.pi / 2, 8, endpoint=False)
    # 6 mm below the top the pads reach 23.5 mm down the sloped wall: the inner pad meets the
    # inner face at its lower edge, below the band
    low = plan_grasp(pts, scores, table_z=0.0, yaws=yaws, depths=(0.006, 0.012, 0.024))
    assert low.region_score < 0.5
    plan = plan_grasp(pts, scores, table_z=0.0, yaws=yaws)
    assert plan.feasible and plan.region_score == 1.0
    assert abs(plan.centre[2] - (0.06 + 0.006)) < 0.002  # the tool centre above the top


def test_points_beyond_the_grasp_reach_never_change_a_grasp():
    # plan_grasp evaluates each candidate on the points within grasp_reach of it: the same plan as on
    # the whole cloud, at every height and yaw, feasible or not
    rng = np.random.default_rng(4)
    cloud = np.concatenate([rng.uniform([-0.04, -0.015, 0.0], [0.04, 0.015, 0.08], (600, 3)),  # a bar
                            rng.uniform([-0.2, -0.2, 0.0], [0.2, 0.2, 0.15], (600, 3))])  # clutter around it
    scores = rng.uniform(0, 1, len(cloud))
    compared = feasible = 0
    for _ in range(200):
        centre = np.array([*rng.uniform(-0.05, 0.05, 2), rng.uniform(0.03, 0.09)])
        yaw = float(rng.uniform(-np.pi, np.pi))
        near = np.linalg.norm(cloud[:, :2] - centre[:2], axis=1) <= grasp_reach()
        whole, cropped = evaluate_grasp(cloud, scores, centre, yaw, 0.0), evaluate_grasp(cloud[near], scores[near], centre, yaw, 0.0)
        assert (whole.feasible, whole.width, whole.region_score) == (cropped.feasible, cropped.width, cropped.region_score)
        np.testing.assert_array_equal(whole.centre, cropped.centre)
        compared += 1
        feasible += whole.feasible
    assert compared == 200 and feasible > 10  # both kinds of grasp were compared
    assert grasp_reach() < 0.07  # the crop leaves out most of a 40 cm scene
