"""Scripted policies that read the ground truth (for solvability checks and baselines, not agents).

:class:`ScriptedToucher` moves the fingertips to one point of the ground-truth goal region: up
to a safe height, over the point (offset along its outward normal), down, then along the inverse
normal into the surface. It picks a point deep inside the region (so the finger's whole contact
patch lands in it) and a finger configuration (both fingers closed together, or one finger of the
open gripper, for narrow openings) whose volume is free of the object on the way down, tested on
the object's collision geometry (a procedural object's exact signed distance, a mesh object's
convex pieces). :func:`tip_action` is the low-level helper: the action that
moves a chosen gripper point toward a world target under the env's action scaling.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from openad_gym.control.robot import GRIPPER_GEOMS, MAX_OPENING
from openad_gym.envs.base import OpenADBaseEnv
from openad_gym.objects.base import ObjectInstance
from openad_gym.transforms import world_to_object
from openad_gym.objects.geometry import parts_bounds, union_sdf

SAFE_CLEARANCE = 0.05  # m above the object's top for moves across it
STANDOFF = 0.02  # m off the surface (along the normal) before pressing in
PRESS = 0.012  # m past the surface the fingertips aim at
FREE_MARGIN = 0.003  # m the gripper's volume must stay off the object on the way to the standoff
CONFIGS = ("closed", "left", "right")  # closed fingertips together, or one finger of the open gripper


def tip_action(env: OpenADBaseEnv, point: np.ndarray, target: np.ndarray, gripper: float) -> np.ndarray:
    """Action moving the world point ``point`` (attached to the gripper) toward ``target``.

    ``gripper`` is the last action entry (-1 open .. +1 closed). For the yaw control mode the
    yaw entry is 0 (keep the yaw).
    """
    step = np.clip((np.asarray(target) - np.asarray(point)) / env.cfg.max_delta, -1.0, 1.0)
    out = np.zeros(env.action_space.shape, dtype=np.float32)
    out[:3] = step
    out[-1] = gripper
    return out


def _box_surface(lo: np.ndarray, hi: np.ndarray, spacing: float) -> np.ndarray:
    """Points on the six faces of the box [lo, hi], at most ``spacing`` apart."""
    axes = [np.linspace(lo[i], hi[i], max(2, int(np.ceil((hi[i] - lo[i]) / spacing)) + 1)) for i in range(3)]
    out = []
    for i in range(3):
        j, k = [a for a in range(3) if a != i]
        gj, gk = np.meshgrid(axes[j], axes[k], indexing="ij")
        for v in (lo[i], hi[i]):
            face = np.empty((gj.size, 3))
            face[:, i], face[:, j], face[:, k] = v, gj.ravel(), gk.ravel()
            out.append(face)
    return np.concatenate(out)


class GripperVolume:
    """The gripper's geoms as boxes relative to a fingertip, for each finger configuration.

    Read from the model at the current state as world-axis bounding boxes (exact for the
    top-down tool at yaw 0, conservative at other yaws), then shifted along the closing axis
    for the configuration's opening.
    """

    def __init__(self, env: OpenADBaseEnv) -> None:
        s, m, d = env.scene, env.scene.model, env.scene.data
        tcp, rot = s.tcp_pos, s.tcp_mat
        opening = s.gripper.opening(d)
        self.boxes: dict[str, list[tuple[np.ndarray, np.ndarray]]] = {}  # (lo, hi) relative to the tip
        self.finger_points: dict[str, np.ndarray] = {}  # corners of the touching finger(s)
        self.tips: dict[str, np.ndarray] = {}
        left_body = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "left_finger")
        right_body = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "right_finger")
        tips_now = env.fingertips()  # left, right pad tips (world)
        closing_axis = rot[:, 1]  # fingers close along the tool y axis
        corners = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], dtype=float)
        for cfg in CONFIGS:
            target_opening = 0.0 if cfg == "closed" else MAX_OPENING
            shift = (target_opening - opening) / 2.0
            left = tips_now[0] + closing_axis * shift
            right = tips_now[1] - closing_axis * shift
            tip = {"closed": (left + right) / 2.0, "left": left, "right": right}[cfg]
            boxes, touching = [], []
            for name in GRIPPER_GEOMS:
                g = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, name)
                half = m.geom_size[g].copy()
                if m.geom_type[g] == mujoco.mjtGeom.mjGEOM_CYLINDER:
                    half = np.array([half[0], half[0], half[1]])
                mat = d.geom_xmat[g].reshape(3, 3)
                centre = d.geom_xpos[g].copy()
                body = m.geom_bodyid[g]
                if body == left_body:
                    centre += closing_axis * shift
                elif body == right_body:
                    centre -= closing_axis * shift
                ext = np.abs(mat) @ half
                boxes.append((centre - ext - tip, centre + ext - tip))
                if (body == left_body and cfg != "right") or (body == right_body and cfg != "left"):
                    touching.append(centre - tip + (corners * half) @ mat.T)
            self.boxes[cfg] = boxes
            self.finger_points[cfg] = np.concatenate(touching)
            self.tips[cfg] = tip - tcp  # tip relative to the tool centre

    def free(self, cfg: str, tip: np.ndarray, rise: float, obj: ObjectInstance, obj_pos: np.ndarray,
             obj_mat: np.ndarray, spacing: float = 0.004) -> bool:
        """True when the gripper (in ``cfg``) clears the object with its tip at ``tip`` and all the
        way up ``rise`` metres above it (the vertical approach), checked on the boxes' surfaces
        against the object's collision geometry: a procedural object's parts (their exact signed
        distance), a mesh object's convex pieces (their face planes).

        Only the parts (pieces) whose bounding boxes come near a gripper box are evaluated.
        """
        for lo, hi in self.boxes[cfg]:
            lo_w, hi_w = tip + lo, tip + hi + np.array([0.0, 0.0, rise])
            corners = np.array([[x, y, z] for x in (lo_w[0], hi_w[0]) for y in (lo_w[1], hi_w[1])
                                for z in (lo_w[2], hi_w[2])])
            local = world_to_object(corners, obj_pos, obj_mat)
            qlo, qhi = local.min(axis=0) - FREE_MARGIN, local.max(axis=0) + FREE_MARGIN
            distance = self._near_distance(obj, qlo, qhi)
            if distance is None:
                continue
            pts = world_to_object(_box_surface(lo_w, hi_w, spacing), obj_pos, obj_mat)
            if distance(pts).min() <= FREE_MARGIN:
                return False
        return True

    def _near_distance(self, obj: ObjectInstance, qlo: np.ndarray, qhi: np.ndarray):
        """The signed distance to the object's geometry near the box [qlo, qhi] (object frame),
        or None when none of it is near."""
        if obj.shape is not None:
            if getattr(self, "_pieces_of", None) is not obj.shape:
                from openad_gym.objects.convex import object_pieces

                self._pieces, self._pieces_of = object_pieces(obj), obj.shape
            near = self._pieces.near(qlo, qhi)
            return (lambda pts: self._pieces.distance(pts, near)) if near else None
        parts = obj.parts
        bounds = self._part_bounds(parts)
        near = [part for part, (plo, phi) in zip(parts, bounds) if np.all(plo <= qhi) and np.all(phi >= qlo)]
        return (lambda pts: union_sdf(near, pts)) if near else None

    def _part_bounds(self, parts) -> list[tuple[np.ndarray, np.ndarray]]:
        key = id(parts)
        if getattr(self, "_bounds_key", None) != key:
            self._bounds = [tuple(np.asarray(b) for b in parts_bounds([p])) for p in parts]
            self._bounds_key = key
        return self._bounds


@dataclass
class TouchPlan:
    """Where and how to touch: the target point, its normal, the finger configuration, waypoints.

    All in the world frame of the object pose the plan was made at; :meth:`in_object_frame`
    turns the waypoints into the object's frame so a policy can follow an object that moves.
    """

    point: np.ndarray
    normal: np.ndarray
    config: str
    waypoints: list[np.ndarray]

    def in_object_frame(self, obj_pos: np.ndarray, obj_mat: np.ndarray) -> list[np.ndarray]:
        return [world_to_object(w[None], obj_pos, obj_mat)[0] for w in self.waypoints]


def plan_ground_truth_touch(env: OpenADBaseEnv, max_checks: int = 12) -> TouchPlan:
    """Pick a ground-truth region point, a finger configuration and a collision-free path to it.

    The ground-truth solvability check's planner (it reads ``env.ground_truth`` and the gripper's
    geoms). A policy that plans on what it perceives uses
    :func:`openad_gym.control.grasp_planner.plan_touch` instead.

    Candidates are ranked by depth inside the region (capped at 3 cm), facing up, and score;
    points facing down are last. An up-facing point is approached straight down. Any other is
    approached from beside it: down to a point ``extra`` metres out along its horizontal normal
    (0 to 10 cm, the first whose way down is free; an overhang such as a bowl's rim needs more),
    then in until the finger's near face is ``STANDOFF`` off the surface, then ``PRESS`` into
    it. The gripper's boxes are checked against the object's exact signed distance. The first
    feasible plan wins; with none, the best-ranked candidate's plan.
    """
    truth, obj = env.ground_truth, env.episode.obj
    pos, mat = env.object_pose()
    pts, nrm = truth.world(pos, mat)
    depth = truth.interior_depth(cap=0.03)
    nz = nrm[:, 2]
    rank = 30.0 * depth + 0.5 * np.clip(nz, -1.0, 1.0) + 0.2 * truth.scores
    rank[nz < -0.3] -= 10.0
    reach = np.zeros(len(pts), dtype=bool)
    reach[env.episode.reachable] = True
    rank[~reach] -= 5.0  # points a finger column cannot get to come last
    order = np.argsort(-rank, kind="stable")
    volume = GripperVolume(env)
    top = float(pos[2] + obj.bounds()[1][2])

    def free(cfg: str, tip: np.ndarray, rise: float = 0.0) -> bool:
        return volume.free(cfg, tip, rise, obj, pos, mat)

    first = None
    for k in order[:max_checks]:
        p, n = pts[k], nrm[k]
        for cfg in CONFIGS:
            if n[2] > 0.7:
                off = p + np.array([0.0, 0.0, STANDOFF])
                safe = max(top, off[2]) + SAFE_CLEARANCE
                plan = TouchPlan(p, n, cfg, [np.array([off[0], off[1], safe]), off, p - PRESS * n])
                first = first or plan
                if free(cfg, off, safe - off[2]):
                    return plan
                continue
            nh = np.array([n[0], n[1], 0.0])
            nh /= max(np.linalg.norm(nh), 1e-9)
            near = float((volume.finger_points[cfg] @ nh).min())  # finger face toward the surface
            off = p + nh * (STANDOFF - near)
            press = p - nh * (near + PRESS)
            safe = max(top, off[2]) + SAFE_CLEARANCE
            if first is None:
                first = TouchPlan(p, n, cfg, [np.array([off[0], off[1], safe]), off, press])
            if not free(cfg, off):
                continue
            for extra in (0.0, 0.03, 0.06, 0.1):
                far = off + nh * extra
                if not free(cfg, far, safe - far[2]):
                    continue
                if extra and not all(free(cfg, off + nh * extra * t) for t in (0.33, 0.67)):
                    continue
                waypoints = [np.array([far[0], far[1], safe]), far] + ([off] if extra else []) + [press]
                return TouchPlan(p, n, cfg, waypoints)
    return first


@dataclass
class ScriptedToucher:
    """Touch the goal region by moving a fingertip to a ground-truth point (see :func:`plan_ground_truth_touch`)."""

    env: OpenADBaseEnv
    tolerance: float = 0.006

    def reset(self) -> None:
        self.plan = plan_ground_truth_touch(self.env)
        self._local = self.plan.in_object_frame(*self.env.object_pose())
        self.phase = 0

    @property
    def point(self) -> np.ndarray:
        return self.plan.point

    def tip(self) -> np.ndarray:
        """The world position of the fingertip that is to touch (configuration dependent)."""
        left, right = self.env.fingertips()
        return {"closed": (left + right) / 2.0, "left": left, "right": right}[self.plan.config]

    def act(self, obs=None) -> np.ndarray:
        """The next action (the observation is not needed: the script reads the ground truth)."""
        tip = self.tip()
        pos, mat = self.env.object_pose()
        waypoints = [mat @ w + pos for w in self._local]  # follow the object if it was pushed
        target = waypoints[self.phase]
        tol = self.tolerance if self.phase else 3.0 * self.tolerance  # the safe point need not be exact
        if self.phase < len(waypoints) - 1 and np.linalg.norm(target - tip) < tol:
            self.phase += 1
            target = waypoints[self.phase]
        if self.phase == 0 and tip[2] < target[2] - self.tolerance:  # rise before crossing
            target = np.array([tip[0], tip[1], target[2]])
        gripper = 1.0 if self.plan.config == "closed" else -1.0
        return tip_action(self.env, tip, target, gripper=gripper)


def run_scripted_touch(env, episodes: int, seed: int = 0, options: dict | None = None) -> list[dict]:
    """Run :class:`ScriptedToucher` for ``episodes`` episodes of a (wrapped) Touch env; per-episode results."""
    policy = ScriptedToucher(env.unwrapped)
    results = []
    for ep in range(episodes):
        obs, info = env.reset(seed=seed + ep, options=options)
        policy.reset()
        done, steps = False, 0
        while not done:
            obs, reward, terminated, truncated, info = env.step(policy.act(obs))
            steps += 1
            done = terminated or truncated
        results.append({"success": bool(info["is_success"]), "steps": steps, "category": info["category"],
                        "goal": info["goal"], "failure": info["failure"], "distance": info.get("distance"),
                        "config": policy.plan.config})
    return results
