"""Carloni et al.'s 1-DOF closed loops, many initial states at once: H_cl (hysteresis on the measured
force) and the discontinuous law of their Section III (position control while x_1 < 0, force control
from the moment x_1 >= 0), on the unit-mass Kelvin-Voigt model (4)-(5). Units: mm, N, s.

Integration: RK4 at `dt`, vectorised over the initial states. H_cl's logic q is a sampled controller
state, updated at the start of each step from the measured force (the true force plus, when sigma > 0,
Gaussian noise redrawn every `noise_period` s and held); the discontinuous law switches on the true
position at every RK4 stage. A trajectory "bounces" when it leaves the surface (x_1 < 0) after its
first contact; it "settles" when it ends within `tol` of the force set-point, in contact. Without noise a
batch stops early once every trajectory has bounced or rests (force within tol/4, |x_2| <= 0.01 mm/s):
the force-controlled loop is linear and stable, so a resting trajectory stays.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from iiwa_wipe.controllers.baselines.carloni import (
    CarloniDesign,
    Hysteresis,
    contact_force,
    force_control,
    position_control,
)
from iiwa_wipe.experiments.papers.integrate import rk4_step


@dataclass(kw_only=True)
class Outcome:
    onsets: np.ndarray  # contact onsets (first contact included)
    switches: np.ndarray  # changes of controller (q jumps, or crossings of x_1 = 0 for the disc. law)
    impact_velocity: np.ndarray  # x_2 at the first contact, mm/s (nan: never touched)
    settled: np.ndarray  # in contact, |f_c - f_c^d| <= tol f_c^d at the end
    switch_state: np.ndarray  # (n, 2): x at H_cl's first 0 -> 1 jump (nan: none)
    trace: dict[str, np.ndarray] | None = None

    @property
    def ok(self) -> np.ndarray:
        """Reached the force set-point without bouncing."""
        return (self.onsets == 1) & self.settled


def _accel(d: CarloniDesign, x1, x2, q, fmeas, law: str):
    fc = contact_force(x1, x2, d.kc, d.bc)
    if law == "disc":
        force_mode = x1 >= 0.0
        fm = fc
    else:
        force_mode = q == 1
        fm = fmeas
    u = np.where(force_mode, force_control(fm, d.fcd, d.kf), position_control(x1, x2, d.x1d, d.kp, d.kd))
    return u - fc


def simulate(
    d: CarloniDesign,
    x1_0,
    x2_0=0.0,
    *,
    law: str = "hybrid",
    t_end: float = 40.0,
    dt: float = 1e-3,
    sigma: float = 0.0,
    noise_period: float = 1e-3,
    seed: int = 0,
    tol: float = 0.02,
    trace_every: int = 0,
    stop_at_switch: bool = False,
) -> Outcome:
    """Simulate every initial state (x1_0[i], x2_0[i]) with q = 0. `trace_every` > 0 records the states
    (every that many steps, for the first trajectory only: the figures). `stop_at_switch` ends a
    trajectory's bookkeeping at its first 0 -> 1 jump (used for x_2^*).

    Long because it is the paper's plant and hysteresis controller integrated step by step for every initial
    state at once, with the bookkeeping of the switches the figures need."""
    if law not in ("hybrid", "disc"):
        raise ValueError(f"law must be 'hybrid' or 'disc', got {law!r}")
    x1 = np.atleast_1d(np.asarray(x1_0, dtype=float)).copy()
    x2 = np.broadcast_to(np.asarray(x2_0, dtype=float), x1.shape).copy()
    n = x1.size
    logic = Hysteresis(d.gamma1, d.gamma2, np.zeros(n, dtype=np.int8))
    q = logic.q
    rng = np.random.default_rng(seed)
    hold = max(1, int(round(noise_period / dt)))
    noise = np.zeros(n)
    touching = x1 >= 0.0
    onsets = touching.astype(int)
    switches = np.zeros(n, dtype=int)
    impact = np.where(touching, x2, np.nan)
    switch_state = np.full((n, 2), np.nan)
    trace = {"t": [], "x1": [], "x2": [], "q": [], "f_meas": []} if trace_every else None
    steps = int(round(t_end / dt))

    def flow(p, v, q, fmeas):
        return v, _accel(d, p, v, q, fmeas, law)

    for k in range(steps):
        if sigma > 0 and k % hold == 0:
            noise = rng.normal(0.0, sigma, n)
        fmeas = contact_force(x1, x2, d.kc, d.bc) + noise
        if law == "hybrid":
            q_new = logic.update(fmeas)
            first = (q_new == 1) & (q == 0) & np.isnan(switch_state[:, 0])
            switch_state[first] = np.column_stack([x1[first], x2[first]])
            switches += q_new != q
            q = q_new
            if stop_at_switch and not np.isnan(switch_state[:, 0]).any():
                break
        if trace is not None and k % trace_every == 0:
            for key, val in (("t", k * dt), ("x1", x1[0]), ("x2", x2[0]), ("q", q[0]), ("f_meas", fmeas[0])):
                trace[key].append(val)
        # RK4 with q and the measured force held over the step
        x1, x2 = rk4_step(flow, (x1, x2), dt, (q, fmeas))
        now = x1 >= 0.0
        new = now & ~touching
        impact = np.where(new & (onsets == 0), x2, impact)
        onsets += new
        if law == "disc":
            switches += now != touching
        touching = now
        if trace is None and sigma == 0 and k % 500 == 499:  # stop once every trajectory is decided
            fc = contact_force(x1, x2, d.kc, d.bc)
            resting = touching & (np.abs(fc - d.fcd) <= 0.25 * tol * d.fcd) & (np.abs(x2) <= 0.01)
            if law == "hybrid":
                resting &= q == 1
            if np.all((onsets >= 2) | resting):
                break
    fc = contact_force(x1, x2, d.kc, d.bc)
    settled = touching & (np.abs(fc - d.fcd) <= tol * d.fcd)
    if law == "hybrid":
        settled &= q == 1
    out = Outcome(onsets=onsets, switches=switches, impact_velocity=impact, settled=settled, switch_state=switch_state)
    if trace is not None:
        out.trace = {k: np.asarray(v) for k, v in trace.items()}
    return out


def farthest_start(
    d: CarloniDesign, law: str, *, span: float = 20.0, cap: float = 1000.0, coarse: int = 200, fine: int = 40, **kw
) -> float:
    """The farthest x_1^0 < 0 (mm, as a positive distance) from which every start (x_1, 0) between it and
    the surface reaches the set-point without bouncing: a grid of `coarse` points up to `span`, doubled
    until a failure shows (at most to `cap`, which is returned when nothing fails), then `fine` points
    between the last success and the first failure."""
    while True:
        grid = np.linspace(span / coarse, span, coarse)
        ok = simulate(d, -grid, law=law, **kw).ok
        if not ok.all():
            break
        if span >= cap:
            return float(cap)
        span = min(2 * span, cap)
    fail = int(np.argmin(ok))
    lo, hi = (0.0, grid[0]) if fail == 0 else (grid[fail - 1], grid[fail])
    sub = np.linspace(lo, hi, fine + 2)[1:-1]
    ok_sub = simulate(d, -sub, law=law, **kw).ok
    if ok_sub.all():
        return float(sub[-1])
    first_fail = int(np.argmin(ok_sub))
    return float(lo if first_fail == 0 else sub[first_fail - 1])


def max_impact_velocity(d: CarloniDesign, *, v_max: float = 200.0, n: int = 200, dt: float = 1e-4) -> float:
    """x_2^* (mm/s): the largest impact velocity v such that, for every impact speed up to v, H_cl's
    switch to force control (from (0, v'), q = 0) happens inside L_VF(r_max), the largest level set of
    V_F in x_1 >= 0. A grid of `n` speeds up to `v_max`, shrunk until at least ten grid speeds pass,
    then refined once between the last pass and the first failure."""

    def inside(v: np.ndarray) -> np.ndarray:
        out = simulate(d, np.zeros_like(v), v, law="hybrid", t_end=10.0, dt=dt, stop_at_switch=True)
        z1 = out.switch_state[:, 0] - d.x1f
        z2 = out.switch_state[:, 1]
        vf = d.a * z1**2 + 2 * d.c * z1 * z2 + d.b * z2**2
        return np.nan_to_num(vf, nan=np.inf) <= d.r_max

    for _ in range(30):
        grid = np.linspace(0.0, v_max, n + 1)
        ok = inside(grid)
        if ok.all():
            return float(v_max)
        fail = int(np.argmin(ok))
        if fail >= 10:
            break
        v_max = grid[max(fail, 1)]
    if fail == 0:
        return 0.0
    sub = np.linspace(grid[fail - 1], grid[fail], 42)
    ok_sub = inside(sub)
    return float(sub[int(np.argmin(ok_sub)) - 1] if not ok_sub.all() else sub[-1])
