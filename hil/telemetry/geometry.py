"""The robot's geometry for the 3D view, from the MuJoCo model the plant runs.

Every geom of a body becomes one static Rerun primitive under the body's entity
(``<root>/<body>/<geom>``), placed in the body frame: boxes, capsules, cylinders, spheres and
ellipsoids as Rerun's own shapes, meshes as ``Mesh3D`` (vertices in the body frame). The
body's pose is the entity's ``Transform3D``, logged per frame by :mod:`hil.telemetry.poses`
for the bodies that move; bodies welded to the world (supports, the rig's housing) get one
static transform, the floor plane a thin box. Units: m; colours RGBA 0–255.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np
import rerun as rr

from plant.model_setup import load_model

PLANE, SPHERE, CAPSULE, ELLIPSOID, CYLINDER, BOX, MESH = (
    int(mujoco.mjtGeom.mjGEOM_PLANE),
    int(mujoco.mjtGeom.mjGEOM_SPHERE),
    int(mujoco.mjtGeom.mjGEOM_CAPSULE),
    int(mujoco.mjtGeom.mjGEOM_ELLIPSOID),
    int(mujoco.mjtGeom.mjGEOM_CYLINDER),
    int(mujoco.mjtGeom.mjGEOM_BOX),
    int(mujoco.mjtGeom.mjGEOM_MESH),
)
SHAPES = (SPHERE, CAPSULE, ELLIPSOID, CYLINDER, BOX, MESH)
"""The geom types drawn on a body (planes: the floor; height fields and SDFs: not drawn)."""

MUJOCO_DEFAULT_RGBA = (0.5, 0.5, 0.5, 1.0)
PALETTE = {SPHERE: (70, 70, 80), CAPSULE: (120, 160, 210), CYLINDER: (120, 160, 210),
           ELLIPSOID: (120, 160, 210), BOX: (60, 60, 60), MESH: (150, 170, 200)}  # fmt: skip
"""Colours of geoms the model leaves at MuJoCo's default grey, by type."""
FLOOR_HALF_M = 1.0
"""Half side of the floor drawn for a plane geom (the model's plane may be much larger)."""


@dataclass(frozen=True)
class Shape:
    """One geom in its body's frame: MuJoCo type and size, pose (m; quaternion x, y, z, w),
    colour; a mesh's vertices (body frame, m) and triangles."""

    name: str
    kind: int
    pos: np.ndarray
    quat_xyzw: np.ndarray
    size: np.ndarray
    rgba: tuple[int, int, int, int]
    vertices: np.ndarray | None = None
    triangles: np.ndarray | None = None


def robot_model(scenario: Any) -> mujoco.MjModel:
    """The MuJoCo model the plant of ``scenario`` (a :class:`hil.config.Scenario`) compiles:
    the robot's MJCF with the scenario's supports, or the single-joint rig. Nominal: the
    as-built perturbations are masses and inertias, not shapes."""
    cfg = scenario.plant_config()
    return load_model(cfg, 1.0 / cfg.physics_hz)


def name_of(model: mujoco.MjModel, obj: mujoco.mjtObj, i: int, fallback: str) -> str:
    """The object's name as one entity-path part (its index if unnamed)."""
    raw = mujoco.mj_id2name(model, obj, i) or f"{fallback}{i}"
    return str(rr.escape_entity_path_part(raw))


def _rot(quat_wxyz: np.ndarray) -> np.ndarray:
    mat = np.empty(9)
    mujoco.mju_quat2Mat(mat, np.asarray(quat_wxyz, dtype=float))
    return mat.reshape(3, 3)


def _rgba(model: mujoco.MjModel, g: int, kind: int) -> tuple[int, int, int, int]:
    rgba = tuple(float(x) for x in model.geom_rgba[g])
    if np.allclose(rgba, MUJOCO_DEFAULT_RGBA):
        r, gr, b = PALETTE[kind]
        return (r, gr, b, 255)
    r, gr, b, a = (round(255 * min(max(x, 0.0), 1.0)) for x in rgba)
    return (r, gr, b, a)


def shapes_of(model: mujoco.MjModel, body: int) -> list[Shape]:
    """The drawable geoms of ``body``, in model order."""
    out = []
    for g in np.flatnonzero(model.geom_bodyid == body).tolist():
        kind = int(model.geom_type[g])
        if kind not in SHAPES:
            continue
        pos = model.geom_pos[g].copy()
        quat = model.geom_quat[g].copy()
        verts = tris = None
        if kind == MESH:
            m = int(model.geom_dataid[g])
            v0, nv = int(model.mesh_vertadr[m]), int(model.mesh_vertnum[m])
            f0, nf = int(model.mesh_faceadr[m]), int(model.mesh_facenum[m])
            verts = model.mesh_vert[v0 : v0 + nv] @ _rot(quat).T + pos  # mesh → body frame
            tris = model.mesh_face[f0 : f0 + nf].astype(np.uint32)
        out.append(
            Shape(
                name=name_of(model, mujoco.mjtObj.mjOBJ_GEOM, g, "geom"),
                kind=kind,
                pos=pos,
                quat_xyzw=np.array([quat[1], quat[2], quat[3], quat[0]]),
                size=model.geom_size[g].copy(),
                rgba=_rgba(model, g, kind),
                vertices=verts,
                triangles=tris,
            )
        )
    return out


def archetype(shape: Shape, rgba: tuple[int, int, int, int] | None = None) -> Any:
    """``shape`` as the Rerun archetype that draws it (``rgba`` overrides its colour)."""
    color = [rgba or shape.rgba]
    solid = rr.components.FillMode.Solid
    s, q, p = shape.size, [shape.quat_xyzw], [shape.pos]
    if shape.kind == BOX:
        return rr.Boxes3D(half_sizes=[s], centers=p, quaternions=q, colors=color, fill_mode=solid)
    if shape.kind == SPHERE:
        return rr.Ellipsoids3D(
            half_sizes=[[s[0]] * 3], centers=p, quaternions=q, colors=color, fill_mode=solid
        )
    if shape.kind == ELLIPSOID:
        return rr.Ellipsoids3D(half_sizes=[s], centers=p, quaternions=q, colors=color,
                               fill_mode=solid)  # fmt: skip
    if shape.kind == CAPSULE:  # MuJoCo: centred on its local z; Rerun: from the origin along +z
        start = shape.pos + _rot(_wxyz(shape.quat_xyzw)) @ np.array([0.0, 0.0, -s[1]])
        return rr.Capsules3D(
            lengths=[2 * s[1]], radii=[s[0]], translations=[start], quaternions=q, colors=color
        )
    if shape.kind == CYLINDER:
        return rr.Cylinders3D(lengths=[2 * s[1]], radii=[s[0]], centers=p, quaternions=q,
                              colors=color, fill_mode=solid)  # fmt: skip
    assert shape.kind == MESH and shape.vertices is not None
    return rr.Mesh3D(
        vertex_positions=shape.vertices,
        triangle_indices=shape.triangles,
        albedo_factor=color[0],
    )


def _wxyz(xyzw: np.ndarray) -> np.ndarray:
    return np.array([xyzw[3], xyzw[0], xyzw[1], xyzw[2]])


def moving_bodies(model: mujoco.MjModel) -> list[int]:
    """The bodies with a pose of their own (not welded to the world): the robot's links."""
    return [b for b in range(1, model.nbody) if int(model.body_weldid[b]) != 0]


def static_bodies(model: mujoco.MjModel) -> list[int]:
    """Bodies other than the world welded to it (supports, a rig's housing)."""
    return [b for b in range(1, model.nbody) if int(model.body_weldid[b]) == 0]


def log_links(
    rec: rr.RecordingStream,
    root: str,
    model: mujoco.MjModel,
    bodies: list[int],
    rgba: tuple[int, int, int, int] | None = None,
) -> dict[int, str]:
    """Each body's geoms, static, under ``<root>/<body>``; returns body → entity path."""
    paths = {}
    for b in bodies:
        path = f"{root}/{name_of(model, mujoco.mjtObj.mjOBJ_BODY, b, 'body')}"
        paths[b] = path
        for shape in shapes_of(model, b):
            rec.log(f"{path}/{shape.name}", archetype(shape, rgba), static=True)
    return paths


def log_environment(rec: rr.RecordingStream, root: str, model: mujoco.MjModel) -> None:
    """The world: ``<root>`` z up, the floor (each plane geom of the world body as a thin
    box at its height), the bodies welded to the world at their fixed pose."""
    rec.log(root, rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
    for g in np.flatnonzero(model.geom_bodyid == 0).tolist():
        if int(model.geom_type[g]) != PLANE:
            continue
        half = [min(float(model.geom_size[g][i]) or FLOOR_HALF_M, FLOOR_HALF_M) for i in (0, 1)]
        z = float(model.geom_pos[g][2])
        rec.log(
            f"{root}/floor/{name_of(model, mujoco.mjtObj.mjOBJ_GEOM, g, 'plane')}",
            rr.Boxes3D(half_sizes=[[half[0], half[1], 0.001]], centers=[[0.0, 0.0, z - 0.001]],
                       colors=[(200, 200, 195, 255)], fill_mode=rr.components.FillMode.Solid),
            static=True,
        )  # fmt: skip
    fixed = static_bodies(model)
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    for b, path in log_links(rec, f"{root}/env", model, fixed).items():
        q = data.xquat[b]
        rec.log(
            path,
            rr.Transform3D(
                translation=data.xpos[b], quaternion=rr.Quaternion(xyzw=[q[1], q[2], q[3], q[0]])
            ),
            static=True,
        )
