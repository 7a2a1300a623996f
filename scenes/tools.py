"""Tools mounted on the flange: each an MJCF model with its tip site and a wrist force-torque sensor.

The tool body's origin is the flange; its z axis is the flange's (out of the flange). The F/T site sits
at the tool's base inside the tool body, so the force/torque sensors measure what the flange exerts
on the tool subtree (the interaction force plus the tool's own weight and inertia).

A tool with a `wrist` is Heck et al.'s compliant wrist: the tip sphere (the small end-effector mass
M_t of their (16)-(17)) rides on a passive slide joint along the tool axis, with stiffness k_t and
damping b_t, below the rigid mount and shaft; the F/T sensor stays at the flange side, so it reads
the wrist's spring and damper force.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import TYPE_CHECKING

from iiwa_wipe.registry import Registry

if TYPE_CHECKING:
    from dm_control import mjcf


@dataclass(frozen=True)
class WristSpec:
    """A passive slide joint along the tool axis: k_t (N/m), b_t (Ns/m), travel (m) each way."""

    stiffness_n_per_m: float
    damping_ns_per_m: float
    travel_m: float = 0.005

    def __post_init__(self) -> None:
        if not (self.stiffness_n_per_m > 0 and self.damping_ns_per_m >= 0 and self.travel_m > 0):
            raise ValueError(f"a wrist needs k_t > 0, b_t >= 0 and travel > 0, got {self}")


@dataclass(frozen=True, kw_only=True)
class ToolSpec:
    """Geometry in metres, masses in kg; the tip point is the lowest point of the tip sphere."""

    name: str
    material: str
    mount_mass_kg: float
    shaft_mass_kg: float
    tip_mass_kg: float
    shaft_length_m: float
    shaft_radius_m: float
    tip_radius_m: float
    mount_radius_m: float = 0.04
    mount_height_m: float = 0.02
    rgba: tuple[float, float, float, float] = (0.7, 0.7, 0.75, 1.0)
    wrist: WristSpec | None = None

    @property
    def mass_kg(self) -> float:
        return self.mount_mass_kg + self.shaft_mass_kg + self.tip_mass_kg

    @property
    def tip_offset_m(self) -> float:
        """Distance from the flange to the tip point along the flange z axis."""
        return self.mount_height_m + self.shaft_length_m + self.tip_radius_m


# A steel wiping tool: aluminium mount, steel shaft, hardened steel ball tip.
METAL_TOOL = ToolSpec(
    name="metal",
    material="metal",
    mount_mass_kg=0.15,
    shaft_mass_kg=0.45,
    tip_mass_kg=0.06,
    shaft_length_m=0.10,
    shaft_radius_m=0.012,
    tip_radius_m=0.012,
)

# A polymer (POM) tool of the same length: lighter and with a larger, softer tip.
PLASTIC_TOOL = ToolSpec(
    name="plastic",
    material="plastic",
    mount_mass_kg=0.15,
    shaft_mass_kg=0.10,
    tip_mass_kg=0.02,
    shaft_length_m=0.10,
    shaft_radius_m=0.012,
    tip_radius_m=0.015,
    rgba=(0.15, 0.35, 0.8, 1.0),
)

# Heck et al.'s compliant wrist on the metal (and the plastic) tool: k_t = 5e4 N/m as in their Section 5, the steel tip
# (0.06 kg, their M_t = 0.05 kg) on the slide, and b_t = 170 Ns/m, above the 163.8 Ns/m that their
# Theorem 1 asks for with b_f = 5 (`wipe reproduce heck`, docs/baselines.md).
METAL_WRIST_TOOL = replace(METAL_TOOL, name="metal_wrist", wrist=WristSpec(5e4, 170.0), rgba=(0.75, 0.6, 0.3, 1.0))

PLASTIC_WRIST_TOOL = replace(
    PLASTIC_TOOL, name="plastic_wrist", wrist=WristSpec(5e4, 170.0), rgba=(0.35, 0.55, 0.85, 1.0)
)

# The one registry of tools (config, CLI and docs read its names): a new tool is its ToolSpec and one
# TOOLS.register call.
TOOLS: Registry[ToolSpec] = Registry("tool")
for _tool in (METAL_TOOL, PLASTIC_TOOL, METAL_WRIST_TOOL, PLASTIC_WRIST_TOOL):
    TOOLS.register(_tool.name, _tool)


def get_tool(name: str) -> ToolSpec:
    return TOOLS[name]  # a ValueError names the registered tools


def build_tool(spec: ToolSpec) -> mjcf.RootElement:
    # the scene builder's mjcf (dm_control): the config reads this registry and loads no simulator
    from iiwa_wipe.scenes import mjcf

    root = mjcf.RootElement(model="tool")
    body = root.worldbody.add("body", name="tool")
    body.add("site", name="ft", pos=[0, 0, 0], size=[0.005], rgba=[1, 0, 0, 1])
    z_mount = spec.mount_height_m
    z_tip = z_mount + spec.shaft_length_m
    common = dict(contype=0, conaffinity=0, rgba=list(spec.rgba), group=1)
    body.add(
        "geom",
        name="mount",
        type="cylinder",
        size=[spec.mount_radius_m, z_mount / 2],
        pos=[0, 0, z_mount / 2],
        mass=spec.mount_mass_kg,
        **common,
    )
    body.add(
        "geom",
        name="shaft",
        type="cylinder",
        size=[spec.shaft_radius_m, spec.shaft_length_m / 2],
        pos=[0, 0, z_mount + spec.shaft_length_m / 2],
        mass=spec.shaft_mass_kg,
        **common,
    )
    tip_body = body
    if spec.wrist is not None:
        w = spec.wrist
        tip_body = body.add("body", name="wrist", gravcomp=1)
        tip_body.add(
            "joint",
            name="wrist_slide",
            type="slide",
            axis=[0, 0, 1],
            stiffness=w.stiffness_n_per_m,
            damping=w.damping_ns_per_m,
            range=[-w.travel_m, w.travel_m],
            limited=True,
        )
    tip_body.add(
        "geom", name="tip", type="sphere", size=[spec.tip_radius_m], pos=[0, 0, z_tip], mass=spec.tip_mass_kg, **common
    )
    tip_body.add("site", name="tip", pos=[0, 0, spec.tip_offset_m], size=[0.004], rgba=[0, 1, 0, 1])
    root.sensor.add("force", name="wrist_force", site="ft")
    root.sensor.add("torque", name="wrist_torque", site="ft")
    return root
