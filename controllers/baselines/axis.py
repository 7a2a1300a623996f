"""The three baselines as controllers of the tool's normal axis on a position-controlled arm.

Each paper's law is written for a mass pushed by a control force u and by the contact force. On the
iiwa (a stiff joint-position servo) each runs as an admittance: the commanded normal motion is that
mass, m_v p_ddot = u - F, driven by the law's u and by F, the normal force the wrist sensor measures,
and the arm follows the commanded motion. p = -Gamma is the penetration of the commanded tip into the
controller's surface model (m, < 0 outside), p_dot = -v_n, F >= 0 when the surface pushes.

- `HysteresisAxis` (Carloni et al.): PD (6) to a set-point x_1^d inside the surface, force law (7), and
  the hysteresis on F with gamma_1 < gamma_2 from their Section V design (`carloni.design`), made for a
  design estimate (k_env, b_env) of the normal axis's stiffness and damping. approach = "pd": the PD
  from the start (as printed); "modulated": the modulated DS brings the tool to the surface (the PD's
  basin is smaller than the start distance, and the DS's contact speed |delta| is below x_2^*), and
  H_cl takes over at contact, in position control (q = 0).
- `SwitchedAxis` (Heck et al.): profile = "ds": free motion from the nominal DS (their (3a) motion
  controller is the user's; here the DS), and while the sensor reads contact, (3b):
  u = F_d + k_f (F_d - F) - b_f p_dot with F_d the force target. profile = "appendix_a": the modulated
  DS is the user's motion profile x~_d up to the first contact (the hand-over), where Appendix A's
  (A.1) glues on the contact reference: F_d(t) from the critically damped filter (A.1a) of rate
  gamma_1 toward the target, x_d(t) from (A.1b), the time derivative of (4) with the estimates k^_e,
  b^_e; after a loss of contact (3a) tracks that x_d with k_p, k_d (M_a = the admittance mass). Its
  b_f is meant to come from Theorem 1 (experiments/studies/arm_design.py), which asks for b_f dt / m >> 2 on
  the steel contact, so its damping is integrated implicitly (the velocity after one tick solves the
  damped update exactly in b_f; the "ds" profile keeps the explicit step). No hysteresis: it switches
  on contact, as the paper's law does.
- `ReachAxis` (Martino and Broucke): Algorithm 4.1 redone for the iiwa's normal axis, the same
  eight-simplex triangulation with affine gains on each simplex (P^3's from Lemma 4.1's vertex values),
  and the switch (18) to the force PD (6e) while |f_s| >= |f_sw| (f_s = -F).

The admittance mass defaults to 6 kg: the arm's operational-space inertia along the surface normal at
the start pose (Pinocchio, (J M^-1 J^T)^-1: 6.0 kg over the plate, 5.8 kg over the fender), so the
commanded normal motion has the inertia the arm has. The other defaults are per kg of that mass.
The ranges in the parameter classes' annotations are what a config file may set (sim/config/ reads
them, with the defaults); each law's constructor checks what the law itself needs.

Every class is pure math: `accel(p, p_dot, F)` gives p_ddot, or None where the DS's own normal
acceleration applies (the switched law in free motion). A law with `modulated_approach` is not called
before the hand-over: the modulated DS moves the tool until the loop's first contact, the same contact
flag the modulated controller switches to its press on (TransitionController). `mode` is 0 in
position/reach control, 1 in force control, and `switches` counts the changes to force control.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Annotated, Literal

import numpy as np
from annotated_types import Ge, Gt, Le, Lt

from iiwa_wipe.controllers.baselines.carloni import CarloniDesign, Hysteresis, design, force_control, position_control
from iiwa_wipe.controllers.baselines.heck import force_control as heck_force_control
from iiwa_wipe.controllers.baselines.heck import motion_control
from iiwa_wipe.controllers.baselines.martino import MartinoParams, ReachController, algorithm_4_1


class _Axis:
    mode: int = 0
    switches: int = 0
    modulated_approach: bool = False  # the modulated DS moves the tool up to the first contact

    def _set_mode(self, mode: int) -> None:
        if mode == 1 and self.mode == 0:
            self.switches += 1
        self.mode = mode


@dataclass(frozen=True, kw_only=True)
class HysteresisParams:
    mass_kg: Annotated[float, Gt(0), Le(100)] = 6.0
    k_env_n_per_m: Annotated[float, Gt(0), Le(1e7)] = 5000.0
    b_env_ns_per_m: Annotated[float, Gt(0), Le(1e5)] = 50.0
    force_gain: Annotated[float, Gt(0), Le(100)] = 0.5
    kp_n_per_m: Annotated[float, Gt(0), Le(1e6)] = 6000.0
    kd_ns_per_m: Annotated[float, Gt(0), Le(1e5)] = 264.0
    # "pd": the PD (6) from the start; "modulated": the modulated DS up to contact
    approach: Literal["pd", "modulated"] = "pd"


class HysteresisAxis(_Axis):
    def __init__(self, params: HysteresisParams, force_target_n: float):
        m = params.mass_kg
        if not m > 0:
            raise ValueError(f"the admittance mass must be > 0, got {m}")
        self.params = params
        # Section V is written for a unit mass: design on the per-kg model, forces scale back by m.
        self.design: CarloniDesign = design(
            params.k_env_n_per_m / m,
            params.b_env_ns_per_m / m,
            force_target_n / m,
            params.force_gain,
            kp=params.kp_n_per_m / m,
            kd=params.kd_ns_per_m / m,
        )
        self.gamma1_n, self.gamma2_n = self.design.gamma1 * m, self.design.gamma2 * m
        self.logic = Hysteresis(self.gamma1_n, self.gamma2_n)
        self.force_target_n = force_target_n
        self.mode, self.switches = 0, 0
        if params.approach not in ("pd", "modulated"):
            raise ValueError(f"hysteresis approach must be 'pd' or 'modulated', got {params.approach!r}")
        self.modulated_approach = params.approach == "modulated"

    def accel(self, p: float, p_dot: float, force_n: float) -> float:
        self._set_mode(int(self.logic.update(force_n)))
        pr, d = self.params, self.design
        if self.mode == 0:
            u = position_control(p, p_dot, d.x1d, pr.kp_n_per_m, pr.kd_ns_per_m)  # (6)
        else:
            u = force_control(force_n, self.force_target_n, d.kf)  # (7)
        return (u - force_n) / pr.mass_kg


@dataclass(frozen=True, kw_only=True)
class SwitchedParams:
    mass_kg: Annotated[float, Gt(0), Le(100)] = 6.0
    force_gain: Annotated[float, Ge(0), Le(100)] = 1.0  # k_f, Heck's example
    b_f_ns_per_m: Annotated[float, Ge(0), Le(1e7)] = 5.0  # Heck's b_f = 5
    contact_threshold_n: Annotated[float, Gt(0), Le(50)] = 1.0  # the sensor reads contact above this
    # "ds": the nominal DS as (3a), F_d the target; "appendix_a": see the module
    profile: Literal["ds", "appendix_a"] = "ds"
    # Appendix A's reference and (3a)'s tracking (profile "appendix_a" only): the axis's design figures
    # (experiments/studies/arm_design.py): k_p, k_d critically damped at the servoed arm's normal bandwidth
    # (32 1/s, m = 6 kg), k^_e, b^_e the joint servo's stiffness and damping seen along the normal.
    kp_n_per_m: Annotated[float, Gt(0), Le(1e6)] = 6144.0
    kd_ns_per_m: Annotated[float, Gt(0), Le(1e5)] = 384.0
    k_e_hat_n_per_m: Annotated[float, Gt(0), Le(1e9)] = 6300.0
    b_e_hat_ns_per_m: Annotated[float, Gt(0), Le(1e6)] = 310.0
    # (A.1a)'s rate: the DS's press rate, so both build force alike
    gamma1_per_s: Annotated[float, Gt(0), Le(1000)] = 15.0
    dt_s: float = 0.005  # the control tick the reference filters and the implicit damping step at


class SwitchedAxis(_Axis):
    def __init__(self, params: SwitchedParams, force_target_n: float):
        if not params.mass_kg > 0:
            raise ValueError(f"the admittance mass must be > 0, got {params.mass_kg}")
        if params.profile not in ("ds", "appendix_a"):
            raise ValueError(f"switched profile must be 'ds' or 'appendix_a', got {params.profile!r}")
        if params.profile == "appendix_a" and not (
            params.k_e_hat_n_per_m > 0 and params.b_e_hat_ns_per_m > 0 and params.gamma1_per_s > 0 and params.dt_s > 0
        ):
            raise ValueError("Appendix A needs k_e_hat, b_e_hat, gamma1_per_s and dt_s > 0")
        self.params, self.force_target_n = params, force_target_n
        self.mode, self.switches = 0, 0
        self.modulated_approach = params.profile == "appendix_a"
        self.reference: np.ndarray | None = None  # (F_d, F_d dot, x_d, x_d dot) once glued on at contact

    def accel(self, p: float, p_dot: float, force_n: float) -> float | None:
        pr = self.params
        self._set_mode(1 if force_n > pr.contact_threshold_n else 0)
        if pr.profile == "appendix_a":  # called from the hand-over on
            return self._appendix_a(p, p_dot, force_n)
        if self.mode == 0:
            return None  # (3a): the motion controller, i.e. the nominal DS
        u = heck_force_control(self.force_target_n, force_n, p_dot, pr.force_gain, pr.b_f_ns_per_m)  # (3b)
        return (u - force_n) / pr.mass_kg

    def _appendix_a(self, p: float, p_dot: float, force_n: float) -> float:
        pr, dt, m = self.params, self.params.dt_s, self.params.mass_kg
        k_hat, b_hat = pr.k_e_hat_n_per_m, pr.b_e_hat_ns_per_m
        if self.reference is None:
            # t_c, the first call (the hand-over at contact): (A.1)'s initial values from the profile's
            # state, its acceleration taken as 0 (the modulated DS arrives at a nearly constant speed)
            self.reference = np.array([k_hat * p + b_hat * p_dot, k_hat * p_dot, p, p_dot])
        fd, fd_dot, xd, xd_dot = self.reference
        g = pr.gamma1_per_s
        fd_dot += dt * (-2.0 * g * fd_dot - g * g * (fd - self.force_target_n))  # (A.1a)
        fd += dt * fd_dot
        # (A.1b) is the time derivative of (4), k^_e x_d + b^_e xdot_d = F_d, and its initial values make
        # (4) hold at t_c, so x_d solves (4): exactly over the tick for the tick's F_d.
        xd = fd / k_hat + (xd - fd / k_hat) * math.exp(-k_hat * dt / b_hat)
        xd_dot = (fd - k_hat * xd) / b_hat
        xd_ddot = (fd_dot - k_hat * xd_dot) / b_hat
        self.reference = np.array([fd, fd_dot, xd, xd_dot])
        if self.mode == 1:  # (3b), the damping b_f implicit over the tick
            u0 = heck_force_control(fd, force_n, 0.0, pr.force_gain, 0.0)  # (3b) without its damping
            rate = pr.b_f_ns_per_m / m
            return ((u0 - force_n) / m - rate * p_dot) / (1.0 + dt * rate)
        u = motion_control(xd, xd_dot, xd_ddot, p, p_dot, m, pr.kp_n_per_m, pr.kd_ns_per_m)  # (3a), M_a = m
        return (u - force_n) / m


@dataclass(frozen=True, kw_only=True)
class ReachParams:
    """Problem 3.1 for the iiwa's normal axis (SI). The environment lies within
    +-surface_uncertainty_m of the controller's surface; its effective stiffness (tool, contact and
    the arm's servo in series) within [k_bar_min, k_bar_max]."""

    mass_kg: Annotated[float, Gt(0), Le(100)] = 6.0
    k_bar_min: Annotated[float, Gt(0)] = 2000.0
    k_bar_max: Annotated[float, Gt(0)] = 10000.0
    surface_uncertainty_m: Annotated[float, Ge(0), Le(0.02)] = 0.001
    k1: Annotated[float, Gt(0)] = 1.1
    k2: Annotated[float, Gt(0)] = 0.06
    f_sw_n: Annotated[float, Gt(0)] = 1.5
    mu_sw_mps: Annotated[float, Gt(0), Le(1.0)] = 0.01  # the impact-speed spec: |delta| of the modulated DS
    mu1_mps: Annotated[float, Gt(0), Le(2.0)] = 0.35
    rho0_m: Annotated[float, Lt(0), Ge(-1.0)] = -0.08
    decel_zone_m: Annotated[float, Gt(0), Le(0.5)] = 0.03  # rho_1 - rho_3
    rho2_margin_m: Annotated[float, Gt(0), Le(0.1)] = 0.01  # rho_2 beyond its lower bound (step 3)
    rate_per_s: Annotated[float, Gt(0), Le(200)] = 20.0  # velocity-regulation rate of P^1, P^2, P^4, P^5


def reach_design(p: ReachParams, force_target_n: float) -> tuple[MartinoParams, np.ndarray, dict]:
    """Algorithm 4.1 and the vertex control values for the iiwa: returns the Problem 3.1 data as
    MartinoParams (r_s = 0, k_e standing for k_bar), the nine vertices and the affine gains per
    simplex (same numbering as the paper's Section V)."""
    m, lam = p.mass_kg, p.rate_per_s
    if not (m > 0 and lam > 0 and p.decel_zone_m > 0 and p.rho2_margin_m > 0):
        raise ValueError("reach design needs mass, rate, decel_zone and rho2_margin > 0")
    e = p.surface_uncertainty_m
    mp = MartinoParams(
        m1=m,
        m2=0.0,
        r_s=0.0,
        k_s=np.inf,
        k_e_min=p.k_bar_min,
        k_e_max=p.k_bar_max,
        rho_hat_min=-e,
        rho_hat_max=e,
        k1=p.k1,
        k2=p.k2,
        f_sd=-force_target_n,
        rho0=p.rho0_m,
        mu1=p.mu1_mps,
        f_sw=-p.f_sw_n,
        mu_sw=p.mu_sw_mps,
        rho2=e + p.f_sw_n / p.k_bar_min + p.rho2_margin_m,
        mu2=1.2 * p.mu_sw_mps,
        rho3=0.0,  # set below, once rho_1 is known
    )
    rho1 = -e + (mp.rho2 + e) * (mp.mu_sw - mp.mu2) / mp.mu_sw  # step 4
    mp = replace(mp, rho3=rho1 - p.decel_zone_m)
    alg = algorithm_4_1(mp)
    rho0, rho1, rho2, rho3 = mp.rho0, alg["rho1"], mp.rho2, mp.rho3
    mu1, mu2 = mp.mu1, mp.mu2
    verts = np.array(
        [(rho0, mu1), (rho0, 0), (rho3, mu1), (rho3, 0), (rho1, mu2), (rho1, 0), (rho2, 0), (rho1, -mu1), (rho2, -mu1)]
    )
    # P^1: cruise at 0.8 mu_1. P^2: track 0.8 x the top edge (rho_3, mu_1)-(rho_1, mu_2) with its slope
    # as feed-forward; a rate >= |slope| keeps the top edge invariant. P^4, P^5: back into P^2.
    slope = (mu2 - mu1) / (rho1 - rho3)
    if lam < abs(slope):
        raise ValueError(f"rate_per_s = {lam} is below the P^2 top-edge slope {abs(slope):.3g} 1/s")
    p1 = ((0.0, -m * lam), m * lam * 0.8 * mu1)
    # u = m [lam (0.8 top(xi1) - xi2) + 0.8 slope xi2], top(xi1) = mu1 + slope (xi1 - rho3)
    p2 = ((m * lam * 0.8 * slope, m * (0.8 * slope - lam)), m * lam * 0.8 * (mu1 - slope * rho3))
    p4 = ((0.0, -m * lam), -m * lam * 0.2 * mu2)  # move back out at 0.2 mu_2
    p5 = ((0.0, -m * lam), m * lam * 0.5 * mu2)  # turn the motion round, into P^2
    # P^3, Lemma 4.1: u < 0 at v4, u above (9) at v5, u = 0 at v6; solve u = K xi + g through them.
    u_v = np.array([-m * lam * mu2, 2.0 * alg["u1_bound_9"], 0.0])
    kg = np.linalg.solve(np.column_stack([verts[[4, 5, 6]], np.ones(3)]), u_v)
    p3 = ((float(kg[0]), float(kg[1])), float(kg[2]))
    gains = {1: p1, 2: p1, 3: p2, 4: p2, 5: p5, 6: p4, 7: p4, 8: p3}
    return mp, verts, gains


class ReachAxis(_Axis):
    def __init__(self, params: ReachParams, force_target_n: float):
        self.params = params
        self.problem, self.vertices, self.gains = reach_design(params, force_target_n)
        self.controller = ReachController(self.problem, dict(self.gains), self.vertices)
        self.k_bar_nominal = float(np.sqrt(params.k_bar_min * params.k_bar_max))
        self.mode, self.switches = 0, 0

    def accel(self, p: float, p_dot: float, force_n: float) -> float:
        f_s = -force_n  # the paper's sign: compression is negative
        self._set_mode(int(self.controller.force_mode(f_s)))
        if self.mode == 1:
            # fdot_s of the reduced model (5), -k_bar xi_2, at the middle of the k_bar range
            u = float(self.controller.u_force(f_s, -self.k_bar_nominal * p_dot))
        else:
            u = float(self.controller.u_rcp(np.array([[p, p_dot]]))[0])
        return (u + f_s) / self.params.mass_kg  # (1a) with the single-mass reduction
