"""Reusable part builders shared by the category generators: walls, rings, capsule chains, boxes.

Every builder returns a list of :class:`Part` and takes the material keywords of a Part
(``density``, ``friction``, ``rgba``) through ``**material``.
"""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np

from openad_gym.objects.base import Part, Region
from openad_gym.objects.geometry import axis_angle_quat, quat_mul, quat_z_to

# Materials (kg / m^3): densities of the solid material of each part.
PLASTIC = 950.0
CERAMIC = 2000.0
GLASS = 2500.0
STEEL = 7800.0
ALUMINIUM = 2700.0
WOOD = 700.0
FABRIC = 400.0
FOAM = 200.0

Vec = Sequence[float]


def box(name: str, center: Vec, half: Vec, quat: Vec = (1.0, 0.0, 0.0, 0.0), **material) -> Part:
    """A box part from its centre and half extents."""
    return Part(name, "box", tuple(float(v) for v in half), tuple(float(v) for v in center),
                tuple(float(v) for v in quat), **material)


def box_span(name: str, lo: Vec, hi: Vec, **material) -> Part:
    """An axis-aligned box part spanning the corners ``lo`` and ``hi``."""
    lo, hi = np.asarray(lo, dtype=float), np.asarray(hi, dtype=float)
    return box(name, (lo + hi) / 2.0, np.abs(hi - lo) / 2.0, **material)


def cylinder(name: str, center: Vec, radius: float, half_height: float,
             axis: Vec = (0.0, 0.0, 1.0), **material) -> Part:
    """A cylinder part along ``axis`` through ``center``."""
    return Part(name, "cylinder", (float(radius), float(half_height), 0.0),
                tuple(float(v) for v in center), quat_z_to(axis), **material)


def capsule_between(name: str, a: Vec, b: Vec, radius: float, **material) -> Part:
    """A capsule whose axis runs from point ``a`` to point ``b``."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    d = b - a
    length = float(np.linalg.norm(d))
    if length < 1e-9:
        raise ValueError(f"capsule {name!r}: end points coincide")
    return Part(name, "capsule", (float(radius), length / 2.0, 0.0), tuple((a + b) / 2.0),
                quat_z_to(d), **material)


def capsule_chain(name: str, points: np.ndarray, radius: float, **material) -> list[Part]:
    """A chain of capsules through consecutive points (a bent rod: handles, bands, spouts)."""
    return [capsule_between(f"{name}{i}", points[i], points[i + 1], radius, **material)
            for i in range(len(points) - 1)]


def arc_points(center: Vec, u: Vec, v: Vec, ru: float, rv: float, a0: float, a1: float, count: int) -> np.ndarray:
    """``count`` points on the ellipse ``center + ru cos(a) u + rv sin(a) v`` for a in [a0, a1]."""
    c, u, v = (np.asarray(x, dtype=float) for x in (center, u, v))
    angles = np.linspace(a0, a1, count)
    return c + np.outer(ru * np.cos(angles), u) + np.outer(rv * np.sin(angles), v)


def frustum_ring(name: str, r0: float, z0: float, r1: float, z1: float, thickness: float,
                 segments: int, overlap: float | None = None, **material) -> list[Part]:
    """A closed ring of ``segments`` boxes forming a wall of revolution around the z axis.

    The wall's mid surface runs from radius ``r0`` at height ``z0`` to ``r1`` at ``z1`` (a
    cylinder when r0 == r1, a cone/bowl wall otherwise, a flat annulus when z0 == z1). Each
    segment is stretched by ``overlap`` (default half the thickness) at both ends so stacked
    rings seal, and is wide enough for neighbours to meet at the outer surface.
    """
    if segments < 3:
        raise ValueError(f"frustum_ring {name!r}: need >= 3 segments, got {segments}")
    overlap = thickness / 2.0 if overlap is None else overlap
    dr, dz = r1 - r0, z1 - z0
    length = math.hypot(dr, dz)
    tilt = math.atan2(dr, dz)
    r_out = max(r0, r1) + thickness / 2.0
    half_width = r_out * math.tan(math.pi / segments) + 2e-4
    rm, zm = (r0 + r1) / 2.0, (z0 + z1) / 2.0
    parts = []
    for k in range(segments):
        theta = 2.0 * math.pi * k / segments
        quat = quat_mul(axis_angle_quat((0, 0, 1), theta), axis_angle_quat((0, 1, 0), tilt))
        parts.append(box(f"{name}{k}", (rm * math.cos(theta), rm * math.sin(theta), zm),
                         (thickness / 2.0, half_width, length / 2.0 + overlap), quat, **material))
    return parts


def profile_walls(name: str, radii: Sequence[float], heights: Sequence[float], thickness: float,
                  segments: int, **material) -> list[Part]:
    """Stacked frustum rings through the (mid-surface radius, height) profile points."""
    parts: list[Part] = []
    for i in range(len(radii) - 1):
        parts += frustum_ring(f"{name}{i}_", radii[i], heights[i], radii[i + 1], heights[i + 1],
                              thickness, segments, **material)
    return parts


def cylinder_region(affordance: str, radius: float, z0: float, z1: float, center_xy: Vec = (0.0, 0.0),
                    **kw) -> Region:
    """A vertical cylindrical region spanning heights z0..z1."""
    return Region(affordance, "cylinder", (float(radius), (z1 - z0) / 2.0, 0.0),
                  (float(center_xy[0]), float(center_xy[1]), (z0 + z1) / 2.0), **kw)


def box_region(affordance: str, lo: Vec, hi: Vec, **kw) -> Region:
    """An axis-aligned box region spanning the corners ``lo`` and ``hi``."""
    lo, hi = np.asarray(lo, dtype=float), np.asarray(hi, dtype=float)
    return Region(affordance, "box", tuple(np.abs(hi - lo) / 2.0), tuple((lo + hi) / 2.0), **kw)


def part_region(affordance: str, part: Part, pad: float = 0.0, **kw) -> Region:
    """A region with the shape of a part, grown by ``pad`` (box/ellipsoid: each half extent)."""
    size = list(part.size)
    if part.kind in ("box", "ellipsoid"):
        size = [s + pad for s in size]
    elif part.kind == "sphere":
        size[0] += pad
    else:
        size[0] += pad
        size[1] += pad
    return Region(affordance, part.kind, tuple(size), part.pos, part.quat, **kw)
