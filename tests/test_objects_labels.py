"""Labels land where they belong: each functional part of each category carries its affordance.

Surface points are sampled on the exposed surface and attributed to the part they lie on; the
checks are written from the geometry (part names, normals, positions), not from the regions.
"""

from __future__ import annotations

import numpy as np
import pytest

from openad_gym.objects.base import ObjectInstance
from openad_gym.objects.geometry import sdf, to_local
from openad_gym.objects.registry import CATEGORY_NAMES, make_object
from openad_gym.vocabulary import TRAIN_LABELS


class Cloud:
    """Sampled surface points of an object with their owning part, normal and hard label name."""

    def __init__(self, obj: ObjectInstance, n: int = 6000, seed: int = 0) -> None:
        self.obj = obj
        self.p, self.n = obj.sample_surface(n, np.random.default_rng(seed))
        dist = np.stack([np.abs(sdf(part, self.p)) for part in obj.parts])
        self.owner = np.array([obj.parts[i].name for i in dist.argmin(axis=0)])
        self.label = np.array(TRAIN_LABELS)[obj.hard_labels(self.p, self.n)]

    def on(self, prefix: str) -> np.ndarray:
        return np.char.startswith(self.owner, prefix)

    def facing(self, direction, cos: float = 0.9) -> np.ndarray:
        d = np.asarray(direction, dtype=float)
        return self.n @ (d / np.linalg.norm(d)) > cos

    def radial_dot(self, axis_xy) -> np.ndarray:
        """cos between the normal and the horizontal direction away from a vertical axis."""
        r = self.p[:, :2] - np.asarray(axis_xy)
        r /= np.maximum(np.linalg.norm(r, axis=1, keepdims=True), 1e-9)
        return np.einsum("ij,ij->i", self.n[:, :2], r)

    def part(self, name: str):
        return next(p for p in self.obj.parts if p.name == name)

    def expect(self, mask: np.ndarray, label: str, min_frac: float = 0.95, what: str = "") -> None:
        assert mask.sum() >= 8, f"{self.obj.category}: too few points on {what or label} ({mask.sum()})"
        frac = float(np.mean(self.label[mask] == label))
        got = dict(zip(*np.unique(self.label[mask], return_counts=True)))
        assert frac >= min_frac, f"{self.obj.category} {what}: {frac:.2f} labelled {label!r}, got {got}"


def check_mug(c: Cloud) -> None:
    p, h = c.obj.params, c.obj.params["height"]
    axis = np.asarray(c.part("bottom").pos[:2])
    r_out = p["radius"] + p["wall"] / 2
    band = max(0.15 * h, 0.012)
    z = c.p[:, 2]
    x_rel = c.p[:, 0] - axis[0]
    c.expect(c.on("handle") & (x_rel > r_out + 0.006), "grasp", what="handle")
    c.expect(c.on("wall") & (c.radial_dot(axis) < -0.8) & (z < h - band - 0.006), "contain", what="inner wall")
    away = (x_rel < 0) | (np.abs(c.p[:, 1]) > p["handle_radius"] + 0.012)
    c.expect(c.on("wall") & (c.radial_dot(axis) > 0.8) & (z < h - band - 0.006) & away, "wrap_grasp", what="outer wall")
    c.expect(c.on("wall") & c.facing((0, 0, 1)) & (z > h - 1e-6), "pourable", what="rim")
    c.expect(c.on("bottom") & c.facing((0, 0, 1)), "contain", what="inner floor")
    c.expect(c.on("bottom") & c.facing((0, 0, -1)), "none", what="underside")


def check_open_vessel(c: Cloud, axis_top: float, pour_from: float) -> None:
    z = c.p[:, 2]
    c.expect(c.on("wall") & (c.radial_dot((0, 0)) < -0.3) & (z < axis_top), "contain", what="inner wall")
    c.expect(c.on("wall") & (c.radial_dot((0, 0)) > 0.3) & (z < axis_top), "wrap_grasp", what="outer wall")
    c.expect(c.on("wall") & (z > pour_from), "pourable", what="rim band")
    c.expect(c.on("bottom") & c.facing((0, 0, -1)), "none", what="underside")


def check_bowl(c: Cloud) -> None:
    h = c.obj.params["height"]
    band = max(0.12 * h, 0.008)
    top = c.obj.bounds()[1][2]
    check_open_vessel(c, h + c.obj.params["wall"] - band - 0.007, top - 0.004)
    c.expect(c.on("bottom") & c.facing((0, 0, 1)), "contain", what="inner floor")


def check_vase(c: Cloud) -> None:
    h = c.obj.params["height"]
    check_open_vessel(c, 0.8 * h, c.obj.bounds()[1][2] - 0.006)


def check_bottle(c: Cloud) -> None:
    p = c.obj.params
    z = c.p[:, 2]
    z_neck = p["body_height"] + p["shoulder_height"]
    z_cap = z_neck + p["neck_height"] - 0.3 * p["cap_height"]
    z_mid = z_neck + 0.6 * (z_cap - z_neck)
    out, inward = c.radial_dot((0, 0)) > 0.8, c.radial_dot((0, 0)) < -0.8
    c.expect(c.on("cap"), "openable", 0.9, what="cap")
    c.expect(c.on("wall0_") & out & (z < p["body_height"] - 0.007), "wrap_grasp", what="body")
    c.expect(c.on("wall0_") & inward, "contain", what="inside")
    c.expect(c.on("wall2_") & out & (z > z_neck + 0.003) & (z < z_mid - 0.006), "grasp", what="neck")
    c.expect(c.on("wall2_") & (z > z_mid + 0.004) & (z < z_cap - 0.003), "pourable", what="upper neck")


def check_trashcan(c: Cloud) -> None:
    h = c.obj.params["height"]
    band = max(0.08 * h, 0.015)
    z = c.p[:, 2]
    c.expect(c.on("lid"), "openable", 0.9, what="lid")
    c.expect(c.on("wall") & (c.radial_dot((0, 0)) < -0.8) & (z < h - band - 0.007), "contain", what="inner wall")
    c.expect(c.on("wall") & c.facing((0, 0, 1)) & (z > h - 1e-6), "pourable", 0.9, what="rim")


def check_bag(c: Cloud) -> None:
    p = c.obj.params
    h, hh = p["height"], p["handle_height"]
    z = c.p[:, 2]
    c.expect(c.on("handle") & (z > h + 0.7 * hh), "grasp", what="handle tops")
    c.expect(c.on("handle") & (z > h + 0.12 * hh) & (z < h + 0.35 * hh), "lift", what="handle legs")
    c.expect(c.on("front") & c.facing((0, 1, 0)) & (z < h - 0.035) & (z > 0.01), "contain", what="inner front wall")
    c.expect(c.on("bottom") & c.facing((0, 0, 1)), "contain", what="inner bottom")
    c.expect(c.on("front") & c.facing((0, -1, 0)) & (z < h - 0.035), "none", what="outer front wall")
    c.expect((c.on("front") | c.on("back")) & (z > h - 0.02) & (np.abs(c.n[:, 2]) < 0.5), "openable", 0.9,
             what="opening rim")


def check_knife(c: Cloud) -> None:
    blade, tip = c.part("blade"), c.part("tip")
    x = c.p[:, 0]
    c.expect(c.on("handle"), "grasp", what="handle")
    c.expect(c.on("blade") & (x > blade.pos[0] - blade.size[0] + 0.02) & (x < tip.pos[0] - 0.008), "cut", what="blade")
    c.expect(c.on("tip") & (x > tip.pos[0] + 0.3 * tip.size[0]), "stab", what="tip")


def check_scissors(c: Cloud) -> None:
    pivot = np.asarray(c.part("pivot").pos)
    c.expect(c.on("ring"), "grasp", what="rings")
    length = c.obj.params["blade_length"]
    tip_len = min(0.02, 0.3 * length)
    for k in (0, 1):
        blade = c.part(f"blade{k}")
        d = to_local(blade, c.p) - 0  # local x runs along the blade
        s = (c.p - pivot) @ (np.asarray(blade.pos) - pivot) / np.linalg.norm(np.asarray(blade.pos) - pivot)
        on = c.on(f"blade{k}") & (np.abs(d[:, 1]) < blade.size[1])
        c.expect(on & (s > 0.018) & (s < length - tip_len - 0.008), "cut", what=f"blade {k}")
        c.expect(on & (s > length - tip_len + 0.006), "stab", what=f"tip {k}")


def check_faucet(c: Cloud) -> None:
    rc = c.obj.params["column_radius"]
    axis = np.asarray(c.part("column").pos[:2])
    dist = np.linalg.norm(c.p[:, :2] - axis, axis=1)
    c.expect(c.on("hub") & c.facing((0, 0, 1)), "openable", what="hub top")
    c.expect(c.on("lever") & (dist > rc + 0.012), "grasp", what="lever")
    c.expect(c.on("base"), "none", what="base")


def check_clock(c: Cloud) -> None:
    c.expect(c.on("face") & c.facing((0, -1, 0)), "display", what="face")
    c.expect(c.on("case") & c.facing((0, 1, 0)), "none", what="back")


def check_display(c: Cloud) -> None:
    c.expect(c.on("panel") & c.facing((0, -1, 0)), "display", what="panel")
    c.expect(c.on("screen") & c.facing((0, 1, 0)), "none", what="back")


def check_earphone(c: Cloud) -> None:
    cs = c.obj.params["cup_size"]
    c.expect(c.on("cushion"), "listen", 0.9, what="cushions")
    c.expect(c.on("band") & (c.p[:, 2] > 2 * cs + 0.03), "grasp", what="band")
    c.expect(c.on("cup") & (c.radial_dot((0, 0)) > 0.9) & (np.abs(c.n[:, 0]) > 0.9), "none", what="cup backs")


def check_keyboard(c: Cloud) -> None:
    c.expect(c.on("key") & c.facing((0, 0, 1)), "press", what="key tops")
    c.expect(c.on("base") & c.facing((0, 0, -1)), "none", what="underside")


def check_laptop(c: Cloud) -> None:
    a = c.obj.params["open_angle"]
    front = (0.0, -np.sin(a), -np.cos(a))
    c.expect(c.on("screen") & c.facing(front), "display", what="screen")
    c.expect(c.on("key") & c.facing((0, 0, 1)), "press", what="key tops")
    c.expect(c.on("base") & c.facing((0, 0, -1)), "none", what="underside")
    c.expect(c.on("lid") & c.facing(-np.asarray(front)), "none", what="lid back")


def check_microwave(c: Cloud) -> None:
    contain = next(r for r in c.obj.regions if r.affordance == "contain")
    c.expect(c.on("top") & c.facing((0, 0, 1)), "support", what="top")
    c.expect(c.on("bottom") & c.facing((0, 0, 1)) & (sdf(contain, c.p) < 1e-6), "contain", what="cavity floor")
    c.expect((c.on("door") | c.on("handle")) & (sdf(contain, c.p) > 0.006), "openable", what="door outside")


def check_cabinet(c: Cloud, inner_prefix: str, door_prefix: str) -> None:
    contain = next(r for r in c.obj.regions if r.affordance == "contain")
    c.expect(c.on(inner_prefix) & c.facing((0, 0, 1)), "contain", what=f"{inner_prefix} tops")
    c.expect(c.on(door_prefix) & (sdf(contain, c.p) > 0.006), "openable", what="doors outside")
    c.expect(c.on("body_back") & c.facing((0, 1, 0)), "none", what="outer back")


def check_door(c: Cloud) -> None:
    leaf = c.part("leaf")
    w = c.obj.params["width"] - 0.002
    x = to_local(leaf, c.p)[:, 0] + leaf.size[0]  # distance from the hinge along the leaf
    c.expect(c.on("lever") | c.on("stem"), "pull", 0.9, what="handles")
    c.expect(c.on("leaf") & (x < 0.65 * w), "pushable", what="leaf near hinge")
    c.expect(c.on("leaf") & (x > 0.75 * w) & (np.abs(c.n[:, 2]) < 0.5), "openable", 0.9, what="leaf free edge")
    c.expect(c.on("stand") & c.facing((0, 0, -1)), "none", what="stand")


def check_bed(c: Cloud) -> None:
    w = c.obj.params["length"] * c.obj.params["width_ratio"]
    mattress = c.part("mattress")
    y = c.p[:, 1] - (mattress.pos[1] - mattress.size[1])  # distance from the mattress's front edge
    top = c.on("mattress") & c.facing((0, 0, 1))
    c.expect(top & (y > 0.35 * w), "layable", what="mattress top")
    c.expect(top & (y < 0.22 * w) & (c.p[:, 0] > mattress.pos[0] - mattress.size[0] + 0.03), "sittable",
             what="mattress edge")
    c.expect(c.on("leg"), "support", what="legs")


def check_chair(c: Cloud) -> None:
    sh = c.obj.params["seat_height"]
    c.expect(c.on("seat") & c.facing((0, 0, 1)) & (c.p[:, 0] > c.part("seat").pos[0] - 0.02), "sittable",
             what="seat top")
    c.expect(c.on("seat") & c.facing((0, 0, -1)), "none", what="seat underside")
    c.expect(c.on("back"), "support", 0.9, what="backrest")
    c.expect(c.on("leg") & (c.p[:, 2] < 0.8 * sh), "move", what="legs")


def check_table(c: Cloud) -> None:
    p = c.obj.params
    c.expect(c.on("top") & c.facing((0, 0, 1)), "support", what="top")
    legs = c.on("leg") | c.on("column") | c.on("foot")
    c.expect(legs & (c.p[:, 2] < p["height"] - p["top_thickness"] - 0.01), "move", what="legs")
    c.expect(c.on("top") & c.facing((0, 0, -1)) & ~legs, "none", 0.9, what="underside")


def check_hat(c: Cloud) -> None:
    p = c.obj.params
    r = p["crown_radius"]
    radial = np.linalg.norm(c.p[:, :2], axis=1)
    c.expect(c.on("crown") & (c.radial_dot((0, 0)) < -0.8) & (c.p[:, 2] > 0.01), "wear", what="inside crown")
    c.expect(c.on("top") & c.facing((0, 0, -1)), "wear", what="inside top")
    c.expect(c.on("brim") & c.facing((0, 0, 1)) & (radial > r + 0.01), "grasp", what="brim")
    c.expect(c.on("crown") & (c.radial_dot((0, 0)) > 0.8) & (c.p[:, 2] > 0.02), "none", what="outside crown")


CHECKS = {
    "Mug": check_mug, "Bowl": check_bowl, "Vase": check_vase, "Bottle": check_bottle,
    "TrashCan": check_trashcan, "Bag": check_bag, "Knife": check_knife, "Scissors": check_scissors,
    "Faucet": check_faucet, "Clock": check_clock, "Display": check_display, "Earphone": check_earphone,
    "Keyboard": check_keyboard, "Laptop": check_laptop, "Microwave": check_microwave,
    "Refrigerator": lambda c: check_cabinet(c, "shelf", "door"),
    "Dishwasher": lambda c: check_cabinet(c, "rack", "door"),
    "StorageFurniture": lambda c: check_cabinet(c, "body_bottom", "drawer"),
    "Door": check_door, "Bed": check_bed, "Chair": check_chair, "Table": check_table, "Hat": check_hat,
}


def test_every_category_has_a_check():
    assert set(CHECKS) == set(CATEGORY_NAMES)


@pytest.mark.parametrize("category", CATEGORY_NAMES)
def test_labels_land_on_the_functional_parts(category):
    for seed in range(3):
        CHECKS[category](Cloud(make_object(category, seed), seed=seed))


def test_normals_from_the_object_match_sampled_normals():
    obj = make_object("Mug", 3)
    pts, nrm = obj.sample_surface(2000, np.random.default_rng(0))
    agree = np.einsum("ij,ij->i", obj.normals_at(pts), nrm)
    assert np.mean(agree > 0.99) > 0.95
    # labelling with normals recovered from the surface gives the same hard labels almost everywhere
    assert np.mean(obj.hard_labels(pts, obj.normals_at(pts)) == obj.hard_labels(pts, nrm)) > 0.98
