"""Grasp (top-down or from the side) and touch planning on a scored point cloud (the env's perceived cloud).

Given the object's cloud in world coordinates and each point's goal score (from the detector,
or the ground truth for the oracle ablation), choose where a two-finger gripper pointing
straight down should go:

- :func:`plan_grasp`: a centre, a yaw and a height such that the part between the pads fits the
  stroke, nothing blocks the fingers on the way down, and the points each pad will meet are in
  the predicted region. Candidates are region points x yaws x heights; the best feasible one wins.
- :func:`plan_side_grasp`: a horizontal grasp (fingers closing horizontally around a body, the
  approach along a horizontal axis toward the body's vertical axis) for ``grasp_approach`` "side"
  and "auto" envs.
- :func:`plan_touch`: a region point with a clear way in along its normal (the one touch planner
  on a perceived cloud; ``envs/scripted.py: plan_ground_truth_touch`` is the ground-truth
  solvability check's, which also plans the gripper's collision-free path).

Gripper geometry (``assets/gripper.xml``): the fingers close along the tool y axis, which at yaw
``t`` is world ``(-sin t, cos t, 0)`` (:func:`openad_gym.transforms.closing_axis`); the pads are 2.2 cm wide (tool x), 3.5 cm tall, centred
on the tool centre; fully open they stand 8.5 cm apart.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from openad_gym.transforms import closing_axis


@dataclass(frozen=True)
class GripperGeometry:
    """The few gripper dimensions planning needs (m)."""

    max_opening: float = 0.085
    pad_half_width: float = 0.011     # along tool x
    pad_half_height: float = 0.0175   # along the tool axis (vertical here)
    finger_thickness: float = 0.015   # pad + finger link, outside the inner face
    clearance: float = 0.004          # extra room kept around the fingers
    table_gap: float = 0.0025         # the pad tips stay this far above the table top


@dataclass(frozen=True)
class GraspPlan:
    """A top-down grasp: tool-centre position (world), yaw (rad), width of the part, score."""

    centre: np.ndarray
    yaw: float
    width: float
    region_score: float
    feasible: bool
    side: bool = False  # a horizontal grasp: approach along (cos yaw, sin yaw, 0), fingers closing across it




def _candidates(points: np.ndarray, scores: np.ndarray, limit: int, rng: np.random.Generator) -> np.ndarray:
    region = np.flatnonzero(scores >= 0.5)
    if len(region) < 3:
        region = np.argsort(-scores)[: max(3, min(16, len(scores)))]
    if len(region) > limit:
        region = rng.choice(region, limit, replace=False)
    return points[region]


GRASP_DEPTHS = (-0.006, 0.006, 0.012, 0.024)
"""How far (m) below the top of the part at a candidate centre the top-down tool centre may go
(negative: above it). The shallowest keeps the pads on a thin rim: a container lifted by its rim
tilts in the pads, and a pad reaching far below the rim band loses its last contact in it. The
tool centre 6 mm *above* the top leaves only the pads' lower 11.5 mm on the part: on a flared
bowl's sloped wall a vertical pad meets the inner face at its lower edge, which at 6 mm deep lies
below the rim band. Scripted planner, 200 validation episodes from seed 5000, with the
narrowest-part preference of :func:`plan_grasp`, oracle: (0.012, 0.024) 75.0%, adding 8 mm 76.0%,
adding 6 mm 77.5% (bowls by the rim failed 10 times), adding 6 mm and -6 mm 83.0% (bowls: 1),
-10 mm instead 76.0%, -2 mm 77.5%; detector: 67.5% -> 80.0% (``bench/bench_planner_variants.py``,
``bench/results/planner_variants.jsonl``). Known cost: on a box the narrowest slice at that
height is at an end, so a bar is taken by its end, closing across its corner
(``tests/test_grasp_proposal.py``)."""


def evaluate_grasp(points: np.ndarray, scores: np.ndarray, centre: np.ndarray, yaw: float,
                   table_z: float, geom: GripperGeometry = GripperGeometry()) -> GraspPlan:
    """How good a top-down grasp at ``centre`` (tool-centre position) and ``yaw`` would be."""
    return evaluate_grasps(points, scores, centre, np.array([yaw], dtype=float), table_z, geom)[0]


def evaluate_grasps(points: np.ndarray, scores: np.ndarray, centre: np.ndarray, yaws: np.ndarray,
                    table_z: float, geom: GripperGeometry = GripperGeometry()) -> list[GraspPlan]:
    """:func:`evaluate_grasp` at each of ``yaws`` (one pass over the points for all of them)."""
    yaws = np.asarray(yaws, dtype=float)
    u = np.column_stack([-np.sin(yaws), np.cos(yaws)])  # closing axes (transforms.closing_axis), horizontal
    rel = points - centre
    s = rel[:, :2] @ u.T  # (N, yaws): along the closing axis
    t = rel[:, :2] @ np.column_stack([u[:, 1], -u[:, 0]]).T  # across it
    dz = rel[:, 2:3]
    half_open = geom.max_opening / 2
    in_width = np.abs(t) < geom.pad_half_width + geom.clearance
    squeezed = in_width & (np.abs(dz) < geom.pad_half_height) & (np.abs(s) < half_open - geom.clearance)
    # the fingers come down outside the squeezed part: nothing may stand there above the pad tips
    finger_band = (np.abs(s) >= half_open - geom.clearance) & (np.abs(s) <= half_open + geom.finger_thickness)
    blockers = in_width & finger_band & (dz > -geom.pad_half_height - geom.clearance)
    low_ok = centre[2] - geom.pad_half_height > table_z + geom.table_gap - 1e-6
    ok = (squeezed.sum(axis=0) >= 3) & (blockers.sum(axis=0) <= 1) & low_ok
    plans = []
    for k, yaw in enumerate(yaws):
        if not ok[k]:
            plans.append(GraspPlan(centre, float(yaw), 0.0, 0.0, False))
            continue
        sk, squeezed_k = s[:, k], squeezed[:, k]
        s_in = sk[squeezed_k]
        lo, hi = float(s_in.min()), float(s_in.max())
        width = hi - lo
        near_lo = squeezed_k & (sk <= lo + 0.006)
        near_hi = squeezed_k & (sk >= hi - 0.006)
        # the mean score (not the share >= 0.5) of what each pad meets: the most confident region
        # wins (detector 53.5% -> 68.5%, oracle 76.5% -> 79%, 200 episodes)
        region_score = float(min(np.mean(np.minimum(scores[near_lo], 1.0)), np.mean(np.minimum(scores[near_hi], 1.0))))
        axis = np.array([u[k, 0], u[k, 1], 0.0])
        centred = centre + axis * (lo + hi) / 2  # the coupled fingers centre the part between them
        fits = width < geom.max_opening - 2 * geom.clearance
        plans.append(GraspPlan(centred, float(yaw), width, region_score, bool(fits)))
    return plans


def grasp_reach(geom: GripperGeometry = GripperGeometry()) -> float:
    """Horizontal distance (m) from the tool centre beyond which no point takes part in
    :func:`evaluate_grasp` at any height or yaw: past the outer face of a fully open finger."""
    return float(np.hypot(geom.max_opening / 2 + geom.finger_thickness, geom.pad_half_width + geom.clearance)) + 1e-6


def complete_by_symmetry(points: np.ndarray, scores: np.ndarray, centre: np.ndarray,
                         view_dir: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The cloud plus its mirror image through the vertical plane across the view at ``centre``.

    One camera sees only the front of an object; planning on the front alone sends the far
    finger through the unseen back. Most table-top objects are near-symmetric front to back,
    so the mirror image stands in for the back (with the scores of the points it mirrors).
    """
    v = np.array([view_dir[0], view_dir[1], 0.0])
    v /= np.linalg.norm(v) or 1.0
    depth = (points - centre) @ v
    mirrored = points - 2.0 * np.outer(depth, v)
    return np.concatenate([points, mirrored]), np.concatenate([scores, scores])


def plan_grasp(points: np.ndarray, scores: np.ndarray, table_z: float, yaws: np.ndarray,
               max_candidates: int = 48, seed: int = 0, n_seen: int | None = None,
               geom: GripperGeometry = GripperGeometry(), exclude: list[np.ndarray] | None = None,
               exclusion: float = 0.02, depths: tuple[float, ...] = GRASP_DEPTHS) -> GraspPlan:
    """The best top-down grasp on the region of a scored cloud (world frame), over ``yaws``.

    Grasp centres are drawn from the first ``n_seen`` points (the ones the camera saw; the rest,
    e.g. a mirrored back, only count as obstacles and as part width). Centres within
    ``exclusion`` (m, horizontally) of a point of ``exclude`` (grasps already tried) are skipped.
    Heights: ``depths`` below the part's top. Ranking: region contacts first, then the narrowest
    part, then the highest grasp.
    """
    points = np.asarray(points, dtype=float)
    scores = np.asarray(scores, dtype=float)
    n_seen = len(points) if n_seen is None else n_seen
    rng = np.random.default_rng(seed)
    best: GraspPlan | None = None
    best_key = (-1.0,)
    tried = np.asarray(exclude, dtype=float).reshape(-1, 3) if exclude else np.zeros((0, 3))
    reach = grasp_reach(geom)
    for c in _candidates(points[:n_seen], scores[:n_seen], max_candidates, rng):
        if len(tried) and np.min(np.linalg.norm(tried[:, :2] - c[:2], axis=1)) < exclusion:
            continue
        horizontal = np.linalg.norm(points[:, :2] - c[:2], axis=1)
        column = horizontal < 0.015
        top = float(points[column, 2].max()) if column.any() else float(c[2])
        # only points within the fingers' reach can count at any height or yaw: evaluate on those
        near = horizontal <= reach
        near_points, near_scores = points[near], scores[near]
        for depth in depths:
            z = max(top - depth, table_z + geom.pad_half_height + geom.table_gap)
            for plan in evaluate_grasps(near_points, near_scores, np.array([c[0], c[1], z]), yaws, table_z, geom):
                if not plan.feasible:
                    continue
                # region contacts first, then the narrowest part (a wall pinched across, not a
                # span; validation oracle 73.5% -> 75.0% against preferring 3 cm wide parts,
                # bench/results/planner_variants.jsonl "before"), then height
                key = (plan.region_score, -plan.width, z)
                if key > best_key:
                    best, best_key = plan, key
    if best is None:  # nothing feasible: go for the best region point itself
        c = points[int(np.argmax(scores))]
        return GraspPlan(np.array([c[0], c[1], max(c[2] - 0.012, table_z + 0.024)]), float(yaws[0]), 0.0, 0.0, False)
    return best


SIDE_MIN_HEIGHT = 0.055
"""m above the table the horizontal tool centre keeps: the wrist coupling reaches 3.7 cm below it
(and the controller keeps the wrist off the table: the tool centre stalls at about 5.4 cm)."""
SIDE_HEIGHT_STEP = 0.01
"""m between the heights a horizontal grasp is tried at, up the goal region."""
SIDE_OFFSETS = (45.0, -45.0, 30.0, -30.0, 60.0, -60.0)
"""Degrees off the line from the robot base a horizontal grasp may come in at."""
SIDE_ROOM = 0.01
"""m of the stroke a horizontal grasp prefers to keep spare (a body wider than its slice shows)."""


def fit_circle(xy: np.ndarray) -> tuple[np.ndarray, float] | None:
    """Least-squares circle (centre (2,), radius) through points ``xy`` (N, 2); ``None`` when the
    fit is ill-posed or its radius is outside 5 mm - 12 cm (no body the gripper could span)."""
    xy = np.asarray(xy, dtype=float)
    if len(xy) < 6:
        return None
    m = xy.mean(axis=0)
    p = xy - m
    A = np.column_stack([p, np.ones(len(p))])
    sol, _, rank, _ = np.linalg.lstsq(A, -(p ** 2).sum(axis=1), rcond=1e-9)
    if rank < 3:  # collinear points: no circle
        return None
    c = -0.5 * sol[:2]
    r2 = float(c @ c - sol[2])
    if not np.isfinite(r2) or r2 <= 0.005 ** 2 or r2 > 0.12 ** 2:
        return None
    r = float(np.sqrt(r2))
    if np.sqrt(np.mean((np.linalg.norm(p - c, axis=1) - r) ** 2)) > 0.25 * r:  # not round
        return None
    return c + m, r


def evaluate_side_grasp(points: np.ndarray, scores: np.ndarray, z: float, yaw: float,
                        geom: GripperGeometry = GripperGeometry()) -> GraspPlan:
    """How good a horizontal grasp at height ``z`` coming along ``(cos yaw, sin yaw, 0)`` would be.

    The pads (2.2 cm tall here, 3.5 cm deep along the approach) close across the approach on the
    slice of the cloud at their height; the tool centre goes to the middle of the region's part
    of that slice (a body's vertical axis), so the fingers straddle it. Infeasible when the part
    between the pads is too wide for the stroke, something stands in a finger's way in, or
    something sticks out of the body toward the palm (a mug's handle on the near side).
    """
    return _side_grasp_on_slice(side_slice(points, scores, z, geom), z, yaw, geom)


def side_slice(points: np.ndarray, scores: np.ndarray, z: float,
               geom: GripperGeometry = GripperGeometry()) -> tuple[np.ndarray, np.ndarray, tuple | None]:
    """The cloud's slice at the pads' height ``z`` for a horizontal grasp: its points, its region
    mask and the circle through the region's part (a body's axis; ``None`` when not round). The
    same for every approach, so :func:`plan_side_grasp` cuts it once per height."""
    band = np.abs(points[:, 2] - z) < geom.pad_half_width + geom.clearance
    pts, body = points[band], scores[band] >= 0.5
    return pts, body, fit_circle(pts[body, :2]) if body.sum() >= 6 else None


def _side_grasp_on_slice(cut: tuple[np.ndarray, np.ndarray, tuple | None], z: float, yaw: float,
                         geom: GripperGeometry) -> GraspPlan:
    """:func:`evaluate_side_grasp` on a slice from :func:`side_slice`."""
    pts, body, axis = cut
    a = np.array([np.cos(yaw), np.sin(yaw), 0.0])
    u = closing_axis(yaw)
    none = GraspPlan(np.array([0.0, 0.0, z]), float(yaw), 0.0, 0.0, False, side=True)
    if body.sum() < 6:
        return none
    t_all, s_all = pts @ a, pts @ u
    if axis is not None:
        t_c, s_c = float(axis[0] @ a[:2]), float(axis[0] @ u[:2])
    else:
        t_c = 0.5 * (float(t_all[body].min()) + float(t_all[body].max()))
        s_c = 0.5 * (float(s_all[body].min()) + float(s_all[body].max()))
    near = np.abs(t_all - t_c) < geom.pad_half_height
    if near.sum() < 4:
        return none
    lo, hi = float(s_all[near].min()), float(s_all[near].max())
    if axis is None:
        s_c = 0.5 * (lo + hi)
    width = 2.0 * max(hi - s_c, s_c - lo)  # the pads close symmetrically about the tool centre
    centre = a * t_c + u * s_c
    centre[2] = z
    half_open = geom.max_opening / 2
    rel_s = s_all - s_c
    finger_band = (np.abs(rel_s) >= half_open - 0.001) & (np.abs(rel_s) <= half_open + geom.finger_thickness)
    blockers = finger_band & (t_all < t_c + geom.pad_half_height)
    toward_palm = (np.abs(rel_s) < half_open) & (t_all < float(t_all[body].min()) - 0.008)
    scores_near = body.astype(float)
    near_lo = near & (s_all <= lo + 0.006)
    near_hi = near & (s_all >= hi - 0.006)
    region_score = float(min(np.mean(scores_near[near_lo]), np.mean(scores_near[near_hi])))
    # coming in along the approach nothing slides down past the pads' faces: 1 mm each side will do
    fits = width < geom.max_opening - 0.002 and blockers.sum() <= 1 and toward_palm.sum() <= 1
    return GraspPlan(centre, float(yaw), width, region_score, bool(fits), side=True)


def plan_side_grasp(points: np.ndarray, scores: np.ndarray, table_z: float, base_xy: np.ndarray,
                    geom: GripperGeometry = GripperGeometry()) -> GraspPlan:
    """The best horizontal grasp around the region of a scored cloud (world frame).

    Heights: every :data:`SIDE_HEIGHT_STEP` up the region (at least :data:`SIDE_MIN_HEIGHT` above
    the table), so a vase's neck or a bottle's waist is found between a too-wide belly and
    shoulder; approaches: :data:`SIDE_OFFSETS` either side of the line from the robot base
    ``base_xy`` to the region (straight out from the base, the iiwa cannot hold a horizontal tool
    close in). Best: feasible, region contacts (to 0.1), room in the stroke (at least
    :data:`SIDE_ROOM` to spare), the approach nearest 45 degrees off that line, the narrowest.
    """
    points = np.asarray(points, dtype=float)
    scores = np.asarray(scores, dtype=float)
    region = scores >= 0.5
    if region.sum() < 6:
        region = scores >= np.sort(scores)[-min(16, len(scores))]
    rz = points[region, 2]
    radial_xy = points[region, :2].mean(axis=0) - np.asarray(base_xy, dtype=float)
    radial = float(np.arctan2(radial_xy[1], radial_xy[0]))
    low = max(float(rz.min()) + geom.pad_half_width, table_z + SIDE_MIN_HEIGHT)
    high = float(rz.max()) - 0.5 * geom.pad_half_width
    heights = np.arange(low, high + 1e-9, SIDE_HEIGHT_STEP) if high >= low else np.array([low])
    best, best_key = None, None
    for z in heights:
        cut = side_slice(points, scores, float(z), geom)
        for off in np.radians(SIDE_OFFSETS):
            plan = _side_grasp_on_slice(cut, float(z), radial + float(off), geom)
            if plan.width <= 0.0:  # no body at that height
                continue
            # with nothing feasible the narrowest slice (the fingers may still close on it)
            key = (plan.feasible, round(plan.region_score, 1) if plan.feasible else -plan.width,
                   plan.width <= geom.max_opening - SIDE_ROOM, -round(abs(abs(off) - np.pi / 4), 2), -plan.width)
            if best_key is None or key > best_key:
                best, best_key = plan, key
    if best is None:
        c = points[region].mean(axis=0)
        c[2] = max(c[2], table_z + SIDE_MIN_HEIGHT)
        return GraspPlan(c, radial + np.pi / 4, 0.0, 0.0, False, side=True)
    return best


SIDE_FINGER_REACH = 0.0725
"""m from a horizontal tool centre's path beside a body to the body's surface: half the open
stroke, a finger's thickness and 1.5 cm to spare (the path passes beside, across the closing axis)."""
SIDE_PAD_REACH = 0.0325
"""m from a horizontal tool's standoff point to the body's surface: the pads' half depth and 1.5 cm."""
SIDE_WRIST_DROP = 0.04
"""m below a horizontal tool centre that the wrist and fingers reach (the wrist coupling: 3.7 cm)."""


def side_clearance(points: np.ndarray, centre: np.ndarray, drop: float = SIDE_WRIST_DROP) -> float:
    """How far (m) the cloud reaches out horizontally from ``centre``'s vertical axis at the heights
    a horizontal tool at ``centre`` sweeps (from ``drop`` below it up): a belly below a neck grasp,
    a handle, a flared lip. The way in must pass beyond it."""
    points = np.asarray(points, dtype=float)
    sweep = points[:, 2] > float(centre[2]) - drop
    if not sweep.any():
        return 0.0
    return float(np.linalg.norm(points[sweep, :2] - np.asarray(centre, dtype=float)[:2], axis=1).max())


def body_fits(points: np.ndarray, table_z: float, geom: GripperGeometry = GripperGeometry(),
              spare: float = 0.004) -> bool:
    """Whether a horizontal grasp could span a body somewhere: at some height a horizontal tool
    centre can take (:data:`SIDE_MIN_HEIGHT` above the table ``table_z`` or more) the slice of
    ``points`` (a body's surface, world frame) is round and ``spare`` m narrower than the stroke."""
    points = np.asarray(points, dtype=float)
    for z in np.arange(table_z + SIDE_MIN_HEIGHT, float(points[:, 2].max()) + 1e-9, SIDE_HEIGHT_STEP):
        fit = fit_circle(points[np.abs(points[:, 2] - z) < geom.pad_half_width, :2])
        if fit is not None and 2.0 * fit[1] < geom.max_opening - spare:
            return True
    return False


TALL_REGION = 0.07
"""m: a goal region this tall (and round at the grasp height) is a body, taken from the side."""


def choose_approach(points: np.ndarray, scores: np.ndarray, n_seen: int, top: GraspPlan | None,
                    side: GraspPlan, tall_region: float = TALL_REGION) -> GraspPlan:
    """Top-down or horizontal: the side plan for a tall, round region (a body: taller than the
    pads' 3.5 cm twice over and round at the grasp height, unlike a cap, rim, open lid, door or
    handle) where it promises about as much region contact as the top-down pinch, which would
    have to reach down past the part above; and wherever the top-down grasp is infeasible.
    ``points[:n_seen]`` are the seen points (the rest mirrored)."""
    seen, region = points[:n_seen], scores[:n_seen] >= 0.5
    tall = region.sum() >= 6 and float(np.ptp(seen[region, 2])) > tall_region
    body = tall and side.feasible and fit_circle(
        seen[region & (np.abs(seen[:, 2] - side.centre[2]) < 0.015), :2]) is not None
    if top is None or (side.feasible and not top.feasible) or (body and side.region_score >= top.region_score - 0.05):
        return side
    return top


def plan_touch(points: np.ndarray, scores: np.ndarray, normals: np.ndarray | None = None,
               max_candidates: int = 64, radius: float = 0.015, reach: float = 0.10,
               seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """A region point to touch and the direction to come from (its outward normal).

    Best first: nothing of the object in the way along the normal (a ``radius`` cylinder out to
    ``reach``), a normal that does not face down (the tool comes from above or the side), a high
    score, close to the region's centroid. Without normals every point is approached from above.
    """
    points = np.asarray(points, dtype=float)
    scores = np.asarray(scores, dtype=float)
    up = np.array([0.0, 0.0, 1.0])
    normals = np.tile(up, (len(points), 1)) if normals is None else np.asarray(normals, dtype=float)
    region = np.flatnonzero(scores >= 0.5)
    if len(region) < 3:
        region = np.argsort(-scores)[: max(3, min(16, len(scores)))]
    centroid = np.average(points[region], axis=0, weights=np.maximum(scores[region], 1e-6))
    rng = np.random.default_rng(seed)
    if len(region) > max_candidates:
        region = rng.choice(region, max_candidates, replace=False)
    best_key, best = None, (points[region[0]], up)
    for i in region:
        p, n = points[i], normals[i] / (np.linalg.norm(normals[i]) or 1.0)
        if n[2] < -0.3:  # facing down: come from the side instead
            n = np.array([n[0], n[1], 0.0]) / (np.linalg.norm(n[:2]) or 1.0)
        rel = points - p
        along = rel @ n
        perp = np.linalg.norm(rel - np.outer(along, n), axis=1)
        clear = not np.any((along > 0.008) & (along < reach) & (perp < radius))
        key = (clear, n[2] > -0.3, round(float(scores[i]), 1), -float(np.linalg.norm(p - centroid)))
        if best_key is None or key > best_key:
            best_key, best = key, (p, n)
    return best
