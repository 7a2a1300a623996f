"""The baselines designed for this arm: each paper's own design procedure applied to the iiwa's normal
axis (docs/baselines.md, "Designed for this arm").

The axis is measured, not assumed, at the start pose at the centre of Table I's start region (8.5 cm
above each scene's aim point):
- m_n, the arm's operational-space inertia along the normal with the tool (controllers/axis_bandwidth.py);
- k_n and b_n, the joint servo's stiffness and damping seen at the tip along the normal (the joint
  gains in series through the kinematics);
- the contact: MuJoCo's calibrated pair (scenes/materials.py) is a spring-damper of rate 1/timeconst
  and damping ratio zeta per unit of the colliding mass, so k_c = m omega^2 and b_c = 2 zeta omega m.
The admittance the baselines run (controllers/baselines/axis.py) commands a position; what it sees
is the servo in series with the contact: k_n k_c / (k_n + k_c) ~ k_n, damped by b_n. The impact
itself is the arm's inertia on the steel contact, which no 200 Hz law reaches.

- **Carloni** (hysteresis): Section V's design on the servo model (k_env, b_env = the rounded k_n,
  b_n), then x_2^* and the basin (the farthest rest start that settles without bouncing) by the
  paper's own procedure on the 1-DOF model (experiments/papers/carloni/plant.py). The approach is limited to x_2^*:
  the modulated DS brings the tool to the surface at |delta| <= x_2^*, and H_cl takes over once the
  sensor reads gamma_1.
- **Heck** (switched): Appendix A's reference, (3a)'s k_p, k_d critically damped at the arm's normal
  bandwidth omega_arm = sqrt(k_n / m_n), and b_f from Theorem 1 on the axis: on the admittance's
  model (servo in series with the contact) and on the rigid model (1)-(2) of their paper with the
  steel contact; the design takes the larger b_f (and never less than their own b_f = 5). The
  compliant-wrist tool's b_f: Theorem 1 on the reduced model (19)-(22), the tool's k_t, b_t in series
  with the contact.
- **Reach** (Martino): Algorithm 4.1 is already redone for the axis (`reach_design`), unchanged.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from iiwa_wipe.controllers.baselines.axis import HysteresisAxis, HysteresisParams, ReachParams, reach_design
from iiwa_wipe.controllers.baselines.heck import HeckGains, gauss_stable, lambda_closed_form, visible_eigenvector
from iiwa_wipe.experiments.papers.carloni.plant import farthest_start, max_impact_velocity
from iiwa_wipe.scenes.materials import calibrate_dampratio
from iiwa_wipe.scenes.tools import get_tool
from iiwa_wipe.sim.config import TrialConfig
from iiwa_wipe.sim.io import write_atomic, write_json
from iiwa_wipe.sim.trial.build import contact_pair

SETUPS = (("plate", "metal"), ("fender", "plastic"))
START_HEIGHT_M = 0.085  # the middle of Table I's 8-9 cm
DESIGN_MASS_KG = 6.0  # every baseline's admittance mass (controllers/baselines/axis.py)
BASIN_CAP_M = 1.0  # the basin search stops here (experiments/papers/carloni/plant.py farthest_start)
HECK_B_F = 5.0  # Heck et al.'s own b_f (their Section 4)


def round_sig(x: float, digits: int = 2) -> float:
    return float(f"{x:.{digits - 1}e}")


def design_figures(figures: list[dict]) -> dict:
    """The design's figures: the two set-ups' mean servo stiffness, damping and bandwidth, to two
    significant digits (a design is made once for the arm, not per scene)."""
    mean = {
        k: float(np.mean([f[k] for f in figures]))
        for k in ("servo_stiffness_n_per_m", "servo_damping_ns_per_m", "omega_arm_per_s")
    }
    return {
        "mass_kg": DESIGN_MASS_KG,
        "k_axis_n_per_m": round_sig(mean["servo_stiffness_n_per_m"]),
        "b_axis_ns_per_m": round_sig(mean["servo_damping_ns_per_m"]),
        "omega_arm_per_s": round_sig(mean["omega_arm_per_s"]),
    }


def axis_figures(scene: str, tool: str) -> dict:
    """m_n, k_n, b_n, omega_arm at the start pose above the aim point, and the contact's k_c, b_c."""
    # the trial builder (MuJoCo), only for the arm's figures
    from iiwa_wipe.sim.trial.build import setup_trial, start_axis_limits

    cfg = TrialConfig(
        scene=scene,
        tool=tool,
        controller="modulated",
        start={"lateral_m": [0.0, 0.0], "height_min_m": START_HEIGHT_M, "height_max_m": START_HEIGHT_M},
    )
    setup = setup_trial(cfg)
    scene_obj, controller, ik, q0 = setup.scene, setup.controller, setup.ik, setup.q0
    normal = controller.frame[:, 2]
    limits = start_axis_limits(scene_obj, ik, q0, normal)
    jn = normal @ ik.kinematics(q0).jacobian[:3]
    kv = scene_obj.model.actuator_gainprm[scene_obj.vel_actuators, 0]
    b_n = 1.0 / float(np.sum(jn**2 / kv))
    pair = contact_pair(cfg)
    zeta = calibrate_dampratio(pair.restitution, pair.timeconst_s, cfg.physics_dt_s, pair.impedance, pair.friction[0])
    omega_c = 1.0 / pair.timeconst_s
    k_c, b_c = limits.mass_kg * omega_c**2, 2.0 * zeta * omega_c * limits.mass_kg
    return {
        "scene": scene,
        "tool": tool,
        "normal_mass_kg": limits.mass_kg,
        "servo_stiffness_n_per_m": limits.stiffness_n_per_m,
        "servo_damping_ns_per_m": b_n,
        "omega_arm_per_s": limits.omega_arm_per_s,
        "contact_stiffness_n_per_m": k_c,
        "contact_damping_ns_per_m": b_c,
        "contact_dampratio": zeta,
        "series_stiffness_n_per_m": 1.0 / (1.0 / limits.stiffness_n_per_m + 1.0 / k_c),
    }


def carloni_on_axis(params: HysteresisParams, force_target_n: float = 15.0) -> dict:
    """Section V on the axis (per kg of the admittance mass, SI), its x_2^* and its basin from rest."""
    axis = HysteresisAxis(params, force_target_n)  # the design the trials run
    d, m = axis.design, params.mass_kg
    return {
        "k_env_n_per_m": params.k_env_n_per_m,
        "b_env_ns_per_m": params.b_env_ns_per_m,
        "x1d_m": d.x1d,
        "gamma1_n": d.gamma1 * m,
        "gamma2_n": d.gamma2 * m,
        "q_positive": d.q_positive,
        "x2star_mps": max_impact_velocity(d, v_max=1.0, dt=1e-4),
        "basin_m": farthest_start(d, "hybrid", span=0.02, cap=BASIN_CAP_M, t_end=10.0, dt=1e-4),
    }


def _bisect_bf(stable, lo: float = 1.0, hi: float = 1e8) -> float:
    """The smallest b_f with Theorem 1's GUAS, between an unstable `lo` and a stable `hi`; 0.0 where
    every b_f >= 0 is stable."""
    if stable(0.0):
        return 0.0
    if stable(lo) or not stable(hi):
        raise ValueError(f"b_f bracket [{lo}, {hi}] does not straddle Theorem 1's boundary")
    while hi / lo > 1 + 1e-9:
        mid = math.sqrt(lo * hi)
        lo, hi = (lo, mid) if stable(mid) else (mid, hi)
    return hi


def round_up(x: float, digits: int = 2) -> float:
    """x rounded up to `digits` significant digits (a design value on the safe side of a bound)."""
    if x <= 0:
        return 0.0
    scale = 10 ** (math.floor(math.log10(x)) - digits + 1)
    return math.ceil(x / scale - 1e-9) * scale


def heck_on_axis(figures: list[dict], force_gain: float = 1.0) -> dict:
    """Theorem 1 on the axis: the b_f each model asks for, with (3a)'s gains critically damped at
    omega_arm for the design mass."""
    fig = design_figures(figures)
    m, w, k_axis, b_axis = fig["mass_kg"], fig["omega_arm_per_s"], fig["k_axis_n_per_m"], fig["b_axis_ns_per_m"]
    kp, kd = m * w * w, 2.0 * m * w

    def gains(k_e: float, b_e: float, b_f: float) -> HeckGains:
        return HeckGains.from_physical(m=m, b=0.0, k_e=k_e, b_e=b_e, k_p=kp, k_d=kd, k_f=force_gain, b_f=b_f)

    def wrist_gains(k_t: float, b_t: float, k_e: float, b_f: float) -> HeckGains:
        share = k_e / (k_t + k_e)  # (19)-(22): the arm feels k_t k_e/(k_t + k_e), b_t k_e/(k_t + k_e)
        return HeckGains(kp / m, kd / m, (1 + force_gain) * k_t * share / m, ((1 + force_gain) * b_t * share + b_f) / m)

    servo = {
        "k_e_n_per_m": k_axis,
        "b_e_ns_per_m": b_axis,
        "b_f_min": _bisect_bf(lambda b: gauss_stable(gains(k_axis, b_axis, b))),
        "visible_eigenvector_at_0": visible_eigenvector(gains(k_axis, b_axis, 0.0)),
    }
    contact = []
    for f in figures:
        k_c = m * f["contact_stiffness_n_per_m"] / f["normal_mass_kg"]  # the same rates, on the design mass
        b_c = m * f["contact_damping_ns_per_m"] / f["normal_mass_kg"]
        b_min = _bisect_bf(lambda b, k=k_c, c=b_c: gauss_stable(gains(k, c, b)))
        wrist = get_tool(f"{f['tool']}_wrist").wrist
        b_wrist = _bisect_bf(
            lambda b, k=k_c, w=wrist: gauss_stable(wrist_gains(w.stiffness_n_per_m, w.damping_ns_per_m, k, b))
        )
        contact.append(
            {
                "tool": f["tool"],
                "k_e_n_per_m": k_c,
                "b_e_ns_per_m": b_c,
                "b_f_min": b_min,
                "lambda_at_heck_bf5": lambda_closed_form(gains(k_c, b_c, 5.0)),
                "wrist_b_f_min": b_wrist,
                "wrist_lambda_at_heck_bf5": lambda_closed_form(
                    wrist_gains(wrist.stiffness_n_per_m, wrist.damping_ns_per_m, k_c, 5.0)
                ),
            }
        )
    # the smallest b_f Theorem 1 accepts on every model, rounded up, and never below the paper's own 5
    b_f = max(HECK_B_F, round_up(max([servo["b_f_min"]] + [c["b_f_min"] for c in contact])))
    b_f_wrist = max(HECK_B_F, round_up(max(c["wrist_b_f_min"] for c in contact)))
    return {
        "kp_n_per_m": kp,
        "kd_ns_per_m": kd,
        "servo_model": servo,
        "steel_contact": contact,
        "b_f_design": b_f,
        "b_f_wrist_design": b_f_wrist,
        "force_time_constant_s": b_f / ((1 + force_gain) * k_axis),
    }


def arm_design(carloni_basins: bool = True) -> dict:
    figures = [axis_figures(scene, tool) for scene, tool in SETUPS]
    fig = design_figures(figures)
    printed = HysteresisParams()
    arm = HysteresisParams(
        k_env_n_per_m=fig["k_axis_n_per_m"], b_env_ns_per_m=fig["b_axis_ns_per_m"], approach="modulated"
    )
    out = {
        "axis": figures,
        "design_figures": fig,
        "heck": heck_on_axis(figures),
        "reach": {k: v for k, v in reach_design(ReachParams(), 15.0)[0].__dict__.items() if np.isscalar(v)},
    }
    if carloni_basins:
        out["carloni"] = {"as_printed": carloni_on_axis(printed), "arm": carloni_on_axis(arm)}
    return out


def basin(m: float) -> str:
    return f">= {1e3 * BASIN_CAP_M:.0f} (no bounce found)" if m >= BASIN_CAP_M else f"{1e3 * m:.1f}"


def markdown(d: dict) -> str:
    lines = [
        "| set-up | m_n (kg) | servo k_n (N/m) | servo b_n (Ns/m) | omega_arm (1/s) | contact k_c (N/m) | "
        "contact b_c (Ns/m) |",
        "|---|---|---|---|---|---|---|",
    ]
    for f in d["axis"]:
        lines.append(
            f"| {f['scene']}, {f['tool']} | {f['normal_mass_kg']:.2f} | {f['servo_stiffness_n_per_m']:.0f} | "
            f"{f['servo_damping_ns_per_m']:.0f} | {f['omega_arm_per_s']:.1f} | {f['contact_stiffness_n_per_m']:.3g} | "
            f"{f['contact_damping_ns_per_m']:.0f} |"
        )
    if "carloni" in d:
        lines += [
            "",
            "| Carloni design | k_env, b_env | x1d (mm) | gamma1, gamma2 (N) | x2* (mm/s) | basin (mm) |",
            "|---|---|---|---|---|---|",
        ]
        for name, c in d["carloni"].items():
            lines.append(
                f"| {name} | {c['k_env_n_per_m']:.0f}, {c['b_env_ns_per_m']:.0f} | {1e3 * c['x1d_m']:.2f} | "
                f"{c['gamma1_n']:.2f}, {c['gamma2_n']:.2f} | {1e3 * c['x2star_mps']:.1f} | {basin(c['basin_m'])} |"
            )
    h = d["heck"]
    lines += ["", "| Heck, Theorem 1 on | k_e (N/m) | b_e (Ns/m) | smallest b_f (Ns/m) |", "|---|---|---|---|"]
    lines.append(
        f"| the servo in series with the contact | {h['servo_model']['k_e_n_per_m']:.0f} | "
        f"{h['servo_model']['b_e_ns_per_m']:.0f} | {h['servo_model']['b_f_min']:.4g} |"
    )
    for c in h["steel_contact"]:
        lines.append(
            f"| the {c['tool']} tool's contact (rigid arm) | {c['k_e_n_per_m']:.3g} | {c['b_e_ns_per_m']:.0f} | "
            f"{c['b_f_min']:.4g} (wrist tool: {c['wrist_b_f_min']:.4g}) |"
        )
    lines.append(
        f"\nDesign: b_f = {h['b_f_design']:.4g} Ns/m (wrist tools {h['b_f_wrist_design']:.4g}); "
        f"(3a) k_p = {h['kp_n_per_m']:.0f} N/m, k_d = {h['kd_ns_per_m']:.0f} Ns/m."
    )
    return "\n".join(lines) + "\n"


def write_arm_design(out: Path) -> dict:
    out.mkdir(parents=True, exist_ok=True)
    d = arm_design()
    write_json(out / "arm_design.json", d)
    write_atomic(out / "arm_design.md", markdown(d).encode())
    return d


if __name__ == "__main__":  # pragma: no cover
    print(json.dumps(arm_design(carloni_basins=False), indent=1, default=float))
