"""What a new user hits first (issue 21): packaged campaigns by name, plug-in paths and parameters from a
campaign file, the plate's two names, the exported scene that holds its pose."""

import json
from pathlib import Path

import pytest
from typer.testing import CliRunner

from iiwa_wipe.experiments.campaign import load_campaign
from iiwa_wipe.experiments.cli import app
from iiwa_wipe.experiments.configs import ConfigError, packaged_campaigns
from iiwa_wipe.sim.config import TrialConfig
from iiwa_wipe.sim.trial import build

ROOT = Path(__file__).resolve().parents[1]
runner = CliRunner()

PLUGIN = """
import numpy as np

class Damped:
    def __init__(self, gain_per_s):
        self.gain = gain_per_s

    def __call__(self, state):
        return -self.gain * state.v_mps
"""


def test_a_packaged_campaign_is_found_by_its_name_from_anywhere(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # not the repository: its experiments/ folder is not here
    assert load_campaign("table1").name == load_campaign(ROOT / "experiments" / "campaigns" / "table1.toml").name
    assert load_campaign("table1.toml").trials == 60
    assert load_campaign("experiments/campaigns/table1.toml").trials == 60  # the README's spelling, from anywhere
    with pytest.raises(ConfigError, match="packaged campaign is named by itself"):
        load_campaign("tabel1")
    listed = runner.invoke(app, ["campaign", "--list"])
    assert listed.exit_code == 0
    for name in packaged_campaigns():
        assert name in listed.output
    assert "Table I: stable contact" in listed.output
    r = runner.invoke(app, ["campaign", "table1", "--out", str(tmp_path / "o"), "--trials", "1", "--workers", "1",
                            "--no-mcap"])  # fmt: skip
    assert r.exit_code == 0, r.output
    assert json.loads((tmp_path / "o" / "summary.json").read_text())["metal_tool_on_plate"]["n"] == 1


def test_plugin_paths_resolve_against_the_campaign_files_folder_and_take_parameters(tmp_path, monkeypatch):
    folder = tmp_path / "study"
    folder.mkdir()
    (folder / "damped.py").write_text(PLUGIN)
    text = (ROOT / "experiments" / "campaigns" / "table1.toml").read_text().split("[setups.")[0]
    text = text.replace(
        'controller = "modulated"', 'controller = { path = "damped.py:Damped", params = { gain_per_s = 20.0 } }'
    )
    text += '[setups.plate]\nscene = "plate"\napproach_timeout_s = 0.3\n'
    (folder / "c.toml").write_text(text.replace("trials = 60", "trials = 1"))
    monkeypatch.chdir(tmp_path)  # not the file's folder
    cfg = load_campaign(folder / "c.toml")
    tcfg = cfg.trial_config("plate", 0)
    assert tcfg.controller == f"{folder / 'damped.py'}:Damped" and tcfg.controller_params == {"gain_per_s": 20.0}
    assert build.plugin(tcfg).gain == 20.0
    r = runner.invoke(
        app, ["campaign", str(folder / "c.toml"), "--out", str(tmp_path / "o"), "--workers", "1", "--no-mcap"]
    )
    assert r.exit_code == 0, r.output
    # a constructor that needs an argument it is not given: one line, before any trial
    (folder / "c.toml").write_text((folder / "c.toml").read_text().replace(", params = { gain_per_s = 20.0 }", ""))
    r = runner.invoke(app, ["campaign", str(folder / "c.toml"), "--out", str(tmp_path / "p"), "--workers", "1"])
    assert r.exit_code == 2 and "Damped(gain_per_s)" in r.output and "params" in r.output
    assert len(r.output.strip().splitlines()) == 1 and not (tmp_path / "p" / "trials").exists()


def test_the_plate_answers_to_both_names():
    assert TrialConfig(scene="plane").scene == TrialConfig(scene="plate").scene == "plate"
    assert TrialConfig.model_validate_json(TrialConfig(scene="plane").model_dump_json()).scene == "plate"
    for name in ("plate", "plane"):
        r = runner.invoke(app, ["run", "--scene", name, "--config", str(_short())])
        assert r.exit_code == 0, r.output
        assert r.output.startswith("plate surface")


def _short() -> Path:
    import tempfile

    path = Path(tempfile.mkdtemp()) / "short.toml"
    path.write_text("approach_timeout_s = 0.1\n")
    return path
