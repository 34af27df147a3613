"""The action mapping: a policy action -> a tool-centre target, yaw and opening -> one control period.

``pd_ee_delta_pos`` actions are ``(dx, dy, dz, gripper)``; ``pd_ee_delta_pos_yaw`` (and the
Grasp primitive mode) add a yaw rate before the gripper entry. A unit action moves the commanded
tool-centre target ``max_delta`` m (kept within ``target_clip`` of the measured tool centre) and
the yaw target ``max_yaw_delta`` rad (kept within four steps of the measured yaw); the gripper
entry maps -1 .. +1 to fully open .. closed (the primitive mode keeps it open: the primitive
closes). One control period is the mink IK controller's joint targets held for ``n_substeps``
physics steps (:meth:`EndEffectorControl.drive`).

The grasp primitive (``control_mode="pd_ee_delta_pos_yaw_grasp"``) is the same move-and-turn plus
one scripted motion, :meth:`EndEffectorControl.grasp` (:class:`GraspPrimitive`): close where the
tool is, lift, hold; on a failure open and rise. The task decides when a trigger is honoured and
evaluates each control period of it (envs/grasp.py).

:class:`FailureCheck` ends an episode early (truncation) on an unstable simulation or an object
off the table.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

import mujoco
import numpy as np

from openad_gym.control.ik import IKConfig, IKController, tool_quat
from openad_gym.control.robot import MAX_OPENING
from openad_gym.envs.config import GRASP_PRIMITIVE, EnvConfig
from openad_gym.envs.scene import Scene, SceneConfig, ik_spec
from openad_gym.transforms import wrap_angle


SIDE_HOME_TCP = (0.62, -0.28, 0.15)
SIDE_HOME_YAW = -0.4
"""Where (world, m) and at which yaw (rad) the horizontal tool starts with ``grasp_approach="side"``:
beside the placement area, so the wrist (behind the tool centre along the approach) never
passes over the object on the way in. The iiwa holds a horizontal tool there, and at 0.6-0.8 m
out, not at the top-down home (0.55, 0, 0.35) nor high up close to its base (static IK)."""


@dataclass(frozen=True)
class GraspPrimitive:
    """The scripted close-lift-hold of one grasp trigger, in control periods."""

    close_steps: int = 8      # periods (0.4 s) to close on the object
    lift: float = 0.08        # m the tool centre rises
    lift_steps: int = 10      # periods of the lift
    hold_steps: int = 14      # periods it may hold after the lift (success needs 10)
    release_steps: int = 6    # periods to open and rise after a failed grasp
    squeeze: float = 0.02     # m the held opening is commanded inside the width the pads closed to
    # (the scripted planner under the primitive, detector, 100 episodes from seed 5000: 0.006 m 50%,
    # 0.02 m 65%; 60 from seed 1000: 0.006 46.7%, 0.012 48.3%, 0.02 53.3%; a shut command, 0.085,
    # let a bottle's neck slip out of the pads in tests/test_grasp.py)

    def targets(self, start: np.ndarray) -> list[np.ndarray]:
        """Tool-centre targets (world) of the close, lift and hold from ``start``."""
        up = np.array([0.0, 0.0, self.lift])
        return ([start] * self.close_steps
                + [start + up * (k + 1) / self.lift_steps for k in range(self.lift_steps)]
                + [start + up] * self.hold_steps)


class Evaluated(Protocol):
    """What the task's evaluation of a control period gives the primitive (envs/base.py: ``Period``)."""

    @property
    def success(self) -> bool: ...


@dataclass(frozen=True)
class GraspRun:
    """How a grasp primitive ended: where it started (world), the evaluated ``period`` that
    succeeded (None: no success), the failure that stopped it, and whether it opened and rose
    again (a failed grasp)."""

    start: np.ndarray
    period: Evaluated | None
    failure: str | None
    released: bool


def action_size(control_mode: str, grasp_approach: str = "top") -> int:
    """Entries of an action in ``control_mode`` (``grasp_approach="auto"`` adds the orientation entry)."""
    return (4 if control_mode == "pd_ee_delta_pos" else 5) + (grasp_approach == "auto")


class EndEffectorControl:
    """Maps actions to tool-centre targets and runs the IK controller (state: the commanded target)."""

    def __init__(self, cfg: EnvConfig, scene_cfg: SceneConfig) -> None:
        self.control_mode = cfg.control_mode
        self.max_delta, self.max_yaw_delta, self.target_clip = cfg.max_delta, cfg.max_yaw_delta, cfg.target_clip
        self.approach = cfg.grasp_approach
        self.shape = (action_size(cfg.control_mode, cfg.grasp_approach),)
        self.side = cfg.grasp_approach == "side"  # the tool's commanded orientation: horizontal or top-down
        self._side_home: np.ndarray | None = None  # joint angles of the horizontal tool at SIDE_HOME_TCP
        self.controller = IKController(ik_spec(scene_cfg).compile(),
                                       IKConfig(dt=scene_cfg.control_dt, iterations=cfg.ik_iterations))
        self.target = np.zeros(3)
        self.yaw_target = 0.0

    def check(self, action) -> np.ndarray:
        """The action as float64, clipped to [-1, 1]; a wrong shape or a NaN is a ValueError."""
        a = np.asarray(action, dtype=np.float64).ravel()
        if a.shape != self.shape:
            raise ValueError(f"action must have shape {self.shape}, got {np.shape(action)}")
        if not np.isfinite(a).all():
            raise ValueError(f"action holds NaN or infinite values: {a.tolist()}")
        return np.minimum(np.maximum(a, -1.0), 1.0)  # np.clip's values, without its Python wrapper

    def reset(self, scene: Scene) -> None:
        """Hold the arm where it is (called after the scene was rebuilt)."""
        self.controller.reset(scene.arm_q)
        self.target = scene.tcp_pos
        self.yaw_target = scene.tcp_yaw()
        self.side = self.approach == "side"
        if self.side:  # start with the tool horizontal, at the home tool centre (static IK, once)
            if self._side_home is None:  # the home tool centre (0.55, 0, 0.35) admits no horizontal tool
                result = self.controller.solve(np.asarray(SIDE_HOME_TCP), quat=tool_quat(SIDE_HOME_YAW, True),
                                               q0=scene.arm_q,
                                               max_iterations=300)
                if not result.converged:
                    raise RuntimeError(f"no horizontal tool pose at {SIDE_HOME_TCP}: "
                                       f"IK errors {result.position_error:.4f} m, {result.orientation_error:.3f} rad")
                self._side_home = result.q
            scene.reset_robot(self._side_home, opening=scene.gripper.opening(scene.data))
            self.controller.reset(scene.arm_q)
            self.target = scene.tcp_pos
            self.yaw_target = scene.tcp_yaw()

    def apply(self, scene: Scene, a: np.ndarray) -> None:
        """One control period toward the target a checked action ``a`` commands."""
        tcp = scene.tcp_pos
        target = self.target + self.max_delta * a[:3]
        self.target = np.minimum(np.maximum(target, tcp - self.target_clip), tcp + self.target_clip)  # np.clip
        yaw = None
        if self.control_mode != "pd_ee_delta_pos":
            step = self.max_yaw_delta
            self.yaw_target = float(self.yaw_target + step * a[3])
            yaw_now = scene.tcp_yaw()
            gap = wrap_angle(self.yaw_target - yaw_now)
            self.yaw_target = yaw_now + float(min(max(gap, -4 * step), 4 * step))
            yaw = self.yaw_target
            if self.approach == "auto":
                side = bool(a[4] > 0.0)
                if side != self.side:  # turn over about the closing axis, keeping the yaw
                    self.side = side
                    self.yaw_target = yaw = scene.tcp_yaw()
        opening = MAX_OPENING if self.control_mode == GRASP_PRIMITIVE else MAX_OPENING * (1.0 - a[-1]) / 2.0
        self.drive(scene, self.target, yaw, opening)

    def grasp(self, scene: Scene, failures: "FailureCheck", evaluate: Callable[[], Evaluated],
              primitive: GraspPrimitive) -> GraspRun:
        """Close, lift and hold where the tool is; ``evaluate()`` judges each period (a success
        ends the grasp there). Without a success the gripper opens and rises, and
        the commanded target is where the tool then is."""
        start = scene.tcp_pos
        failure, opening = None, 0.0
        for k, target in enumerate(primitive.targets(start)):
            if k == primitive.close_steps:  # from now on squeeze a little inside the closed width
                opening = max(scene.gripper.opening(scene.data) - primitive.squeeze, 0.0)
            self.drive(scene, target, None, opening)  # yaw free: the gripper keeps the yaw it came with
            failure = failures.check(scene)
            if failure is not None:
                return GraspRun(start, None, failure, released=False)
            period = evaluate()
            if period.success:
                return GraspRun(start, period, None, released=False)
        up = start + np.array([0.0, 0.0, primitive.lift])
        for _ in range(primitive.release_steps):
            self.drive(scene, up, None, MAX_OPENING)
        self.target = scene.tcp_pos
        return GraspRun(start, None, failures.check(scene), released=True)

    def drive(self, scene: Scene, target: np.ndarray, yaw: float | None, opening: float) -> None:
        """One control period toward a tool-centre target (world), yaw and gripper opening (m).

        ``yaw`` turns the tool about the vertical in its current orientation (top-down or
        horizontal, :attr:`side`); ``None`` keeps the commanded orientation.
        """
        if self.side and yaw is not None:
            clip = self.controller.set_target(target, quat=tool_quat(yaw, True))
        else:  # top-down (or keep): the controller's own top-down yaw path
            clip = self.controller.set_target(target, yaw=yaw)
        self.target = clip.applied
        scene.gripper.set_opening(scene.data, opening)
        scene.step(self.controller.compute(scene.data))


class FailureCheck:
    """Why an episode must end early, if it must: ``"unstable_simulation"`` or ``"object_off_table"``."""

    def __init__(self, scene_cfg: SceneConfig) -> None:
        c = scene_cfg
        self._cx, self._cy = c.table_center
        self._hx, self._hy = c.table_half_size
        self._z_min = c.table_top_z - 0.05
        self._bad_qacc = 0

    def reset(self, scene: Scene) -> None:
        self._bad_qacc = int(scene.data.warning[mujoco.mjtWarning.mjWARN_BADQACC].number)

    def check(self, scene: Scene) -> str | None:
        d = scene.data
        warnings = int(d.warning[mujoco.mjtWarning.mjWARN_BADQACC].number)
        if warnings > self._bad_qacc:  # MuJoCo found NaN / huge accelerations (and reset the state)
            self._bad_qacc = warnings
            return "unstable_simulation"
        if not np.abs(d.qvel).max() < 1e3:  # also catches NaN
            return "unstable_simulation"
        x, y, z = d.xpos[scene.object_body_id].tolist()
        if abs(x - self._cx) > self._hx or abs(y - self._cy) > self._hy or z < self._z_min:
            return "object_off_table"
        return None
