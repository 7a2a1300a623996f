"""The KUKA LBR iiwa 14 R820: one MJCF file for MuJoCo and Pinocchio (README.md gives every source)."""

from __future__ import annotations

from pathlib import Path

from iiwa_wipe.robots import ElasticJoints, RobotSpec

MODEL = Path(__file__).resolve().parent / "iiwa14.xml"


def _pinocchio():
    # Pinocchio where the model is built: reading the spec loads no simulator
    import pinocchio as pin

    return pin.buildModelFromMJCF(str(MODEL))


SPEC = RobotSpec(
    name="iiwa14",
    description=MODEL,
    joints=tuple(f"joint{i}" for i in range(1, 8)),
    flange="flange",
    kp_nm_per_rad=(4000.0, 4000.0, 2000.0, 2000.0, 1000.0, 500.0, 500.0),
    kv_nms_per_rad=(200.0, 200.0, 100.0, 100.0, 40.0, 20.0, 20.0),
    gains_source=(
        "ours: KUKA does not publish its position controller's gains; the stiffness follows each axis's torque "
        "class (320 / 176 / 110 / 40 Nm), kv = kp / 20 (A1-A4) and kp / 25 (A5-A7); along the surface normal "
        "the servoed arm's natural frequency is 31-33 rad/s (docs/baselines.md)"
    ),
    mjcf_xml=MODEL.read_text,
    pinocchio=_pinocchio,
    # Series elastic joints (README.md "Elastic joints"): assumptions, no identified figure of the iiwa's
    # joint stiffness or damping being at hand; the rotor inertia is the rigid model's armature.
    elastic_joints=ElasticJoints(
        stiffness_nm_per_rad=(1e4, 1e4, 1e4, 1e4, 5e3, 5e3, 5e3),
        damping_nms_per_rad=(6.3, 6.3, 6.3, 6.3, 3.2, 3.2, 3.2),  # zeta 0.1 of the rotor on its spring
        rotor_inertia_kgm2=(0.1, 0.1, 0.1, 0.1, 0.05, 0.05, 0.05),
        source="assumed (robots/iiwa14/README.md): the order of a 1:160 harmonic drive in series with a joint "
        "torque sensor; swept x0.3 to x3 in docs/cell.md",
    ),
)
