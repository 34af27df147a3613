"""Tool categories: Knife, Scissors (both lying flat on the table) and Faucet."""

from __future__ import annotations

import math

import numpy as np

from openad_gym.objects.base import Part, Region
from openad_gym.objects.builders import (
    PLASTIC, STEEL, WOOD, arc_points, box, box_region, box_span, capsule_between, capsule_chain,
    cylinder, cylinder_region, part_region,
)
from openad_gym.objects.generator import ObjectGenerator
from openad_gym.objects.geometry import axis_angle_quat

METAL = dict(density=STEEL, friction=0.6, rgba=(0.78, 0.8, 0.82, 1.0))


class Knife(ObjectGenerator):
    """A kitchen knife lying flat: box handle, thin box blade, half-ellipsoid tip (along +x)."""

    category = "Knife"
    PARAMS = {
        "blade_length": (0.10, 0.20),
        "blade_width": (0.02, 0.04),
        "blade_thickness": (0.0015, 0.003),
        "handle_length": (0.08, 0.12),
        "handle_width": (0.018, 0.026),
        "handle_height": (0.014, 0.022),
        "tip_fraction": (0.15, 0.3),
    }

    def build(self, p: dict[str, float]) -> tuple[tuple[Part, ...], tuple[Region, ...]]:
        bl, bw, bt = p["blade_length"], p["blade_width"], p["blade_thickness"]
        hl, hw, hh = p["handle_length"], p["handle_width"], p["handle_height"]
        tip = p["tip_fraction"] * bl
        yb = hw / 2 - bw / 2  # blade spine flush with the handle's side
        handle = box_span("handle", (-hl, -hw / 2, 0), (0.0, hw / 2, hh),
                          density=WOOD * 1.4, friction=0.9, rgba=(0.25, 0.15, 0.1, 1.0))
        blade = box_span("blade", (-0.005, yb - bw / 2, 0), (bl - tip, yb + bw / 2, bt), **METAL)
        tip_part = Part("tip", "ellipsoid", (tip, bw / 2, bt / 2), (bl - tip, yb, bt / 2), **METAL)
        regions = (
            part_region("grasp", handle, pad=0.002, margin=0.006),
            box_region("cut", (0.01, yb - bw / 2 - 0.002, -0.002), (bl - tip, yb + bw / 2 + 0.002, bt + 0.002),
                       margin=0.006),
            box_region("stab", (bl - tip, yb - bw / 2 - 0.002, -0.002), (bl + 0.004, yb + bw / 2 + 0.002, bt + 0.002),
                       margin=0.006),
        )
        return (handle, blade, tip_part), regions


class Scissors(ObjectGenerator):
    """Scissors lying flat, opened by ``open_angle``: two blades crossing at a pivot, two ring handles."""

    category = "Scissors"
    PARAMS = {
        "blade_length": (0.06, 0.11),
        "blade_width": (0.008, 0.014),
        "blade_thickness": (0.0015, 0.0025),
        "ring_radius": (0.011, 0.016),   # finger hole radius
        "ring_thickness": (0.003, 0.005),
        "open_angle": (0.1, 0.5),
    }

    def build(self, p: dict[str, float]) -> tuple[tuple[Part, ...], tuple[Region, ...]]:
        bl, bw, bt = p["blade_length"], p["blade_width"], p["blade_thickness"]
        rr, rt, a = p["ring_radius"], p["ring_thickness"], p["open_angle"]
        plastic = dict(density=PLASTIC, friction=0.9, rgba=(0.1, 0.3, 0.8, 1.0))
        parts: list[Part] = [cylinder("pivot", (0, 0, bt), 0.004, bt + 0.0005, **METAL)]
        regions: list[Region] = []
        for k, sign in enumerate((1.0, -1.0)):
            ang = sign * a / 2
            d = np.array([math.cos(ang), math.sin(ang), 0.0])
            lateral = np.array([-d[1], d[0], 0.0]) * sign
            z = bt / 2 + k * bt
            blade = box(f"blade{k}", (d[0] * bl / 2, d[1] * bl / 2, z), (bl / 2 + 0.006, bw / 2, bt / 2),
                        axis_angle_quat((0, 0, 1), ang), **METAL)
            parts.append(blade)
            ring_c = -d * (0.015 + rr + rt) + lateral * (rr + rt + 0.002)
            ring_c[2] = rt
            pts = arc_points(ring_c, (1, 0, 0), (0, 1, 0), rr + rt, rr + rt, 0.0, 2 * math.pi, 11)
            parts += capsule_chain(f"ring{k}_", pts, rt, **plastic)
            toward_pivot = -ring_c[:2] / np.linalg.norm(ring_c[:2])
            near = ring_c[:2] + toward_pivot * (rr + rt)  # the ring's point closest to the pivot
            parts.append(capsule_between(f"shank{k}", (-d[0] * 0.006, -d[1] * 0.006, rt), (near[0], near[1], rt),
                                         rt, **plastic))
            tip_len = min(0.02, 0.3 * bl)
            mid = d * (0.01 + (bl - tip_len - 0.01) / 2)
            regions.append(Region("cut", "box", ((bl - tip_len - 0.01) / 2, bw / 2 + 0.002, bt + 0.002),
                                  (mid[0], mid[1], z), axis_angle_quat((0, 0, 1), ang), margin=0.004))
            tip_c = d * (bl - tip_len / 2 + 0.003)
            regions.append(Region("stab", "box", (tip_len / 2 + 0.003, bw / 2 + 0.002, bt + 0.002),
                                  (tip_c[0], tip_c[1], z), axis_angle_quat((0, 0, 1), ang), margin=0.004))
            regions.append(cylinder_region("grasp", rr + 2 * rt + 0.002, -0.002, 2 * rt + 0.002,
                                           center_xy=ring_c[:2], margin=0.005))
        return tuple(parts), tuple(regions)


class Faucet(ObjectGenerator):
    """A single-lever faucet: base plate, column, arched spout, lever on a hub on top."""

    category = "Faucet"
    PARAMS = {
        "base_radius": (0.025, 0.04),
        "column_height": (0.10, 0.18),
        "column_radius": (0.012, 0.018),
        "spout_length": (0.08, 0.14),
        "spout_rise": (0.02, 0.05),
        "spout_radius": (0.007, 0.01),
        "lever_length": (0.05, 0.09),
    }

    def build(self, p: dict[str, float]) -> tuple[tuple[Part, ...], tuple[Region, ...]]:
        hc, rc = p["column_height"], p["column_radius"]
        chrome = dict(density=3000.0, friction=0.6, rgba=(0.8, 0.8, 0.85, 1.0))
        base = cylinder("base", (0, 0, 0.005), p["base_radius"], 0.005, density=STEEL, friction=0.8,
                        rgba=(0.6, 0.6, 0.65, 1.0))
        column = cylinder("column", (0, 0, hc / 2), rc, hc / 2, **chrome)
        sl, rise = p["spout_length"], p["spout_rise"]
        z_sp = 0.8 * hc
        pts = arc_points((sl / 2, 0, z_sp), (1, 0, 0), (0, 0, 1), sl / 2, rise, math.pi, 0.3, 8)
        spout = capsule_chain("spout", pts, p["spout_radius"], **chrome)
        hub_h = 0.018
        hub = cylinder("hub", (0, 0, hc + hub_h / 2 - 0.002), rc * 1.05, hub_h / 2, **chrome)
        ll = p["lever_length"]
        tilt = math.radians(25)
        z_l = hc + hub_h / 2
        lever = capsule_between("lever", (0, 0, z_l), (-ll * math.cos(tilt), 0, z_l + ll * math.sin(tilt)),
                                0.006, **chrome)
        regions = (
            part_region("openable", hub, pad=0.002, margin=0.005),
            box_region("grasp", (-ll * math.cos(tilt) - 0.01, -0.012, z_l - 0.006),
                       (-rc - 0.003, 0.012, z_l + ll * math.sin(tilt) + 0.01), margin=0.005),
        )
        return (base, column, *spout, hub, lever), regions
