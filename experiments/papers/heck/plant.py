"""Heck et al.'s 1-DOF simulations (Figs. 3, 4, 6): the switched controller (3) on the rigid model
(1)-(2) and on the compliant-wrist model (16)-(17), with Appendix A's continuous reference profiles.

Profiles (ours; the paper gives the method, not its numbers): free motion toward the wall at
2 cm/s from x = -2 mm, intended contact on [0.1, 0.25] s with a force bump F~_d = 7 sin^2 N (the
paper's maximum of 7 N and its 0.15 s of intended contact), then back to -2 mm. Appendix A's filters
(A.1)-(A.2) glue them with gamma_1 = 2000 1/s, gamma_2 = 200 1/s and exact estimates k^_e, b^_e. (The glue starts
F_d at k_e x_d + b_e xdot_d with slope k_e xdot_d, so a faster approach or a slower filter makes F_d
overshoot by about k_e xdot_d / (e gamma_1): 3.7 N here.) Integration: RK4 at 2 us (the rigid contact's
natural period is 4.4 ms).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from iiwa_wipe.controllers.baselines.heck import force_control, motion_control
from iiwa_wipe.experiments.papers.integrate import rk4_step

T_CONTACT, T_BREAK, T_END = 0.10, 0.25, 0.35
APPROACH_MPS, START_M, F_MAX_N = 0.02, -0.002, 7.0


@dataclass(frozen=True, kw_only=True)
class HeckPlant:
    m: float = 1.0
    b: float = 0.0
    k_e: float = 1e6
    b_e: float = 10.0
    m_a: float = 0.8
    k_p: float = 4000.0
    k_d: float = 80.0
    k_f: float = 1.0
    b_f: float = 5.0
    # compliant wrist (16)-(17); None: the rigid manipulator (1)
    m_t: float | None = None
    k_t: float = 5e4
    b_t: float = 0.0


def _f_tilde(t: float) -> float:
    if T_CONTACT <= t <= T_BREAK:
        return F_MAX_N * math.sin(math.pi * (t - T_CONTACT) / (T_BREAK - T_CONTACT)) ** 2
    return 0.0


def _forces(plant: HeckPlant, compliant: bool, ref: tuple, x: float, v: float, xt: float, vt: float):
    """Contact force (2) on the tip (the arm itself when rigid) and the switched control force (3)."""
    xd, vd, ad, fd = ref
    pos, vel = (xt, vt) if compliant else (x, v)
    fe = plant.k_e * pos + plant.b_e * vel if pos > 0 else 0.0
    if pos <= 0:  # (3)(a): motion control while the tip is free
        return fe, motion_control(xd, vd, ad, x, v, plant.m_a, plant.k_p, plant.k_d)
    return fe, force_control(fd, fe, v, plant.k_f, plant.b_f)  # (3)(b): force control in contact


def _deriv(plant: HeckPlant, compliant: bool, ref: tuple, state: np.ndarray) -> np.ndarray:
    x, v, xt, vt = state
    fe, fc = _forces(plant, compliant, ref, x, v, xt, vt)
    if compliant:  # (16)-(17)
        ft = plant.k_t * (x - xt) + plant.b_t * (v - vt)
        return np.array([v, (fc - ft - plant.b * v) / plant.m, vt, (ft - fe) / plant.m_t])
    a = (fc - fe - plant.b * v) / plant.m  # (1)
    return np.array([v, a, v, a])


def simulate(
    plant: HeckPlant, dt: float = 2e-6, gamma: float = 2000.0, gamma_free: float = 200.0, every: int = 10
) -> dict[str, np.ndarray]:
    """Time series (every `every` steps): t, x, x_tip, x_d, F_d, F_e, F_c, contact; and `onsets`, the
    contact onsets counted at every integration step."""
    compliant = plant.m_t is not None
    state = np.array([START_M, APPROACH_MPS, START_M, APPROACH_MPS])
    xd, vd, ad = START_M, APPROACH_MPS, 0.0
    y1 = y1d = 0.0  # the force-profile filter (A.1a)
    out = {k: [] for k in ("t", "x", "x_tip", "x_d", "F_d", "F_e", "F_c", "contact")}
    started, in_contact, onsets = False, False, 0

    def flow(y, ref):
        return (_deriv(plant, compliant, ref, y),)

    for step in range(int(round(T_END / dt))):
        t = step * dt
        fd = 0.0
        if t < T_CONTACT:  # the user's approach profile
            xd, vd, ad = START_M + APPROACH_MPS * t, APPROACH_MPS, 0.0
        elif t <= T_BREAK:  # (A.1): F_d filtered from F~_d, x_d from the time derivative of (4)
            if not started:
                started = True
                y1, y1d = plant.k_e * xd + plant.b_e * vd, plant.k_e * vd + plant.b_e * ad
            y1dd = -2 * gamma * y1d - gamma**2 * (y1 - _f_tilde(t))
            ad = (-plant.k_e * vd + y1d) / plant.b_e
            y1, y1d = y1 + y1d * dt, y1d + y1dd * dt
            fd = y1
            vd, xd = vd + ad * dt, xd + (vd + ad * dt) * dt
        else:  # (A.2): back to the user's free-motion profile
            ad = -2 * gamma_free * vd - gamma_free**2 * (xd - START_M)
            vd, xd = vd + ad * dt, xd + (vd + ad * dt) * dt
        ref = (xd, vd, ad, fd)
        (state,) = rk4_step(flow, (state,), dt, (ref,))
        touching = (state[2] if compliant else state[0]) > 0
        onsets += touching and not in_contact
        in_contact = touching
        if step % every == 0:
            x, v, xt, vt = state
            fe, fc = _forces(plant, compliant, ref, x, v, xt, vt)
            for key, val in (
                ("t", t),
                ("x", x),
                ("x_tip", xt if compliant else x),
                ("x_d", xd),
                ("F_d", fd),
                ("F_e", fe),
                ("F_c", fc),
                ("contact", (xt if compliant else x) > 0),
            ):
                out[key].append(val)
    series = {k: np.asarray(v) for k, v in out.items()}
    series["onsets"] = np.asarray(onsets)
    return series
