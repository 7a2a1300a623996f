"""Martino and Broucke: reach control on a triangulated state space, a force PD (6e) and the switching
rule (18), for the 1-DOF normal motion of a feedback-linearised manipulator carrying a sensed mass.

State xi = (xi_1, xi_2): position and velocity of the first mass (m). Forces in N, f_s < 0 in
compression. The triangulation (eight simplices on the vertices v0..v8 of Section V) and the affine
gains u = K xi + g are the paper's. The paper's Fig. 7 (which simplex is which) is not in our copy, so
the simplices are assigned from the printed gains: each gain is put on the simplex whose vertex values
it fits, and `vertex_checks` reports the reach conditions each one meets (docs/baselines.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True, kw_only=True)
class MartinoParams:
    """Section V's problem data (the manipulator of Fig. 1, x-dynamics only)."""

    m1: float = 5000.0
    m2: float = 40.0
    r_s: float = 0.05
    k_s: float = 1e7
    k_e_min: float = 1e5
    k_e_max: float = 1e6
    rho_hat_min: float = 10.05
    rho_hat_max: float = 10.07
    k1: float = 1.1
    k2: float = 0.11
    f_sd: float = -150.0
    rho0: float = 0.0
    mu1: float = 0.35
    # Algorithm 4.1's choices, as the paper makes them
    f_sw: float = -15.0
    mu_sw: float = 0.0055
    rho2: float = 11.0205
    mu2: float = 0.0066
    rho3: float = 9.3

    @property
    def mu_bar(self) -> float:
        """(14): mu_bar = 2 (|f_s^d| - |f_sw|) k_2 / m_1, the bound on mu_sw (m/s)."""
        return 2 * (abs(self.f_sd) - abs(self.f_sw)) * self.k2 / self.m1

    def k_bar(self, k_e: float) -> float:
        """The effective spring constant k_s k_e / (k_s + k_e) of (5) (k_e itself for a rigid sensor)."""
        return k_e if math.isinf(self.k_s) else self.k_s * k_e / (self.k_s + k_e)


def algorithm_4_1(p: MartinoParams) -> dict[str, float]:
    """Steps 2-5 of Algorithm 4.1: mu_bar (14), the bound on rho_2, and rho_1; raises ValueError on a
    choice that breaks a step."""
    if not abs(p.f_sw) < abs(p.f_sd):
        raise ValueError(f"step 1 needs |f_sw| < |f_s^d|, got {p.f_sw} and {p.f_sd}")
    mu_bar = p.mu_bar
    if not 0 < p.mu_sw < mu_bar:
        raise ValueError(f"step 2 needs 0 < mu_sw < mu_bar = {mu_bar:.5g} m/s, got {p.mu_sw}")
    rho_e_min, rho_e_max = p.rho_hat_min - p.r_s, p.rho_hat_max - p.r_s
    rho2_min = rho_e_max + abs(p.f_sw) / p.k_bar(p.k_e_min)
    if not p.rho2 > rho2_min:
        raise ValueError(f"step 3 needs rho_2 > {rho2_min:.6g} m, got {p.rho2}")
    if not p.mu_sw < p.mu2 < p.mu1:
        raise ValueError(f"step 4 needs mu_sw < mu_2 < mu_1, got {p.mu_sw}, {p.mu2}, {p.mu1}")
    # Step 4 as printed, rho_emin + (rho_2 - rho_emin)(mu_sw - mu_2)/mu_sw: this is the rho_1 that puts
    # (rho_emin, mu_sw) on the edge v0-v2 of P^3.
    rho1 = rho_e_min + (p.rho2 - rho_e_min) * (p.mu_sw - p.mu2) / p.mu_sw
    if not p.rho0 < p.rho3 < rho1:
        raise ValueError(f"step 5 needs rho_0 < rho_3 < rho_1 = {rho1:.6g}, got {p.rho3}")
    return {
        "mu_bar": mu_bar,
        "rho2_min": rho2_min,
        "rho1": rho1,
        "rho_e_min": rho_e_min,
        "rho_e_max": rho_e_max,
        "u1_bound_9": abs(p.f_sw) * (p.rho2 - rho1) / (p.rho2 - rho_e_max - abs(p.f_sw) / p.k_bar(p.k_e_min)),
    }


# Section V's vertices (m, m/s) and affine reach controllers u = K xi + g, as printed
VERTICES = np.array(
    [
        (0.0, 0.35),
        (0.0, 0.0),
        (9.3, 0.35),
        (9.3, 0.0),
        (9.796, 0.0066),
        (9.796, 0.0),
        (11.0205, 0.0),
        (9.796, -0.35),
        (11.0205, -0.35),
    ]
)
PRINTED_GAINS = {
    1: ((0.0, -3571.0), 1000.0),
    2: ((0.0, -3571.0), 1000.0),
    3: ((-1093.0, -5000.0), 10664.0),
    4: ((0.0, -87120.0), 500.0),
    5: ((-1159.0, -4143.0), 11283.0),
    6: ((0.0, -7143.0), -500.0),
    7: ((0.0, -7143.0), -500.0),
    8: ((-424.0, -87300.0), 4667.0),
}
# Our reading of Fig. 7: simplex index -> (vertex indices, region P^j). S^3, S^4 share the edge v3-v4,
# where u^3 and u^4 agree to 1 N; u^8 meets Lemma 4.1's vertex values on P^3 (u < 0 at v4, u > (9) at
# v5, u ~ 0 at v6); u^5 pushes up at v3 and v7 (P^5 exits upward into P^2); u^6 = u^7 drive the
# states in P^4 leftward into P^5.
SIMPLICES = {
    1: ((0, 1, 3), 1),
    2: ((0, 3, 2), 1),
    3: ((2, 3, 4), 2),
    4: ((3, 5, 4), 2),
    5: ((3, 7, 5), 5),
    6: ((5, 6, 8), 4),
    7: ((5, 8, 7), 4),
    8: ((4, 5, 6), 3),
}


@dataclass
class ReachController:
    """The piecewise-affine u_rcp on the triangulation, plus (18)'s switch to the force PD."""

    params: MartinoParams = field(default_factory=MartinoParams)
    gains: dict = field(default_factory=lambda: dict(PRINTED_GAINS))
    vertices: np.ndarray = field(default_factory=lambda: VERTICES.copy())

    def __post_init__(self):
        # barycentric maps: lambda = T^-1 (xi - w0)
        self._tri = []
        for idx in sorted(SIMPLICES):
            (i0, i1, i2), _ = SIMPLICES[idx]
            w0, w1, w2 = self.vertices[i0], self.vertices[i1], self.vertices[i2]
            t_inv = np.linalg.inv(np.column_stack([w1 - w0, w2 - w0]))
            k, g = self.gains[idx]
            self._tri.append((w0, t_inv, np.asarray(k, float), float(g)))

    def simplex(self, xi: np.ndarray) -> np.ndarray:
        """Index (1..8) of the simplex holding each state (n, 2); outside P: the simplex it is nearest
        to in barycentric terms (the least negative coordinate)."""
        xi = np.atleast_2d(xi)
        score = np.empty((xi.shape[0], len(self._tri)))
        for j, (w0, t_inv, _, _) in enumerate(self._tri):
            lam = (xi - w0) @ t_inv.T
            lam_all = np.column_stack([1 - lam.sum(axis=1), lam])
            score[:, j] = lam_all.min(axis=1)
        return np.argmax(score, axis=1) + 1

    def u_rcp(self, xi: np.ndarray) -> np.ndarray:
        xi = np.atleast_2d(xi)
        s = self.simplex(xi) - 1
        ks = np.array([t[2] for t in self._tri])[s]
        gs = np.array([t[3] for t in self._tri])[s]
        return np.einsum("ij,ij->i", ks, xi) + gs

    def u_force(self, f_s, f_s_dot):
        """The force PD (6e)."""
        p = self.params
        return -f_s + p.k1 * (f_s - p.f_sd) + p.k2 * f_s_dot

    def force_mode(self, f_s) -> np.ndarray:
        """(18): force control while |f_s| >= |f_sw|."""
        return np.abs(f_s) >= abs(self.params.f_sw)


def vertex_checks(p: MartinoParams | None = None) -> dict[int, dict]:
    """For each simplex: the printed control at its vertices, and the closed-loop free-motion velocity
    (xi_2, u / m_1) there."""
    p = p or MartinoParams()
    out = {}
    for idx, (verts, region) in SIMPLICES.items():
        k, g = PRINTED_GAINS[idx]
        rows = []
        for i in verts:
            u = float(np.dot(k, VERTICES[i]) + g)
            rows.append({"vertex": i, "u": u, "xi_dot": (float(VERTICES[i][1]), u / p.m1)})
        out[idx] = {"region": region, "vertices": rows}
    return out


def q1_printed(p: MartinoParams) -> float:
    """Q_1 of (15) as printed."""
    return math.sqrt(p.k_bar(p.k_e_max) * p.k1 / p.m1 * p.mu_sw)


def q1_corrected(p: MartinoParams) -> float:
    """The Q_1 that makes (17) give mu_Q(k_bar_max) = mu_sw, as the proof of Lemma 4.2 uses:
    Q_1^2 / (Q_1^2 + k_bar_max k_1 / m_1) = mu_sw / mu_bar."""
    mu_bar = p.mu_bar
    return math.sqrt(p.k_bar(p.k_e_max) * p.k1 / p.m1 * p.mu_sw / (mu_bar - p.mu_sw))


def lemma_4_2(p: MartinoParams, k_e: float, q1: float | None = None) -> dict[str, float]:
    """Lemma 4.2 at one k_e: Q = diag(Q_1, 1/Q_1) (Q_2 = 0; `q1` None: (15) as printed), P from the
    Lyapunov equation next to (12)'s closed form, and mu_Q of (13) and (17) against mu_sw."""
    kb = p.k_bar(k_e)
    q1 = q1_printed(p) if q1 is None else q1
    q3 = 1 / q1
    a = np.array([[0.0, 1.0], [-kb * p.k1 / p.m1, -kb * p.k2 / p.m1]])
    from scipy.linalg import solve_continuous_lyapunov  # lazy, as in heck.py

    pm = solve_continuous_lyapunov(a.T, -np.diag([q1, q3]))
    p2 = q1 * p.m1 / (2 * kb * p.k1)
    p3 = (q1 * p.m1 / (kb * p.k1) + q3) * p.m1 / (2 * kb * p.k2)
    mu_bar = p.mu_bar
    rho_e = p.rho_hat_min - p.r_s  # the level set's geometry does not depend on rho_e
    rho_sw, rho_fd = rho_e + abs(p.f_sw) / kb, rho_e + abs(p.f_sd) / kb
    # V(rho_sw, mu) = V(rho_sw, 0): 2 P2 (rho_sw - rho_fd) mu + P3 mu^2 = 0
    mu_q_numeric = -2 * pm[0, 1] * (rho_sw - rho_fd) / pm[1, 1]
    return {
        "k_bar": kb,
        "P2_lyapunov": float(pm[0, 1]),
        "P2_eq12": p2,
        "P3_lyapunov": float(pm[1, 1]),
        "P3_eq12": p3,
        "mu_Q_numeric": float(mu_q_numeric),
        "mu_Q_eq17": mu_bar * q1**2 / (q1**2 + kb * p.k1 / p.m1),
        "mu_sw": p.mu_sw,
    }
