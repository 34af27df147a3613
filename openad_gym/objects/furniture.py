"""Furniture and large appliances at model scale (10-30 cm, so they fit on a table).

Bed, Chair, Dishwasher, Door, Refrigerator, StorageFurniture, Table. Fronts face -y (Chair: +x).
"""

from __future__ import annotations

import math

import numpy as np

from openad_gym.objects.base import Part, Region
from openad_gym.objects.builders import (
    FABRIC, FOAM, PLASTIC, WOOD, box, box_region, box_span, capsule_between, cylinder, cylinder_region,
    part_region,
)
from openad_gym.objects.generator import ObjectGenerator
from openad_gym.objects.geometry import axis_angle_quat

UP = (0.0, 0.0, 1.0)
WOODEN = dict(density=WOOD, friction=0.8, rgba=(0.6, 0.45, 0.3, 1.0))
WHITE = dict(density=1200.0, friction=0.8, rgba=(0.92, 0.92, 0.92, 1.0))
GLASS_SHELF = 2500.0
METAL_HANDLE = dict(density=3000.0, friction=0.7, rgba=(0.6, 0.6, 0.62, 1.0))


def _legs(name: str, x: float, y: float, height: float, half: float, inset: float, **material) -> list[Part]:
    """Four square legs under the corners of a [-x, x] x [-y, y] footprint."""
    return [box_span(f"{name}{i}", (sx * (x - inset) - half, sy * (y - inset) - half, 0.0),
                     (sx * (x - inset) + half, sy * (y - inset) + half, height), **material)
            for i, (sx, sy) in enumerate(((-1, -1), (1, -1), (1, 1), (-1, 1)))]


class Hinged:
    """A rigid placement rotated about a vertical (``axis='z'``) or horizontal x axis through ``pivot``."""

    def __init__(self, pivot: tuple[float, float, float], angle: float, axis: str = "z") -> None:
        self.pivot = np.asarray(pivot, dtype=float)
        vec = (0, 0, 1) if axis == "z" else (1, 0, 0)
        self.quat = axis_angle_quat(vec, angle)
        c, s = math.cos(angle), math.sin(angle)
        self.rot = (np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]]) if axis == "z"
                    else np.array([[1, 0, 0], [0, c, -s], [0, s, c]]))

    def at(self, local: tuple[float, float, float]) -> tuple[float, float, float]:
        """Object-frame position of a point given relative to the pivot before rotation."""
        return tuple(self.pivot + self.rot @ np.asarray(local, dtype=float))

    def box(self, name: str, lo: tuple[float, float, float], hi: tuple[float, float, float], **material) -> Part:
        """A box spanning ``lo``..``hi`` relative to the pivot, then rotated."""
        lo_, hi_ = np.asarray(lo, float), np.asarray(hi, float)
        return box(name, self.at(tuple((lo_ + hi_) / 2)), np.abs(hi_ - lo_) / 2, self.quat, **material)

    def region(self, affordance: str, lo, hi, **kw) -> Region:
        """A box region spanning ``lo``..``hi`` relative to the pivot, then rotated."""
        lo_, hi_ = np.asarray(lo, float), np.asarray(hi, float)
        return Region(affordance, "box", tuple(np.abs(hi_ - lo_) / 2), self.at(tuple((lo_ + hi_) / 2)), self.quat, **kw)


def _shell(name: str, w: float, d: float, h: float, t: float, **material) -> list[Part]:
    """An open-front box carcass over [-w/2, w/2] x [-d/2, d/2] x [0, h] with walls of thickness t."""
    x, y = w / 2, d / 2
    return [
        box_span(f"{name}_bottom", (-x, -y, 0), (x, y, t), **material),
        box_span(f"{name}_top", (-x, -y, h - t), (x, y, h), **material),
        box_span(f"{name}_left", (-x, -y, 0), (-x + t, y, h), **material),
        box_span(f"{name}_right", (x - t, -y, 0), (x, y, h), **material),
        box_span(f"{name}_back", (-x, y - t, 0), (x, y, h), **material),
    ]


class Bed(ObjectGenerator):
    """A bed: legs, a frame, a mattress, a headboard and a pillow."""

    category = "Bed"
    PARAMS = {
        "length": (0.18, 0.28),
        "width_ratio": (0.5, 0.8),
        "leg_height": (0.015, 0.035),
        "mattress_thickness": (0.015, 0.03),
        "headboard_height": (0.04, 0.08),
        "pillow_size": (0.2, 0.35),     # pillow length / bed width
    }

    def build(self, p: dict[str, float]) -> tuple[tuple[Part, ...], tuple[Region, ...]]:
        ln, lh, mt = p["length"], p["leg_height"], p["mattress_thickness"]
        w = ln * p["width_ratio"]
        x, y, ft = ln / 2, w / 2, 0.01
        legs = _legs("leg", x, y, lh + 0.002, 0.006, 0.008, **WOODEN)
        frame = box_span("frame", (-x, -y, lh), (x, y, lh + ft), **WOODEN)
        z_m = lh + ft
        mattress = box_span("mattress", (-x + 0.012, -y + 0.004, z_m - 0.001), (x - 0.004, y - 0.004, z_m + mt),
                            density=FOAM * 2, friction=1.0, rgba=(0.95, 0.95, 0.9, 1.0))
        head = box_span("headboard", (-x, -y, 0), (-x + 0.012, y, z_m + mt + p["headboard_height"]), **WOODEN)
        pl = p["pillow_size"] * w
        pillow = Part("pillow", "ellipsoid", (0.022, pl, 0.008), (-x + 0.04, 0, z_m + mt + 0.006),
                      density=FOAM, friction=1.0, rgba=(0.8, 0.85, 0.95, 1.0))
        top = z_m + mt
        edge = -y + 0.3 * w
        regions = (
            box_region("layable", (-x + 0.012, edge, top - 0.002), (x, y, top + 0.02), normal=UP, margin=0.004),
            part_region("layable", pillow, pad=0.002, margin=0.004),
            box_region("sittable", (-x + 0.03, -y - 0.002, top - 0.4 * mt), (x, edge, top + 0.002), margin=0.004),
            box_region("support", (-x - 0.002, -y - 0.002, -0.002), (x + 0.002, y + 0.002, z_m), margin=0.003),
        )
        return (*legs, frame, mattress, head, pillow), regions


class Chair(ObjectGenerator):
    """A chair facing +x: four legs, a seat, a (tilted) backrest, optional armrests."""

    category = "Chair"
    PARAMS = {
        "seat_width": (0.08, 0.12),
        "seat_depth": (0.08, 0.12),
        "seat_height": (0.08, 0.12),
        "seat_thickness": (0.008, 0.014),
        "back_height": (0.07, 0.12),
        "back_tilt": (0.0, 0.25),
        "leg_thickness": (0.006, 0.012),
        "armrests": (0, 1),
    }
    INTEGER_PARAMS = ("armrests",)

    def build(self, p: dict[str, float]) -> tuple[tuple[Part, ...], tuple[Region, ...]]:
        sw, sd, sh, st = p["seat_width"], p["seat_depth"], p["seat_height"], p["seat_thickness"]
        bh, tilt, lt = p["back_height"], p["back_tilt"], p["leg_thickness"]
        x, y = sd / 2, sw / 2
        legs = _legs("leg", x, y, sh + 0.001, lt / 2, lt / 2, **WOODEN)
        seat = box_span("seat", (-x, -y, sh), (x, y, sh + st), density=WOOD, friction=0.9, rgba=(0.7, 0.3, 0.2, 1.0))
        bt = 0.008
        quat = axis_angle_quat((0, 1, 0), -tilt)
        back_c = (-x + bt / 2 - math.sin(tilt) * bh / 2, 0.0, sh + st + math.cos(tilt) * bh / 2 - 0.002)
        back = box("back", back_c, (bt / 2, y, bh / 2 + 0.004), quat, **WOODEN)
        axis = np.array([-math.sin(tilt), 0.0, math.cos(tilt)])
        back_zone = Region("support", "box", (bt / 2 + 0.002, y + 0.002, bh / 2 + 0.002),
                           tuple(np.asarray(back_c) + axis * 0.004), quat, margin=0.004)  # above the seat only
        parts = [*legs, seat, back]
        regions: list[Region] = [
            box_region("sittable", (-x + bt, -y, sh + st - 0.002), (x, y, sh + st + 0.004), normal=UP, margin=0.004),
            back_zone,
            box_region("move", (-x - 0.002, -y - 0.002, -0.002), (x + 0.002, y + 0.002, sh - 0.004), margin=0.004),
        ]
        if p["armrests"]:
            za = sh + st + 0.035
            for k, sy in enumerate((-1.0, 1.0)):
                arm = box_span(f"arm{k}", (-x, sy * y - 0.004, za), (x, sy * y + 0.004, za + 0.006), **WOODEN)
                post = box_span(f"arm_post{k}", (x - 0.008, sy * y - 0.003, sh + st - 0.001), (x - 0.002, sy * y + 0.003, za),
                                **WOODEN)
                parts += [arm, post]
                regions.append(part_region("support", arm, pad=0.002, margin=0.004))
        return tuple(parts), tuple(regions)


class Table(ObjectGenerator):
    """A table: a rectangular top on four legs, or a round top on a pedestal."""

    category = "Table"
    PARAMS = {
        "top_width": (0.15, 0.30),
        "depth_ratio": (0.5, 1.0),
        "height": (0.10, 0.18),
        "top_thickness": (0.008, 0.015),
        "leg_thickness": (0.008, 0.016),
        "round": (0, 1),
    }
    INTEGER_PARAMS = ("round",)

    def build(self, p: dict[str, float]) -> tuple[tuple[Part, ...], tuple[Region, ...]]:
        w, h, tt, lt = p["top_width"], p["height"], p["top_thickness"], p["leg_thickness"]
        d = w * p["depth_ratio"]
        if p["round"]:
            r = min(w, d) / 2
            top = cylinder("top", (0, 0, h - tt / 2), r, tt / 2, **WOODEN)
            legs = [cylinder("column", (0, 0, h / 2), lt, h / 2 - 0.001, **WOODEN),
                    cylinder("foot", (0, 0, 0.004), 0.6 * r, 0.004, **WOODEN)]
            support = cylinder_region("support", r, h - 0.002, h + 0.004, normal=UP, margin=0.004)
        else:
            top = box_span("top", (-w / 2, -d / 2, h - tt), (w / 2, d / 2, h), **WOODEN)
            legs = _legs("leg", w / 2, d / 2, h - tt + 0.001, lt / 2, lt, **WOODEN)
            support = box_region("support", (-w / 2, -d / 2, h - 0.002), (w / 2, d / 2, h + 0.004), normal=UP, margin=0.004)
        move = box_region("move", (-w / 2, -d / 2, -0.002), (w / 2, d / 2, h - tt - 0.003), margin=0.003)
        return (top, *legs), (support, move)


class Door(ObjectGenerator):
    """A door in its frame on a stand: a leaf hinged on the left post, ajar by ``open_angle``, with handles."""

    category = "Door"
    PARAMS = {
        "width": (0.08, 0.12),
        "height": (0.18, 0.28),
        "thickness": (0.006, 0.01),
        "frame": (0.008, 0.014),
        "handle_height": (0.4, 0.55),   # handle height / door height
        "open_angle": (0.0, 0.9),
    }

    def build(self, p: dict[str, float]) -> tuple[tuple[Part, ...], tuple[Region, ...]]:
        w, h, t, f = p["width"], p["height"], p["thickness"], p["frame"]
        plate_t, depth = 0.006, 0.09
        frame_mat = dict(density=WOOD, friction=0.8, rgba=(0.45, 0.3, 0.2, 1.0))
        parts = [
            box_span("stand", (-w / 2 - f - 0.01, -depth / 2, 0), (w / 2 + f + 0.01, depth / 2, plate_t), **frame_mat),
            box_span("post_left", (-w / 2 - f, -t / 2 - 0.004, 0), (-w / 2, t / 2 + 0.004, h + f), **frame_mat),
            box_span("post_right", (w / 2, -t / 2 - 0.004, 0), (w / 2 + f, t / 2 + 0.004, h + f), **frame_mat),
            box_span("lintel", (-w / 2 - f, -t / 2 - 0.004, h), (w / 2 + f, t / 2 + 0.004, h + f), **frame_mat),
        ]
        leaf_w, z0 = w - 0.002, plate_t + 0.002
        hinge = Hinged((-w / 2, 0.0, 0.0), -p["open_angle"], axis="z")  # the leaf swings toward -y
        leaf = hinge.box("leaf", (0.0, -t / 2, z0), (leaf_w, t / 2, h - 0.002),
                         density=WOOD, friction=0.8, rgba=(0.75, 0.6, 0.4, 1.0))
        parts.append(leaf)
        zh = p["handle_height"] * h
        xh = leaf_w - 0.014
        regions: list[Region] = [
            hinge.region("pushable", (0.0, -t / 2 - 0.002, z0), (0.7 * leaf_w, t / 2 + 0.002, h - 0.002), margin=0.004),
            hinge.region("openable", (0.7 * leaf_w, -t / 2 - 0.002, z0), (leaf_w + 0.002, t / 2 + 0.002, h - 0.002),
                         margin=0.004),
        ]
        for k, sy in enumerate((-1.0, 1.0)):
            stem_a = hinge.at((xh, sy * t / 2, zh))
            stem_b = hinge.at((xh, sy * (t / 2 + 0.008), zh))
            stem = capsule_between(f"stem{k}", stem_a, stem_b, 0.002, **METAL_HANDLE)
            lever = capsule_between(f"lever{k}", stem_b, hinge.at((xh - 0.02, sy * (t / 2 + 0.008), zh)), 0.0025,
                                    **METAL_HANDLE)
            parts += [stem, lever]
            regions.append(hinge.region("pull", (xh - 0.026, sy * (t / 2 + 0.0015) - 0.0005, zh - 0.006),
                                        (xh + 0.005, sy * (t / 2 + 0.012), zh + 0.006), margin=0.004))
        return tuple(parts), tuple(regions)


def _hinged_door(name: str, hinge: Hinged, w: float, z0: float, z1: float, t: float, out: float,
                 parts: list[Part], regions: list[Region]) -> None:
    """A door slab (local x in [0, w], local y from 0 to ``out * t``) with a vertical bar handle."""
    door = hinge.box(name, (0.0, min(0.0, out * t), z0), (w, max(0.0, out * t), z1), **WHITE)
    zm, hx, hy = (z0 + z1) / 2, 0.85 * w, out * (t + 0.006)
    a, b = hinge.at((hx, hy, zm - 0.25 * (z1 - z0))), hinge.at((hx, hy, zm + 0.25 * (z1 - z0)))
    handle = capsule_between(f"{name}_handle", a, b, 0.0025, **METAL_HANDLE)
    posts = [capsule_between(f"{name}_post{i}", hinge.at((hx, out * t * 0.5, z)), hinge.at((hx, hy, z)), 0.0018,
                             **METAL_HANDLE) for i, z in enumerate((zm - 0.2 * (z1 - z0), zm + 0.2 * (z1 - z0)))]
    parts += [door, handle, *posts]
    regions += [part_region("openable", door, pad=0.002, margin=0.004),
                part_region("openable", handle, pad=0.003, margin=0.005)]


class Refrigerator(ObjectGenerator):
    """A two-door fridge: freezer on top, fridge below with shelves; doors hinged on the right."""

    category = "Refrigerator"
    PARAMS = {
        "width": (0.10, 0.15),
        "depth": (0.10, 0.14),
        "height": (0.20, 0.30),
        "wall": (0.006, 0.01),
        "freezer_fraction": (0.25, 0.4),
        "door_angle": (0.0, 1.4),      # fridge door, radians open; under 0.3 it is shut
        "shelves": (1, 3),
    }
    INTEGER_PARAMS = ("shelves",)

    def build(self, p: dict[str, float]) -> tuple[tuple[Part, ...], tuple[Region, ...]]:
        w, d, h, t = p["width"], p["depth"], p["height"], p["wall"]
        x, y = w / 2, d / 2
        parts = _shell("body", w, d, h, t, **WHITE)
        zf = h - p["freezer_fraction"] * h
        parts.append(box_span("divider", (-x, -y, zf - t / 2), (x, y, zf + t / 2), **WHITE))
        n = int(p["shelves"])
        for i in range(n):
            zs = t + (zf - t) * (i + 1) / (n + 1)
            parts.append(box_span(f"shelf{i}", (-x + t, -y + 0.01, zs - 0.0015), (x - t, y - t, zs + 0.0015),
                                  density=GLASS_SHELF, friction=0.6, rgba=(0.8, 0.9, 0.95, 0.8)))
        regions: list[Region] = [
            box_region("contain", (-x + t, -y, t), (x - t, y - t, zf - t / 2), margin=0.004),
            box_region("contain", (-x + t, -y, zf + t / 2), (x - t, y - t, h - t), margin=0.004),
        ]
        angle = p["door_angle"] if p["door_angle"] >= 0.3 else 0.0
        dt = 0.008
        # Doors hinge on the right front edge and swing toward -y; local x runs leftwards.
        fridge = Hinged((x, -y, 0.0), math.pi + angle)
        freezer = Hinged((x, -y, 0.0), math.pi)
        # Rotated by pi, the door's local +y points to the front (-y).
        _hinged_door("door", fridge, w, 0.0, zf - 0.001, dt, 1.0, parts, regions)
        _hinged_door("freezer_door", freezer, w, zf + 0.001, h, dt, 1.0, parts, regions)
        return tuple(parts), tuple(regions)


class Dishwasher(ObjectGenerator):
    """A dishwasher: a carcass on a plinth with racks and a drop-down door hinged at the bottom."""

    category = "Dishwasher"
    PARAMS = {
        "width": (0.12, 0.18),
        "depth": (0.12, 0.18),
        "height": (0.15, 0.22),
        "wall": (0.006, 0.01),
        "plinth": (0.01, 0.02),
        "door_angle": (0.0, 1.5),     # radians folded down; under 0.3 it is shut
        "racks": (1, 2),
    }
    INTEGER_PARAMS = ("racks",)

    def build(self, p: dict[str, float]) -> tuple[tuple[Part, ...], tuple[Region, ...]]:
        w, d, h, t, pl = p["width"], p["depth"], p["height"], p["wall"], p["plinth"]
        x, y = w / 2, d / 2
        parts = _shell("body", w, d, h, t, **WHITE)
        parts.append(box_span("plinth", (-x, -y, 0), (x, y, pl + t), **WHITE))
        z0 = pl + t
        n = int(p["racks"])
        for i in range(n):
            zr = z0 + (h - t - z0) * (0.3 + 0.4 * i)
            parts.append(box_span(f"rack{i}", (-x + t, -y + 0.01, zr - 0.002), (x - t, y - t - 0.005, zr + 0.002),
                                  density=1500.0, friction=0.6, rgba=(0.6, 0.6, 0.65, 1.0)))
        regions: list[Region] = [box_region("contain", (-x + t, -y, z0), (x - t, y - t, h - t), margin=0.004)]
        angle = p["door_angle"] if p["door_angle"] >= 0.3 else 0.0
        dt = 0.01
        # The door hinges about the x axis on the front bottom edge and folds toward -y.
        hinge = Hinged((0.0, -y, pl), angle, axis="x")
        door = hinge.box("door", (-x, -dt, 0.0), (x, 0.0, h - pl), **WHITE)
        a = hinge.at((-0.6 * x, -dt - 0.006, h - pl - 0.014))
        b = hinge.at((0.6 * x, -dt - 0.006, h - pl - 0.014))
        handle = capsule_between("door_handle", a, b, 0.0025, **METAL_HANDLE)
        parts += [door, handle]
        regions += [part_region("openable", door, pad=0.002, margin=0.004),
                    part_region("openable", handle, pad=0.003, margin=0.005)]
        return tuple(parts), tuple(regions)


class StorageFurniture(ObjectGenerator):
    """A cabinet: open shelves on top, a stack of closed drawers with knobs below."""

    category = "StorageFurniture"
    PARAMS = {
        "width": (0.15, 0.30),
        "depth": (0.08, 0.14),
        "height": (0.12, 0.25),
        "wall": (0.006, 0.012),
        "drawers": (1, 3),
        "open_rows": (1, 2),
    }
    INTEGER_PARAMS = ("drawers", "open_rows")

    def build(self, p: dict[str, float]) -> tuple[tuple[Part, ...], tuple[Region, ...]]:
        w, d, h, t = p["width"], p["depth"], p["height"], p["wall"]
        x, y = w / 2, d / 2
        nd, no = int(p["drawers"]), int(p["open_rows"])
        rows = nd + no
        parts = _shell("body", w, d, h, t, **WOODEN)
        pitch = (h - t) / rows
        regions: list[Region] = [box_region("contain", (-x + t, -y, t), (x - t, y - t, h - t), margin=0.004)]
        for i in range(1, rows):
            z = i * pitch + t / 2
            parts.append(box_span(f"shelf{i}", (-x + t / 2, -y, z - t / 2), (x - t / 2, y - t / 2, z + t / 2), **WOODEN))
        for i in range(nd):
            z0, z1 = i * pitch + t + 0.001, (i + 1) * pitch - 0.001
            front = box_span(f"drawer{i}", (-x + t + 0.001, -y - 0.008, z0), (x - t - 0.001, -y, z1),
                             density=WOOD, friction=0.8, rgba=(0.7, 0.55, 0.35, 1.0))
            knob = Part(f"knob{i}", "sphere", (0.005, 0.0, 0.0), (0.0, -y - 0.012, (z0 + z1) / 2), **METAL_HANDLE)
            parts += [front, knob]
            regions += [part_region("openable", front, pad=0.002, margin=0.004),
                        part_region("openable", knob, pad=0.003, margin=0.005)]
        return tuple(parts), tuple(regions)
