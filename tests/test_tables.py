"""experiments/cli/tables.py: `wipe run`'s verdict names the standards a trial passes and fails."""

from iiwa_wipe.experiments.cli.tables import verdict_line

TOUCHED = {"time_to_contact": 1.2, "stable": False, "stable_strict": False, "stable_sensor": False}


def test_the_verdict_names_each_standard_it_passes_and_fails():
    line = verdict_line({**TOUCHED, "stable_measured": False, "stable_visible": True})
    assert line == (
        "verdict: stable by 1 of 5 standards: visible (the paper's video); "
        "not by gap (the headline), strict, sensor, measured (the paper's robot data)"
    )
    every = verdict_line({**TOUCHED, "stable": True, "stable_strict": True, "stable_sensor": True,
                          "stable_measured": True, "stable_visible": True})  # fmt: skip
    assert every.startswith("verdict: stable by 5 of 5 standards: gap (the headline), strict") and "not by" not in every
    unknown = verdict_line({**TOUCHED, "stable_measured": None, "stable_visible": False})
    assert unknown.endswith("unknown by measured (the paper's robot data)") and "stable by 0 of 5" in unknown
    assert verdict_line({"time_to_contact": None}) == "verdict: no contact, so no standard applies"
