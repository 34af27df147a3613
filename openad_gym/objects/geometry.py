"""Geometry of MuJoCo primitives: signed distances, surface normals, area-uniform surface samples.

Sizes, positions and quaternions follow MuJoCo's geom conventions (see :class:`Part`). All
functions are vectorised over points and work in the frame the parts are expressed in (the
object frame). The ellipsoid distance is the usual first-order approximation (exact on the
surface, a bound elsewhere); the other four are exact.
"""

from __future__ import annotations

from functools import lru_cache
from typing import Protocol, Sequence

import numpy as np

BURIED_TOL = 1e-4
"""A point more than this far inside another part is buried (not on the exposed surface)."""


class Primitive(Protocol):
    """Anything with a MuJoCo primitive's shape and pose (a Part or a Region)."""

    kind: str
    size: tuple[float, float, float]
    pos: tuple[float, float, float]
    quat: tuple[float, float, float, float]


# Rotations -------------------------------------------------------------------------------------
def quat_to_mat(quat: Sequence[float]) -> np.ndarray:
    """3x3 rotation matrix of a MuJoCo (w, x, y, z) quaternion (normalised first)."""
    if isinstance(quat, tuple):
        return _cached_mat(quat)
    return _quat_to_mat(quat)


@lru_cache(maxsize=4096)
def _cached_mat(quat: tuple[float, float, float, float]) -> np.ndarray:
    mat = _quat_to_mat(quat)
    mat.flags.writeable = False
    return mat


def _quat_to_mat(quat: Sequence[float]) -> np.ndarray:
    w, x, y, z = np.asarray(quat, dtype=np.float64) / np.linalg.norm(quat)
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ])


def quat_mul(a: Sequence[float], b: Sequence[float]) -> tuple[float, float, float, float]:
    """Hamilton product a * b (rotate by b, then by a)."""
    w1, x1, y1, z1 = a
    w2, x2, y2, z2 = b
    return (
        w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
        w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
        w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
        w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
    )


def axis_angle_quat(axis: Sequence[float], angle: float) -> tuple[float, float, float, float]:
    """Quaternion of a rotation by ``angle`` radians about ``axis``."""
    axis = np.asarray(axis, dtype=np.float64)
    axis = axis / np.linalg.norm(axis)
    s = np.sin(angle / 2.0)
    return (float(np.cos(angle / 2.0)), float(axis[0] * s), float(axis[1] * s), float(axis[2] * s))


def quat_z_to(direction: Sequence[float]) -> tuple[float, float, float, float]:
    """Quaternion turning the local z axis onto ``direction`` (for capsules and cylinders)."""
    d = np.asarray(direction, dtype=np.float64)
    d = d / np.linalg.norm(d)
    z = np.array([0.0, 0.0, 1.0])
    c = float(np.dot(z, d))
    if c > 1.0 - 1e-12:
        return (1.0, 0.0, 0.0, 0.0)
    if c < -1.0 + 1e-12:
        return (0.0, 1.0, 0.0, 0.0)
    return axis_angle_quat(np.cross(z, d), float(np.arccos(c)))


def to_local(prim: Primitive, points: np.ndarray) -> np.ndarray:
    """Points (N, 3) expressed in the primitive's local frame."""
    rot = quat_to_mat(prim.quat)
    return (np.asarray(points, dtype=np.float64) - np.asarray(prim.pos)) @ rot


def _to_world(prim: Primitive, local_points: np.ndarray, local_vectors: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    rot = quat_to_mat(prim.quat)
    return local_points @ rot.T + np.asarray(prim.pos), local_vectors @ rot.T


# Signed distances and gradients in the local frame -----------------------------------------------
_EDGE_EPS = 1e-9  # closer than this to a face counts as on it (its normal is the face's)

def _max3(q: np.ndarray) -> np.ndarray:
    """``q.max(axis=-1)`` of (..., 3) values, as two elementwise maxima (the same values, several
    times faster than a reduction over so short an axis)."""
    return np.maximum(np.maximum(q[..., 0], q[..., 1]), q[..., 2])


def _box_sdf(p: np.ndarray, h: np.ndarray) -> np.ndarray:
    q = np.abs(p) - h
    outside = np.linalg.norm(np.maximum(q, 0.0), axis=-1)
    inside = np.minimum(_max3(q), 0.0)
    return outside + inside


def _box_grad(p: np.ndarray, h: np.ndarray) -> np.ndarray:
    q = np.abs(p) - h
    sign = np.where(p >= 0, 1.0, -1.0)
    out = np.maximum(q, 0.0) * sign
    g = np.zeros_like(p)
    is_out = _max3(q) > _EDGE_EPS
    g[is_out] = out[is_out]
    inner = ~is_out
    axis = q[inner].argmax(axis=1)
    g[np.flatnonzero(inner), axis] = sign[inner, axis]
    return g


def _cyl_sdf(p: np.ndarray, r, hl) -> np.ndarray:
    d = np.stack([np.hypot(p[..., 0], p[..., 1]) - r, np.abs(p[..., 2]) - hl], axis=-1)
    return np.minimum(np.maximum(d[..., 0], d[..., 1]), 0.0) + np.linalg.norm(np.maximum(d, 0.0), axis=-1)


def _cyl_grad(p: np.ndarray, r: float, hl: float) -> np.ndarray:
    rho = np.hypot(p[:, 0], p[:, 1])
    radial = np.zeros_like(p)
    ok = rho > 1e-12
    radial[ok, 0] = p[ok, 0] / rho[ok]
    radial[ok, 1] = p[ok, 1] / rho[ok]
    radial[~ok, 0] = 1.0
    axial = np.zeros_like(p)
    axial[:, 2] = np.where(p[:, 2] >= 0, 1.0, -1.0)
    dr, dz = rho - r, np.abs(p[:, 2]) - hl
    outside = np.maximum(dr, dz) > _EDGE_EPS
    w_r = np.where(outside, np.maximum(dr, 0.0), (dr >= dz).astype(float))
    w_z = np.where(outside, np.maximum(dz, 0.0), (dz > dr).astype(float))
    return radial * w_r[:, None] + axial * w_z[:, None]


def _capsule_axis_offset(p: np.ndarray, hl) -> np.ndarray:
    c = p.copy()
    c[..., 2] = p[..., 2] - np.clip(p[..., 2], -hl, hl)
    return c


def _ellipsoid_sdf(p: np.ndarray, a: np.ndarray) -> np.ndarray:
    k0 = np.linalg.norm(p / a, axis=-1)
    k1 = np.linalg.norm(p / (a * a), axis=-1)
    return np.where(k1 > 1e-12, k0 * (k0 - 1.0) / np.maximum(k1, 1e-12), -a.min(axis=-1))


def local_sdf(kind: str, size: Sequence[float] | np.ndarray, p: np.ndarray) -> np.ndarray:
    """Signed distance (negative inside) of local-frame points to a primitive at the origin.

    ``p`` is (..., 3); ``size`` is (3,) or broadcasts against ``p`` (e.g. (k, 3) for (M, k, 3)
    points, one size per primitive).
    """
    s = np.asarray(size, dtype=np.float64)
    if kind == "box":
        return _box_sdf(p, s)
    if kind == "sphere":
        return np.linalg.norm(p, axis=-1) - s[..., 0]
    if kind == "capsule":
        return np.linalg.norm(_capsule_axis_offset(p, s[..., 1]), axis=-1) - s[..., 0]
    if kind == "cylinder":
        return _cyl_sdf(p, s[..., 0], s[..., 1])
    if kind == "ellipsoid":
        return _ellipsoid_sdf(p, s)
    raise ValueError(f"unknown primitive {kind!r}")


def local_grad(kind: str, size: Sequence[float], p: np.ndarray) -> np.ndarray:
    """Unit outward gradient of the signed distance at local-frame points (+z where undefined)."""
    s = np.asarray(size, dtype=np.float64)
    if kind == "box":
        g = _box_grad(p, s)
    elif kind == "sphere":
        g = p.copy()
    elif kind == "capsule":
        g = _capsule_axis_offset(p, s[1])
    elif kind == "cylinder":
        g = _cyl_grad(p, s[0], s[1])
    elif kind == "ellipsoid":
        g = p / (s * s)
    else:
        raise ValueError(f"unknown primitive {kind!r}")
    norm = np.linalg.norm(g, axis=1)
    bad = norm < 1e-12
    g[bad] = (0.0, 0.0, 1.0)
    norm[bad] = 1.0
    return g / norm[:, None]


def sdf(prim: Primitive, points: np.ndarray) -> np.ndarray:
    """Signed distance (N,) of object-frame points to one primitive (negative inside)."""
    return local_sdf(prim.kind, prim.size, to_local(prim, np.atleast_2d(points)))


def sdf_normal(prim: Primitive, points: np.ndarray) -> np.ndarray:
    """Unit outward gradient (N, 3) of one primitive's signed distance, object frame."""
    p = to_local(prim, np.atleast_2d(points))
    return local_grad(prim.kind, prim.size, p) @ quat_to_mat(prim.quat).T


def sdf_matrix(parts: Sequence[Primitive], points: np.ndarray) -> np.ndarray:
    """(N, P) signed distances of every point to every part, computed a primitive kind at a time."""
    points = np.atleast_2d(np.asarray(points, dtype=np.float64))
    out = np.empty((len(points), len(parts)))
    by_kind: dict[str, list[int]] = {}
    for j, part in enumerate(parts):
        by_kind.setdefault(part.kind, []).append(j)
    for kind, idx in by_kind.items():
        rot = np.stack([quat_to_mat(parts[j].quat) for j in idx])          # (k, 3, 3)
        pos = np.array([parts[j].pos for j in idx], dtype=np.float64)      # (k, 3)
        size = np.array([parts[j].size for j in idx], dtype=np.float64)    # (k, 3)
        local = np.einsum("nkj,kji->nki", points[:, None, :] - pos[None], rot)
        out[:, idx] = local_sdf(kind, size, local)
    return out


def union_sdf(parts: Sequence[Primitive], points: np.ndarray) -> np.ndarray:
    """Signed distance of points to the union of parts."""
    if not parts:
        raise ValueError("union_sdf: no parts")
    return sdf_matrix(parts, points).min(axis=1)


def surface_normals(parts: Sequence[Primitive], points: np.ndarray) -> np.ndarray:
    """Outward unit normals (N, 3) at points on (or near) the surface of the union of parts.

    The normal is the analytic one of the part whose surface is nearest in the union's signed
    distance (the part that attains the minimum).
    """
    if not parts:
        raise ValueError("surface_normals: no parts")
    points = np.atleast_2d(np.asarray(points, dtype=np.float64))
    owner = sdf_matrix(parts, points).argmin(axis=1)
    normals = np.zeros_like(points)
    for i, part in enumerate(parts):
        sel = owner == i
        if sel.any():
            normals[sel] = sdf_normal(part, points[sel])
    return normals


# Bounds -----------------------------------------------------------------------------------------
def primitive_half_extents(prim: Primitive) -> np.ndarray:
    """Half extents (3,) of the world-axis-aligned box around one primitive."""
    rot = quat_to_mat(prim.quat)
    s = np.asarray(prim.size, dtype=np.float64)
    if prim.kind == "box":
        return np.abs(rot) @ s
    if prim.kind == "sphere":
        return np.full(3, s[0])
    if prim.kind == "ellipsoid":
        return np.sqrt((rot * s) ** 2 @ np.ones(3))
    axis = rot[:, 2]
    if prim.kind == "capsule":
        return np.abs(axis) * s[1] + s[0]
    if prim.kind == "cylinder":
        return np.abs(axis) * s[1] + s[0] * np.sqrt(np.clip(1.0 - axis * axis, 0.0, 1.0))
    raise ValueError(f"unknown primitive {prim.kind!r}")


def parts_bounds(parts: Sequence[Primitive]) -> tuple[np.ndarray, np.ndarray]:
    """Axis-aligned bounding box (lo, hi) of all parts."""
    if not parts:
        raise ValueError("parts_bounds: no parts")
    lo = np.min([np.asarray(p.pos) - primitive_half_extents(p) for p in parts], axis=0)
    hi = np.max([np.asarray(p.pos) + primitive_half_extents(p) for p in parts], axis=0)
    return lo, hi


# Surface area and sampling -----------------------------------------------------------------------
def surface_area(kind: str, size: Sequence[float]) -> float:
    """Surface area of one primitive (Thomsen's approximation for ellipsoids, error < 1.1 %)."""
    s = np.asarray(size, dtype=np.float64)
    if kind == "box":
        x, y, z = 2 * s
        return float(2 * (x * y + y * z + x * z))
    if kind == "sphere":
        return float(4 * np.pi * s[0] ** 2)
    if kind == "capsule":
        return float(4 * np.pi * s[0] ** 2 + 2 * np.pi * s[0] * 2 * s[1])
    if kind == "cylinder":
        return float(2 * np.pi * s[0] ** 2 + 2 * np.pi * s[0] * 2 * s[1])
    if kind == "ellipsoid":
        p = 1.6075
        a, b, c = s ** p
        return float(4 * np.pi * ((a * b + a * c + b * c) / 3.0) ** (1.0 / p))
    raise ValueError(f"unknown primitive {kind!r}")


def _unit_vectors(n: int, rng: np.random.Generator) -> np.ndarray:
    v = rng.standard_normal((n, 3))
    norm = np.linalg.norm(v, axis=1, keepdims=True)
    return v / np.maximum(norm, 1e-12)


def _sample_box(h: np.ndarray, n: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    areas = np.array([h[1] * h[2], h[0] * h[2], h[0] * h[1]])  # face normal to x, y, z
    axis = rng.choice(3, size=n, p=areas / areas.sum())
    sign = np.where(rng.random(n) < 0.5, -1.0, 1.0)
    p = (rng.random((n, 3)) * 2.0 - 1.0) * h
    p[np.arange(n), axis] = sign * h[axis]
    normal = np.zeros((n, 3))
    normal[np.arange(n), axis] = sign
    return p, normal


def _sample_round_side(r: float, hl: float, n: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    phi = rng.random(n) * 2 * np.pi
    radial = np.stack([np.cos(phi), np.sin(phi), np.zeros(n)], axis=1)
    p = radial * r
    p[:, 2] = (rng.random(n) * 2.0 - 1.0) * hl
    return p, radial


def _sample_capsule(r: float, hl: float, n: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    side = 4 * np.pi * r * hl
    caps = 4 * np.pi * r * r
    on_side = rng.random(n) < side / (side + caps)
    p = np.zeros((n, 3))
    normal = np.zeros((n, 3))
    k = int(on_side.sum())
    p[on_side], normal[on_side] = _sample_round_side(r, hl, k, rng)
    u = _unit_vectors(n - k, rng)
    normal[~on_side] = u
    p[~on_side] = u * r
    p[~on_side, 2] += np.where(u[:, 2] >= 0, hl, -hl)
    return p, normal


def _sample_cylinder(r: float, hl: float, n: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    side = 4 * np.pi * r * hl
    caps = 2 * np.pi * r * r
    on_side = rng.random(n) < side / (side + caps)
    p = np.zeros((n, 3))
    normal = np.zeros((n, 3))
    k = int(on_side.sum())
    p[on_side], normal[on_side] = _sample_round_side(r, hl, k, rng)
    m = n - k
    rho = r * np.sqrt(rng.random(m))
    phi = rng.random(m) * 2 * np.pi
    sign = np.where(rng.random(m) < 0.5, -1.0, 1.0)
    p[~on_side] = np.stack([rho * np.cos(phi), rho * np.sin(phi), sign * hl], axis=1)
    normal[~on_side] = np.stack([np.zeros(m), np.zeros(m), sign], axis=1)
    return p, normal


def _sample_ellipsoid(a: np.ndarray, n: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    # Map the unit sphere onto the ellipsoid and keep each point with probability proportional to
    # the local area stretch, which makes the kept points area-uniform.
    out = []
    need = n
    g_max = 1.0 / a.min()
    while need > 0:
        u = _unit_vectors(max(2 * need, 64), rng)
        g = np.linalg.norm(u / a, axis=1)
        keep = u[rng.random(len(u)) * g_max < g]
        out.append(keep[:need])
        need -= len(out[-1])
    u = np.concatenate(out)
    p = u * a
    normal = p / (a * a)
    return p, normal / np.linalg.norm(normal, axis=1, keepdims=True)


def sample_primitive_surface(prim: Primitive, n: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """``n`` area-uniform points on one primitive's surface and their outward normals (object frame)."""
    s = np.asarray(prim.size, dtype=np.float64)
    if prim.kind == "box":
        p, nrm = _sample_box(s, n, rng)
    elif prim.kind == "sphere":
        nrm = _unit_vectors(n, rng)
        p = nrm * s[0]
    elif prim.kind == "capsule":
        p, nrm = _sample_capsule(s[0], s[1], n, rng)
    elif prim.kind == "cylinder":
        p, nrm = _sample_cylinder(s[0], s[1], n, rng)
    elif prim.kind == "ellipsoid":
        p, nrm = _sample_ellipsoid(s, n, rng)
    else:
        raise ValueError(f"unknown primitive {prim.kind!r}")
    return _to_world(prim, p, nrm)


class _SortedAxis:
    """One coordinate of a point set, sorted once, to find the points near an interval quickly."""

    def __init__(self, values: np.ndarray) -> None:
        self.order = np.argsort(values, kind="stable")
        self.sorted = values[self.order]

    def within(self, centre: float, half: float) -> np.ndarray:
        """Ascending indices of a superset of the points with ``|value - centre| <= half``: the
        interval is widened by far more than the rounding of that test, which callers still apply."""
        slack = 1e-9 * (1.0 + abs(centre) + abs(half))
        lo = np.searchsorted(self.sorted, centre - half - slack, side="left")
        hi = np.searchsorted(self.sorted, centre + half + slack, side="right")
        return np.sort(self.order[lo:hi])


def exposed_mask(parts: Sequence[Primitive], owner: np.ndarray, points: np.ndarray, normals: np.ndarray,
                 tol: float = BURIED_TOL) -> np.ndarray:
    """Which surface points (of part ``owner[i]``) lie on the exposed surface of the union.

    A point is hidden when it is more than ``tol`` inside another part. On a surface shared
    with another part (|distance| <= tol): facing opposite normals it is a buried contact face
    (dropped); facing the same way it is a duplicate, kept only for the lower-index part.
    Only points inside a part's bounding box are tested against it.
    """
    keep = np.ones(len(points), dtype=bool)
    if len(points) == 0:
        return keep
    columns = [np.ascontiguousarray(points[:, a]) for a in range(3)]
    axis = int(np.argmax([c.max() - c.min() for c in columns]))  # the most selective axis, usually
    others = [a for a in range(3) if a != axis]
    along = _SortedAxis(columns[axis])
    for j, part in enumerate(parts):
        pos = np.asarray(part.pos)
        half = primitive_half_extents(part) + 2 * tol
        # the points in the part's box, |p - pos| <= half on each axis: candidates along the
        # sorted axis, then the exact test an axis at a time on the shrinking set
        idx = along.within(pos[axis], half[axis])
        for a in (axis, *others):
            idx = idx[np.abs(columns[a][idx] - pos[a]) <= half[a]]
        idx = idx[(owner[idx] != j) & keep[idx]]
        if idx.size == 0:
            continue
        d = sdf(part, points[idx])
        hidden = d < -tol
        near = np.flatnonzero(np.abs(d) <= tol)
        if near.size:
            same = np.einsum("ij,ij->i", sdf_normal(part, points[idx[near]]), normals[idx[near]]) > 0.0
            hidden[near] = ~same | (owner[idx[near]] > j)
        keep[idx[hidden]] = False
    return keep


def sample_exposed_surface(parts: Sequence[Primitive], n: int, rng: np.random.Generator,
                           oversample: float = 1.5) -> tuple[np.ndarray, np.ndarray]:
    """``n`` area-uniform points on the exposed surface of a union of parts, with outward normals.

    Points are drawn on every part in proportion to its area, those buried in another part are
    rejected (see :func:`exposed_mask`), and exactly ``n`` of the survivors are drawn without
    replacement; the batch grows until enough survive. Returns float64 (n, 3) arrays.
    """
    if int(n) != n or n <= 0:
        raise ValueError(f"sample_exposed_surface: n must be a positive integer, got {n!r}")
    if not parts:
        raise ValueError("sample_exposed_surface: no parts")
    n = int(n)
    areas = np.array([surface_area(p.kind, p.size) for p in parts])
    probs = areas / areas.sum()
    pts_all, nrm_all = [], []
    have = 0
    batch = int(np.ceil(n * oversample)) + 16
    for _ in range(50):
        counts = rng.multinomial(batch, probs)
        pts, nrm, own = [], [], []
        for i, (part, k) in enumerate(zip(parts, counts)):
            if k:
                p, q = sample_primitive_surface(part, int(k), rng)
                pts.append(p)
                nrm.append(q)
                own.append(np.full(int(k), i))
        pts_b, nrm_b, own_b = np.concatenate(pts), np.concatenate(nrm), np.concatenate(own)
        keep = exposed_mask(parts, own_b, pts_b, nrm_b)
        pts_all.append(pts_b[keep])
        nrm_all.append(nrm_b[keep])
        have += int(keep.sum())
        if have >= n:
            break
        frac = max(keep.mean(), 0.02)
        batch = int(np.ceil((n - have) / frac * 1.3)) + 16
    else:
        raise RuntimeError(f"sample_exposed_surface: only {have} of {n} points found on the exposed surface")
    points = np.concatenate(pts_all)
    normals = np.concatenate(nrm_all)
    pick = rng.choice(len(points), size=n, replace=False)
    return points[pick], normals[pick]
