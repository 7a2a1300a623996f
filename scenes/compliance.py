"""Compliances in series with the contact, as options on the scene: the sheet under the contact and the
arm's elastic joints (docs/contact.md, "Where the impact energy goes"). Both off, a scene is the rigid one
of before, bit for bit.

**The sheet** (`Panel`): the surface as a thin steel panel clamped at its edges, reduced to its
fundamental mode under a load at the centre: an equivalent spring-mass-damper along the normal, with
- k, the panel's static point-load stiffness: for a clamped square plate of side L under a central
  point load the deflection is w = 0.00560 P L^2 / D (Timoshenko & Woinowsky-Krieger, Theory of Plates
  and Shells, 1959, the clamped plate under a central load), D = E t^3 / (12 (1 - nu^2)), so
  k = D / (0.00560 L^2). A curved panel (the fender) is stiffer than this flat bound: a shallow
  spherical shell of radius R under a point load has k = 4 E t^2 / (sqrt(3 (1 - nu^2)) R) (Reissner,
  1946); `curvature_factor` scales k between the two (docs/contact.md gives both bounds);
- m, the modal mass that, on that k, has the plate's fundamental frequency: omega_1 = 35.99 / L^2
  sqrt(D / (rho t)) for the clamped square plate (Leissa, Vibration of Plates, NASA SP-160, 1969), so
  m = k / omega_1^2 (about 0.2 of the plate's mass);
- c = eta sqrt(k m), eta the panel's loss factor (2 zeta).
In MuJoCo the surface's body gets a slide joint along its normal with that stiffness and damping, that
mass (its weight compensated: the panel's shape at rest is the calibrated one), and the contact is
between the tool and that body; the joint's position is recorded, so that the gap rule measures the tip
against the moving sheet (sim/metrics.py).

**The joints** (`ElasticJoints`): every arm joint as a series elastic joint. A rotor (the motor side:
the reflected rotor inertia J_m N^2 as its armature) turns on its own hinge, and a fixed tendon
q_link - q_rotor with the joint's stiffness and damping couples it to the link joint; the servo acts on
the rotor, as a robot's motor-side position control does, and the links' side is what the encoders
read and Pinocchio computes with. The rotors hang off the world body (their stators' motion is
neglected, as a rigid model's armature neglects it), after every other joint in the model, so that the
arm's own joints keep their addresses.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from iiwa_wipe.robots import ElasticJoints
from iiwa_wipe.scenes import mjcf
from iiwa_wipe.scenes.surfaces import surface_kind

PLATE_COEF_CLAMPED_SQUARE = 0.00560  # w = coef P L^2 / D at the centre (Timoshenko & Woinowsky-Krieger)
PLATE_LAMBDA2_CLAMPED_SQUARE = 35.99  # omega_1 L^2 sqrt(rho t / D) (Leissa, NASA SP-160)


@dataclass(frozen=True, kw_only=True)
class Panel:
    """A clamped square steel panel of side `span_m` and thickness `thickness_m`, loss factor `loss_factor`;
    `curvature_factor` multiplies the flat plate's stiffness (1: flat)."""

    thickness_m: float
    span_m: float
    loss_factor: float
    curvature_factor: float = 1.0
    youngs_pa: float = 207e9  # steel
    poisson: float = 0.3
    density_kg_m3: float = 7850.0

    def __post_init__(self) -> None:
        for name in ("thickness_m", "span_m", "loss_factor", "curvature_factor", "youngs_pa", "density_kg_m3"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"Panel.{name} must be > 0, got {value}")

    @property
    def rigidity_nm(self) -> float:
        return self.youngs_pa * self.thickness_m**3 / (12.0 * (1.0 - self.poisson**2))

    @property
    def stiffness_n_per_m(self) -> float:
        return self.curvature_factor * self.rigidity_nm / (PLATE_COEF_CLAMPED_SQUARE * self.span_m**2)

    @property
    def omega_per_s(self) -> float:
        """The flat plate's fundamental frequency (rad/s), scaled with the stiffness's factor."""
        flat = (
            PLATE_LAMBDA2_CLAMPED_SQUARE
            / self.span_m**2
            * math.sqrt(self.rigidity_nm / (self.density_kg_m3 * self.thickness_m))
        )
        return flat * math.sqrt(self.curvature_factor)

    @property
    def mass_kg(self) -> float:
        return self.stiffness_n_per_m / self.omega_per_s**2

    @property
    def damping_ns_per_m(self) -> float:
        return self.loss_factor * math.sqrt(self.stiffness_n_per_m * self.mass_kg)

    def shell_bound_n_per_m(self, radius_m: float) -> float:
        """A shallow spherical shell's point-load stiffness (Reissner): the upper bound for a curved panel."""
        return 4.0 * self.youngs_pa * self.thickness_m**2 / (math.sqrt(3.0 * (1.0 - self.poisson**2)) * radius_m)


def add_sheet(surface_geom: mjcf.Element, normal_local: np.ndarray, panel: Panel) -> mjcf.Element:
    """Make the surface's body the panel's mode: a slide joint along its normal (body frame), with the
    panel's stiffness, damping and modal mass, its weight compensated; returns the joint."""
    body = surface_geom.parent
    body.add("inertial", pos=[0, 0, 0], mass=panel.mass_kg, diaginertia=[1e-3, 1e-3, 1e-3])
    body.gravcomp = 1
    return body.add(
        "joint",
        name="sheet",
        type="slide",
        axis=list(np.asarray(normal_local, dtype=float)),
        stiffness=panel.stiffness_n_per_m,
        damping=panel.damping_ns_per_m,
    )


def panel_for(kind: str, radius_m: float, **given) -> Panel:
    """The panel of a surface kind, `given` fields (not None) over its registry entry's figures
    (scenes/surfaces.py SURFACES, `panel`); a curved panel's
    curvature_factor, where None, is the geometric mean of the flat plate's and the spherical shell's
    stiffness (both computed here)."""
    figures = {**surface_kind(kind).panel, **{k: v for k, v in given.items() if v is not None}}
    if figures["curvature_factor"] is None:
        flat = Panel(thickness_m=figures["thickness_m"], span_m=figures["span_m"], loss_factor=figures["loss_factor"])
        figures["curvature_factor"] = math.sqrt(flat.shell_bound_n_per_m(radius_m) / flat.stiffness_n_per_m)
    return Panel(**figures)


ROTOR = "rotor_"  # a rotor's body and joint: ROTOR + the arm joint's name


def make_joints_elastic(arena: mjcf.RootElement, arm: mjcf.RootElement, joints, elastic: ElasticJoints) -> None:
    """Give every arm joint a rotor coupled by a spring-damper tendon, and move its two servo actuators
    (`<joint>_pos`, `<joint>_vel`) onto the rotor. The link joint's own armature moves to the rotor
    (it is the reflected rotor inertia of a rigid model); the link keeps its damping and friction."""
    for i, name in enumerate(joints):
        link = arm.find("joint", name)
        rotor_body = arena.worldbody.add("body", name=ROTOR + name, pos=[0.0, 0.0, -1.0 - 0.01 * i])
        rotor_body.add("inertial", pos=[0, 0, 0], mass=1e-3, diaginertia=[1e-6, 1e-6, 1e-6])
        rotor = rotor_body.add(
            "joint",
            name=ROTOR + name,
            type="hinge",
            axis=[0, 0, 1],
            armature=elastic.rotor_inertia_kgm2[i],
            range=list(link.range) if link.range is not None else None,
        )
        link.armature = 0.0
        tendon = arena.tendon.add(
            "fixed",
            name=f"spring_{name}",
            stiffness=elastic.stiffness_nm_per_rad[i],
            damping=elastic.damping_nms_per_rad[i],
            springlength=[0.0, 0.0],
        )
        tendon.add("joint", joint=link, coef=1.0)
        tendon.add("joint", joint=rotor, coef=-1.0)
        for suffix in ("_pos", "_vel"):
            arm.find("actuator", name + suffix).joint = rotor
