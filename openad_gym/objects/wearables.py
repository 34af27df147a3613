"""Wearables: Hat (upright on its brim, the opening facing down)."""

from __future__ import annotations

from openad_gym.objects.base import Part, Region
from openad_gym.objects.builders import FABRIC, cylinder, cylinder_region, frustum_ring
from openad_gym.objects.generator import ObjectGenerator


class Hat(ObjectGenerator):
    """A brimmed hat: a hollow crown (wall ring and top disk) and a flat annular brim."""

    category = "Hat"
    PARAMS = {
        "crown_radius": (0.08, 0.10),
        "crown_height": (0.07, 0.13),
        "crown_taper": (0.8, 1.0),     # top radius / bottom radius
        "brim_width": (0.02, 0.08),
        "thickness": (0.003, 0.005),
        "segments": (14, 20),
    }
    INTEGER_PARAMS = ("segments",)

    def build(self, p: dict[str, float]) -> tuple[tuple[Part, ...], tuple[Region, ...]]:
        r, h, t, seg = p["crown_radius"], p["crown_height"], p["thickness"], int(p["segments"])
        r_top = r * p["crown_taper"]
        bw = p["brim_width"]
        mat = dict(density=FABRIC, friction=1.0, rgba=(0.45, 0.3, 0.2, 1.0))
        parts = frustum_ring("brim", r, t / 2, r + bw, t / 2, t, seg, **mat)
        parts += frustum_ring("crown", r, t / 2, r_top, h - t / 2, t, seg, overlap=t / 2, **mat)
        parts.append(cylinder("top", (0, 0, h - t / 2), r_top + t / 2, t / 2, **mat))
        regions = (
            cylinder_region("wear", r - t / 2, -0.002, h - t, inward=True, normal=(0, 0, -1), margin=0.005),
            cylinder_region("grasp", r + bw + t, -0.002, 1.5 * t, margin=0.004),
        )
        return tuple(parts), regions
