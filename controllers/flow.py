"""The DS's own flow over one control tick (`modulation.integrator = "exact"`).

The paper's theorems are about the continuous-time system x_ddot = M(x, x_dot) f(x, x_dot). A 200 Hz
loop that advances the DS state by one semi-implicit Euler step a tick (v += a dt, x += v dt) travels
(delta - v0)(1 - omega dt)/omega, not (delta - v0)/omega, before v_n reaches delta under Proposition
1: it arrives about Gamma0 omega dt early (docs/modulation.md derives it). Here the state is advanced
by the law's own flow instead, held fixed over the tick only where it is discrete in the robot too
(the press depth d, integrated from the wrist force at the tick; the wiping target's offset; the
contact phase):

- `TickLaw`: the continuous part of a tick's law, x_ddot = a(x, x_dot): "nominal" (f), "modulated"
  (M f, eqs. 3-10, with Proposition 1's omega fixed at the entry state), or "press" (the contact
  phases' N = -kappa - 2 w v_n - w^2 (Gamma + d), the DS tangentially).
- `advance`: one classical Runge-Kutta (RK4) step of (x, v) over the tick, the state of the law
  (the entry into the transition region) updated where the flow crosses Gamma = rho inside the tick:
  the step is split at the crossing (located on the cubic Hermite interpolant of Gamma), so that omega
  is fixed at the continuous-time entry state Gamma0 = rho.
- For a planar surface model (a `Plane`, as Table I's plate and the fender's tangent plane) the step
  runs on plain floats in the plane's frame, where Gamma is a coordinate; for a curved one, on numpy
  arrays through the surface's `normal_frame`. Both evaluate the same laws (`normal_acceleration`,
  `blend_weight`) and agree to rounding on a plane (tested).

RK4's local error is of order (omega dt)^5: at omega <= 60 1/s and dt = 5 ms it is below 1e-5 of the
state's excursion per tick, and the switches of (6)-(8) are continuous in the acceleration (the paper's
Appendix B: the law is continuous at v_n = delta and at v_n = 0), so one step a tick follows the
continuous-time trajectory to within micrometres (tests/test_flow.py: against RK4 at dt/64).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from iiwa_wipe.controllers.modulation import Modulator, blend_weight, normal_acceleration
from iiwa_wipe.controllers.nominal_ds import LinearDS
from iiwa_wipe.controllers.surfaces import Plane

NOMINAL_LAW, MODULATED_LAW, PRESS_LAW = "nominal", "modulated", "press"


@dataclass(kw_only=True)
class TickLaw:
    """The law a tick integrates: its kind, the DS, where the DS pulls this tick (its target moved by
    the wiping offset; None: the DS's own target), the controller's surface model, the modulator (its
    params and entry state), and the press's rate w and depth d."""

    kind: str
    ds: LinearDS
    surface: object
    modulator: Modulator
    press_rate_per_s: float = 0.0
    press_depth_m: float = 0.0
    frame: PlaneFrame | None = None  # a planar model's frame, made once a trial (the float path)
    target_m: np.ndarray | None = None

    def pulled_ds(self) -> LinearDS:
        """The DS with this tick's target."""
        if self.target_m is None:
            return self.ds
        return self.ds.with_target(self.target_m)

    def omega(self, gamma: float, vn: float) -> float:
        """Proposition 1's omega: fixed at the entry state once entered; before, the same formula at the
        current state with Gamma clamped to rho (the modulator's own rule, continuous at Gamma = rho)."""
        mod = self.modulator
        if mod.omega is not None:
            return mod.omega
        p = mod.params
        return p.omega_at_entry(max(gamma, p.rho_m), vn)

    def normal(self, gamma: float, vn: float, fn: float, kappa: float) -> float:
        """q1^T x_ddot: the law's normal acceleration, given q1^T f = fn and the curvature term kappa."""
        if self.kind == NOMINAL_LAW:
            return fn
        if self.kind == PRESS_LAW:
            w = self.press_rate_per_s
            return -kappa - 2.0 * w * vn - w * w * (gamma + self.press_depth_m)
        p = self.modulator.params
        weight = blend_weight(p, gamma)
        if weight < 1e-12:
            return fn
        n_accel = normal_acceleration(p, gamma, vn, kappa, self.omega(gamma, vn), self.modulator.branch_vn)
        return fn + weight * (n_accel - fn)

    def accel(self, x: np.ndarray, v: np.ndarray) -> np.ndarray:
        """a(x, v) on numpy arrays (any surface model): f with its normal component replaced by the
        law's normal acceleration."""
        f = self.pulled_ds()(x, v)
        gamma, q1, dq1 = self.surface.normal_frame(x)
        vn = float(q1 @ v)
        kappa = 0.0 if dq1 is None else float(v @ dq1 @ v)
        fn = float(q1 @ f)
        return f + (self.normal(gamma, vn, fn, kappa) - fn) * q1

    def entering(self) -> bool:
        """Whether this law's state can change inside the tick (the modulated approach, not yet entered)."""
        return self.kind == MODULATED_LAW and self.modulator.omega is None


def _rk4(accel, x: np.ndarray, v: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray]:
    a1 = accel(x, v)
    x2, v2 = x + 0.5 * h * v, v + 0.5 * h * a1
    a2 = accel(x2, v2)
    x3, v3 = x + 0.5 * h * v2, v + 0.5 * h * a2
    a3 = accel(x3, v3)
    x4, v4 = x + h * v3, v + h * a3
    a4 = accel(x4, v4)
    return x + (h / 6.0) * (v + 2.0 * v2 + 2.0 * v3 + v4), v + (h / 6.0) * (a1 + 2.0 * a2 + 2.0 * a3 + a4)


class PlaneFrame:
    """A planar surface model's frame (columns t1, t2, n; origin on the plane) and a linear DS's gains in
    it, computed once: y = R^T (x - p), so that Gamma = y[2] and v_n = u[2]. The DS's target (which the
    wiping pattern moves) is taken from the law at each tick."""

    def __init__(self, plane: Plane, ds: LinearDS, compiled: bool = False) -> None:
        n = plane.normal
        t1 = np.cross(n, [1.0, 0.0, 0.0] if abs(n[0]) < 0.9 else [0.0, 1.0, 0.0])
        t1 /= np.linalg.norm(t1)
        self.rot = np.column_stack([t1, np.cross(n, t1), n])
        self.origin = plane.point_m
        self.plane, self.damping, self.stiffness = plane, ds.damping, ds.stiffness
        r = self.rot
        self.d = tuple((r.T @ ds.damping @ r).ravel().tolist())
        self.k = tuple((r.T @ ds.stiffness @ r).ravel().tolist())
        self.r = tuple(r.ravel().tolist())  # row-major: r[3 i + j] = R_ij
        self.o = tuple(self.origin.tolist())
        self.step = None  # compiled: controllers/kernels.py's plane_rk4 takes the RK4 step
        if compiled:
            from iiwa_wipe.controllers import kernels  # numba: loaded by the compiled engine only

            self.step, self._vector, self._tick = kernels.plane_rk4, kernels.modulation_vector, kernels.plane_tick
            self._r, self._o = np.array(self.r), np.array(self.o)
            self._kinds = dict(zip((NOMINAL_LAW, MODULATED_LAW, PRESS_LAW), kernels.KINDS, strict=True))
            self._dk = np.array(self.d + self.k)
            self._mp: tuple | None = None  # (ModulationParams, its kernel vector), made at the first tick

    def kernel_constants(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """What the compiled tick reads of the frame (compiled only): R row-major, the origin, and the DS's
        damping and stiffness in the frame, row-major, one after the other."""
        return self._r, self._o, self._dk

    def fits(self, law: TickLaw) -> bool:
        return law.surface is self.plane and law.ds.damping is self.damping and law.ds.stiffness is self.stiffness

    def advance(self, law: TickLaw, x: np.ndarray, v: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
        """One tick of the law's flow in the plane's frame: (x, v) and the target into the frame, RK4
        (split at the entry, `_split_at_entry`) on floats or compiled, and back."""
        if self.step is not None and not law.entering():  # compiled, in one call: into the frame, RK4, back
            mod = law.modulator
            return self._tick(
                x, v, law.ds.target_m if law.target_m is None else law.target_m, self._r, self._o, dt, self._dk,
                self._kinds[law.kind], law.press_rate_per_s, law.press_depth_m,
                math.nan if mod.omega is None else mod.omega,
                math.nan if mod.branch_vn is None else mod.branch_vn, self.modulation_vector(mod.params),
            )  # fmt: skip
        r0, r1, r2, r3, r4, r5, r6, r7, r8 = self.r
        o0, o1, o2 = self.o
        # R^T (target - o), R^T (x - o), R^T v
        a0, a1, a2 = (law.ds.target_m if law.target_m is None else law.target_m).tolist()
        a0, a1, a2 = a0 - o0, a1 - o1, a2 - o2
        t0, t1, t2 = r0 * a0 + r3 * a1 + r6 * a2, r1 * a0 + r4 * a1 + r7 * a2, r2 * a0 + r5 * a1 + r8 * a2
        a0, a1, a2 = x.tolist()
        a0, a1, a2 = a0 - o0, a1 - o1, a2 - o2
        b0, b1, b2 = v.tolist()
        start = (
            r0 * a0 + r3 * a1 + r6 * a2, r1 * a0 + r4 * a1 + r7 * a2, r2 * a0 + r5 * a1 + r8 * a2,
            r0 * b0 + r3 * b1 + r6 * b2, r1 * b0 + r4 * b1 + r7 * b2, r2 * b0 + r5 * b1 + r8 * b2,
        )  # fmt: skip
        if self.step is not None:
            y0, y1, y2, u0, u1, u2 = self._compiled(law, (t0, t1, t2), start, dt)
        else:
            y0, y1, y2, u0, u1, u2 = self._floats(law, (t0, t1, t2), start, dt)
        return (
            np.array([
                o0 + r0 * y0 + r1 * y1 + r2 * y2,
                o1 + r3 * y0 + r4 * y1 + r5 * y2,
                o2 + r6 * y0 + r7 * y1 + r8 * y2,
            ]),
            np.array([
                r0 * u0 + r1 * u1 + r2 * u2,
                r3 * u0 + r4 * u1 + r5 * u2,
                r6 * u0 + r7 * u1 + r8 * u2,
            ]),
        )  # fmt: skip

    def _compiled(self, law: TickLaw, target: tuple, start: tuple, dt: float) -> tuple:
        """The tick in the frame by the compiled RK4 step (the same law as `_floats`)."""
        mod = law.modulator
        rk4, dk, mp, kind, t = (
            self.step,
            self._dk,
            self.modulation_vector(mod.params),
            self._kinds[law.kind],
            np.array(target),
        )
        w, depth = law.press_rate_per_s, law.press_depth_m
        branch = math.nan if mod.branch_vn is None else mod.branch_vn

        def step(s, h):
            omega = math.nan if mod.omega is None else mod.omega  # read at each step: an entry fixes it
            return rk4(np.asarray(s, dtype=float), h, t, dk, kind, w, depth, omega, branch, mp)

        return tuple(_split_at_entry(law, step, lambda s: (float(s[2]), float(s[5])), start, dt).tolist())

    def modulation_vector(self, params) -> np.ndarray:
        """The modulation's parameters as the kernels read them (compiled only), made again only where
        they change."""
        if self._mp is None or self._mp[0] is not params:
            self._mp = (params, self._vector(params))
        return self._mp[1]

    def _floats(self, law: TickLaw, target: tuple, start: tuple, dt: float) -> tuple:
        """The tick in the frame on Python floats.

        Long because it is written out on unpacked floats: a 6-vector RK4 on numpy arrays costs several
        times as much a tick (docs/performance.md, the exact flow's cost)."""
        t0, t1, t2 = target
        d0, d1, d2, d3, d4, d5, d6, d7, d8 = self.d
        k0, k1, k2, k3, k4, k5, k6, k7, k8 = self.k
        normal, kind = law.normal, law.kind
        press = kind == PRESS_LAW
        # The press's normal law, written out (the same operations as TickLaw.normal, kappa = 0 on a
        # plane): it is most of a trial's ticks.
        w = law.press_rate_per_s
        two_w, w_sq, depth = 2.0 * w, w * w, law.press_depth_m

        def deriv(y0, y1, y2, u0, u1, u2):
            e0, e1, e2 = y0 - t0, y1 - t1, y2 - t2
            f0 = -(d0 * u0 + d1 * u1 + d2 * u2) - (k0 * e0 + k1 * e1 + k2 * e2)
            f1 = -(d3 * u0 + d4 * u1 + d5 * u2) - (k3 * e0 + k4 * e1 + k5 * e2)
            if press:  # the law replaces f's normal component whole
                return f0, f1, -0.0 - two_w * u2 - w_sq * (y2 + depth)
            f2 = -(d6 * u0 + d7 * u1 + d8 * u2) - (k6 * e0 + k7 * e1 + k8 * e2)
            return f0, f1, f2 if kind == NOMINAL_LAW else normal(y2, u2, f2, 0.0)

        def step(s, h):
            y0, y1, y2, u0, u1, u2 = s
            a0, a1, a2 = deriv(y0, y1, y2, u0, u1, u2)
            g = 0.5 * h
            p0, p1, p2, q0, q1, q2 = y0 + g * u0, y1 + g * u1, y2 + g * u2, u0 + g * a0, u1 + g * a1, u2 + g * a2
            b0, b1, b2 = deriv(p0, p1, p2, q0, q1, q2)
            m0, m1, m2, s0, s1, s2 = y0 + g * q0, y1 + g * q1, y2 + g * q2, u0 + g * b0, u1 + g * b1, u2 + g * b2
            c0, c1, c2 = deriv(m0, m1, m2, s0, s1, s2)
            n0, n1, n2, w0, w1, w2 = y0 + h * s0, y1 + h * s1, y2 + h * s2, u0 + h * c0, u1 + h * c1, u2 + h * c2
            e0, e1, e2 = deriv(n0, n1, n2, w0, w1, w2)
            h6 = h / 6.0
            return (
                y0 + h6 * (u0 + 2.0 * (q0 + s0) + w0),
                y1 + h6 * (u1 + 2.0 * (q1 + s1) + w1),
                y2 + h6 * (u2 + 2.0 * (q2 + s2) + w2),
                u0 + h6 * (a0 + 2.0 * (b0 + c0) + e0),
                u1 + h6 * (a1 + 2.0 * (b1 + c1) + e1),
                u2 + h6 * (a2 + 2.0 * (b2 + c2) + e2),
            )

        return _split_at_entry(law, step, lambda s: (s[2], s[5]), start, dt)


def _crossing(g0: float, d0: float, g1: float, d1: float, h: float, level: float) -> float:
    """The time in (0, h] at which the cubic Hermite interpolant of Gamma (values g0, g1 and slopes d0,
    d1 at 0 and h) first reaches `level`, by bisection (g0 > level >= g1)."""
    lo, hi = 0.0, h
    for _ in range(40):
        t = 0.5 * (lo + hi)
        s = t / h
        h00, h10, h01, h11 = 2 * s**3 - 3 * s**2 + 1, s**3 - 2 * s**2 + s, -2 * s**3 + 3 * s**2, s**3 - s**2
        g = h00 * g0 + h10 * h * d0 + h01 * g1 + h11 * h * d1
        lo, hi = (t, hi) if g > level else (lo, t)
    return hi


def _split_at_entry(law: TickLaw, step, gamma_vn, start, dt: float):
    """One tick of `step` from `start`; a modulated approach that crosses Gamma = rho inside the tick is
    stepped to the crossing, entered there (the modulator's entry state and omega), and stepped on."""
    end = step(start, dt)
    if not law.entering():
        return end
    rho = law.modulator.params.rho_m
    g0, vn0 = gamma_vn(start)
    g1, vn1 = gamma_vn(end)
    if g0 <= rho:  # already inside (a start in the region): entered at the tick's start
        law.modulator.enter(g0, vn0)
        return step(start, dt)
    if g1 > rho:
        return end
    tau = _crossing(g0, vn0, g1, vn1, dt, rho)
    mid = step(start, tau)
    law.modulator.enter(*gamma_vn(mid))
    return step(mid, dt - tau) if dt - tau > 1e-12 else mid


def advance(law: TickLaw, x: np.ndarray, v: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """(x, v) after one tick of the law's own flow: on floats in the plane's frame where the law has one
    that fits it, else on numpy arrays through the surface's `normal_frame`."""
    if law.frame is not None and law.frame.fits(law):
        return law.frame.advance(law, x, v, dt)

    def gamma_vn(s):
        gamma, q1, _ = law.surface.normal_frame(s[0])
        return gamma, float(q1 @ s[1])

    return _split_at_entry(law, lambda s, h: _rk4(law.accel, s[0], s[1], h), gamma_vn, (x, v), dt)


def zero_order_hold(x: np.ndarray, v: np.ndarray, accel: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """The exact flow of an acceleration held over the tick (a law evaluated once a tick: a baseline's
    normal-axis law, a plug-in): x + v dt + a dt^2 / 2, v + a dt."""
    return x + dt * v + (0.5 * dt * dt) * accel, v + dt * accel


def bound_speed(v: np.ndarray, max_speed: float) -> np.ndarray:
    """v with its norm bounded by `max_speed`, its direction kept: the lab's bound on a DS's velocity
    command (sim/config/models.py NominalConfig)."""
    speed = float(np.linalg.norm(v))
    return v if speed <= max_speed else v * (max_speed / speed)
