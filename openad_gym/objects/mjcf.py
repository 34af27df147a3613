"""MuJoCo model building for objects: one body per object, one geom per part, through ``mujoco.MjSpec``."""

from __future__ import annotations

from typing import Sequence

import mujoco
import numpy as np

from openad_gym.objects.base import ObjectInstance

GEOM_TYPES = {
    "box": mujoco.mjtGeom.mjGEOM_BOX,
    "capsule": mujoco.mjtGeom.mjGEOM_CAPSULE,
    "cylinder": mujoco.mjtGeom.mjGEOM_CYLINDER,
    "sphere": mujoco.mjtGeom.mjGEOM_SPHERE,
    "ellipsoid": mujoco.mjtGeom.mjGEOM_ELLIPSOID,
}
TORSION_FRICTION = 0.005
ROLLING_FRICTION = 0.0001
TABLE_HALF = (0.5, 0.5, 0.02)


def add_object(spec_or_body: mujoco.MjSpec | mujoco.MjsBody, obj: ObjectInstance, name: str = "object",
               pos: Sequence[float] = (0.0, 0.0, 0.0), quat: Sequence[float] = (1.0, 0.0, 0.0, 0.0),
               free: bool = True, condim: int = 4) -> mujoco.MjsBody:
    """Attach ``obj`` as a body named ``name`` (with a freejoint ``f"{name}/free"`` when ``free``).

    Each part becomes a colliding geom ``f"{name}/{part.name}"`` with the part's density,
    friction (sliding; small torsional and rolling terms) and colour. ``condim`` is 3, 4 or 6.
    """
    if isinstance(spec_or_body, mujoco.MjSpec):
        parent = spec_or_body.worldbody
    elif isinstance(spec_or_body, mujoco.MjsBody):
        parent = spec_or_body
    else:
        raise ValueError(f"add_object: expected an MjSpec or MjsBody, got {type(spec_or_body).__name__}")
    if condim not in (1, 3, 4, 6):
        raise ValueError(f"add_object: condim must be 1, 3, 4 or 6, got {condim}")
    if not name or "/" in name:
        raise ValueError(f"add_object: name must be non-empty without '/', got {name!r}")
    body = parent.add_body(name=name, pos=[float(v) for v in pos], quat=[float(v) for v in quat])
    if free:
        body.add_freejoint(name=f"{name}/free")
    if obj.shape is not None:
        if not isinstance(spec_or_body, mujoco.MjSpec):
            raise ValueError("add_object: a mesh object needs the MjSpec (its meshes are the spec's assets)")
        _add_mesh_geoms(spec_or_body, body, obj, name, condim)
        return body
    for part in obj.parts:
        body.add_geom(
            name=f"{name}/{part.name}",
            type=GEOM_TYPES[part.kind],
            size=[float(v) for v in part.size],
            pos=[float(v) for v in part.pos],
            quat=[float(v) for v in part.quat],
            density=float(part.density),
            friction=[float(part.friction), TORSION_FRICTION, ROLLING_FRICTION],
            condim=condim,
            contype=1,
            conaffinity=1,
            rgba=[float(v) for v in part.rgba],
        )
    return body


MESH_DENSITY = 700.0
"""kg / m^3 of a mesh object without a ``density`` in its ``meta`` (the procedural parts' default)."""
MESH_FRICTION = 0.8
MESH_RGBA = (0.7, 0.7, 0.7, 1.0)


def _add_mesh_geoms(spec: mujoco.MjSpec, body: mujoco.MjsBody, obj: ObjectInstance, name: str, condim: int) -> None:
    """The visual surface (seen by cameras, no contacts, no mass) and the convex collision pieces
    (contacts, mass and inertia from the density; hidden in geom group 3) of a mesh object."""
    from openad_gym.objects.convex import DecompositionSettings

    shape = obj.shape
    settings = DecompositionSettings(**obj.meta.get("convex", {}))
    density = float(obj.meta.get("density", MESH_DENSITY))
    spec.add_mesh(name=f"{name}/surface", uservert=shape.vertices.ravel().tolist(),
                  userface=shape.faces.ravel().tolist())
    body.add_geom(name=f"{name}/surface", type=mujoco.mjtGeom.mjGEOM_MESH, meshname=f"{name}/surface",
                  contype=0, conaffinity=0, density=0.0, rgba=list(MESH_RGBA), group=0)
    for i, (v, f) in enumerate(shape.collision_pieces(settings)):
        spec.add_mesh(name=f"{name}/piece{i}", uservert=v.ravel().tolist(), userface=f.ravel().tolist())
        body.add_geom(name=f"{name}/piece{i}", type=mujoco.mjtGeom.mjGEOM_MESH, meshname=f"{name}/piece{i}",
                      density=density, friction=[MESH_FRICTION, TORSION_FRICTION, ROLLING_FRICTION], condim=condim,
                      contype=1, conaffinity=1, rgba=[0.5, 0.5, 0.5, 0.0], group=3)


def object_geom_ids(model: mujoco.MjModel, name: str = "object") -> np.ndarray:
    """Sorted geom ids (int64) of the object added as ``name`` (ValueError if it has none)."""
    prefix = f"{name}/"
    ids = [i for i in range(model.ngeom)
           if (mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, i) or "").startswith(prefix)]
    if not ids:
        raise ValueError(f"object_geom_ids: no geoms named {prefix!r}* in the model")
    return np.asarray(ids, dtype=np.int64)


def standalone_spec(obj: ObjectInstance, table: bool = True, name: str = "object",
                    free: bool = True, drop_height: float = 0.0005, timestep: float = 0.002) -> mujoco.MjSpec:
    """A small scene: a static table top at z = 0 (or a floor plane), a light, and the object on it."""
    spec = mujoco.MjSpec()
    spec.modelname = f"{obj.category}_scene"
    spec.option.timestep = timestep
    world = spec.worldbody
    world.add_light(name="light", pos=[0.0, -0.5, 1.5], dir=[0.0, 0.3, -1.0])
    if table:
        world.add_geom(name="table", type=mujoco.mjtGeom.mjGEOM_BOX, size=list(TABLE_HALF),
                       pos=[0.0, 0.0, -TABLE_HALF[2]], friction=[0.8, TORSION_FRICTION, ROLLING_FRICTION],
                       rgba=[0.55, 0.45, 0.35, 1.0], condim=4)
    else:
        world.add_geom(name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[2.0, 2.0, 0.1],
                       friction=[0.8, TORSION_FRICTION, ROLLING_FRICTION], rgba=[0.5, 0.5, 0.5, 1.0], condim=4)
    add_object(spec, obj, name=name, pos=(0.0, 0.0, drop_height), free=free)
    return spec
