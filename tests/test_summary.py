"""experiments/campaign/summary.py: a campaign's records to its summary, counted as the README's tables count."""

import pytest

from iiwa_wipe.experiments.campaign.summary import label_runs, summarize


def record(setup, trial, **kw):
    r = {"setup": setup, "trial": trial, "status": "ok", "stable": False, "stable_gap": False,
         "stable_strict": False, "stable_sensor": False, "impacts": 2, "impacts_gap": 2, "impacts_strict": 5,
         "impacts_sensor": 3, "pre_contact_normal_velocity": -0.01, "pre_transition_normal_velocity": -0.6,
         "peak_contact_force": 100.0, "time_to_contact": 0.5, "contact_fraction_after_impact": 0.99,
         "max_separation_m": 2e-5, "mean_wipe_force": 15.0}  # fmt: skip
    r.update(kw)
    return r


def test_counts_and_spreads_per_set_up():
    records = [
        record("a", 0, stable=True, stable_gap=True, impacts=1, pre_contact_normal_velocity=-0.002),
        record("a", 1, pre_contact_normal_velocity=-0.05),  # faster than delta
        record("a", 2, pre_contact_normal_velocity=None, time_to_contact=None),  # never touched
        {"setup": "a", "trial": 3, "status": "failed", "reason": "ValueError: x"},
        record("b", 0),
    ]
    s = summarize(records, {"a": -0.01, "b": -0.01})
    a = s["a"]
    assert (a["n"], a["stable"], a["stable_gap"], a["failed"], a["no_contact"], a["below_delta"]) == (4, 1, 1, 1, 1, 1)
    assert a["pre_contact_speed"]["mean"] == pytest.approx(0.026) and a["pre_contact_speed"]["max"] == 0.05
    assert a["pre_contact_speed"]["std"] == pytest.approx(0.033941125, rel=1e-6)  # sample std (ddof 1)
    assert a["impacts"]["mean"] == pytest.approx(5 / 3)  # over the trials that ran
    assert a["failures"] == [{"trial": 3, "reason": "ValueError: x"}]
    assert s["b"]["n"] == 1 and s["b"]["failures"] == []


def test_a_set_up_without_records_has_empty_figures_and_draws_are_spread():
    s = summarize([record("a", 0, drawn={"surface_error_m": 0.001}), record("a", 1, drawn={"surface_error_m": 0.003})],
                  {"a": -0.01, "empty": -0.01})  # fmt: skip
    assert s["empty"]["n"] == 0 and s["empty"]["pre_contact_speed"]["mean"] is None
    assert s["a"]["draws"]["surface_error_m"]["mean"] == pytest.approx(0.002)


def test_runs_are_labelled_with_their_set_up_and_point():
    class Run:
        setup, point = "plate", {"contact.restitution": 0.4}

    s = {"plate@contact.restitution=0.4": {}}
    label_runs(s, {"plate@contact.restitution=0.4": Run(), "absent": Run()})
    assert s == {"plate@contact.restitution=0.4": {"setup": "plate", "point": {"contact.restitution": 0.4}}}
