"""The DS's own flow over a tick (controllers/flow.py, `modulation.integrator = "exact"`) against the
continuous-time design: Proposition 1's v_n reaches delta at Gamma = eta_bar, in 1-D, in 3-D and on the
arm; the semi-implicit loop's shortfall; the loop before the exact flow reproduced bit for bit."""

import json
from pathlib import Path

import numpy as np
import pytest

from iiwa_wipe.controllers.flow import MODULATED_LAW, NOMINAL_LAW, PRESS_LAW, PlaneFrame, TickLaw, advance
from iiwa_wipe.controllers.modulation import ModulationParams, Modulator
from iiwa_wipe.controllers.nominal_ds import paper_iiwa_ds
from iiwa_wipe.controllers.surfaces import Plane
from iiwa_wipe.scenes.surfaces import canonical_surface
from iiwa_wipe.sim.config import TrialConfig
from iiwa_wipe.sim.trial.loop import run_trial

ROOT = Path(__file__).resolve().parents[1]
DT = 0.005
PLANE = Plane(np.zeros(3), np.array([0.0, 0.0, 1.0]))
FRAME_WORLD = np.eye(3)  # the surface frame [t1, t2, n] is the world's


def _law(eta_bar: float = 0.0, frame: bool = True) -> TickLaw:
    params = ModulationParams(rho_m=0.05, sigma_m=0.01, delta_mps=-0.01, eta_bar_m=eta_bar)
    ds = paper_iiwa_ds(np.array([0.0, 0.0, -0.003]), FRAME_WORLD)
    law = TickLaw(kind=MODULATED_LAW, ds=ds, surface=PLANE, modulator=Modulator(params, PLANE))
    if frame:
        law.frame = PlaneFrame(PLANE, ds)
    return law


def _run(law: TickLaw, x: np.ndarray, v: np.ndarray, ticks: int, substeps: int = 1):
    xs, vs = [x], [v]
    for _ in range(ticks):
        for _ in range(substeps):
            x, v = advance(law, x, v, DT / substeps)
        xs.append(x)
        vs.append(v)
    return np.array(xs), np.array(vs)


def _gamma_at_delta(gamma: np.ndarray, vn: np.ndarray, delta: float) -> float:
    """Gamma where v_n first reaches delta, interpolated between the two ticks around it."""
    k = int(np.flatnonzero(vn >= delta)[0])
    s = (delta - vn[k - 1]) / (vn[k] - vn[k - 1])
    return float(gamma[k - 1] + s * (gamma[k] - gamma[k - 1]))


def _semi_implicit(law: TickLaw, x: np.ndarray, v: np.ndarray, ticks: int):
    """The loop's old scheme on the same law: one evaluation a tick, v += a dt, then x += v dt."""
    gammas, vns = [x[2]], [v[2]]
    mod = law.modulator
    for _ in range(ticks):
        a = mod(x, v, law.ds(x, v)).accel
        v = v + a * DT
        x = x + v * DT
        gammas.append(x[2])
        vns.append(v[2])
    return np.array(gammas), np.array(vns)


@pytest.mark.parametrize("eta_bar", [0.0, 0.005])
@pytest.mark.parametrize("v0", [-0.3, -0.6, -0.9, -1.2])
def test_in_1d_v_n_reaches_delta_within_half_a_millimetre_of_eta_bar(v0, eta_bar):
    law = _law(eta_bar)
    x0, v00 = np.array([0.0, 0.0, 0.0500001]), np.array([0.0, 0.0, v0])  # entering the region at v0
    xs, vs = _run(law, x0, v00, 120)
    assert law.modulator.entry[0] == pytest.approx(0.05, abs=1e-6)  # entered at the crossing itself
    assert abs(_gamma_at_delta(xs[:, 2], vs[:, 2], -0.01) - eta_bar) < 0.5e-3
    # the semi-implicit loop from the same state: it reaches delta about Gamma0 omega dt early
    g, vn = _semi_implicit(_law(eta_bar), x0, v00, 120)
    omega = (-0.01 - v0) / (0.05 - eta_bar)
    early = _gamma_at_delta(g, vn, -0.01) - eta_bar
    assert early == pytest.approx((0.05 - eta_bar) * omega * DT, rel=0.3)


def test_in_3d_the_flow_stays_within_a_tenth_of_a_millimetre_of_the_continuous_trajectory():
    """A Table I-like approach (from rest, 8.5 cm up, 1 cm aside, through the tail of eq. 3 into the
    region and onto the surface) against the same law integrated at dt/64."""
    x0, v0 = np.array([0.01, -0.007, 0.085]), np.zeros(3)
    coarse, _ = _run(_law(), x0, v0, 100)
    fine, _ = _run(_law(), x0, v0, 100, substeps=64)
    assert np.abs(coarse - fine).max() < 0.1e-3
    assert fine[:, 2].min() < 0.002  # it reached the surface's neighbourhood


@pytest.mark.parametrize("kind", [MODULATED_LAW, NOMINAL_LAW, PRESS_LAW])
@pytest.mark.parametrize("moved", [False, True])
def test_the_float_path_is_the_numpy_path_on_a_plane(kind, moved):
    # every law the float path writes out (the press's in full), with the DS's own target and with a
    # wiping tick's moved one, against the numpy path's TickLaw.accel
    x0, v0 = np.array([0.01, -0.007, 0.085]), np.array([0.1, 0.0, -0.2])
    if kind == PRESS_LAW:
        x0, v0 = np.array([0.01, -0.007, 0.0004]), np.array([0.02, 0.01, -0.01])

    def run(frame: bool, moved: bool):
        law = _law(frame=frame)
        law.kind, law.press_rate_per_s, law.press_depth_m = kind, 30.0, 0.001
        if moved:
            law.target_m = law.ds.target_m + np.array([0.02, -0.01, 0.0])
        return _run(law, x0, v0, 60)

    (floats, v_floats), (arrays, v_arrays) = run(True, moved), run(False, moved)
    np.testing.assert_allclose(floats, arrays, atol=1e-12, rtol=0)
    np.testing.assert_allclose(v_floats, v_arrays, atol=1e-10, rtol=0)
    if moved:  # the moved target is the one pulled to, tangentially
        unmoved, _ = run(True, False)
        assert np.abs(floats[-1, :2] - unmoved[-1, :2]).min() > 1e-3


def _table1(seed: int, **over) -> TrialConfig:
    base = {
        "scene": "plane",
        "tool": "metal",
        "seed": seed,
        "modulation": {"law": "inelastic", "delta_mps": -0.01, "rho_m": 0.05, "sigma_m": 0.01},
        "start": {"lateral_m": [0.01, 0.01], "height_min_m": 0.08, "height_max_m": 0.30},
        "wipe": {"pattern": "none"},
        "contact": {"settle_s": 0.05},
    }
    for key, value in over.items():
        base[key] = {**base.get(key, {}), **value} if isinstance(value, dict) else value
    return TrialConfig.model_validate(base)


def test_on_the_arm_the_reference_reaches_delta_at_eta_bar_across_entry_speeds():
    """Starts from 6 to 40 cm up and up to 5 cm aside (entries at 0.26-1.09 m/s, the arm's joint-velocity
    limits cap them near 1.1): v_n of the DS state first reaches delta within 0.5 mm of Gamma = eta_bar,
    for eta_bar = 0 and 3 mm, the fast entries' saturated ticks included (an entry from a state the arm
    could not follow is taken again from the commanded one). The true surface lies 1 cm beyond the
    controller's model here, so that the tool, which runs ahead of its reference, does not touch before
    the reference has crossed (on the surface itself the approach ends at the first contact)."""
    entries = []
    for seed in range(10):
        for eta_bar in (0.0, 0.003):
            start = {"lateral_m": [0.05, 0.05], "height_min_m": 0.058, "height_max_m": 0.40}
            cfg = _table1(seed, modulation={"eta_bar_m": eta_bar}, start=start, surface_error_m=-0.01,
                          approach_timeout_s=1.5)  # fmt: skip
            r = run_trial(cfg)
            c = r.control
            entries.append(abs(r.info["entry_state"]["vn_mps"]))
            inside = (c.phase == 0) & (np.cumsum(c.region == 1) > 0)  # from the entry on, up to contact
            gamma = _gamma_at_delta(c.gamma_ref[inside], c.vn_ref[inside], -0.01)
            assert abs(gamma - eta_bar) < 0.5e-3, (seed, eta_bar, gamma)
    assert min(entries) < 0.3 and max(entries) > 1.05


def test_semi_implicit_reproduces_the_loop_before_the_exact_flow_bit_for_bit():
    """tests/golden/semi_implicit.json holds record hashes made with the code before the exact flow
    (tests/golden/make_semi_implicit.py at commit 3851584), one per CPU it was run on: on those CPUs the
    records are the same bits; on another, whose vector paths differ in the last bits, every record
    array's sum and sum of magnitudes agree to 1e-9 relative. The metrics, made on the first CPU, agree to
    1e-9 relative, the discrete ones exactly. On the Python tick, the reference (issue 31)."""
    import sys

    sys.path.insert(0, str(ROOT / "tests" / "golden"))
    from make_semi_implicit import CASES, config, fingerprint, record_hash

    golden = json.loads((ROOT / "tests" / "golden" / "semi_implicit.json").read_text())
    assert set(golden) == set(CASES)
    for name in CASES:
        cfg = config(name)
        cfg["modulation"] = {**cfg.get("modulation", {}), "integrator": "semi_implicit"}
        r = run_trial(TrialConfig.model_validate({**cfg, "engine": "python"}))
        # the golden was made when the plate was called "plane" (now its alias, issue 21): the label only
        want = {**golden[name]["metrics"], "scene": canonical_surface(golden[name]["metrics"]["scene"])}
        got = json.loads(json.dumps(r.metrics))  # made on the first CPU: the others' last bits differ
        added = {"impacts_measured", "stable_measured", "impacts_visible", "stable_visible"}  # counts since (issue 27)
        assert got.keys() - added == want.keys(), name
        for key, value in want.items():
            if isinstance(value, float) and not isinstance(got[key], bool):
                assert got[key] == pytest.approx(value, rel=1e-9, abs=1e-12), (name, key)
            else:
                assert got[key] == value, (name, key)
        if record_hash(r) in golden[name]["sha256"]:
            continue  # the same bits as the code before on this CPU
        prints = fingerprint(r)
        assert prints.keys() == golden[name]["fingerprint"].keys(), name
        for key, sums in golden[name]["fingerprint"].items():
            assert prints[key] == pytest.approx(sums, rel=1e-9, abs=1e-9), (name, key)
