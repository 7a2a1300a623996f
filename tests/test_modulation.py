"""The modulation against the paper's closed forms and guarantees, on a point mass."""

import math

import numpy as np
import pytest

from iiwa_wipe.controllers.modulation import (
    ModulationParams,
    Modulator,
    householder_basis,
    lambda_matrix,
    modulated_acceleration,
    modulation_matrix,
    normal_acceleration,
)
from iiwa_wipe.controllers.nominal_ds import critically_damped_ds, paper_iiwa_ds
from iiwa_wipe.controllers.surfaces import Fender, Plane, Sphere


def integrate(modulator, ds, x0, v0, t_end, dt=1e-4, stop=None):
    """RK4 on x_ddot = M(x, v) f(x, v); returns times, positions, velocities."""

    def acc(x, v):
        return modulator(x, v, ds(x, v)).accel

    x, v = np.array(x0, float), np.array(v0, float)
    ts, xs, vs = [0.0], [x.copy()], [v.copy()]
    for i in range(int(round(t_end / dt))):
        k1x, k1v = v, acc(x, v)
        k2x, k2v = v + 0.5 * dt * k1v, acc(x + 0.5 * dt * k1x, v + 0.5 * dt * k1v)
        k3x, k3v = v + 0.5 * dt * k2v, acc(x + 0.5 * dt * k2x, v + 0.5 * dt * k2v)
        k4x, k4v = v + dt * k3v, acc(x + dt * k3x, v + dt * k3v)
        x = x + dt / 6 * (k1x + 2 * k2x + 2 * k3x + k4x)
        v = v + dt / 6 * (k1v + 2 * k2v + 2 * k3v + k4v)
        ts.append((i + 1) * dt)
        xs.append(x.copy())
        vs.append(v.copy())
        if stop is not None and stop(x, v):
            break
    return np.array(ts), np.array(xs), np.array(vs)


SURFACES = {
    "plane": Plane([0.0, 0.0, 0.0], [0.0, 0.0, 1.0]),
    "fender": Fender([0.0, 0.0, -0.45], [0.0, 1.0, 0.0], 0.45),
    "sphere": Sphere([0.0, 0.0, -0.3], 0.3),
}


@pytest.mark.parametrize("name", SURFACES)
def test_theorem1_gamma_follows_closed_form_12(name):
    surface = SURFACES[name]
    omega = 10.0
    p = ModulationParams(rho_m=0.05, sigma_m=0.01, law="elastic", omega_rule="fixed", omega_per_s=omega)
    x0 = np.array([0.02, -0.01, 0.04])
    q1 = surface.gradient(x0)
    v0 = -0.2 * q1 + 0.1 * np.cross(q1, [0, 1.0, 0])  # approaching and sliding
    g0, vn0 = float(surface.gamma(x0)), float(q1 @ v0)
    assert 0 < g0 <= p.rho_m and omega >= abs(vn0) / g0  # the theorem's premises, eq. (5)
    ds = paper_iiwa_ds(np.array([0.3, 0.2, -0.1]), np.eye(3))
    ts, xs, _ = integrate(Modulator(p, surface), ds, x0, v0, 1.0)
    closed = np.exp(-omega * ts) * (g0 + (g0 * omega + vn0) * ts)
    np.testing.assert_allclose(surface.gamma(xs), closed, atol=1e-8)
    assert np.all(surface.gamma(xs) > 0)  # contact only asymptotically, at zero normal speed


def test_theorem2_region1_follows_16_then_stays_in_delta_zero_until_contact():
    surface = SURFACES["plane"]
    delta, nu, omega = -0.05, 0.08, 10.0
    x0, v0 = np.array([0.0, 0.0, 0.05]), np.array([0.1, 0.0, -0.15])
    g0, vn0 = 0.05, -0.15
    p = ModulationParams(rho_m=0.05, law="inelastic", delta_mps=delta, nu_mps=nu, omega_rule="fixed", omega_per_s=omega)
    mod = Modulator(p, surface)
    ts, xs, vs = integrate(mod, paper_iiwa_ds(np.zeros(3), np.eye(3)), x0, v0, 3.0, stop=lambda x, v: x[2] <= 0)
    assert mod.violations == []  # (5) and (9) hold for this start
    vn, gam = vs[:, 2], xs[:, 2]
    assert gam[-1] <= 0, "contact is reached"
    first = np.argmax(vn >= delta)
    # region 1 of the proof: eq. (16a), (16b)
    t = ts[:first]
    c = nu + delta
    np.testing.assert_allclose(vn[:first], (vn0 - c) * np.exp(-omega * t) + c, atol=1e-8)
    g16 = g0 + c * t + (vn0 - c) * (1 - np.exp(-omega * t)) / omega  # the integral of (16b)
    np.testing.assert_allclose(gam[:first], g16, atol=1e-8)
    # then the normal velocity stays in [delta, 0] until contact
    assert np.all(vn[first:] >= delta - 1e-9) and np.all(vn[first:] <= 1e-9)


def test_theorem2_from_a_slow_entry_stays_in_delta_zero():
    surface = SURFACES["fender"]
    p = ModulationParams(rho_m=0.05, law="inelastic", delta_mps=-0.05, nu_mps=0.06, omega_rule="fixed", omega_per_s=8.0)
    x0 = surface.crown_m() + np.array([0.0, 0.0, 0.05])
    ts, xs, vs = integrate(
        Modulator(p, surface),
        paper_iiwa_ds(np.zeros(3), np.eye(3)),
        x0,
        [0.05, 0, -0.03],
        4.0,
        stop=lambda x, v: surface.gamma(x) <= 0,
    )
    vn = np.sum(surface.gradient(xs) * vs, axis=1)
    assert surface.gamma(xs[-1]) <= 0
    assert np.all(vn >= -0.05 - 1e-9) and np.all(vn <= 1e-9)


@pytest.mark.parametrize("eta", [0.0, 0.002, 0.005, -0.005])
def test_proposition1_bounds_the_impact_velocity_under_surface_error(eta):
    # The controller believes the plane z = 0; the true surface is at z = eta, |eta| <= eta_bar.
    believed = SURFACES["plane"]
    delta, eta_bar = -0.01, 0.005
    p = ModulationParams(rho_m=0.05, law="inelastic", delta_mps=delta, omega_rule="proposition1", eta_bar_m=eta_bar)
    mod = Modulator(p, believed)
    ts, xs, vs = integrate(
        mod,
        paper_iiwa_ds(np.zeros(3), np.eye(3)),
        [0, 0, 0.05],
        [0.05, 0.0, -0.3],
        6.0,
        dt=2e-4,
        stop=lambda x, v: x[2] <= eta,
    )
    assert mod.omega == pytest.approx((delta - (-0.3)) / (0.05 - eta_bar))  # eq. (10)
    if eta >= 0:
        assert xs[-1, 2] <= eta, "contact with the true surface is reached"
    if xs[-1, 2] <= eta:
        assert vs[-1, 2] >= delta - 1e-6


def test_lambda_is_identity_beyond_rho_up_to_the_sigma_decay():
    rng = np.random.default_rng(0)
    p = ModulationParams(rho_m=0.05, sigma_m=0.01)
    surface = SURFACES["plane"]
    mod = Modulator(p, surface)
    for k in (0.0, 1.0, 3.0, 10.0):
        x = np.array([0.0, 0.0, p.rho_m + k * p.sigma_m])
        v, f = rng.normal(size=3), rng.normal(size=3)
        s = mod(x, v, f)
        q = householder_basis(s.q1)
        raw = lambda_matrix(f, q, s.n_accel, 1.0)
        lam = lambda_matrix(f, q, s.n_accel, s.weight)
        assert s.weight == pytest.approx(math.exp(-k))
        np.testing.assert_allclose(lam - np.eye(3), math.exp(-k) * (raw - np.eye(3)), atol=1e-12)
        np.testing.assert_allclose(lam[1:], np.eye(3)[1:])  # rows i != 1 are the identity's
    far = mod(np.array([0.0, 0.0, 1.0]), np.ones(3), np.array([1.0, 2.0, 3.0]))
    np.testing.assert_allclose(far.accel, [1.0, 2.0, 3.0])


@pytest.mark.parametrize("d", [2, 3, 5])
def test_m_f_equals_the_paper_construction_and_sets_the_normal_acceleration(d):
    rng = np.random.default_rng(d)
    for _ in range(20):
        q1 = rng.normal(size=d)
        q1 /= np.linalg.norm(q1)
        f = rng.normal(size=d)
        n_accel, w = rng.normal(), rng.uniform()
        m, lam = modulation_matrix(q1, f, n_accel, w)
        q = householder_basis(q1)
        np.testing.assert_allclose(q.T @ q, np.eye(d), atol=1e-12)
        np.testing.assert_allclose(q[:, 0], q1, atol=1e-12)
        np.testing.assert_allclose(m @ f, modulated_acceleration(q1, f, n_accel, w), atol=1e-12)
        assert float(q1 @ (m @ f)) == pytest.approx(w * n_accel + (1 - w) * float(q1 @ f))
        tangential = np.eye(d) - np.outer(q1, q1)
        np.testing.assert_allclose(tangential @ (m @ f), tangential @ f, atol=1e-12)


def test_the_same_code_runs_in_2d():
    circle = Sphere([0.0, 0.0], 1.0)
    p = ModulationParams(
        rho_m=0.3, sigma_m=0.1, law="inelastic", delta_mps=-0.5, nu_mps=0.5, omega_rule="fixed", omega_per_s=10.0
    )
    mod = Modulator(p, circle)
    ds = critically_damped_ds(5.0, np.array([0.0, 0.0]))
    ts, xs, vs = integrate(mod, ds, [0.0, 1.3], [0.5, -1.5], 3.0, dt=1e-4, stop=lambda x, v: circle.gamma(x) <= 0)
    assert circle.gamma(xs[-1]) <= 0
    assert float(circle.gradient(xs[-1]) @ vs[-1]) >= -0.5 - 1e-6


def test_normal_acceleration_branches_are_continuous():
    p = ModulationParams(law="inelastic", delta_mps=-0.01, nu_mps=0.02, omega_rule="fixed", omega_per_s=5.0)
    for gamma in (0.0, 0.01, 0.04):
        for vn in (p.delta_mps, 0.0):
            lo = normal_acceleration(p, gamma, vn - 1e-12, 0.0, 5.0)
            hi = normal_acceleration(p, gamma, vn + 1e-12, 0.0, 5.0)
            assert lo == pytest.approx(hi, abs=1e-9)


@pytest.mark.parametrize(
    "kwargs, name",
    [
        (dict(rho_m=0.0), "rho_m"),
        (dict(sigma_m=-1.0), "sigma_m"),
        (dict(delta_mps=0.01), "delta_mps"),
        (dict(eta_bar_m=0.06, rho_m=0.05), "eta_bar_m"),
        (dict(omega_rule="fixed"), "omega_per_s"),
        (dict(omega_rule="fixed", omega_per_s=5.0), "nu_mps"),
        (dict(omega_per_s=5.0), "omega_per_s"),
        (dict(nu_mps=0.3), "nu_mps"),
        (dict(law="plastic"), "law"),
    ],
)
def test_bad_parameters_name_the_parameter_and_the_bound(kwargs, name):
    with pytest.raises(ValueError, match=name):
        ModulationParams(**kwargs)


def test_entry_conditions_5_and_9_are_checked():
    p = ModulationParams(law="inelastic", delta_mps=-0.01, nu_mps=0.01, omega_rule="fixed", omega_per_s=2.0)
    out = p.entry_violations(0.05, -0.3, 2.0)
    assert any(v.startswith("(5)") for v in out) and any(v.startswith("(9)") for v in out)
    assert p.entry_violations(0.05, -0.005, 2.0) == []


def test_the_search_option_holds_delta_through_the_error_band_only():
    hold = ModulationParams(eta_bar_m=0.005)
    search = ModulationParams(eta_bar_m=0.005, beyond_surface="search")
    omega, kappa = 8.0, 0.3
    for gamma, vn in ((0.004, -0.02), (0.0, -0.001), (-0.0049, -0.002)):  # inside |Gamma| < eta_bar, v_n <= 0
        assert normal_acceleration(search, gamma, vn, kappa, omega) == -kappa + omega * (search.delta_mps - vn)
    for gamma, vn in ((0.006, -0.004), (-0.006, -0.004), (0.02, -0.05)):  # outside: the paper's laws
        assert normal_acceleration(search, gamma, vn, kappa, omega) == normal_acceleration(
            hold, gamma, vn, kappa, omega
        )
    # the paper's law (7) has its fixed point on the modelled surface: at rest there, no acceleration
    assert normal_acceleration(hold, 0.0, 0.0, 0.0, omega) == 0.0
    assert normal_acceleration(search, 0.0, 0.0, 0.0, omega) == omega * search.delta_mps < 0  # search goes on
    with pytest.raises(ValueError, match="beyond_surface"):
        ModulationParams(law="elastic", beyond_surface="search", omega_rule="fixed", omega_per_s=5.0)
