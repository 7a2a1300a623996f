"""Contact parameters per material pair, chosen and documented as physical behaviour.

MuJoCo's soft contact is a spring-damper in constraint space: solref = (timeconst, dampratio) sets
the contact's time constant (about the impact duration / pi) and its damping ratio zeta, which sets
the restitution of a bounce, e ~ exp(-pi zeta / sqrt(1 - zeta^2)) for a linear spring-damper (the
solver's impedance solimp makes the real value differ a little; `sim/drop_test.py` measures it and
the README lists what it measured). solimp = (d0, dwidth, width, midpoint, power) makes the contact
stiffen over the first `width` metres of penetration. friction = (sliding, torsional, rolling).
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class ContactPair:
    timeconst_s: float
    dampratio: float
    friction: tuple[float, float, float]
    # Impedance 0.5 over the first 0.1 mm of penetration rising to 0.99 beyond: the contact is softer
    # and more dissipative at micrometre penetrations (surface asperities, oxide and oil films). With a
    # uniform impedance MuJoCo's lightly damped contact never comes to rest: a tool resting under its
    # own weight keeps opening and closing (7 steps on, 1 off) forever.
    solimp: tuple[float, float, float, float, float] = (0.5, 0.99, 0.0001, 0.5, 2.0)
    note: str = ""

    def __post_init__(self) -> None:
        if not self.timeconst_s > 0:
            raise ValueError(f"contact timeconst_s must be > 0, got {self.timeconst_s}")
        if not 0 < self.dampratio:
            raise ValueError(f"contact dampratio must be > 0, got {self.dampratio}")

    @property
    def solref(self) -> tuple[float, float]:
        return (self.timeconst_s, self.dampratio)


# Steel tool tip on a steel sheet: a short, lightly damped contact (zeta 0.3),
# so a dropped tool rebounds visibly; dry steel-on-steel sliding friction ~0.4 (lubricated 0.1-0.2).
METAL_ON_METAL = ContactPair(
    timeconst_s=0.002,
    dampratio=0.3,
    friction=(0.4, 0.005, 0.0001),
    note="steel tip on steel sheet: stiff, lightly damped, bouncy",
)

# Polymer (POM/nylon) tip on steel: softer and much more dissipative (zeta 0.6), friction ~0.3.
PLASTIC_ON_METAL = ContactPair(
    timeconst_s=0.004,
    dampratio=0.6,
    friction=(0.3, 0.005, 0.0001),
    note="polymer tip on steel sheet: softer, well damped",
)

PAIRS: dict[tuple[str, str], ContactPair] = {
    ("metal", "metal"): METAL_ON_METAL,
    ("plastic", "metal"): PLASTIC_ON_METAL,
}


def contact_pair(tool_material: str, surface_material: str) -> ContactPair:
    try:
        return PAIRS[(tool_material, surface_material)]
    except KeyError:
        known = ", ".join(f"{a}-on-{b}" for a, b in PAIRS)
        raise KeyError(
            f"no contact parameters for a {tool_material} tool on a {surface_material} surface; known pairs: {known}"
        ) from None
