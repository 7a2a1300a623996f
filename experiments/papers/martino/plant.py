"""Martino and Broucke's closed loop, many environments at once, on either plant:

- `reduced`: the single-mass model the design is made for, (6a)-(6c): free motion (6a), and in contact
  (x_1 >= rho_e = rho^_e - r_s) the sensed force (5), f_s = k_bar (rho_e - x_1), on m_1 (6b);
- `two_mass`: the full model (1)-(3): m_1 driven by u and the sensed spring f_s = k_s (x_2 - x_1 - r_s),
  m_2 pushed by the spring and, in contact, by the environment f_e = k_e (rho^_e - x_2). Nothing in
  (1)-(3) damps the spring, so m_2 rings at sqrt((k_s + k_e) / m_2) = 500-520 rad/s.
 The controller (18) is evaluated from xi = (x_1, xdot_1) and the
measured f_s, fdot_s at the start of each step and held over it (a 1/dt Hz controller); RK4.
A reach-to-force transfer is counted each time (18) moves from u_rcp to u_f.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from iiwa_wipe.controllers.baselines.martino import MartinoParams, ReachController
from iiwa_wipe.experiments.papers.integrate import rk4_step


@dataclass(kw_only=True)
class MartinoRun:
    switches: np.ndarray  # reach -> force transfers
    impact_velocity: np.ndarray  # xdot_2 at the first contact of m_2 (m/s); nan: none
    impact_xi2: np.ndarray  # xdot_1 at that instant (the velocity mu_sw bounds)
    contact_onsets: np.ndarray
    final_force: np.ndarray  # f_s at the end (N)
    t_contact: np.ndarray  # time of the first contact (s)
    t_first_switch: np.ndarray  # time of the first reach -> force transfer (s)
    trace: dict[str, np.ndarray] | None = None


def simulate(
    k_e,
    rho_hat,
    *,
    params: MartinoParams | None = None,
    model: str = "reduced",
    xi0: tuple[float, float] = (0.0, 0.0),
    t_end: float = 120.0,
    dt: float | None = None,
    trace_every: int = 0,
) -> MartinoRun:
    """Start at rest at xi0 (m_2 at the spring's rest length). dt: 5 ms for the reduced model, 0.5 ms
    for the two-mass model (its spring mode).

    Long because it integrates either of the paper's models (reduced or two-mass) for every stiffness at once,
    in one loop over arrays with the sensed force, the mode switch and the bookkeeping of contacts, switches
    and the trace that the figures need."""
    if model not in ("reduced", "two_mass"):
        raise ValueError(f"model must be 'reduced' or 'two_mass', got {model!r}")
    p = params or MartinoParams()
    dt = dt or (5e-3 if model == "reduced" else 5e-4)
    ctl = ReachController(p)
    k_e = np.atleast_1d(np.asarray(k_e, float))
    rho_hat = np.broadcast_to(np.asarray(rho_hat, float), k_e.shape).copy()
    n = k_e.size
    x1 = np.full(n, xi0[0])
    v1 = np.full(n, xi0[1])
    x2 = x1 + p.r_s
    v2 = v1.copy()

    k_bar = p.k_bar(k_e)
    rho_e = rho_hat - p.r_s

    def sensed(x1, v1, x2, v2):
        if model == "reduced":
            inside = x1 >= rho_e
            return np.where(inside, k_bar * (rho_e - x1), 0.0), np.where(inside, -k_bar * v1, 0.0)
        return p.k_s * (x2 - x1 - p.r_s), p.k_s * (v2 - v1)

    def deriv(x1, v1, x2, v2, u):
        if model == "reduced":  # m_2 rides on m_1: x_2 = x_1 + r_s out of contact, (6c) in it
            fs = np.where(x1 >= rho_e, k_bar * (rho_e - x1), 0.0)
            a1 = (fs + u) / p.m1
            return v1, a1, v1, a1
        fs = p.k_s * (x2 - x1 - p.r_s)
        fe = np.where(x2 >= rho_hat, k_e * (rho_hat - x2), 0.0)
        return v1, (fs + u) / p.m1, v2, (-fs + fe) / p.m2

    force = np.zeros(n, bool)
    switches = np.zeros(n, int)
    onsets = np.zeros(n, int)
    touching = np.zeros(n, bool)
    impact = np.full(n, np.nan)
    impact_xi2 = np.full(n, np.nan)
    t_contact = np.full(n, np.nan)
    t_switch = np.full(n, np.nan)
    trace = {"t": [], "x1": [], "v1": [], "x2": [], "f_s": [], "force": []} if trace_every else None
    for k in range(int(round(t_end / dt))):
        fs, fs_dot = sensed(x1, v1, x2, v2)
        now_force = ctl.force_mode(fs)
        switches += now_force & ~force
        t_switch = np.where(now_force & ~force & np.isnan(t_switch), k * dt, t_switch)
        force = now_force
        xi = np.column_stack([x1, v1])
        u = np.where(force, ctl.u_force(fs, fs_dot), ctl.u_rcp(xi))
        if trace is not None and k % trace_every == 0:
            for key, val in (
                ("t", k * dt),
                ("x1", x1[0]),
                ("v1", v1[0]),
                ("x2", x2[0]),
                ("f_s", fs[0]),
                ("force", force[0]),
            ):
                trace[key].append(val)
        x1, v1, x2, v2 = rk4_step(deriv, (x1, v1, x2, v2), dt, (u,))
        now = (x1 >= rho_e) if model == "reduced" else (x2 >= rho_hat)
        new = now & ~touching
        first = new & (onsets == 0)
        impact = np.where(first, v2, impact)
        impact_xi2 = np.where(first, v1, impact_xi2)
        t_contact = np.where(first, (k + 1) * dt, t_contact)
        onsets += new
        touching = now
    run = MartinoRun(
        switches=switches, impact_velocity=impact, impact_xi2=impact_xi2, contact_onsets=onsets,
        final_force=sensed(x1, v1, x2, v2)[0], t_contact=t_contact, t_first_switch=t_switch,
    )  # fmt: skip
    if trace is not None:
        run.trace = {k: np.asarray(v) for k, v in trace.items()}
    return run
