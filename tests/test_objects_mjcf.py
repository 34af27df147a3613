"""Objects in real MuJoCo: they compile, come to rest on a table, and containers hold a sphere."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from openad_gym.objects.mjcf import add_object, object_geom_ids, standalone_spec
from openad_gym.objects.registry import CATEGORY_NAMES, make_object

CONTAINERS = ("Mug", "Bowl", "Vase", "TrashCan", "Bag")


def _world_corners(obj, pos: np.ndarray, quat: np.ndarray) -> np.ndarray:
    lo, hi = obj.bounds()
    corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
    rot = np.zeros(9)
    mujoco.mju_quat2Mat(rot, quat)
    return corners @ rot.reshape(3, 3).T + pos


def _step(model: mujoco.MjModel, data: mujoco.MjData, seconds: float) -> None:
    for _ in range(int(round(seconds / model.opt.timestep))):
        mujoco.mj_step(model, data)


def test_geoms_are_named_and_collide():
    obj = make_object("Mug", 0)
    spec = mujoco.MjSpec()
    holder = spec.worldbody.add_body(name="holder", pos=[0.3, 0, 0])
    body = add_object(holder, obj, name="cup", pos=(0, 0, 0.1), free=False, condim=6)
    assert body.name == "cup"
    model = spec.compile()
    ids = object_geom_ids(model, "cup")
    assert len(ids) == len(obj.parts)
    for gid, part in zip(ids, obj.parts):
        assert model.geom(int(gid)).name == f"cup/{part.name}"
        assert model.geom_contype[gid] == 1 and model.geom_conaffinity[gid] == 1 and model.geom_condim[gid] == 6
        assert model.geom_friction[gid][0] == pytest.approx(part.friction)
    assert model.njnt == 0  # not free
    with pytest.raises(ValueError, match="no geoms named 'object/'"):
        object_geom_ids(model, "object")
    with pytest.raises(ValueError, match="condim"):
        add_object(spec, obj, name="other", condim=5)
    with pytest.raises(ValueError, match="MjSpec or MjsBody"):
        add_object("world", obj)


@pytest.mark.parametrize("category", CATEGORY_NAMES)
def test_settles_on_a_table_and_stays(category):
    for seed in (0, 1):
        obj = make_object(category, seed)
        model = standalone_spec(obj).compile()
        data = mujoco.MjData(model)
        bid = model.body("object").id
        mass = model.body_subtreemass[bid]
        assert 0.005 < mass < 20.0, f"{category}: implausible mass {mass:.3f} kg"
        _step(model, data, 1.0)
        before = _world_corners(obj, data.xpos[bid].copy(), data.xquat[bid].copy())
        _step(model, data, 0.5)
        after = _world_corners(obj, data.xpos[bid], data.xquat[bid])
        assert np.abs(after - before).max() < 1e-3, f"{category} seed {seed} still moving"
        assert abs(data.xpos[bid][2]) < 3e-3  # resting where it was built, not fallen over
        assert abs(data.xquat[bid][0]) > np.cos(np.radians(3) / 2)


def _drop_sphere(obj, radius: float = 0.009) -> tuple[mujoco.MjModel, mujoco.MjData, int, np.ndarray]:
    contain = next(r for r in obj.regions if r.affordance == "contain")
    lo, hi = obj.bounds()
    spec = standalone_spec(obj)
    ball = spec.worldbody.add_body(name="ball", pos=[contain.pos[0], contain.pos[1], hi[2] + 0.01])
    ball.add_freejoint()
    # A stiff contact (time constant 5 ms) keeps a fast ball from tunnelling through a thin floor;
    # the ball's priority makes its contact parameters the pair's (MuJoCo 4 has no solmix).
    ball.add_geom(type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[radius, 0, 0], density=1000.0, condim=4,
                  solref=[0.005, 1.0], priority=1)
    model = spec.compile()
    return model, mujoco.MjData(model), model.body("ball").id, np.asarray(contain.pos)


@pytest.mark.parametrize("category", CONTAINERS)
def test_containers_hold_a_dropped_sphere(category):
    for seed in (0, 1, 2):
        obj = make_object(category, seed)
        model, data, ball, centre = _drop_sphere(obj)
        _step(model, data, 1.5)
        p = data.xpos[ball]
        lo, hi = obj.bounds()
        contain = next(r for r in obj.regions if r.affordance == "contain")
        radial = float(np.hypot(*(p[:2] - centre[:2])))
        half_width = contain.size[0] if contain.kind == "cylinder" else float(np.hypot(*contain.size[:2]))
        assert radial < half_width, f"{category} seed {seed}: ball left the cavity ({p})"
        assert p[2] < hi[2] and p[2] > 0.0, f"{category} seed {seed}: ball not inside ({p})"
        speed = np.linalg.norm(data.qvel[model.body("ball").dofadr[0]:][:3])
        assert speed < 0.05, f"{category} seed {seed}: ball still moving at {speed:.3f} m/s"


def test_mug_handle_leaves_a_hole_a_finger_fits_through():
    from openad_gym.objects.geometry import union_sdf

    for seed in range(5):
        mug = make_object("Mug", seed)
        handle = [p for p in mug.parts if p.name.startswith("handle")]
        cz = float(np.mean([p.pos[2] for p in handle]))
        axis_x = next(p.pos[0] for p in mug.parts if p.name == "bottom")
        wall_out = mug.params["radius"] + mug.params["wall"] / 2
        x = np.linspace(axis_x + wall_out, mug.bounds()[1][0], 400)  # from the outer wall to the handle
        probe = np.stack([x, np.zeros_like(x), np.full_like(x, cz)], axis=1)
        clearance = union_sdf(mug.parts, probe)
        best = probe[clearance.argmax()]
        assert clearance.max() >= 0.009, f"seed {seed}: hole radius {clearance.max():.4f} m"
        # a finger-sized rod (radius 9 mm) along y through that point touches nothing
        y = np.linspace(-0.06, 0.06, 121)
        rod = np.stack([np.full_like(y, best[0]), y, np.full_like(y, cz)], axis=1)
        assert union_sdf(mug.parts, rod).min() >= 0.009
        # and the hole is closed around the rod: the handle lies beyond it in +x
        assert max(p.pos[0] for p in handle) > best[0]


def test_standalone_scene_with_a_floor():
    obj = make_object("Bowl", 0)
    model = standalone_spec(obj, table=False).compile()
    assert model.geom("floor").type == mujoco.mjtGeom.mjGEOM_PLANE
    assert model.njnt == 1 and model.jnt_type[0] == mujoco.mjtJoint.mjJNT_FREE
