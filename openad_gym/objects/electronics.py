"""Electronics: Clock, Display, Earphone, Keyboard, Laptop, Microwave. Screens face -y (the front)."""

from __future__ import annotations

import math

import numpy as np

from openad_gym.objects.base import Part, Region
from openad_gym.objects.builders import (
    FOAM, PLASTIC, arc_points, box, box_region, box_span, capsule_between, capsule_chain,
    cylinder, part_region,
)
from openad_gym.objects.generator import ObjectGenerator
from openad_gym.objects.geometry import axis_angle_quat

FRONT = (0.0, -1.0, 0.0)
UP = (0.0, 0.0, 1.0)
DARK = (0.12, 0.12, 0.14, 1.0)
SCREEN = (0.05, 0.1, 0.2, 1.0)
HAND_DENSITY = 2000.0


def key_grid(name: str, x0: float, x1: float, y0: float, y1: float, z: float, rows: int, cols: int,
             key_height: float, gap: float, spacebar: bool = True, **material) -> list[Part]:
    """A grid of key boxes on the plane z over [x0, x1] x [y0, y1]; the front row gets a space bar."""
    px, py = (x1 - x0) / cols, (y1 - y0) / rows
    keys = []
    for row in range(rows):
        cells = [(c, c + 1) for c in range(cols)]
        if spacebar and row == 0 and cols >= 8:
            cells = [(c, c + 1) for c in range(3)] + [(3, cols - 3)] + [(c, c + 1) for c in range(cols - 3, cols)]
        for c0, c1 in cells:
            keys.append(box_span(f"{name}{row}_{c0}", (x0 + c0 * px + gap / 2, y0 + row * py + gap / 2, z - 0.001),
                                 (x0 + c1 * px - gap / 2, y0 + (row + 1) * py - gap / 2, z + key_height),
                                 **material))
    return keys


class Clock(ObjectGenerator):
    """A desk clock: a round face standing on a box foot, with two hands on the front."""

    category = "Clock"
    PARAMS = {
        "radius": (0.05, 0.10),
        "depth": (0.025, 0.05),
        "foot_width": (0.6, 1.0),    # foot half width / radius
        "foot_height": (0.01, 0.02),
        "bezel": (0.003, 0.01),
        "hour_angle": (0.0, 2 * math.pi),
    }

    def build(self, p: dict[str, float]) -> tuple[tuple[Part, ...], tuple[Region, ...]]:
        r, d, fh = p["radius"], p["depth"], p["foot_height"]
        zc = fh + r
        case = cylinder("case", (0, 0, zc), r, d / 2, axis=FRONT, density=600.0, friction=0.8,
                        rgba=(0.55, 0.35, 0.2, 1.0))
        foot = box_span("foot", (-p["foot_width"] * r, -d / 2 - 0.01, 0), (p["foot_width"] * r, d / 2 + 0.01, fh + 0.01),
                        density=600.0, friction=0.9, rgba=(0.4, 0.25, 0.15, 1.0))
        face_r = r - p["bezel"]
        face = cylinder("face", (0, -d / 2, zc), face_r, 0.001, axis=FRONT, density=PLASTIC,
                        rgba=(0.95, 0.95, 0.9, 1.0))
        parts = [case, foot, face]
        for name, length, ang in (("hour", 0.5, p["hour_angle"]), ("minute", 0.8, 2.7 * p["hour_angle"])):
            half = length * face_r / 2
            dx, dz = math.sin(ang), math.cos(ang)
            parts.append(box(f"hand_{name}", (dx * half, -d / 2 - 0.0015, zc + dz * half), (0.0015, 0.001, half),
                             axis_angle_quat((0, 1, 0), ang), density=HAND_DENSITY, rgba=DARK))
        display = Region("display", "cylinder", (face_r + 0.001, 0.004, 0.0), (0, -d / 2, zc),
                         axis_angle_quat((1, 0, 0), math.pi / 2), normal=FRONT, margin=0.004)
        return tuple(parts), (display,)


class Display(ObjectGenerator):
    """A monitor: a screen box with an inset panel, on a neck and a base plate."""

    category = "Display"
    PARAMS = {
        "width": (0.22, 0.40),
        "aspect": (0.5, 0.7),          # screen height / width
        "thickness": (0.012, 0.03),
        "neck_height": (0.04, 0.09),
        "base_depth": (0.10, 0.16),
        "bezel": (0.005, 0.015),
    }

    def build(self, p: dict[str, float]) -> tuple[tuple[Part, ...], tuple[Region, ...]]:
        w, t, bz = p["width"], p["thickness"], p["bezel"]
        hs, zn = p["aspect"] * w, p["neck_height"]
        mat = dict(density=700.0, friction=0.8, rgba=DARK)
        base = box_span("base", (-0.3 * w, -p["base_depth"] / 2, 0), (0.3 * w, p["base_depth"] / 2, 0.01), **mat)
        neck = box_span("neck", (-0.02, t / 2 - 0.004, 0.005), (0.02, t / 2 + 0.014, zn + 0.4 * hs), **mat)
        screen = box_span("screen", (-w / 2, -t / 2, zn), (w / 2, t / 2, zn + hs), **mat)
        panel = box_span("panel", (-w / 2 + bz, -t / 2 - 0.0015, zn + bz), (w / 2 - bz, -t / 2 + 0.001, zn + hs - bz),
                         density=700.0, rgba=SCREEN)
        display = box_region("display", (-w / 2 + bz, -t / 2 - 0.003, zn + bz), (w / 2 - bz, -t / 2, zn + hs - bz),
                             normal=FRONT, margin=0.004)
        return (base, neck, screen, panel), (display,)


class Earphone(ObjectGenerator):
    """Over-ear headphones standing on their cups: box cups with cushions, an arched capsule band."""

    category = "Earphone"
    PARAMS = {
        "half_span": (0.07, 0.095),    # cup centre distance from the middle
        "band_rise": (0.08, 0.12),
        "band_radius": (0.005, 0.009),
        "cup_size": (0.03, 0.042),     # cup half height
        "cup_thickness": (0.02, 0.032),
        "cushion_ratio": (0.7, 0.95),
    }

    def build(self, p: dict[str, float]) -> tuple[tuple[Part, ...], tuple[Region, ...]]:
        s, cs, ct = p["half_span"], p["cup_size"], p["cup_thickness"]
        shell = dict(density=500.0, friction=0.8, rgba=DARK)
        parts: list[Part] = []
        regions: list[Region] = []
        cr = p["cushion_ratio"] * cs * 0.95
        for k, sign in enumerate((-1.0, 1.0)):
            cup = box(f"cup{k}", (sign * s, 0, cs), (ct / 2, 0.85 * cs, cs), **shell)
            cushion = cylinder(f"cushion{k}", (sign * (s - ct / 2 - 0.006), 0, cs), cr, 0.008, axis=(1, 0, 0),
                               density=FOAM, friction=1.0, rgba=(0.3, 0.3, 0.32, 1.0))
            parts += [cup, cushion]
            regions.append(part_region("listen", cushion, pad=0.002, margin=0.005))
        pts = arc_points((0, 0, 1.6 * cs), (1, 0, 0), (0, 0, 1), s, p["band_rise"] + 0.4 * cs, 0.0, math.pi, 13)
        parts += capsule_chain("band", pts, p["band_radius"], **shell)
        top = 1.6 * cs + p["band_rise"] + 0.4 * cs
        regions.append(box_region("grasp", (-s - 0.03, -0.03, 2 * cs + 0.015), (s + 0.03, 0.03, top + 0.03), margin=0.008))
        return tuple(parts), tuple(regions)


class Keyboard(ObjectGenerator):
    """A keyboard: a base slab and a grid of key caps with a space bar."""

    category = "Keyboard"
    PARAMS = {
        "width": (0.28, 0.44),
        "depth": (0.10, 0.16),
        "base_height": (0.01, 0.02),
        "rows": (4, 6),
        "cols": (10, 15),
        "key_height": (0.004, 0.008),
        "key_gap": (0.002, 0.004),
    }
    INTEGER_PARAMS = ("rows", "cols")

    def build(self, p: dict[str, float]) -> tuple[tuple[Part, ...], tuple[Region, ...]]:
        w, d, bh, kh = p["width"], p["depth"], p["base_height"], p["key_height"]
        border = 0.01
        base = box_span("base", (-w / 2, -d / 2, 0), (w / 2, d / 2, bh), density=900.0, friction=0.9, rgba=DARK)
        keys = key_grid("key", -w / 2 + border, w / 2 - border, -d / 2 + border, d / 2 - border, bh,
                        int(p["rows"]), int(p["cols"]), kh, p["key_gap"], density=PLASTIC, rgba=(0.85, 0.85, 0.85, 1.0))
        press = box_region("press", (-w / 2 + border, -d / 2 + border, bh + 0.4 * kh),
                           (w / 2 - border, d / 2 - border, bh + kh + 0.002), margin=0.002)
        return (base, *keys), (press,)


class Laptop(ObjectGenerator):
    """An open laptop: base with keys and touchpad, lid hinged at the back, opened by ``open_angle``."""

    category = "Laptop"
    PARAMS = {
        "width": (0.28, 0.38),
        "depth": (0.19, 0.25),
        "base_thickness": (0.012, 0.02),
        "lid_thickness": (0.005, 0.009),
        "open_angle": (1.75, 2.05),    # angle between base and lid (pi/2 = upright)
        "bezel": (0.006, 0.015),
        "cols": (11, 14),
    }
    INTEGER_PARAMS = ("cols",)

    def build(self, p: dict[str, float]) -> tuple[tuple[Part, ...], tuple[Region, ...]]:
        w, d, bt, lt, a, bz = (p[k] for k in ("width", "depth", "base_thickness", "lid_thickness", "open_angle", "bezel"))
        shell = dict(density=1000.0, friction=0.8, rgba=(0.6, 0.62, 0.65, 1.0))
        base = box_span("base", (-w / 2, -d / 2, 0), (w / 2, d / 2, bt), **shell)
        ky0 = -d / 2 + 0.42 * d
        keys = key_grid("key", -w / 2 + 0.02, w / 2 - 0.02, ky0, d / 2 - 0.02, bt, 5, int(p["cols"]), 0.0025, 0.002,
                        density=PLASTIC, rgba=DARK)
        pad = box_span("touchpad", (-0.05, -d / 2 + 0.03, bt - 0.001), (0.05, ky0 - 0.02, bt + 0.001),
                       density=PLASTIC, rgba=(0.5, 0.52, 0.55, 1.0))
        hinge = np.array([0.0, d / 2 - 0.004, bt])
        along = np.array([0.0, -math.cos(a), math.sin(a)])      # from the hinge up the lid
        front = np.array([0.0, -math.sin(a), -math.cos(a)])     # the screen side's normal
        quat = axis_angle_quat((1, 0, 0), math.pi / 2 - a)
        lid_c = hinge + along * (d / 2) + front * (lt / 2)
        lid = box("lid", lid_c, (w / 2, lt / 2, d / 2), quat, **shell)
        scr_c = lid_c + front * (lt / 2 + 0.0005)
        screen = box("screen", scr_c, (w / 2 - bz, 0.001, d / 2 - bz), quat, density=1000.0, rgba=SCREEN)
        hinge_bar = cylinder("hinge", hinge, 0.006, w / 2 - 0.03, axis=(1, 0, 0), **shell)
        regions = (
            Region("display", "box", (w / 2 - bz, 0.003, d / 2 - bz), tuple(scr_c), quat, normal=tuple(front),
                   margin=0.004),
            box_region("press", (-w / 2 + 0.02, ky0, bt + 0.001), (w / 2 - 0.02, d / 2 - 0.02, bt + 0.004), margin=0.002),
            box_region("press", (-0.05, -d / 2 + 0.03, bt), (0.05, ky0 - 0.02, bt + 0.003), margin=0.002, normal=UP),
        )
        return (base, *keys, pad, lid, screen, hinge_bar), regions


class Microwave(ObjectGenerator):
    """A microwave oven: a box shell with a cavity, a side control block and a hinged door."""

    category = "Microwave"
    PARAMS = {
        "width": (0.32, 0.48),
        "depth": (0.25, 0.36),
        "height": (0.18, 0.28),
        "wall": (0.008, 0.014),
        "panel_fraction": (0.2, 0.28),
        "door_angle": (0.0, 1.6),      # radians open; under 0.35 the door is shut
    }

    def build(self, p: dict[str, float]) -> tuple[tuple[Part, ...], tuple[Region, ...]]:
        w, d, h, t = p["width"], p["depth"], p["height"], p["wall"]
        x0, x1, y0, y1 = -w / 2, w / 2, -d / 2, d / 2
        xp = x1 - p["panel_fraction"] * w
        shell = dict(density=2000.0, friction=0.8, rgba=(0.85, 0.85, 0.87, 1.0))
        parts = [
            box_span("bottom", (x0, y0, 0), (x1, y1, t), **shell),
            box_span("top", (x0, y0, h - t), (x1, y1, h), **shell),
            box_span("left", (x0, y0, 0), (x0 + t, y1, h), **shell),
            box_span("right", (x1 - t, y0, 0), (x1, y1, h), **shell),
            box_span("back", (x0, y1 - t, 0), (x1, y1, h), **shell),
            box_span("panel", (xp, y0, t), (x1 - t, y1 - t, h - t), density=300.0, friction=0.8, rgba=(0.3, 0.3, 0.32, 1.0)),
        ]
        for i, bz in enumerate((0.65, 0.5, 0.35)):
            parts.append(cylinder(f"knob{i}", ((xp + x1) / 2, y0 - 0.006, bz * h), 0.012, 0.006, axis=FRONT,
                                  density=PLASTIC, rgba=DARK))
        angle = p["door_angle"] if p["door_angle"] >= 0.35 else 0.0
        dt, dw = 0.016, xp - x0
        hinge = np.array([x0, y0, 0.0])
        rot = axis_angle_quat((0, 0, 1), -angle)
        c, s = math.cos(-angle), math.sin(-angle)

        def place(local: tuple[float, float, float]) -> tuple[float, float, float]:
            return (hinge[0] + c * local[0] - s * local[1], hinge[1] + s * local[0] + c * local[1], local[2])

        door = box("door", place((dw / 2, -dt / 2, h / 2)), (dw / 2, dt / 2, h / 2), rot,
                   density=700.0, friction=0.8, rgba=(0.15, 0.15, 0.18, 1.0))
        a = place((dw - 0.025, -dt - 0.012, 0.25 * h))
        b = place((dw - 0.025, -dt - 0.012, 0.75 * h))
        handle = capsule_between("handle", a, b, 0.006, density=PLASTIC, rgba=(0.7, 0.7, 0.72, 1.0))
        posts = [capsule_between(f"handle_post{i}", place((dw - 0.025, -dt + 0.002, z * h)),
                                 place((dw - 0.025, -dt - 0.012, z * h)), 0.004, density=PLASTIC)
                 for i, z in enumerate((0.3, 0.7))]
        parts += [door, handle, *posts]
        regions = (
            box_region("contain", (x0 + t, y0, t), (xp, y1 - t, h - t), margin=0.005),
            part_region("openable", door, pad=0.002, margin=0.004),
            part_region("openable", handle, pad=0.004, margin=0.006),
            box_region("support", (x0, y0, h - 0.002), (x1, y1, h + 0.002), normal=UP, margin=0.004),
        )
        return tuple(parts), regions
