"""Container categories: Mug, Bowl, Bottle, Vase, TrashCan, Bag.

Each keeps a real cavity: a bottom plus a closed ring of box segments as its wall, so a small
sphere dropped in stays inside. Inner surfaces carry ``contain``; outer walls ``wrap_grasp``.
"""

from __future__ import annotations

import math

import numpy as np

from openad_gym.objects.base import Part, Region
from openad_gym.objects.builders import (
    CERAMIC, FABRIC, GLASS, PLASTIC, arc_points, box_region, box_span, capsule_chain, cylinder,
    cylinder_region, frustum_ring, part_region, profile_walls,
)
from openad_gym.objects.generator import ObjectGenerator
from openad_gym.objects.geometry import axis_angle_quat

UP = (0.0, 0.0, 1.0)


def _open_vessel_regions(r_out: float, height: float, floor: float, band: float,
                         pour: bool = True) -> list[Region]:
    """contain (inside), wrap_grasp (outer wall) and pourable (rim band) of an open vessel."""
    regions = [
        cylinder_region("contain", r_out, floor - 0.002, height - band, inward=True, normal=UP, margin=0.006),
        cylinder_region("wrap_grasp", r_out + 0.003, -0.002, height - band, outward=True, margin=0.006),
    ]
    if pour:
        regions.append(cylinder_region("pourable", r_out + 0.004, height - band, height + 0.004, margin=0.006))
    return regions


class Mug(ObjectGenerator):
    """A cylindrical mug with a C-shaped capsule handle a finger fits through."""

    category = "Mug"
    PARAMS = {
        "radius": (0.032, 0.048),          # wall mid-surface radius
        "height": (0.075, 0.12),
        "wall": (0.003, 0.006),
        "handle_clearance": (0.02, 0.03),  # free gap between handle and wall
        "handle_radius": (0.005, 0.008),
        "handle_span": (0.45, 0.65),       # handle height / mug height
        "segments": (14, 20),
    }
    INTEGER_PARAMS = ("segments",)

    def build(self, p: dict[str, float]) -> tuple[tuple[Part, ...], tuple[Region, ...]]:
        r, h, t, seg = p["radius"], p["height"], p["wall"], int(p["segments"])
        r_out, r_in = r + t / 2, r - t / 2
        floor = max(1.5 * t, 0.006)
        mat = dict(density=CERAMIC, friction=0.8, rgba=(0.85, 0.82, 0.75, 1.0))
        parts = frustum_ring("wall", r, 0.0, r, h, t, seg, overlap=0.0, **mat)
        parts.append(cylinder("bottom", (0, 0, floor / 2), r, floor / 2, **mat))
        hr = p["handle_radius"]
        cx = r_out - 0.5 * hr
        rx = p["handle_clearance"] + 1.5 * hr
        band = max(0.15 * h, 0.012)
        rz = p["handle_span"] * h / 2
        cz = h - band - rz - hr - 0.003
        pts = arc_points((cx, 0, cz), (1, 0, 0), (0, 0, 1), rx, rz, -math.pi / 2, math.pi / 2, 8)
        parts += capsule_chain("handle", pts, hr, **mat)
        regions = _open_vessel_regions(r_out, h, floor, band)
        regions[0] = cylinder_region("contain", r_in + 0.001, floor - 0.002, h - band, inward=True,
                                     normal=UP, margin=0.006)
        regions.append(box_region("grasp", (r_out + 0.001, -hr - 0.002, cz - rz - hr - 0.002),
                                  (cx + rx + hr + 0.002, hr + 0.002, cz + rz + hr + 0.002), margin=0.005))
        return tuple(parts), tuple(regions)


class Bowl(ObjectGenerator):
    """A flared bowl: a flat bottom and a sloped wall ring."""

    category = "Bowl"
    PARAMS = {
        "radius": (0.06, 0.10),       # rim mid-surface radius
        "height": (0.04, 0.075),
        "base_ratio": (0.45, 0.7),    # bottom radius / rim radius
        "wall": (0.003, 0.006),
        "segments": (16, 22),
    }
    INTEGER_PARAMS = ("segments",)

    def build(self, p: dict[str, float]) -> tuple[tuple[Part, ...], tuple[Region, ...]]:
        r, h, t, seg = p["radius"], p["height"], p["wall"], int(p["segments"])
        rb = r * p["base_ratio"]
        floor = max(t, 0.006)
        mat = dict(density=CERAMIC, friction=0.8, rgba=(0.9, 0.9, 0.95, 1.0))
        parts = [cylinder("bottom", (0, 0, floor / 2), rb + t, floor / 2, **mat)]
        parts += frustum_ring("wall", rb, 0.75 * t, r, h, t, seg, **mat)
        band = max(0.12 * h, 0.008)
        regions = _open_vessel_regions(r + t, h + t, floor, band)
        return tuple(parts), tuple(regions)


class Bottle(ObjectGenerator):
    """A capped bottle: body, shoulder and neck walls of revolution, a cylindrical cap."""

    category = "Bottle"
    PARAMS = {
        "radius": (0.025, 0.04),
        "body_height": (0.10, 0.17),
        "shoulder_height": (0.02, 0.04),
        "neck_radius": (0.010, 0.015),
        "neck_height": (0.03, 0.05),
        "wall": (0.002, 0.003),
        "cap_height": (0.012, 0.02),
    }

    def build(self, p: dict[str, float]) -> tuple[tuple[Part, ...], tuple[Region, ...]]:
        r, t, rn = p["radius"], p["wall"], p["neck_radius"]
        hb, hs, hn = p["body_height"], p["shoulder_height"], p["neck_height"]
        floor = 0.005
        z_sh, z_neck, z_top = hb, hb + hs, hb + hs + hn
        mat = dict(density=GLASS, friction=0.7, rgba=(0.35, 0.6, 0.4, 0.9))
        parts = [cylinder("bottom", (0, 0, floor / 2), r + t / 2, floor / 2, **mat)]
        parts += profile_walls("wall", (r, r, rn, rn), (0.75 * t, z_sh, z_neck, z_top), t, 14, **mat)
        ch = p["cap_height"]
        cap = cylinder("cap", (0, 0, z_top + 0.2 * ch), rn + t / 2 + 0.002, ch / 2,
                       density=PLASTIC, friction=0.9, rgba=(0.9, 0.2, 0.2, 1.0))
        parts.append(cap)
        z_cap = z_top - 0.3 * ch
        z_mid = z_neck + 0.6 * (z_cap - z_neck)
        regions = [
            cylinder_region("contain", r + t, floor - 0.002, z_mid, inward=True, normal=UP, margin=0.005),
            cylinder_region("wrap_grasp", r + t + 0.003, -0.002, z_sh, outward=True, margin=0.006),
            cylinder_region("grasp", r + t, z_sh + 0.3 * hs, z_mid, outward=True, margin=0.006),
            cylinder_region("pourable", rn + t + 0.003, z_mid, z_cap, margin=0.004),
            part_region("openable", cap, pad=0.001, margin=0.004),
        ]
        return tuple(parts), tuple(regions)


class Vase(ObjectGenerator):
    """A vase with a belly, a narrow neck and a flared lip."""

    category = "Vase"
    PARAMS = {
        "base_radius": (0.03, 0.05),
        "height": (0.15, 0.28),
        "belly_ratio": (1.1, 1.5),     # belly radius / base radius
        "belly_pos": (0.3, 0.5),       # belly height / height
        "neck_radius": (0.024, 0.035),
        "lip_flare": (0.0, 0.02),      # lip radius - neck radius
        "wall": (0.003, 0.006),
    }

    def build(self, p: dict[str, float]) -> tuple[tuple[Part, ...], tuple[Region, ...]]:
        rb, h, t = p["base_radius"], p["height"], p["wall"]
        rm, rn = rb * p["belly_ratio"], p["neck_radius"]
        rl = rn + p["lip_flare"]
        floor = 0.008
        mat = dict(density=CERAMIC, friction=0.8, rgba=(0.3, 0.45, 0.75, 1.0))
        parts = [cylinder("bottom", (0, 0, floor / 2), rb + t, floor / 2, **mat)]
        parts += profile_walls("wall", (rb, rm, rn, rl), (0.75 * t, p["belly_pos"] * h, 0.8 * h, h), t, 18, **mat)
        band = 0.12 * h
        regions = _open_vessel_regions(rm + t, h + t, floor, band)
        return tuple(parts), tuple(regions)


class TrashCan(ObjectGenerator):
    """A cylindrical bin with its lid hinged open at the back rim."""

    category = "TrashCan"
    PARAMS = {
        "radius": (0.07, 0.11),
        "height": (0.16, 0.28),
        "wall": (0.003, 0.005),
        "lid_angle": (1.7, 1.95),   # radians the lid is swung open (pi/2 = upright)
        "segments": (14, 20),
    }
    INTEGER_PARAMS = ("segments",)

    def build(self, p: dict[str, float]) -> tuple[tuple[Part, ...], tuple[Region, ...]]:
        r, h, t, seg = p["radius"], p["height"], p["wall"], int(p["segments"])
        floor = 0.006
        mat = dict(density=PLASTIC, friction=0.8, rgba=(0.35, 0.35, 0.38, 1.0))
        parts = frustum_ring("wall", r, 0.0, r, h, t, seg, overlap=0.0, **mat)
        parts.append(cylinder("bottom", (0, 0, floor / 2), r, floor / 2, **mat))
        # The lid: a disk hinged on the back rim (x = -r), rotated open about the y axis.
        lid_r, lid_t = r + t / 2 + 0.004, 0.006
        a = p["lid_angle"]
        hinge = np.array([-(r + t / 2), 0.0, h])
        rel = np.array([lid_r, 0.0, lid_t / 2])  # lid centre from the hinge when closed
        rot = np.array([[math.cos(-a), 0, math.sin(-a)], [0, 1, 0], [-math.sin(-a), 0, math.cos(-a)]])
        lid = Part("lid", "cylinder", (lid_r, lid_t / 2, 0.0), tuple(hinge + rot @ rel),
                   axis_angle_quat((0, 1, 0), -a), density=PLASTIC, friction=0.8, rgba=(0.2, 0.5, 0.3, 1.0))
        parts.append(lid)
        band = max(0.08 * h, 0.015)
        contain, _, pourable = _open_vessel_regions(r + t / 2, h, floor, band)
        regions = [contain, pourable, part_region("openable", lid, pad=0.002, margin=0.004)]
        return tuple(parts), tuple(regions)


class Bag(ObjectGenerator):
    """An open tote bag: box walls and bottom, two arched capsule handles."""

    category = "Bag"
    PARAMS = {
        "width": (0.22, 0.36),
        "depth": (0.08, 0.14),
        "height": (0.18, 0.30),
        "handle_height": (0.07, 0.13),
        "handle_spread": (0.3, 0.6),   # distance between a handle's feet / width
        "handle_radius": (0.005, 0.008),
        "wall": (0.003, 0.005),
    }

    def build(self, p: dict[str, float]) -> tuple[tuple[Part, ...], tuple[Region, ...]]:
        w, d, h, t = p["width"], p["depth"], p["height"], p["wall"]
        x, y = w / 2, d / 2
        mat = dict(density=FABRIC, friction=1.0, rgba=(0.6, 0.4, 0.25, 1.0))
        parts = [
            box_span("front", (-x, -y, 0), (x, -y + t, h), **mat),
            box_span("back", (-x, y - t, 0), (x, y, h), **mat),
            box_span("left", (-x, -y, 0), (-x + t, y, h), **mat),
            box_span("right", (x - t, -y, 0), (x, y, h), **mat),
            box_span("bottom", (-x, -y, 0), (x, y, t), **mat),
        ]
        hh, hr, s = p["handle_height"], p["handle_radius"], p["handle_spread"] * w / 2
        rim = 0.025
        regions = [box_region("contain", (-x + t, -y + t, t), (x - t, y - t, h - rim), margin=0.6 * t),
                   box_region("openable", (-x, -y, h - rim), (x, y, h), margin=0.004)]
        for side, yy in (("front", -y + t / 2), ("back", y - t / 2)):
            pts = arc_points((0, yy, h - 0.02), (1, 0, 0), (0, 0, 1), s, hh + 0.02, 0.0, math.pi, 9)
            parts += capsule_chain(f"handle_{side}", pts, hr, **mat)
            z_split = h + 0.45 * hh
            regions.append(box_region("grasp", (-s - hr - 0.004, yy - hr - 0.004, z_split),
                                      (s + hr + 0.004, yy + hr + 0.004, h + hh + hr + 0.004), margin=0.005))
            regions.append(box_region("lift", (-s - hr - 0.004, yy - hr - 0.004, h + 0.004),
                                      (s + hr + 0.004, yy + hr + 0.004, z_split), margin=0.005))
        return tuple(parts), tuple(regions)
