"""The trial metrics on synthetic recordings with known answers (the bounce counts' blocks: test_bounces)."""

from pathlib import Path

import numpy as np
import pytest

from iiwa_wipe.controllers.surfaces import Plane
from iiwa_wipe.sim.bounces import BounceRules
from iiwa_wipe.sim.metrics import TrialSignals, metrics_of
from iiwa_wipe.sim.physics_record import PhysicsRecord


def compute_metrics(rec, true_surface, controller_surface, rho_m, rules, **signals) -> dict:
    """Every registered metric of a synthetic record, through the public path (TrialSignals, metrics_of)."""
    return metrics_of(
        TrialSignals(rec=rec, true_surface=true_surface, controller_surface=controller_surface, rho_m=rho_m,
                     rules=rules, **signals)
    )  # fmt: skip


DT = 0.00025
PLANE = Plane([0, 0, 0], [0, 0, 1])
RULES = BounceRules(
    debounce_s=0.002,
    separation_gap_m=1e-5,
    sensor_rate_hz=1000.0,
    sensor_threshold_n=0.1875,
    control_dt_s=0.005,
    visible_gap_m=0.3 / 1920,
    visible_frame_s=1.0 / 30.0,
    measured_threshold_mps=1e-3,
)


def contact_from(pattern):
    """pattern: list of (in_contact, steps)."""
    return np.concatenate([np.full(n, c, dtype=bool) for c, n in pattern])


def test_on_a_compliant_sheet_the_gap_is_to_the_sheet_where_it_is():
    """The sheet gives 0.1 mm under the press and springs back while the tip lifts 50 um: to the sheet
    at rest the tip never left it (within the 10 um gap), to the sheet where it is the tip rose 50 um
    off it for 5 ms, a loss of contact. The count and the onsets (the logs' markers) agree."""
    c = contact_from([(0, 100), (1, 200), (0, 20), (1, 200)])
    lifted = np.flatnonzero(~c)[100:]
    offset = np.where(c, -1e-4, 0.0)
    offset[lifted] = -1e-4 + 2e-5 * np.linspace(0, 1, lifted.size)  # springing back, still 80 um down
    z = np.where(c, -1e-4, 0.0)
    z[lifted] = offset[lifted] + 5e-5  # 50 um above the sheet where it is, 30-50 um below its rest
    z[:100] = 0.01  # the approach
    rec = _record(z, np.zeros(c.size), c)
    rigid = TrialSignals(rec=rec, true_surface=PLANE, controller_surface=PLANE, rho_m=None, rules=RULES)
    rec.surface_offset_m = offset
    sheet = TrialSignals(rec=rec, true_surface=PLANE, controller_surface=PLANE, rho_m=None, rules=RULES)
    assert (rigid.impacts, rigid.impact_onsets) == (1, [100])
    assert (sheet.impacts, sheet.impact_onsets) == (2, [100, 320])
    assert compute_metrics(rec, PLANE, PLANE, 0.05, RULES)["impacts"] == 2


def _record(z, vz, contact, force=None, wrist_z=None):
    n = z.size
    pos = np.column_stack([np.zeros(n), np.zeros(n), z])
    vel = np.column_stack([np.zeros(n), np.zeros(n), vz])
    f = np.zeros((n, 3)) if force is None else np.column_stack([np.zeros(n), np.zeros(n), -force])
    wrist = np.zeros((n, 3))
    wrist[:, 2] = (np.zeros(n) if force is None else force) if wrist_z is None else wrist_z
    return PhysicsRecord(
        time_s=np.arange(1, n + 1) * DT,
        tip_pos_m=pos,
        tip_vel_mps=vel,
        contact_count=contact.astype(float),
        contact_force_n=f,
        wrist_force_n=wrist,
        wrist_torque_nm=np.zeros((n, 3)),
    )


def test_metrics_of_a_known_approach():
    # 0.1 m at -0.2 m/s to rho, then slow down to -5 mm/s, contact, press 10 N.
    n = 4000
    t = np.arange(1, n + 1) * DT
    z = np.maximum(0.1 - 0.2 * t, 0.0)
    vz = np.where(z > 0, -0.2, 0.0)
    vz[np.argmax(z <= 0)] = -0.005
    contact = z <= 0
    rec = _record(z, vz, contact, force=np.where(contact, 10.0, 0.0))
    m = compute_metrics(rec, PLANE, PLANE, rho_m=0.05, rules=RULES)
    i_rho = np.argmax(z < 0.05)
    assert m["pre_transition_normal_velocity"] == pytest.approx(-0.2)
    assert rec.time_s[i_rho] == pytest.approx((0.1 - 0.05) / 0.2, abs=2 * DT)
    assert m["pre_contact_normal_velocity"] == pytest.approx(-0.005)
    assert m["time_to_contact"] == pytest.approx(0.5, abs=2 * DT)
    assert m["impacts"] == 1 and m["stable"] is True
    assert (m["impacts_strict"], m["stable_strict"], m["impacts_sensor"], m["stable_sensor"]) == (1, True, 1, True)
    paper_counts = (m["impacts_measured"], m["stable_measured"], m["impacts_visible"], m["stable_visible"])
    assert paper_counts == (1, True, 1, True)
    assert m["peak_contact_force"] == pytest.approx(10.0)
    assert m["contact_fraction_after_impact"] == pytest.approx(1.0)


def test_a_bounce_and_a_lost_contact_are_not_stable():
    c = contact_from([(0, 100), (1, 40), (0, 80), (1, 100)])
    z = np.where(c, 0.0, 1e-4)
    m = compute_metrics(_record(z, np.zeros(c.size), c), PLANE, PLANE, 0.05, RULES)
    assert m["impacts"] == 2 and not m["stable"]
    c2 = contact_from([(0, 100), (1, 400), (0, 80)])  # lifted off at the end
    m2 = compute_metrics(_record(np.where(c2, 0.0, 1e-4), np.zeros(c2.size), c2), PLANE, PLANE, 0.05, RULES)
    assert m2["impacts"] == 1 and not m2["stable"]
    m3 = compute_metrics(_record(np.full(100, 0.2), np.zeros(100), np.zeros(100, bool)), PLANE, PLANE, 0.05, RULES)
    assert m3["time_to_contact"] is None and m3["pre_contact_normal_velocity"] is None and not m3["stable"]


def test_stable_strict_implies_stable_gap_on_random_recordings():
    rng = np.random.default_rng(0)
    strict_stable = 0
    for _ in range(300):
        runs = [(i % 2, int(rng.integers(1, 60))) for i in range(int(rng.integers(1, 7)))]
        c = contact_from(runs)
        z = np.where(c, 0.0, rng.uniform(0, 3e-5))
        m = compute_metrics(_record(z, np.zeros(c.size), c), PLANE, PLANE, 0.05, RULES)
        assert m["impacts_gap"] == m["impacts"] and m["stable_gap"] == m["stable"]
        assert m["impacts_strict"] >= m["impacts_gap"]
        if m["stable_strict"]:
            strict_stable += 1
            assert m["stable_gap"]
    assert strict_stable > 10  # the implication was exercised


def test_tip_clearance_is_the_spheres_gap_not_the_tip_points():
    from iiwa_wipe.controllers.surfaces import Fender, tangent_plane_at
    from iiwa_wipe.sim.metrics import tip_clearance

    fender = Fender([0.6, 0.0, 0.25 - 0.45], [0.0, 1.0, 0.0], 0.45)
    crown = fender.crown_m()
    plane = tangent_plane_at(fender, crown)
    r = 0.015
    # a vertical tool whose sphere touches the fender 4 cm from the crown: its centre lies on the
    # fender's normal there, r out; the tip point (r below the centre) is off the contact point
    theta = 0.04 / 0.45
    contact = fender.point_m + 0.45 * np.array([np.sin(theta), 0.0, np.cos(theta)])
    centre = contact + r * np.array([np.sin(theta), 0.0, np.cos(theta)])
    tip = centre - np.array([0.0, 0.0, r])
    assert float(fender.gamma(tip)) > 5e-5  # the tip point hovers ~60 um
    assert float(tip_clearance(fender, plane, tip, r)) == pytest.approx(0.0, abs=1e-12)
    lifted = tip + np.array([0.0, 0.0, 1e-3])
    assert float(tip_clearance(fender, fender, lifted, 0.0)) == float(fender.gamma(lifted))  # no radius: the point


@pytest.fixture
def lift_metric():
    """A metric registered as a user would: one function (removed again after the test)."""
    from iiwa_wipe.sim.metrics import METRICS

    @METRICS.register("test_peak_lift_m", meaning="the largest tip height over the surface after first contact (m)",
            summary="stats", among="contact", unknown_when_partial=True)  # fmt: skip
    def peak_lift(s):
        if s.first_contact is None:
            return None
        return float(np.max(s.gap[s.first_contact :]))

    yield "test_peak_lift_m"
    METRICS.unregister("test_peak_lift_m")


def test_a_new_metric_is_one_function(lift_metric, tmp_path):
    from types import SimpleNamespace

    from iiwa_wipe.experiments.campaign.summary import summarize
    from iiwa_wipe.experiments.cli.tables import summary_lines
    from iiwa_wipe.sim.config import TrialConfig
    from iiwa_wipe.sim.metrics import METRICS
    from iiwa_wipe.sim.trial.replay import replay_file, unknown_when_partial

    # in every trial's metrics, after the built-ins
    c = contact_from([(0, 100), (1, 40), (0, 40), (1, 100)])
    z = np.where(c, 0.0, 3e-5)
    rec = _record(z, np.zeros_like(z), c, force=np.where(c, 10.0, 0.0))
    m = compute_metrics(rec, PLANE, PLANE, rho_m=0.05, rules=RULES)
    assert list(m)[-1] == lift_metric and m[lift_metric] == pytest.approx(3e-5)
    assert METRICS[lift_metric].builtin is False and METRICS["impacts"].builtin is True
    # in the campaign summary, by its summary rule, over the trials that touched
    records = [{**m, "setup": "s", "status": "ok", lift_metric: v} for v in (1.0, 3.0)]
    records.append({**m, "setup": "s", "status": "ok", "pre_contact_normal_velocity": None, lift_metric: 50.0})
    stats = summarize(records, {"s": -0.01})["s"][lift_metric]
    assert (stats["mean"], stats["min"], stats["max"]) == (2.0, 1.0, 3.0)
    # in `wipe run`'s table, with its meaning
    metrics = {**m, "stable": True}
    info = {"start_tip_m": [0.6, 0.0, 0.3], "condition_violations": []}
    lines = summary_lines(SimpleNamespace(metrics=metrics, config=TrialConfig(), info=info))
    assert any(line.startswith(f"  {lift_metric} = ") and "largest tip height" in line for line in lines)
    # in replay, from a stored MCAP file (one written before the metric existed), and unknown when cut short
    replayed, damage, _ = replay_file(Path(__file__).parent / "data" / "trial_3851584.mcap")
    assert damage is None and replayed[lift_metric] is not None and replayed[lift_metric] >= 0.0
    assert lift_metric in unknown_when_partial() and "stable" in unknown_when_partial()


def test_a_metric_registered_twice_or_with_an_unknown_rule_is_refused():
    from iiwa_wipe.sim.metrics import METRICS

    with pytest.raises(ValueError, match="registered already"):
        METRICS.register("impacts", meaning="again")(lambda s: 0)
    with pytest.raises(ValueError, match="summary is None, 'stats' or 'count'"):
        METRICS.register("x", meaning="x", summary="mean")(lambda s: 0)
