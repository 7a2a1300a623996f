"""Physical surfaces for the scenes, each paired with its exact distance function Gamma.

Poses come from config: `position_m` is the surface point the tool aims at (the plate's top centre,
the fender's crown) and `rpy_deg` tilts the surface about that point (fixed-axis roll, pitch, yaw).
Orientations are written to MJCF as quaternions, never as euler angles.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from iiwa_wipe.controllers.surfaces import Fender, Plane
from iiwa_wipe.registry import Registry
from iiwa_wipe.rotations import matrix_quat_wxyz, rpy_matrix

if TYPE_CHECKING:
    from dm_control import mjcf


@dataclass(frozen=True, kw_only=True)
class SurfaceSpec:
    kind: str  # a SURFACES name: "plate" or "fender"
    position_m: tuple[float, float, float]
    rpy_deg: tuple[float, float, float] = (0.0, 0.0, 0.0)
    material: str = "metal"
    half_size_m: tuple[float, float] = (0.25, 0.25)  # plate half extents (x, y)
    thickness_m: float = 0.01
    radius_m: float = 0.45  # fender radius of curvature
    half_length_m: float = 0.25  # fender half length along its axis
    half_angle_deg: float = 35.0  # fender panel's angular half span, around the crown

    def __post_init__(self) -> None:
        object.__setattr__(self, "kind", canonical_surface(self.kind))  # "plane" is the plate

    @property
    def rotation(self) -> np.ndarray:
        return rpy_matrix(np.deg2rad(self.rpy_deg))

    @property
    def frame(self) -> np.ndarray:
        """Columns [t1, t2, n]: the surface frame at the aim point (n the outward normal)."""
        return self.rotation

    def distance_function(self) -> Plane | Fender:
        return surface_kind(self.kind).distance(self)

    def mesh(self, offset_m: float = 0.0, n: int = 48) -> tuple[np.ndarray, np.ndarray]:
        """Vertices (V, 3) and triangles (T, 3) of the surface moved `offset_m` along its normal (offset
        rho gives the transition-region boundary Gamma = rho), for the viewers."""
        return surface_kind(self.kind).mesh(self, offset_m, n)


METAL_RGBA = [0.62, 0.64, 0.68, 1.0]


def _plane_distance(spec: SurfaceSpec) -> Plane:
    return Plane(np.asarray(spec.position_m, dtype=float), spec.rotation[:, 2])


def _plane_geom(arena: mjcf.RootElement, spec: SurfaceSpec) -> mjcf.Element:
    rot, p = spec.rotation, np.asarray(spec.position_m, dtype=float)
    center = p - rot[:, 2] * spec.thickness_m / 2
    body = arena.worldbody.add("body", name="surface", pos=center, quat=matrix_quat_wxyz(rot))
    return body.add(
        "geom",
        name="surface",
        type="box",
        size=[spec.half_size_m[0], spec.half_size_m[1], spec.thickness_m / 2],
        rgba=METAL_RGBA,
        contype=0,
        conaffinity=1,
    )


def _plane_mesh(spec: SurfaceSpec, offset_m: float, n: int) -> tuple[np.ndarray, np.ndarray]:
    rot, aim = spec.rotation, np.asarray(spec.position_m, dtype=float)
    hx, hy = spec.half_size_m
    corners = [(-hx, -hy), (hx, -hy), (hx, hy), (-hx, hy)]
    verts = np.array([aim + rot @ np.array([x, y, offset_m]) for x, y in corners])
    return verts, np.array([[0, 1, 2], [0, 2, 3]])


def _fender_distance(spec: SurfaceSpec) -> Fender:
    rot, p = spec.rotation, np.asarray(spec.position_m, dtype=float)
    return Fender(
        p - spec.radius_m * rot[:, 2],
        rot[:, 1],
        spec.radius_m,
        half_length_m=spec.half_length_m,
        half_angle_rad=np.deg2rad(spec.half_angle_deg),
        up=rot[:, 2],
    )


def _fender_geom(arena: mjcf.RootElement, spec: SurfaceSpec) -> mjcf.Element:
    rot = spec.rotation
    gamma = spec.distance_function()
    # A MuJoCo cylinder's axis is its local z: map local z to the fender axis (world t2).
    cyl_rot = np.column_stack([rot[:, 0], -rot[:, 2], rot[:, 1]])
    body = arena.worldbody.add("body", name="surface", pos=gamma.point_m, quat=matrix_quat_wxyz(cyl_rot))
    return body.add(
        "geom",
        name="surface",
        type="cylinder",
        size=[spec.radius_m, spec.half_length_m],
        rgba=METAL_RGBA,
        contype=0,
        conaffinity=1,
    )


def _fender_mesh(spec: SurfaceSpec, offset_m: float, n: int) -> tuple[np.ndarray, np.ndarray]:
    rot = spec.rotation
    fender = spec.distance_function()
    r = fender.radius_m + offset_m
    angles = np.linspace(-fender.half_angle_rad, fender.half_angle_rad, n)[:, None]
    radial = np.cos(angles) * rot[:, 2] + np.sin(angles) * rot[:, 0]  # (n, 3)
    verts = [fender.point_m + r * radial + y * fender.axis for y in (-fender.half_length_m, fender.half_length_m)]
    i = np.arange(n - 1)[:, None]
    tris = np.concatenate([i, i + 1, n + i + 1, i, n + i + 1, n + i], axis=1).reshape(-1, 3)
    return np.concatenate(verts), tris


@dataclass(frozen=True, kw_only=True)
class SurfaceKind:
    """What a kind of surface provides: its exact distance function Gamma (controllers/surfaces.py),
    its MuJoCo geom, a mesh for the viewers, and the point the tool aims at where neither the config
    nor the robot's spec gives one (m, world), and its panel's figures where the sheet is compliant
    (`sheet.model = "panel"`: scenes/compliance.py Panel's fields, `curvature_factor` None for a curved
    one's, computed there)."""

    distance: Callable[[SurfaceSpec], Plane | Fender]
    add_geom: Callable[[mjcf.RootElement, SurfaceSpec], mjcf.Element]
    mesh: Callable[[SurfaceSpec, float, int], tuple[np.ndarray, np.ndarray]]
    aim_m: tuple[float, float, float]
    panel: dict


# The one registry of surfaces (config, CLI and docs read its names): adding one is one
# SURFACES.register call with its SurfaceKind. "plate" is the flat sheet (the paper's word); ALIASES are
# other names the configs, campaign files and the CLI accept for one (old files and MCAP logs say "plane").
#
# The panels' figures by surface kind, fixed before any trial ran with them (docs/contact.md gives the
# derivation and the bounds; docs/cell.md the sweeps):
# - "fender": a car fender's outer panel is a 0.7-0.8 mm steel sheet (0.75 mm here); the scene's panel
#   spans 0.5 m each way; its crown's radius (0.45 m) makes it stiffer than the flat plate by a factor
#   up to the spherical shell's bound (x 110 at 0.75 mm): `curvature_factor` None takes the geometric
#   mean of the two bounds (x 10.5, k = 6.0e4 N/m), the cylinder's single curvature lying between them;
# - "plate": the paper's plate is "metallic and rigid"; its thickness is not given: 10 mm, clamped
#   over the scene's 0.5 m, is k = 1.35e7 N/m, of the order of the steel contact's own stiffness;
# - loss factor 0.01 for both: a bolted steel panel's structural damping, of order 1e-3 to 1e-2 (the
#   steel's own material loss factor is of order 1e-4); swept from 0.001 to 0.05.
SURFACES: Registry[SurfaceKind] = Registry("surface")
SURFACES.register(
    "plate",
    SurfaceKind(
        distance=_plane_distance, add_geom=_plane_geom, mesh=_plane_mesh, aim_m=(0.6, 0.0, 0.2),
        panel={"thickness_m": 0.010, "span_m": 0.5, "loss_factor": 0.01, "curvature_factor": 1.0},
    ),
)  # fmt: skip
SURFACES.register(
    "fender",
    SurfaceKind(
        distance=_fender_distance, add_geom=_fender_geom, mesh=_fender_mesh, aim_m=(0.6, 0.0, 0.25),
        panel={"thickness_m": 0.00075, "span_m": 0.5, "loss_factor": 0.01, "curvature_factor": None},
    ),
)  # fmt: skip


ALIASES = {"plane": "plate"}


def canonical_surface(name: str) -> str:
    """A surface's registry name, for the name or an alias of it."""
    return ALIASES.get(name, name)


def surface_kind(kind: str) -> SurfaceKind:
    kind = canonical_surface(kind)
    if kind not in SURFACES:
        raise ValueError(f"unknown surface kind {kind!r}; kinds: {list(SURFACES)}")
    return SURFACES[kind]


def add_surface(arena: mjcf.RootElement, spec: SurfaceSpec) -> mjcf.Element:
    """Adds the surface body and its collision geom to the arena; returns the geom."""
    return surface_kind(spec.kind).add_geom(arena, spec)
