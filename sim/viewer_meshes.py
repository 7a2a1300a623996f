"""Scene geometry for the viewers: the arm's and tool's geoms (in their body frames) and the surface
and transition shell as meshes (in the world frame). One source for the Rerun and MCAP sinks."""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import partial

import mujoco
import numpy as np

from iiwa_wipe.sim.config import TrialConfig


@dataclass(kw_only=True)
class Primitive:
    name: str
    frame: str  # body name, or "world"
    kind: str  # box | sphere | cylinder | mesh
    pos: np.ndarray = field(default_factory=lambda: np.zeros(3))
    quat: np.ndarray = field(default_factory=lambda: np.array([1.0, 0, 0, 0]))  # wxyz
    size: np.ndarray = field(default_factory=lambda: np.zeros(3))  # full extents (diameters, length)
    rgba: tuple[float, float, float, float] = (0.7, 0.7, 0.7, 1.0)
    vertices: np.ndarray | None = None
    triangles: np.ndarray | None = None


def mesh_geometry(model: mujoco.MjModel, geom: int) -> tuple[np.ndarray, np.ndarray]:
    """A mesh geom's vertices (V, 3, in the geom's frame) and triangles (T, 3), as MuJoCo compiled
    them (MuJoCo recentres a mesh on its inertial frame and stores the geom's pose relative to that)."""
    mesh = int(model.geom_dataid[geom])
    v0, nv = int(model.mesh_vertadr[mesh]), int(model.mesh_vertnum[mesh])
    f0, nf = int(model.mesh_faceadr[mesh]), int(model.mesh_facenum[mesh])
    return model.mesh_vert[v0 : v0 + nv].astype(float), model.mesh_face[f0 : f0 + nf].astype(np.int64)


def robot_primitives(model: mujoco.MjModel, prefix: str, capsules: bool = False) -> list[Primitive]:
    """The robot's and tool's geoms (bodies named `prefix`...): a capsule stays one (`capsules`, for a
    viewer that draws them: Rerun) or becomes a cylinder and two spheres (Foxglove's SceneUpdate has no
    capsule); a mesh keeps its vertices and triangles."""
    out = []
    for g in range(model.ngeom):
        body = model.geom_bodyid[g]
        bname = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, body)
        if not bname or not bname.startswith(prefix):
            continue
        gname = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, g) or f"geom{g}"
        pos, quat, size = model.geom_pos[g].copy(), model.geom_quat[g].copy(), model.geom_size[g]
        rgba = tuple(float(c) for c in model.geom_rgba[g])
        kind = int(model.geom_type[g])
        prim = partial(Primitive, name=gname, frame=bname, pos=pos, quat=quat, rgba=rgba)  # this geom's
        tube, ball = np.array([2 * size[0], 2 * size[0], 2 * size[1]]), np.full(3, 2 * size[0])
        if kind == mujoco.mjtGeom.mjGEOM_MESH:
            v, t = mesh_geometry(model, g)
            out.append(prim(kind="mesh", size=np.ones(3), vertices=v, triangles=t))
        elif kind == mujoco.mjtGeom.mjGEOM_BOX:
            out.append(prim(kind="box", size=2 * size.copy()))
        elif kind == mujoco.mjtGeom.mjGEOM_SPHERE:
            out.append(prim(kind="sphere", size=ball))
        elif capsules and kind == int(mujoco.mjtGeom.mjGEOM_CAPSULE):
            out.append(prim(kind="capsule", size=tube))
        elif kind in (int(mujoco.mjtGeom.mjGEOM_CYLINDER), int(mujoco.mjtGeom.mjGEOM_CAPSULE)):
            out.append(prim(kind="cylinder", size=tube))
            if kind == int(mujoco.mjtGeom.mjGEOM_CAPSULE):
                axis = np.zeros(3)
                mujoco.mju_rotVecQuat(axis, np.array([0.0, 0.0, size[1]]), quat)
                for sign, end in ((1, "a"), (-1, "b")):
                    out.append(prim(name=f"{gname}_{end}", kind="sphere", pos=pos + sign * axis, size=ball))
    return out


def surface_mesh(cfg: TrialConfig, offset_m: float = 0.0, n: int = 48) -> tuple[np.ndarray, np.ndarray]:
    """Vertices (V, 3) and triangles (T, 3) of the physical surface moved `offset_m` along its normal
    (offset rho gives the transition-region boundary Gamma = rho)."""
    return cfg.surface_spec().mesh(offset_m, n)


def scene_primitives(scene, cfg: TrialConfig) -> list[Primitive]:
    items = robot_primitives(scene.model, scene.robot.prefix)
    v, t = surface_mesh(cfg)
    items.append(
        Primitive(name="surface", frame="world", kind="mesh", rgba=(0.62, 0.64, 0.68, 1.0), vertices=v, triangles=t)
    )
    v, t = surface_mesh(cfg, cfg.modulation.rho_m)
    items.append(
        Primitive(
            name="transition_boundary", frame="world", kind="mesh", rgba=(0.2, 0.6, 1.0, 0.15), vertices=v, triangles=t
        )
    )
    return items
