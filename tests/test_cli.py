"""The `wipe` command line: the README's commands, and clear errors for bad input."""

import json

from typer.testing import CliRunner

from experiments.cli import app

runner = CliRunner()


def test_help_explains_every_option():
    result = runner.invoke(app, ["run", "--help"])
    assert result.exit_code == 0
    for option in ("--scene", "--tool", "--controller", "--seed", "--out", "--config"):
        assert option in result.output


def test_run_writes_metrics(tmp_path):
    out = tmp_path / "trial"
    result = runner.invoke(
        app,
        ["run", "--scene", "plane", "--tool", "metal", "--controller", "modulated", "--seed", "0", "--out", str(out)],
    )
    assert result.exit_code == 0, result.output
    assert "STABLE" in result.output
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["stable"] is True and metrics["impacts"] == 1
    assert metrics["seed"] == 0 and metrics["controller"] == "modulated"
    config = json.loads((out / "config.json").read_text())
    assert config["seed"] == 0 and config["modulation"]["delta_mps"] == -0.01
    assert not list(out.glob("*.partial"))


def test_config_file_settings_hold_unless_an_option_overrides_them(tmp_path):
    cfg = tmp_path / "trial.toml"
    cfg.write_text('scene = "fender"\ntool = "plastic"\nseed = 4\napproach_timeout_s = 0.2\n')
    out = tmp_path / "a"
    assert runner.invoke(app, ["run", "--config", str(cfg), "--out", str(out)]).exit_code == 0
    written = json.loads((out / "config.json").read_text())
    assert (written["scene"], written["tool"], written["seed"]) == ("fender", "plastic", 4)
    out = tmp_path / "b"
    assert runner.invoke(app, ["run", "--config", str(cfg), "--seed", "7", "--out", str(out)]).exit_code == 0
    assert json.loads((out / "config.json").read_text())["seed"] == 7


def test_unknown_options_and_bad_values_fail_clearly(tmp_path):
    r = runner.invoke(app, ["run", "--sceen", "plane"])
    assert r.exit_code == 2 and "No such option" in r.output
    r = runner.invoke(app, ["run", "--scene", "torus"])
    assert r.exit_code == 2 and "torus" in r.output
    r = runner.invoke(app, ["run", "--seed", "-3"])
    assert r.exit_code == 2 and "--seed" in r.output and "greater than or equal to 0" in r.output
    cfg = tmp_path / "bad.toml"
    cfg.write_text("[modulation]\nrho_m = 0.05\neta_bar_m = 0.2\n")
    r = runner.invoke(app, ["run", "--config", str(cfg)])
    assert r.exit_code == 2 and "eta_bar" in r.output and str(cfg) in r.output
    r = runner.invoke(app, ["run", "--config", str(tmp_path / "missing.toml")])
    assert r.exit_code == 2 and "not found" in r.output


def test_run_a_baseline_on_the_wrist_tool_with_its_config(tmp_path):
    cfg = tmp_path / "trial.toml"
    cfg.write_text("[baselines.switched]\nb_f_ns_per_m = 300.0\n[wipe]\nduration_s = 0.2\n")
    out = tmp_path / "t"
    args = ["run", "--controller", "switched", "--tool", "metal_wrist", "--config", str(cfg), "--out", str(out)]
    result = runner.invoke(app, args)
    assert result.exit_code == 0, result.output
    assert "switched baseline" in result.output and "switches to force control" in result.output
    written = json.loads((out / "config.json").read_text())
    assert written["baselines"]["switched"]["b_f_ns_per_m"] == 300.0 and written["tool"] == "metal_wrist"
    info = json.loads((out / "info.json").read_text())
    assert info["force_control_switches"] >= 1
    bad = tmp_path / "bad.toml"
    bad.write_text("[baselines.reach]\nmu_sw_mps = -1.0\n")
    result = runner.invoke(app, ["run", "--controller", "reach", "--config", str(bad)])
    assert result.exit_code == 2 and "mu_sw_mps" in result.output
