"""Martino and Broucke: Algorithm 4.1, Lemma 4.2, the reach controllers and the switching rule (18)."""

import json

import numpy as np
import pytest

from iiwa_wipe.controllers.baselines.martino import (
    PRINTED_GAINS,
    SIMPLICES,
    VERTICES,
    MartinoParams,
    ReachController,
    algorithm_4_1,
    lemma_4_2,
    q1_corrected,
)
from iiwa_wipe.experiments.papers.martino.plant import simulate
from iiwa_wipe.experiments.papers.martino.reproduce import reproduce_martino


def test_algorithm_4_1_gives_the_printed_numbers():
    a = algorithm_4_1(MartinoParams())
    assert a["mu_bar"] == pytest.approx(0.00594)
    assert a["rho1"] == pytest.approx(9.796, abs=1e-3)
    assert a["rho2_min"] < 11.0205
    with pytest.raises(ValueError, match="step 2"):
        algorithm_4_1(MartinoParams(mu_sw=0.007))
    with pytest.raises(ValueError, match="step 3"):
        algorithm_4_1(MartinoParams(rho2=10.01))


def test_lemma_4_2_needs_a_corrected_q1():
    p = MartinoParams()
    for ke in (p.k_e_min, 3e5, p.k_e_max):
        printed = lemma_4_2(p, ke)
        assert printed["P2_lyapunov"] == pytest.approx(printed["P2_eq12"], rel=1e-9)  # (12) is right
        assert printed["P3_lyapunov"] == pytest.approx(printed["P3_eq12"], rel=1e-9)
        assert printed["mu_Q_numeric"] == pytest.approx(printed["mu_Q_eq17"], rel=1e-6)
        assert printed["mu_Q_eq17"] < 0.1 * p.mu_sw  # (15) as printed breaks the lemma's claim
        fixed = lemma_4_2(p, ke, q1_corrected(p))
        assert fixed["mu_Q_eq17"] >= p.mu_sw * (1 - 1e-9)
    assert lemma_4_2(p, p.k_e_max, q1_corrected(p))["mu_Q_eq17"] == pytest.approx(p.mu_sw)


def test_the_triangulation_covers_p_and_each_gain_sits_on_its_simplex():
    ctl = ReachController()
    for idx, (verts, _) in SIMPLICES.items():
        centroid = VERTICES[list(verts)].mean(axis=0)
        assert ctl.simplex(centroid)[0] == idx
        k, g = PRINTED_GAINS[idx]
        assert ctl.u_rcp(centroid)[0] == pytest.approx(np.dot(k, centroid) + g)
    # Lemma 4.1's vertex values on P^3 = S^8: u < 0 at v4, u > the bound (9) at v5, u ~ 0 at v6
    k, g = PRINTED_GAINS[8]
    u = VERTICES[[4, 5, 6]] @ np.asarray(k) + g
    assert u[0] < 0 and u[1] > algorithm_4_1(MartinoParams())["u1_bound_9"] and abs(u[2]) < 10


def test_force_rule_18_and_pd_6e():
    ctl = ReachController()
    assert list(ctl.force_mode(np.array([-14.9, -15.0, 20.0]))) == [False, True, True]
    p = ctl.params
    assert ctl.u_force(p.f_sd, 0.0) == pytest.approx(-p.f_sd)  # at the set-point u balances f_s


def test_reduced_model_one_switch_and_impact_below_mu_sw_over_the_ranges():
    p = MartinoParams()
    ke = np.array([p.k_e_min, p.k_e_max, p.k_e_min, p.k_e_max])
    rho = np.array([p.rho_hat_min, p.rho_hat_min, p.rho_hat_max, p.rho_hat_max])
    run = simulate(ke, rho, t_end=130.0)
    assert (run.switches == 1).all() and (run.contact_onsets == 1).all()
    assert np.all(run.impact_velocity <= p.mu_sw) and np.all(run.impact_velocity > 0)
    np.testing.assert_allclose(run.final_force, p.f_sd, atol=0.05)


def test_two_mass_plant_switches_in_free_space():
    """The undamped sensor spring of (1)-(3) rings past |f_sw| = 15 N when u_rcp steps at t = 0."""
    run = simulate([1e6], [10.06], model="two_mass", t_end=2.0)
    assert run.switches[0] > 1 and run.t_first_switch[0] < 1.0 and run.contact_onsets[0] == 0


def test_reproduce_writes_martino_json(tmp_path, capsys):
    r = reproduce_martino(tmp_path, two_mass=False, n_ke=2, n_rho=2)
    assert "Martino: nominal, ranges, checks" in capsys.readouterr().err  # its progress bar
    data = json.loads((tmp_path / "martino.json").read_text())
    assert data["switches"] == 1 == r["switches"]
    assert 0 < data["impact_velocity_mmps"] < 5.5
    assert data["final_force_N"] == pytest.approx(-150.0, abs=0.05)
    assert data["ranges"]["all_one_switch"] and data["ranges"]["runs"] == 4
    assert (tmp_path / "martino_fig8.png").stat().st_size > 10_000
