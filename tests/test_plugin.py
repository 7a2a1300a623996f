"""Controller plug-ins: a user's class in a trial and a campaign, and the errors a bad name gets."""

import json
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from iiwa_wipe.controllers.plugin import Controller, ControllerState, load_controller
from iiwa_wipe.experiments.cli import app
from iiwa_wipe.sim.config import TrialConfig
from iiwa_wipe.sim.trial import build
from iiwa_wipe.sim.trial.loop import run_trial

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = "examples/normal_pd.py:NormalPD"
runner = CliRunner()


class Hover:
    """Holds the start pose: the smallest plug-in."""

    def __call__(self, state: ControllerState) -> np.ndarray:
        return -20.0 * state.v_mps


def test_a_plugin_gets_the_state_and_sets_the_acceleration(monkeypatch):
    monkeypatch.chdir(ROOT)
    assert isinstance(load_controller(EXAMPLE)(), Controller)
    r = run_trial(TrialConfig(controller=f"{__name__}:Hover", approach_timeout_s=0.5))
    assert r.metrics["time_to_contact"] is None  # it never approaches
    assert np.abs(r.control.x_ref - r.control.x_ref[0]).max() < 2e-5  # it holds (the IK settles the tool axis)
    assert r.metrics["controller"] == f"{__name__}:Hover"


def test_the_example_plugin_touches_slowly_and_presses(monkeypatch):
    monkeypatch.chdir(ROOT)
    r = run_trial(TrialConfig(controller=EXAMPLE, seed=1000, wipe={"duration_s": 0.5}))
    assert -0.0035 < r.metrics["pre_contact_normal_velocity"] < 0  # its 3 mm/s floor
    assert r.metrics["stable"] and r.control.mode[-1] == 1
    assert r.metrics["mean_wipe_force"] == pytest.approx(15.0, abs=2.0)


def test_the_example_plugin_runs_a_two_trial_campaign(monkeypatch, tmp_path):
    monkeypatch.chdir(ROOT)
    out = tmp_path / "c"
    r = runner.invoke(
        app, ["campaign", "examples/plugin_campaign.toml", "--out", str(out), "--trials", "1", "--workers", "1"]
    )
    assert r.exit_code == 0, r.output
    summary = json.loads((out / "summary.json").read_text())
    assert {k: v["n"] for k, v in summary.items()} == {"plastic_tool_on_fender": 1, "metal_tool_on_plate": 1}
    assert all(v["failed"] == 0 for v in summary.values())


def test_a_bad_plugin_name_is_refused_with_its_reason(monkeypatch, tmp_path):
    monkeypatch.chdir(ROOT)
    for name, reason in (
        ("nosuch.module:X", "cannot import 'nosuch.module'"),
        ("examples/normal_pd.py:Nope", "has no class 'Nope'"),
        ("examples/missing.py:X", "no file"),
    ):
        cfg = TrialConfig(controller=name)  # validating data imports nothing: only a name's form is checked
        with pytest.raises(ValueError, match=reason):
            build.plugin(cfg)  # setting a trial up imports it
    with pytest.raises(ValueError, match="module:Class"):
        TrialConfig(controller="not a name")
    r = runner.invoke(app, ["run", "--controller", "nosuch.module:X"])
    assert r.exit_code == 2 and "cannot import 'nosuch.module'" in r.output
