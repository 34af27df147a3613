"""Differential inverse kinematics for the iiwa 14 with mink: tool-centre pose -> joint targets.

Each control step, :meth:`IKController.compute` runs a few mink ``solve_ik`` iterations (daqp)
with a ``FrameTask`` on the ``tcp`` site, a ``PostureTask`` pulling toward the home pose, and the
``ConfigurationLimit``, ``VelocityLimit`` and ``CollisionAvoidanceLimit`` (gripper and wrist vs
tabletop) constraints, and returns the integrated joint positions as servo targets. The controller
keeps its own commanded configuration and re-syncs it to the measured one when the arm lags far
behind (e.g. blocked by a contact). A QP without a solution never raises into the step loop: the
last safe target is kept and ``n_failures`` / ``last_failed`` report it.

The QP is mink's (``mink.build_ik``: the tasks' weighted residuals and the limits' inequalities,
stacked in the same order) but it is assembled in preallocated buffers and handed to
``daqp.solve`` directly (:class:`_DirectIK`), skipping qpsolvers' ``Problem`` / ``solve_problem``
wrappers and recomputing only the configuration-dependent rows of the joint and velocity limits:
the same matrices reach DAQP, so the solution is the one ``mink.solve_ik(..., "daqp")`` gives,
bit for bit (``tests/test_ik.py`` checks it). Any other solver name goes through ``mink.solve_ik``.
"""

from __future__ import annotations

from ctypes import c_int
from dataclasses import dataclass, field

import mink
import mujoco
import numpy as np

try:
    import daqp
except ImportError:  # pragma: no cover - daqp comes with the package's dependencies
    daqp = None

from openad_gym.control.robot import (
    ARM_JOINTS,
    GRIPPER_GEOMS,
    HOME_Q,
    JOINT_SPEED_LIMITS,
    TCP_SITE,
    arm_qpos_adr,
    name_ids,
)
from openad_gym.transforms import mat_to_quat, yaw_quat

# The tool points straight down (tool z = world -z, tool x = world -x) with its fingers closing along
# world y at yaw 0: the pose of the planar home configuration with joint 7 at 0.
TOP_DOWN_QUAT = np.array([0.0, 0.0, 1.0, 0.0])


def top_down_quat(yaw: float) -> np.ndarray:
    """Quaternion (w, x, y, z) of the tool pointing down, turned by ``yaw`` about the world z axis."""
    out = np.zeros(4)
    mujoco.mju_mulQuat(out, yaw_quat(yaw), TOP_DOWN_QUAT)
    return out


def side_quat(yaw: float) -> np.ndarray:
    """Quaternion (w, x, y, z) of the horizontal tool: fingers closing along world ``(-sin, cos, 0)``
    of ``yaw`` (as the top-down tool at that yaw), approach (tool z) along ``(cos, sin, 0)``, tool x
    pointing down. At yaw 0 the tool points away from the robot base along world +x."""
    c, s = np.cos(yaw), np.sin(yaw)
    mat = np.array([[0.0, -s, c], [0.0, c, s], [-1.0, 0.0, 0.0]])  # columns: tool x, y, z in the world
    return mat_to_quat(mat)


def tool_quat(yaw: float, side: bool = False) -> np.ndarray:
    """:func:`side_quat` when ``side``, else :func:`top_down_quat`."""
    return side_quat(yaw) if side else top_down_quat(yaw)


def quat_angle(q1: np.ndarray, q2: np.ndarray) -> float:
    """Angle (rad) of the rotation between two unit quaternions."""
    return float(2.0 * np.arccos(np.clip(abs(float(np.dot(q1, q2))), 0.0, 1.0)))


@dataclass
class IKConfig:
    """Settings of :class:`IKController` (SI units; workspace in world coordinates)."""

    dt: float = 0.05  # control period the joint velocity limits apply over
    iterations: int = 1  # solve_ik calls per compute(); 1 tracks as well as 2 at 20 Hz and costs half
    solver: str = "daqp"
    position_cost: float = 1.0
    orientation_cost: float = 0.5
    posture_cost: float = 1e-3
    lm_damping: float = 1e-4
    damping: float = 1e-6
    velocity_scale: float = 1.0  # fraction of the iiwa's rated joint speeds
    collision_avoidance: bool = True
    collision_geoms: tuple[str, ...] = GRIPPER_GEOMS + ("link7_col", "link6_col")
    obstacle_geoms: tuple[str, ...] = ("table_top",)
    min_distance: float = 0.001  # m, kept between the gripper and the tabletop (a knife blade is 1.6 mm thick)
    collision_gain: float = 0.5  # fraction of the remaining gap (beyond min_distance) one step may close
    detection_distance: float = 0.08  # m, pairs closer than this become constraints (> one step of tool travel)
    workspace_lo: tuple[float, float, float] = (0.25, -0.55, 0.0)
    workspace_hi: tuple[float, float, float] = (1.0, 0.55, 0.7)
    resync_tolerance: float = 0.15  # rad; commanded vs measured joint gap that triggers a re-sync
    posture: tuple[float, ...] = tuple(HOME_Q)

    def __post_init__(self) -> None:
        if self.dt <= 0:
            raise ValueError(f"IKConfig: dt must be > 0, got {self.dt}")
        if self.iterations < 1:
            raise ValueError(f"IKConfig: iterations must be >= 1, got {self.iterations}")
        if np.any(np.asarray(self.workspace_lo) >= np.asarray(self.workspace_hi)):
            raise ValueError(f"IKConfig: workspace_lo {self.workspace_lo} must be below workspace_hi {self.workspace_hi}")
        if not 0.0 < self.collision_gain <= 1.0:
            raise ValueError(f"IKConfig: collision_gain must be in (0, 1], got {self.collision_gain}")
        if len(self.posture) != 7:
            raise ValueError(f"IKConfig: posture must have 7 joint angles, got {len(self.posture)}")


@dataclass(frozen=True)
class ClipInfo:
    """What :meth:`IKController.set_target` did with a requested position."""

    requested: np.ndarray
    applied: np.ndarray
    clipped: bool
    axes: np.ndarray = field(default_factory=lambda: np.zeros(3, dtype=bool))  # which axes were clipped


@dataclass(frozen=True)
class IKResult:
    """Outcome of a static :meth:`IKController.solve`."""

    q: np.ndarray
    converged: bool
    iterations: int
    position_error: float
    orientation_error: float


class _DirectIK:
    """``mink.solve_ik(configuration, tasks, dt, "daqp", damping, limits=limits)`` without the wrappers.

    Builds exactly the arrays mink builds (``_compute_qp_objective``: stacked weighted residuals,
    ``H = W.T @ W`` plus the damping diagonal, ``c = -(e @ W)``; ``_compute_qp_inequalities``: each
    limit's ``G, h`` stacked in list order) and calls ``daqp.solve`` with the arguments qpsolvers'
    DAQP wrapper passes, so the velocity is identical. ``ConfigurationLimit`` (hinge/slide joints
    only) and ``VelocityLimit`` rows are constant, written once; only their ``h`` entries are
    recomputed each call, with mink's arithmetic. mink's ``check_limits`` call is skipped (with
    ``safety_break=False`` it only logs at debug level).
    """

    def __init__(self, configuration: mink.Configuration, tasks: list, limits: list, damping: float) -> None:
        self.configuration = configuration
        self.tasks = list(tasks)
        self.damping = float(damping)
        model = configuration.model
        nv = model.nv
        self._nv = nv
        self._limits = list(limits)
        # Limit blocks: ("conf", limit, row0), ("vel", limit, row0), ("gen", limit, row0, rows).
        blocks, rows = [], 0
        for limit in limits:
            if type(limit) is mink.ConfigurationLimit and _plain_joints(model) and len(limit._ball_qposadr) == 0:
                if limit.projection_matrix is None:
                    continue
                blocks.append(("conf", limit, rows, len(limit.indices)))
                rows += 2 * len(limit.indices)
            elif type(limit) is mink.VelocityLimit:
                if limit.projection_matrix is None:
                    continue
                blocks.append(("vel", limit, rows, len(limit.indices)))
                rows += 2 * len(limit.indices)
            else:
                con = limit.compute_qp_inequalities(configuration, 1.0)
                if con.inactive:
                    raise ValueError(f"{type(limit).__name__} may be inactive; use mink.solve_ik")
                blocks.append(("gen", limit, rows, con.G.shape[0]))
                rows += con.G.shape[0]
        self._blocks = blocks
        self._G = np.zeros((rows, nv))
        self._h = np.zeros(rows)
        for kind, limit, r0, n in blocks:
            if kind in ("conf", "vel"):
                self._G[r0:r0 + n] = limit.projection_matrix
                self._G[r0 + n:r0 + 2 * n] = -limit.projection_matrix
        self._blower = np.full(rows, -1e30)
        self._sense = np.zeros(rows, dtype=c_int)
        self._vel_dt: float | None = None

    def solve(self, dt: float) -> np.ndarray:
        """Velocity in tangent space (``delta_q / dt``); raises ``mink.NoSolutionFound``."""
        conf = self.configuration
        # Objective (mink.solve_ik._compute_qp_objective, same operations in the same order).
        jacobians, errors, mu_total = [], [], 0.0
        for task in self.tasks:
            residual = task.compute_qp_residual(conf)
            if residual is None:  # a task with a dense Hessian: mink's general path
                return mink.solve_ik(conf, self.tasks, dt, "daqp", damping=self.damping, limits=self._limits)
            weighted_jacobian, weighted_error, mu = residual
            jacobians.append(weighted_jacobian)
            errors.append(weighted_error)
            mu_total += mu
        W = np.vstack(jacobians)
        H = W.T @ W
        c = -(np.concatenate(errors) @ W)
        H.flat[:: self._nv + 1] += self.damping + mu_total
        # Inequalities (mink's limits' compute_qp_inequalities, stacked in list order).
        G, h = self._G, self._h
        q = conf.data.qpos
        for kind, limit, r0, n in self._blocks:
            if kind == "conf":
                idx = limit.indices
                h[r0:r0 + n] = limit.gain * (limit.upper - q)[idx]
                h[r0 + n:r0 + 2 * n] = limit.gain * (q - limit.lower)[idx]
            elif kind == "vel":
                if self._vel_dt != dt:
                    h[r0:r0 + n] = dt * limit.limit
                    h[r0 + n:r0 + 2 * n] = dt * limit.limit
            else:
                con = limit.compute_qp_inequalities(conf, dt)
                G[r0:r0 + n] = con.G
                h[r0:r0 + n] = con.h
        self._vel_dt = dt
        x, _, exitflag, _ = daqp.solve(H, c, G, h, self._blower, self._sense, primal_start=None)
        if exitflag <= 0:
            raise mink.NoSolutionFound("daqp")
        return x / dt


def _plain_joints(model: mujoco.MjModel) -> bool:
    """Only hinge and slide joints (qpos and qvel coincide, mj_differentiatePos is a difference)."""
    return bool(np.all((model.jnt_type == mujoco.mjtJoint.mjJNT_HINGE) | (model.jnt_type == mujoco.mjtJoint.mjJNT_SLIDE)))


class IKController:
    """mink differential IK on the arm-only kinematic model (seven dofs, see ``envs.scene.ik_spec``)."""

    def __init__(self, model: mujoco.MjModel, config: IKConfig | None = None) -> None:
        self.config = cfg = config or IKConfig()
        if model.nq != 7:
            raise ValueError(
                f"IKController needs the 7-dof arm model (nq=7, fingers welded), got nq={model.nq}; "
                "build it with openad_gym.envs.scene.ik_spec(...).compile()"
            )
        name_ids(model, mujoco.mjtObj.mjOBJ_JOINT, ARM_JOINTS)
        name_ids(model, mujoco.mjtObj.mjOBJ_SITE, (TCP_SITE,))
        self.model = model
        self.configuration = mink.Configuration(model)
        self.frame_task = mink.FrameTask(
            TCP_SITE, "site", position_cost=cfg.position_cost, orientation_cost=cfg.orientation_cost,
            lm_damping=cfg.lm_damping,
        )
        self.posture_task = mink.PostureTask(model, cost=cfg.posture_cost)
        self.posture_task.set_target(np.asarray(cfg.posture, dtype=float))
        self.tasks = [self.frame_task, self.posture_task]
        self.lower = model.jnt_range[:, 0].copy()
        self.upper = model.jnt_range[:, 1].copy()
        velocities = {name: cfg.velocity_scale * v for name, v in zip(ARM_JOINTS, JOINT_SPEED_LIMITS)}
        self.limits: list[mink.Limit] = [mink.ConfigurationLimit(model), mink.VelocityLimit(model, velocities)]
        if cfg.collision_avoidance:
            name_ids(model, mujoco.mjtObj.mjOBJ_GEOM, cfg.collision_geoms + cfg.obstacle_geoms)
            # mink bounds the step's normal displacement by gain * (d - d_min) / dt, so a 50 ms step
            # with gain 0.85 may close 17 gaps' worth and sinks into the table (measured: 4.6 mm);
            # scaling the gain by the iteration's dt makes it "close this fraction of the gap".
            self.limits.append(mink.CollisionAvoidanceLimit(
                model, geom_pairs=[(list(cfg.collision_geoms), list(cfg.obstacle_geoms))],
                gain=cfg.collision_gain * cfg.dt / cfg.iterations,
                minimum_distance_from_collisions=cfg.min_distance,
                collision_detection_distance=cfg.detection_distance,
            ))
        self._static_limits: list[mink.Limit] = [mink.ConfigurationLimit(model)]
        self._direct = self._direct_static = None
        if cfg.solver == "daqp" and daqp is not None:
            self._direct = _DirectIK(self.configuration, self.tasks, self.limits, cfg.damping)
            self._direct_static = _DirectIK(self.configuration, self.tasks, self._static_limits, cfg.damping)
        self.ws_lo = np.asarray(cfg.workspace_lo, dtype=float)
        self.ws_hi = np.asarray(cfg.workspace_hi, dtype=float)
        self.n_failures = 0
        self.last_failed = False
        self.n_resyncs = 0
        self._adr_model: mujoco.MjModel | None = None
        self._adr = np.arange(7)
        self.reset(np.asarray(cfg.posture, dtype=float))

    # State ---------------------------------------------------------------------------------------
    def reset(self, q: np.ndarray) -> None:
        """Start from joint angles ``q``; the target becomes the tool pose there (the arm holds)."""
        q = self._checked_q(q, "reset")
        self.configuration.update(np.clip(q, self.lower, self.upper))
        pose = self.configuration.get_transform_frame_to_world(TCP_SITE, "site")
        self.target_pos = pose.translation().copy()
        self.target_quat = pose.rotation().wxyz.copy()
        self.frame_task.set_target(pose)
        self.last_failed = False

    @property
    def q(self) -> np.ndarray:
        """The commanded joint configuration (the latest targets)."""
        return self.configuration.q.copy()

    def tcp_pose(self, q: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Tool-centre position and quaternion at ``q`` (the commanded q by default)."""
        if q is not None:
            saved = self.configuration.q.copy()
            self.configuration.update(self._checked_q(q, "tcp_pose"))
        pose = self.configuration.get_transform_frame_to_world(TCP_SITE, "site")
        out = pose.translation().copy(), pose.rotation().wxyz.copy()
        if q is not None:
            self.configuration.update(saved)
        return out

    # Targets -------------------------------------------------------------------------------------
    def set_target(self, pos: np.ndarray, yaw: float | None = None, quat: np.ndarray | None = None) -> ClipInfo:
        """Set the tool-centre target: position, and a top-down yaw or a full quaternion (w, x, y, z).

        With neither ``yaw`` nor ``quat`` the current target orientation is kept. Positions outside
        the workspace box are clipped to it (see the returned :class:`ClipInfo`). Non-finite values
        are a ValueError and leave the target unchanged, so the arm holds.
        """
        p = np.asarray(pos, dtype=float).ravel()
        if p.shape != (3,):
            raise ValueError(f"set_target: pos must have 3 entries, got shape {np.shape(pos)}")
        if not np.all(np.isfinite(p)):
            raise ValueError(f"set_target: non-finite position {p}; target unchanged, arm holds")
        if quat is not None:
            qt = np.asarray(quat, dtype=float).ravel()
            if qt.shape != (4,) or not np.all(np.isfinite(qt)) or np.linalg.norm(qt) < 1e-9:
                raise ValueError(f"set_target: quat must be 4 finite numbers, not all zero, got {quat}")
            qt = qt / np.linalg.norm(qt)
        elif yaw is not None:
            if not np.isfinite(yaw):
                raise ValueError(f"set_target: non-finite yaw {yaw}; target unchanged, arm holds")
            qt = top_down_quat(float(yaw))
        else:
            qt = self.target_quat
        applied = np.clip(p, self.ws_lo, self.ws_hi)
        axes = applied != p
        self.target_pos, self.target_quat = applied, qt
        self.frame_task.set_target(mink.SE3.from_rotation_and_translation(mink.SO3(wxyz=qt), applied))
        return ClipInfo(requested=p, applied=applied.copy(), clipped=bool(axes.any()), axes=axes)

    # Solving -------------------------------------------------------------------------------------
    def compute(self, data: mujoco.MjData | None = None) -> np.ndarray:
        """Joint position targets (7,) for this control step, from the measured state in ``data``.

        ``data`` may belong to any model built from the robot spec (the arm joints are found by
        name); ``None`` iterates from the commanded configuration alone.
        """
        cfg = self.config
        if data is not None:
            if data.model is not self._adr_model:
                self._adr = arm_qpos_adr(data.model)
                self._adr_model = data.model
            q_meas = data.qpos[self._adr]
            if np.all(np.isfinite(q_meas)) and np.max(np.abs(q_meas - self.configuration.q)) > cfg.resync_tolerance:
                self.configuration.update(np.clip(q_meas, self.lower, self.upper))
                self.n_resyncs += 1
        dt = cfg.dt / cfg.iterations
        self.last_failed = False
        for _ in range(cfg.iterations):
            safe = self.configuration.q
            try:
                vel = self._solve(self._direct, self.limits, dt)
            except mink.NoSolutionFound:
                vel = None
            if vel is None or not np.all(np.isfinite(vel)):
                self.configuration.update(safe)
                self.n_failures += 1
                self.last_failed = True
                break
            self.configuration.integrate_inplace(vel, dt)
        q = np.clip(self.configuration.q, self.lower, self.upper)
        return q

    def errors(self, q: np.ndarray | None = None) -> tuple[float, float]:
        """Position (m) and orientation (rad) error of the tool at ``q`` (commanded q by default) to the target."""
        pos, quat = self.tcp_pose(q)
        return float(np.linalg.norm(pos - self.target_pos)), quat_angle(quat, self.target_quat)

    def solve(self, pos: np.ndarray, yaw: float | None = None, quat: np.ndarray | None = None,
              q0: np.ndarray | None = None, max_iterations: int = 50, pos_tol: float = 2e-3,
              rot_tol: float = 0.02) -> IKResult:
        """Static IK: iterate from ``q0`` (commanded q by default) until the target pose is reached.

        Uses only the joint limits (no velocity or collision limits), so it answers "which joint
        angles put the tool there". The controller's commanded state is left as it was; the
        target becomes the one given here.
        """
        saved = self.configuration.q.copy()
        self.set_target(pos, yaw=yaw, quat=quat)
        self.configuration.update(self._checked_q(saved if q0 is None else q0, "solve"))
        converged, it = False, 0
        pe, re = self.errors()
        while it < max_iterations and not (converged := pe <= pos_tol and re <= rot_tol):
            try:
                vel = self._solve(self._direct_static, self._static_limits, 1.0)
            except mink.NoSolutionFound:
                break
            self.configuration.integrate_inplace(vel, 1.0)
            it += 1
            pe, re = self.errors()
        converged = pe <= pos_tol and re <= rot_tol
        result = IKResult(self.configuration.q.copy(), converged, it, pe, re)
        self.configuration.update(saved)
        return result

    def _solve(self, direct: _DirectIK | None, limits: list, dt: float) -> np.ndarray:
        if direct is not None:
            return direct.solve(dt)
        return mink.solve_ik(self.configuration, self.tasks, dt, self.config.solver, damping=self.config.damping,
                             limits=limits)

    @staticmethod
    def _checked_q(q: np.ndarray, where: str) -> np.ndarray:
        q = np.asarray(q, dtype=float).ravel()
        if q.shape != (7,) or not np.all(np.isfinite(q)):
            raise ValueError(f"{where}: q must be 7 finite joint angles, got {q}")
        return q
