"""Heck et al.'s stability test: the closed-form Lambda of (11)-(13) against the measured return map."""

import math

import numpy as np
import pytest

from iiwa_wipe.controllers.baselines.heck import (
    HeckGains,
    bt_min,
    compliant_wrist_gains,
    heck_rigid_example,
    lambda_closed_form,
    lambda_i,
    lambda_numeric,
    visible_eigenvector,
)


def _random_spiralling_gains(rng, n):
    out = []
    while len(out) < n:
        k1 = 10 ** rng.uniform(2, 4)
        k2 = k1 * 10 ** rng.uniform(0.5, 3)
        b1 = rng.uniform(0.2, 2.5) * math.sqrt(k1)  # under- and over-damped free motion
        b2 = rng.uniform(0.05, 3.0) * math.sqrt(k2)
        g = HeckGains(k1, b1, k2, b2)
        if not visible_eigenvector(g):
            out.append(g)
    return out


def test_closed_form_equals_the_integrated_return_map():
    rng = np.random.default_rng(0)
    cases = set()
    for g in _random_spiralling_gains(rng, 12):
        cases.add((g.b1**2 > 4 * g.k1, g.b2**2 > 4 * g.k2))
        assert lambda_closed_form(g) == pytest.approx(lambda_numeric(g), rel=1e-9)
    assert len(cases) >= 3  # (11) and (13) in both subsystems, mixed


def test_the_critically_damped_case_12_is_the_limit_of_11_and_13():
    """Regression for the printed (12), which lacks the (-1)^i power on its first factor: as printed it
    gives 23.3 here, against 0.00585 from (11), (13) and the return map."""
    k1, k2, b2 = 4000.0, 2e6, 25.0
    g = HeckGains(k1, 2 * math.sqrt(k1), k2, b2)
    assert g.b1**2 == 4 * g.k1
    at = lambda_i(g, 1)
    for f in (1 - 1e-6, 1 + 1e-6):
        near = HeckGains(k1, 2 * math.sqrt(k1) * f, k2, b2)
        assert lambda_i(near, 1) == pytest.approx(at, rel=1e-4)
    assert lambda_closed_form(g) == pytest.approx(lambda_numeric(g), rel=1e-6)


def test_rigid_example_of_section_4():
    soft, damped = heck_rigid_example(5.0), heck_rigid_example(9000.0)
    assert not visible_eigenvector(soft) and not visible_eigenvector(damped)
    assert lambda_closed_form(soft) == pytest.approx(lambda_numeric(soft), rel=1e-9)
    assert lambda_closed_form(soft) > 1  # "potentially unstable", as the paper says
    # The paper says b_f = 9000 makes Sigma^w GUAS; both computations give Lambda > 1 (docs/baselines.md).
    assert lambda_closed_form(damped) == pytest.approx(lambda_numeric(damped), rel=1e-9)
    assert lambda_closed_form(damped) == pytest.approx(1.1783, abs=1e-4)
    assert lambda_closed_form(heck_rigid_example(10000.0)) < 1


def test_bt_min_is_the_stability_boundary_of_the_reduced_wrist_model():
    b = bt_min()
    assert lambda_closed_form(compliant_wrist_gains(b * 0.999)) > 1
    assert lambda_closed_form(compliant_wrist_gains(b * 1.001)) < 1
    assert 100 < b < 300


def test_bad_parameters():
    with pytest.raises(ValueError):
        HeckGains.from_physical(m=0.0, b=0, k_e=1e6, b_e=10, k_p=4000, k_d=80, k_f=1, b_f=5)
    with pytest.raises(ValueError, match="K_1 < K_2"):
        visible_eigenvector(HeckGains(1e6, 10.0, 1e3, 10.0))


def test_one_dof_simulations_of_figs_3_4_6():
    from iiwa_wipe.experiments.papers.heck.plant import HeckPlant, simulate

    rigid_soft = simulate(HeckPlant(b_f=5.0), dt=1e-5, every=50)
    rigid_damped = simulate(HeckPlant(b_f=9000.0), dt=1e-5, every=50)
    wrist = simulate(HeckPlant(b_f=5.0, m_t=0.05, k_t=5e4, b_t=1.01 * bt_min()), dt=1e-5, every=50)
    for s in (rigid_soft, rigid_damped, wrist):
        assert np.all(np.isfinite(s["F_e"])) and s["contact"].any() and int(s["onsets"]) >= 1
        assert s["F_e"].max() > 5.0  # it reached the wall and pressed
    # the damped rigid arm bounces no more than the soft one, and the wrist lowers the impact peak
    assert int(rigid_damped["onsets"]) <= int(rigid_soft["onsets"])
    assert wrist["F_e"].max() < rigid_soft["F_e"].max()


def test_reproduce_heck_writes_the_issue_keys(tmp_path, monkeypatch):
    import json

    import iiwa_wipe.experiments.papers.heck.reproduce as heck_mod
    from iiwa_wipe.experiments.papers.heck.plant import simulate as full

    monkeypatch.setattr(heck_mod, "simulate", lambda plant, dt=2e-6: full(plant, dt=1e-5, every=50))
    numbers = heck_mod.reproduce_heck(tmp_path)
    data = json.loads((tmp_path / "heck.json").read_text())
    assert data == json.loads(json.dumps(numbers))
    for key in ("lambda_bf5", "lambda_bf9000", "lambda_bf5_numeric", "lambda_bf9000_numeric", "bt_min"):
        assert key in data
    assert data["lambda_bf5"] == pytest.approx(data["lambda_bf5_numeric"], rel=1e-9)
    assert data["lambda_bf9000"] == pytest.approx(data["lambda_bf9000_numeric"], rel=1e-9)
    for fig in ("heck_fig3.png", "heck_fig4.png", "heck_fig6.png"):
        assert (tmp_path / fig).read_bytes()[:4] == b"\x89PNG"
