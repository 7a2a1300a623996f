"""Contact parameters per material pair, set from physical figures: a coefficient of restitution and a
contact time constant, with MuJoCo's solver parameters derived from them (docs/contact.md).

MuJoCo's soft contact, with solref in its direct form (-stiffness, -damping) and a uniform impedance d
(solimp d0 = dmax = d), gives the reference acceleration a_ref = -(stiffness/d^2) r - (damping/d) v
with r the penetration, and the solver blends it with the unconstrained acceleration by d: a linear
spring-damper in contact space, the same per unit mass for any body. Its restitution therefore does
not depend on the impact speed, as a pair's material figure should not (a nonlinear impedance,
solimp d0 != dmax, makes it depend on the penetration and so on the speed). The pair gives e and the
time constant tau; `mujoco_params` sets stiffness = d / tau^2 (omega_n = 1/tau in d a_ref) and finds
the damping ratio zeta by bisection on MuJoCo's own collision at the scene's physics step
(`calibrate_dampratio`), so the discrete integration and the friction cone's regularisation are part
of the calibration, not errors on top of it (with the pyramidal cone at d = 0.3 the damping acts more
strongly than the ideal spring-damper's, e = 0.2 at zeta = 0.2 instead of 0.57). The drop test
(`sim/droptest/tool.py`, `wipe droptest --gravity off`) checks the result on every tool and surface from
5 mm/s to 1 m/s.

A collision of a few physics steps depends on where in a step it begins: with the default time
constant, e ranges over about +-0.05 with that phase. The calibration matches the mean over
`PHASES`, as trials meet the surface at any phase; the drop test reports the range.

Why d = 0.3: with a uniform impedance of 0.5 or more, a tool resting under its weight keeps opening
and closing its contact (about 450 onsets/s, by a fraction of a micrometre: a limit cycle of the
discrete contact at the 4 kHz step, measured with `resting_contact_onsets`, not derived); at d = 0.3
both tools come to rest, and the arm's wipe has 4-5 contact onsets a trial instead of over 1000. d only
sets how much of the other forces the contact passes while penetrating; the collision itself (e,
duration) is calibrated for whatever d is.

Lazy imports: MuJoCo only in the calibration, which the scene builder runs; the trial config reads the
material table and loads no simulator.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from functools import lru_cache

import numpy as np

from iiwa_wipe.registry import Registry

IMPEDANCE = 0.3
# The bisection's collision: a unit sphere meeting a plane at this speed (any speed gives the same e),
# started at these fractions of a physics step's travel above the plane.
_CALIBRATION_SPEED_MPS = 0.1
PHASES = (0.1, 0.3, 0.5, 0.7, 0.9)


@dataclass(frozen=True, kw_only=True)
class ContactPair:
    """A tool material on a surface material.

    restitution: e = -v_out / v_in of a free collision (no gravity); timeconst_s: 1/omega_n of the
    contact spring (a free collision lasts about pi * timeconst_s); friction: (sliding, torsional,
    rolling); source: where the figures come from.
    """

    restitution: float
    timeconst_s: float
    friction: tuple[float, float, float]
    impedance: float = IMPEDANCE
    source: str = ""

    def __post_init__(self) -> None:
        if not 0 < self.restitution < 1:
            raise ValueError(f"contact restitution must be in (0, 1), got {self.restitution}")
        if not self.timeconst_s > 0:
            raise ValueError(f"contact timeconst_s must be > 0, got {self.timeconst_s}")
        if not 0 < self.impedance < 1:
            raise ValueError(f"contact impedance must be in (0, 1), got {self.impedance}")

    @property
    def solimp(self) -> tuple[float, float, float, float, float]:
        return (self.impedance, self.impedance, 0.001, 0.5, 2.0)

    def mujoco_params(self, dt_s: float) -> tuple[tuple[float, float], tuple[float, ...]]:
        """(solref, solimp) for MuJoCo at physics step dt_s: solref in the direct form."""
        omega = 1.0 / self.timeconst_s
        if omega * dt_s > 1.0:
            raise ValueError(
                f"contact timeconst_s={self.timeconst_s} s is shorter than the physics step dt={dt_s} s "
                "resolves (omega dt must be <= 1); lengthen it or shorten physics_dt_s"
            )
        zeta = calibrate_dampratio(self.restitution, self.timeconst_s, dt_s, self.impedance, self.friction[0])
        return (-self.impedance * omega**2, -2.0 * zeta * omega), self.solimp


def _collision_restitution(model, data, zeta: float, omega: float, impedance: float, phase: float) -> float:
    import mujoco

    model.pair_solref[0] = (-impedance * omega**2, -2.0 * zeta * omega)
    mujoco.mj_resetData(model, data)
    data.qpos[2] = 0.01 + phase * _CALIBRATION_SPEED_MPS * model.opt.timestep
    data.qvel[2] = -_CALIBRATION_SPEED_MPS
    mujoco.mj_forward(model, data)
    started = False
    for _ in range(100_000):
        v_before = data.qvel[2]
        mujoco.mj_step(model, data)
        touching = data.ncon > 0 and data.contact[0].dist < 0
        if touching and not started:
            started, v_in = True, v_before
        elif started and not touching:
            return float(data.qvel[2] / -v_in)
    return 0.0


class RestitutionUnreachable(ValueError):
    """The contact cannot rebound as little as asked at this time constant and physics step."""


@lru_cache(maxsize=256)
def calibrate_dampratio(
    restitution: float, timeconst_s: float, dt_s: float, impedance: float, friction: float
) -> float:
    """The damping ratio zeta at which MuJoCo's collision, at step dt_s, rebounds with `restitution` on
    average over the onset phases, found on a sphere meeting a plane in zero gravity (same integrator
    and friction cone as the scenes).

    e falls with zeta only up to a point: MuJoCo applies the contact's damping explicitly, and past
    about zeta = impedance / (2 omega dt) it overshoots within a step and e rises again. A scan finds
    the end of the falling branch (the lowest e this time constant and step can give); bisection on
    that branch then finds zeta (40 halvings). A target below the lowest e raises
    RestitutionUnreachable, which names both."""
    import mujoco

    xml = f"""<mujoco><option timestep="{dt_s}" integrator="implicitfast" gravity="0 0 0"/>
    <worldbody><geom name="plane" type="box" size="1 1 0.01" pos="0 0 -0.01" contype="0" conaffinity="1"/>
    <body pos="0 0 0.01"><freejoint/>
    <geom name="ball" type="sphere" size="0.01" mass="1" contype="0" conaffinity="0"/></body></worldbody>
    <contact><pair geom1="ball" geom2="plane" condim="3" friction="{friction} 0.005 0.0001"
    solimp="{impedance} {impedance} 0.001 0.5 2"/></contact></mujoco>"""
    model = mujoco.MjModel.from_xml_string(xml)
    data = mujoco.MjData(model)
    omega = 1.0 / timeconst_s

    def mean_e(zeta: float) -> float:
        return float(np.mean([_collision_restitution(model, data, zeta, omega, impedance, p) for p in PHASES]))

    grid = np.linspace(0.0, 1.0, 41)
    lowest, hi = mean_e(grid[0]), grid[0]
    for zeta in grid[1:]:
        e = mean_e(zeta)
        if e > lowest:
            break
        lowest, hi = e, zeta
    if restitution < lowest:
        raise RestitutionUnreachable(
            f"restitution {restitution} is below the lowest MuJoCo's contact reaches at timeconst_s="
            f"{timeconst_s} s and physics_dt_s={dt_s} s ({lowest:.3f}, at zeta {hi:.3f}); lengthen the time "
            "constant or shorten the step"
        )
    lo = 0.0
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        if mean_e(mid) > restitution:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


# Steel tip on a steel sheet. e: the default 0.6, inside the range measured for steel spheres
# on steel plates, which falls with the plate's thinness (thin plates ring and take energy; Sondergaard,
# Chaney & Brennen, J. Appl. Mech. 57 (1990) 694-699; Goldsmith, Impact, 1960, ch. 4) - hence the
# sensitivity sweep of e. Time constant: a Hertz contact of the 12 mm steel ball lasts 0.3-0.7 ms
# between 1 m/s and 5 mm/s (docs/contact.md); 0.5 ms (a collision of about 1.5 ms) is MuJoCo's
# shortest recommended time constant at the 4 kHz step (timeconst >= 2 dt). Dry steel-on-steel
# sliding friction about 0.4 (lubricated 0.1-0.2).
METAL_ON_METAL = ContactPair(
    restitution=0.6,
    timeconst_s=0.0005,
    friction=(0.4, 0.005, 0.0001),
    source="e: steel spheres on steel plates (Sondergaard et al. 1990; Goldsmith 1960); "
    "timeconst: the 4 kHz step's shortest (Hertz: shorter); friction: dry steel on steel",
)

# Polymer (POM/nylon) tip on steel: e 0.5 (the default; hard polymers on steel rebound at
# about 0.5-0.8), the same time constant rule (Hertz for a 15 mm POM tip: 0.6-1.8 ms between 1 m/s and
# 5 mm/s, so a little closer to what the step resolves), friction about 0.3.
PLASTIC_ON_METAL = ContactPair(
    restitution=0.5,
    timeconst_s=0.0005,
    friction=(0.3, 0.005, 0.0001),
    source="e: hard polymer on steel (about 0.5-0.8); timeconst: the 4 kHz step's shortest; friction: POM on steel",
)


@dataclass(frozen=True)
class Elastic:
    """Young's modulus (Pa) and Poisson's ratio, for the Hertz estimate only (MuJoCo's contact is linear)."""

    youngs_pa: float
    poisson: float


# Handbook figures: structural steel E = 200-210 GPa, nu = 0.29-0.30; POM (acetal) E = 2.8-3.1 GPa, nu = 0.35.
# The materials by name (a tool's and a surface's `material`): their elastic figures.
MATERIALS: Registry[Elastic] = Registry("material")
MATERIALS.register("metal", Elastic(210e9, 0.29))
MATERIALS.register("plastic", Elastic(3.0e9, 0.35))


def hertz_impact(
    tool_material: str, surface_material: str, tip_radius_m: float, mass_kg: float, speed_mps: float
) -> tuple[float, float]:
    """(contact duration s, peak force N) of an elastic Hertz impact of a sphere of radius R and mass m
    on a flat half-space (Johnson, Contact Mechanics, 1985, sec. 11.4): E* = 1/sum((1-nu^2)/E),
    delta_max = (15 m v^2 / (16 E* sqrt(R)))^(2/5), F_max = 4/3 E* sqrt(R) delta_max^(3/2),
    t_c = 2.87 (m^2 / (R E*^2 v))^(1/5)."""
    a, b = MATERIALS[tool_material], MATERIALS[surface_material]
    e_star = 1.0 / ((1 - a.poisson**2) / a.youngs_pa + (1 - b.poisson**2) / b.youngs_pa)
    delta = (15 * mass_kg * speed_mps**2 / (16 * e_star * math.sqrt(tip_radius_m))) ** 0.4
    force = 4.0 / 3.0 * e_star * math.sqrt(tip_radius_m) * delta**1.5
    duration = 2.87 * (mass_kg**2 / (tip_radius_m * e_star**2 * speed_mps)) ** 0.2
    return duration, force


# The contact pairs by (tool material, surface material): a new tool or surface material needs its pair
# with each material it can touch, registered here with its sources.
PAIRS: Registry[ContactPair] = Registry("contact pair")
PAIRS.register(("metal", "metal"), METAL_ON_METAL)
PAIRS.register(("plastic", "metal"), PLASTIC_ON_METAL)


def contact_pair(
    tool_material: str,
    surface_material: str,
    restitution: float | None = None,
    timeconst_s: float | None = None,
    friction: float | None = None,
) -> ContactPair:
    """The pair's parameters, with a study's override of e, the time constant or the sliding friction
    where given."""
    if (tool_material, surface_material) not in PAIRS:
        known = ", ".join(f"{a}-on-{b}" for a, b in PAIRS)
        raise KeyError(
            f"no contact parameters for a {tool_material} tool on a {surface_material} surface; known pairs: {known}"
        )
    pair = PAIRS[(tool_material, surface_material)]
    if restitution is not None:
        pair = replace(pair, restitution=restitution)
    if timeconst_s is not None:
        pair = replace(pair, timeconst_s=timeconst_s)
    if friction is not None:
        pair = replace(pair, friction=(friction, *pair.friction[1:]))
    return pair
