"""The mink IK controller: static reach, tracking with physics, clipping, bad input, QP failure."""

import mujoco
import numpy as np
import pytest

from openad_gym.control.ik import ClipInfo, IKConfig, IKController, quat_angle, top_down_quat
from openad_gym.control.robot import HOME_Q, JOINT_LIMITS, compile_spec, robot_spec
from openad_gym.envs.scene import Scene

SHOULDER = np.array([0.0, 0.0, 0.36])  # joint 2 axis above the base
WRIST_OFFSET = 0.271  # tcp -> wrist centre along the tool axis (0.145 + 0.045 + 0.081)


@pytest.fixture(scope="module")
def scene():
    return Scene()


def reachable_targets(n, rng):
    """Top-down tool poses over the table whose wrist centre is within 0.78 m of the shoulder (reach 0.82)."""
    out = []
    while len(out) < n:
        pos = rng.uniform([0.35, -0.4, 0.02], [0.85, 0.4, 0.45])
        if np.linalg.norm(pos + [0, 0, WRIST_OFFSET] - SHOULDER) <= 0.78:
            out.append((pos, rng.uniform(-np.pi / 2, np.pi / 2)))
    return out


def test_static_ik_reaches_random_targets(scene):
    ik = scene.make_controller()
    results = [ik.solve(p, yaw=y, q0=HOME_Q, max_iterations=50) for p, y in reachable_targets(100, np.random.default_rng(0))]
    reached = [r for r in results if r.converged]
    assert len(reached) >= 95, [(r.position_error, r.orientation_error) for r in results if not r.converged]
    for r in reached:
        assert r.iterations <= 50 and r.position_error <= 2e-3 and r.orientation_error <= 0.02
        assert np.all(np.abs(r.q) <= JOINT_LIMITS + 1e-9)
    # The reported errors agree with an independent forward-kinematics check.
    p, y = reachable_targets(1, np.random.default_rng(1))[0]
    r = ik.solve(p, yaw=y, q0=HOME_Q)
    pos, quat = ik.tcp_pose(r.q)
    assert np.linalg.norm(pos - p) <= 2e-3 and quat_angle(quat, top_down_quat(y)) <= 0.02


def test_compute_converges_to_a_held_target_kinematically(scene):
    ik = scene.make_controller()
    ik.reset(HOME_Q)
    ik.set_target([0.65, 0.12, 0.18], yaw=0.4)
    for _ in range(60):
        ik.compute(None)
    pos_err, rot_err = ik.errors()
    assert pos_err < 1e-3 and rot_err < 0.01 and ik.n_failures == 0


def test_circle_tracked_at_20hz_with_physics():
    scene = Scene()
    ik = scene.make_controller()
    centre, radius, period = np.array([0.6, 0.0, 0.2]), 0.05, 100  # 10 cm circle in 5 s
    ik.set_target(centre + [radius, 0, 0], yaw=0.0)
    for _ in range(30):
        scene.step(ik.compute(scene.data))
    errors = []
    for k in range(period):
        theta = 2 * np.pi * (k + 1) / period
        target = centre + radius * np.array([np.cos(theta), np.sin(theta), 0.0])
        ik.set_target(target, yaw=0.0)
        scene.step(ik.compute(scene.data))
        errors.append(np.linalg.norm(scene.tcp_pos - target))
    assert max(errors) <= 5e-3, max(errors)
    assert ik.n_failures == 0


def test_targets_outside_workspace_are_clipped_and_reported(scene):
    ik = scene.make_controller()
    info = ik.set_target([2.0, 0.0, -0.5], yaw=0.0)
    assert isinstance(info, ClipInfo) and info.clipped
    np.testing.assert_array_equal(info.axes, [True, False, True])
    np.testing.assert_allclose(info.applied, [ik.config.workspace_hi[0], 0.0, ik.config.workspace_lo[2]])
    np.testing.assert_allclose(ik.target_pos, info.applied)
    inside = ik.set_target([0.6, 0.0, 0.2])
    assert not inside.clipped and not inside.axes.any()


@pytest.mark.parametrize("bad", [[np.nan, 0, 0.2], [0.6, np.inf, 0.2]])
def test_non_finite_target_is_refused_and_arm_holds(bad):
    scene = Scene()
    ik = scene.make_controller()
    ik.set_target([0.6, 0.0, 0.25], yaw=0.0)
    before = ik.target_pos.copy()
    with pytest.raises(ValueError, match="non-finite"):
        ik.set_target(bad)
    with pytest.raises(ValueError, match="yaw"):
        ik.set_target([0.6, 0, 0.2], yaw=float("nan"))
    np.testing.assert_array_equal(ik.target_pos, before)
    ik.reset(scene.arm_q)  # hold where the arm is
    q_hold = ik.q
    for _ in range(10):
        scene.step(ik.compute(scene.data))
    np.testing.assert_allclose(scene.arm_q, q_hold, atol=2e-3)


def test_bad_shapes_are_errors(scene):
    ik = scene.make_controller()
    with pytest.raises(ValueError, match="3 entries"):
        ik.set_target([0.1, 0.2])
    with pytest.raises(ValueError, match="quat"):
        ik.set_target([0.6, 0, 0.2], quat=[0, 0, 0, 0])
    with pytest.raises(ValueError, match="7 finite"):
        ik.reset(np.zeros(6))
    with pytest.raises(ValueError, match="nq=9"):
        IKController(compile_spec(robot_spec(finger_joints=True)))
    with pytest.raises(ValueError, match="workspace_lo"):
        IKConfig(workspace_lo=(1, 0, 0), workspace_hi=(0, 1, 1))


def test_infeasible_qp_keeps_last_safe_target_without_raising(scene):
    # A commanded state past joint 2's limit with almost no speed allowed cannot be brought back
    # inside the limits in one step: daqp finds no solution.
    ik = scene.make_controller(IKConfig(velocity_scale=1e-3))
    q = HOME_Q.copy()
    q[1] = JOINT_LIMITS[1] + 0.05
    ik.configuration.update(q)
    ik.set_target([0.6, 0.0, 0.2])
    out = ik.compute(None)
    assert ik.last_failed and ik.n_failures == 1
    assert np.all(np.isfinite(out)) and np.all(np.abs(out) <= JOINT_LIMITS + 1e-12)
    np.testing.assert_allclose(out[[0, 2, 3, 4, 5, 6]], q[[0, 2, 3, 4, 5, 6]])


def _min_pad_table_gap(model, data):
    gaps = []
    for pad in ("left_pad", "right_pad"):
        g = model.geom(pad).id
        top = data.geom_xpos[g][2] - model.geom_size[g][2]  # tool points down: the pad's lowest face
        gaps.append(top)
    return min(gaps)


@pytest.mark.parametrize("avoid", [True, False])
def test_collision_avoidance_keeps_the_pads_off_the_table(scene, avoid):
    ik = scene.make_controller(IKConfig(collision_avoidance=avoid))
    ik.set_target([0.6, 0.0, 0.0], yaw=0.0)  # the tool centre on the tabletop: pads would sink 17.5 mm
    for _ in range(80):
        ik.compute(None)
    data = mujoco.MjData(ik.model)
    data.qpos[:] = ik.q
    mujoco.mj_kinematics(ik.model, data)
    lowest = _min_pad_table_gap(ik.model, data)
    if avoid:
        assert lowest >= ik.config.min_distance - 1.5e-3 and ik.n_failures == 0
    else:
        assert lowest < -0.01


def test_direct_daqp_qp_is_mink_solve_ik_bit_for_bit():
    # compute() builds mink's QP in place and calls daqp directly: the velocity must be the one
    # mink.solve_ik(..., "daqp") gives, exactly, with the tabletop collision rows active or not.
    import mink

    scene = Scene()
    ik = scene.make_controller()
    assert ik._direct is not None
    rng = np.random.default_rng(3)
    compared = 0
    for k in range(120):
        if k % 40 == 0:
            ik.set_target(rng.uniform([0.4, -0.3, 0.0], [0.8, 0.3, 0.4]), yaw=float(rng.uniform(-1.5, 1.5)))
        for direct, limits, dt in ((ik._direct, ik.limits, 0.05), (ik._direct_static, ik._static_limits, 1.0)):
            try:
                ref = mink.solve_ik(ik.configuration, ik.tasks, dt, "daqp", damping=ik.config.damping, limits=limits)
            except mink.NoSolutionFound:
                ref = None
            try:
                got = direct.solve(dt)
            except mink.NoSolutionFound:
                got = None
            assert (ref is None) == (got is None), k
            if ref is not None:
                np.testing.assert_array_equal(got, ref, err_msg=f"step {k}")
                compared += 1
        scene.step(ik.compute(scene.data))
    assert compared >= 200


def test_other_solver_names_go_through_mink():
    pytest.importorskip("qpsolvers")
    import qpsolvers

    if "quadprog" not in qpsolvers.available_solvers and "osqp" not in qpsolvers.available_solvers:
        pytest.skip("no second QP solver installed")
    solver = "quadprog" if "quadprog" in qpsolvers.available_solvers else "osqp"
    ik = Scene().make_controller(IKConfig(solver=solver))
    assert ik._direct is None
    ik.set_target([0.6, 0.1, 0.2], yaw=0.2)
    assert np.all(np.isfinite(ik.compute(None)))
