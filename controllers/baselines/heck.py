"""Heck et al., switched motion-force control of a 1-DOF manipulator: the stability test of Theorem 1.

Closed loop (7): z = (x_d - x, xdot_d - xdot), zdot = A_i z with A_i = [[0, 1], [-K_i, -B_i]], i = 1 in
free motion, 2 in contact, gains (8a)-(8b). Lemma 1's worst-case system Sigma^w switches on the sign
of s(z) = z2 (dK z1 + dB z2): A_1 where s <= 0, A_2 where s > 0. Without a visible eigenvector the
response spirals and one rotation scales |z| by Lambda = Lambda_1^2 Lambda_2^2 (the closed forms
(11)-(13)); `lambda_numeric` measures the same return map by integrating Sigma^w exactly (matrix
exponentials inside each cone, bisection on the switching surfaces).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


def motion_control(xd: float, vd: float, ad: float, x: float, v: float, m_a: float, k_p: float, k_d: float):
    """(3a), motion control while the tip is free: M_a xddot_d + K_d (xdot_d - xdot) + K_p (x_d - x)."""
    return m_a * ad + k_d * (vd - v) + k_p * (xd - x)


def force_control(fd: float, fe: float, v: float, k_f: float, b_f: float):
    """(3b), force control in contact: F_d + K_f (F_d - F_e) - B_f xdot."""
    return fd + k_f * (fd - fe) - b_f * v


@dataclass(frozen=True)
class HeckGains:
    """K_i, B_i of (8a)-(8b): free motion (1) and contact (2)."""

    k1: float
    b1: float
    k2: float
    b2: float

    @classmethod
    def from_physical(
        cls, m: float, b: float, k_e: float, b_e: float, k_p: float, k_d: float, k_f: float, b_f: float
    ) -> HeckGains:
        if min(m, k_e, b_e, k_p, k_d) <= 0 or b < 0 or k_f < 0 or b_f < 0:
            raise ValueError("Heck's model needs M, k_e, b_e, k_p, k_d > 0 and b, k_f, b_f >= 0")
        return cls(k_p / m, (k_d + b) / m, (1 + k_f) * k_e / m, ((1 + k_f) * b_e + b_f + b) / m)

    @property
    def d_k(self) -> float:
        return self.k1 - self.k2

    @property
    def d_b(self) -> float:
        return self.b1 - self.b2

    def matrix(self, i: int) -> np.ndarray:
        k, b = (self.k1, self.b1) if i == 1 else (self.k2, self.b2)
        return np.array([[0.0, 1.0], [-k, -b]])


def visible_eigenvector(g: HeckGains) -> bool:
    """Theorem 1 (i): a visible eigenvector with a negative eigenvalue (no bouncing)."""
    dk, db = g.d_k, g.d_b
    if dk >= 0:
        raise ValueError(f"Theorem 1 needs K_1 < K_2 (a stiff environment), got dK = {dk}")
    a = db < 0 and g.b1**2 >= 4 * g.k1 and dk / db < 2 * g.k1 / (g.b1 - math.sqrt(g.b1**2 - 4 * g.k1))
    b = g.b2**2 >= 4 * g.k2 and (db > 0 or (db < 0 and dk / db > 2 * g.k2 / (g.b2 + math.sqrt(g.b2**2 - 4 * g.k2))))
    return bool(a or b)


def lambda_i(g: HeckGains, i: int) -> float:
    """Lambda_i of (11), (12) or (13).

    (12), the critically damped case, is printed as |B L / (2 dK - B dB)| e^((-1)^i 2 dK/(2 dK - B dB));
    that is not the limit of (11) and (13) as B^2 -> 4K, nor the measured return map. With the first
    factor raised to (-1)^i, as in (11), it is both (tests/test_heck.py), so that is what we use.
    (13) is evaluated in logarithms: near critical damping its exponents grow without bound."""
    k, b = (g.k1, g.b1) if i == 1 else (g.k2, g.b2)
    dk, db = g.d_k, g.d_b
    big_l = math.hypot(dk, db)
    sign = (-1) ** i
    disc = b * b - 4 * k
    if disc < 0:
        w = 0.5 * math.sqrt(-disc)
        q = b * dk - 2 * k * db
        phi = (-math.atan(sign * 2 * w * dk / q)) % math.pi
        base = k / w * (dk**2 / big_l**2 + q**2 / (4 * w**2 * big_l**2)) ** -0.5
        return base**sign * math.exp(-b / (2 * w) * phi)
    if disc == 0:
        return abs(b * big_l / (2 * dk - b * db)) ** sign * math.exp(sign * 2 * dk / (2 * dk - b * db))
    la, lb = (-b - math.sqrt(disc)) / 2, (-b + math.sqrt(disc)) / 2
    log_l = sign * la / (lb - la) * math.log(abs((dk * lb + k * db) / (k * big_l))) + sign * lb / (la - lb) * math.log(
        abs((dk * la + k * db) / (k * big_l))
    )
    return math.exp(log_l)


def lambda_closed_form(g: HeckGains) -> float:
    """Lambda = Lambda_1^2 Lambda_2^2 of Theorem 1 (ii)."""
    return (lambda_i(g, 1) * lambda_i(g, 2)) ** 2


def _cone(g: HeckGains, z: np.ndarray) -> int:
    return 1 if z[1] * (g.d_k * z[0] + g.d_b * z[1]) <= 0 else 2


def lambda_numeric(g: HeckGains, steps_per_cone: int = 4000, rotations: int = 1) -> float:
    """|z| after `rotations` full turns of Sigma^w from z0 = (1, 0), to the power 1/rotations.

    Inside a cone the flow is exact (expm); the time of each switching is found by bisection to
    machine precision, so the return map is measured, not approximated by a fixed-step integrator."""
    from scipy.linalg import expm  # lazy: scipy.linalg costs 0.3 s to import, and the trial needs none

    z = np.array([1.0, 0.0])
    crossings, i = 0, _cone(g, z + np.array([0.0, -1e-12]))
    # a time scale per cone: a quarter of the slowest natural period
    scales = {j: math.pi / (2 * math.sqrt(k)) for j, k in ((1, g.k1), (2, g.k2))}
    while crossings < 4 * rotations:
        a = g.matrix(i)
        dt = scales[i] * 4 / steps_per_cone
        step = expm(a * dt)
        t_in, z_prev = 0.0, z
        while True:
            z_next = step @ z_prev
            if _cone(g, z_next) != i:
                lo, hi = 0.0, dt
                for _ in range(80):
                    mid = 0.5 * (lo + hi)
                    if _cone(g, expm(a * mid) @ z_prev) == i:
                        lo = mid
                    else:
                        hi = mid
                z = expm(a * hi) @ z_prev
                break
            z_prev = z_next
            t_in += dt
            if t_in > 1e3 * scales[i]:
                raise RuntimeError("Sigma^w did not leave the cone: a visible eigenvector (Theorem 1 (i))")
        crossings += 1
        i = 3 - i
    return float(np.linalg.norm(z)) ** (1.0 / rotations)


def heck_rigid_example(b_f: float) -> HeckGains:
    """Section 4's rigid example: M = 1 kg, b = 0, k_e = 1e6 N/m, b_e = 10 Ns/m, k_p = 4000, k_d = 80,
    k_f = 1 (M_a = 0.8 kg enters only the perturbation w_1)."""
    return HeckGains.from_physical(m=1.0, b=0.0, k_e=1e6, b_e=10.0, k_p=4000.0, k_d=80.0, k_f=1.0, b_f=b_f)


def gauss_stable(g: HeckGains) -> bool:
    """Theorem 1: GUAS of Sigma^w (a visible eigenvector, or Lambda < 1)."""
    return visible_eigenvector(g) or lambda_closed_form(g) < 1.0


def compliant_wrist_gains(
    b_t: float,
    k_t: float = 5e4,
    b_f: float = 5.0,
    m: float = 1.0,
    b: float = 0.0,
    k_e: float = 1e6,
    b_e: float = 10.0,
    k_p: float = 4000.0,
    k_d: float = 80.0,
    k_f: float = 1.0,
) -> HeckGains:
    """The reduced-order model (19)-(20), (22) of the compliant wrist: the arm feels an environment of
    stiffness k_t k_e/(k_t + k_e) and damping b_t k_e/(k_t + k_e). (M_t does not enter it.)"""
    share = k_e / (k_t + k_e)
    return HeckGains(k_p / m, (k_d + b) / m, (1 + k_f) * k_t * share / m, ((1 + k_f) * b_t * share + b_f + b) / m)


def bt_min(k_t: float = 5e4, b_f: float = 5.0, lo: float = 1e-3, hi: float = 1e5, **kw) -> float:
    """The smallest wrist damping b_t (N s/m) for which Theorem 1 holds for the reduced model, by
    bisection between an unstable `lo` and a stable `hi`."""
    if gauss_stable(compliant_wrist_gains(lo, k_t, b_f, **kw)) or not gauss_stable(
        compliant_wrist_gains(hi, k_t, b_f, **kw)
    ):
        raise ValueError(f"b_t bracket [{lo}, {hi}] does not straddle the stability boundary")
    for _ in range(200):
        mid = math.sqrt(lo * hi)
        if gauss_stable(compliant_wrist_gains(mid, k_t, b_f, **kw)):
            hi = mid
        else:
            lo = mid
        if hi / lo - 1 < 1e-12:
            break
    return hi
