"""The small mismatches a new user met (issue 30's list), each held: `plane` wherever `plate` goes, one
term for a touch faster than delta, summaries that say what ran, full titles, `--list`'s sizes (in
tests/test_campaigns.py), `home` as the exported keyframe (tests/test_robots.py) and clean `--help`."""

import re
from pathlib import Path

import pytest
from typer.testing import CliRunner

from iiwa_wipe.experiments.campaign import load_campaign
from iiwa_wipe.experiments.cli import app

ROOT = Path(__file__).resolve().parents[1]
runner = CliRunner()


def _commands(group=app, prefix=()):
    import typer.main

    click_group = typer.main.get_command(group)
    found = [prefix]
    for name, command in getattr(click_group, "commands", {}).items():
        sub = (*prefix, name)
        found += [(*sub, *rest[len(sub) :]) for rest in _sub(command, sub)]
    return found


def _sub(command, prefix):
    out = [prefix]
    for name, child in getattr(command, "commands", {}).items():
        out += _sub(child, (*prefix, name))
    return out


def test_no_help_text_shows_a_type_beside_a_flag():
    commands = _commands()
    assert ("campaign",) in commands and ("scene", "export") in commands and len(commands) > 8
    for command in commands:
        r = runner.invoke(app, [*command, "--help"], terminal_width=200)
        assert r.exit_code == 0, (command, r.output)
        assert "<bool>" not in r.output, command


def test_plane_is_accepted_wherever_plate_is(tmp_path):
    (tmp_path / "c.toml").write_text(
        'name = "plane"\ntrials = 1\n[defaults]\nscene = "plane"\n[setups.a]\ntool = "metal"\n'
        '[setups.b]\nscene = "plane"\n[sweep]\n"scene" = ["plane", "fender"]\n'
    )
    cfg = load_campaign(tmp_path / "c.toml")
    assert {cfg.trial_config(run, 0).scene for run in cfg.runs()} == {"plate", "fender"}
    (tmp_path / "t.toml").write_text('scene = "plane"\napproach_timeout_s = 0.2\n')
    r = runner.invoke(app, ["run", "--config", str(tmp_path / "t.toml")])
    assert r.exit_code == 0 and r.output.startswith("plate surface"), r.output
    r = runner.invoke(app, ["scene", "export", "--scene", "plane", "--out", str(tmp_path / "x")])
    assert r.exit_code == 0, r.output
    import gymnasium

    import iiwa_wipe  # noqa: F401 - registers the envs

    env = gymnasium.make("iiwa_wipe/Wipe-v0", config={"scene": "plane"})
    assert env.unwrapped.base.scene == "plate"
    env.close()


@pytest.mark.timeout(300)
def test_one_term_for_a_touch_faster_than_delta_and_a_summary_that_says_what_ran(tmp_path):
    pages = [ROOT / "README.md", *(ROOT / "docs").glob("*.md")]
    sources = [*(ROOT / "experiments").rglob("*.py"), *(ROOT / "sim").rglob("*.py")]
    said = [str(p.relative_to(ROOT)) for p in [*pages, *sources] if re.search(r"below (δ|delta)\b", p.read_text())]
    assert not said, said
    r = runner.invoke(app, ["campaign", "compare", "--out", str(tmp_path / "c"), "--trials", "1", "--no-mcap"])
    assert r.exit_code == 0, r.output
    summary = (tmp_path / "c" / "summary.md").read_text()
    cfg = load_campaign("compare")
    runs, controllers = len(cfg.runs()), len({cfg.trial_config(run, 0).controller for run in cfg.runs()})
    assert f"Ran: {runs} runs of {controllers} controllers, 1 trial each, {runs} in all." in summary
    assert "faster than δ" in summary and "Six controllers" not in summary
    assert load_campaign("compare").name in r.stderr  # the progress bar's full title


@pytest.mark.timeout(300)
def test_a_campaign_folder_from_before_sinks_names_the_way_to_rewrite_it(tmp_path):
    import json

    (tmp_path / "c.toml").write_text('name = "old"\ntrials = 1\n[defaults]\napproach_timeout_s = 0.3\n[setups.a]\n')
    out = tmp_path / "out"
    assert runner.invoke(app, ["campaign", str(tmp_path / "c.toml"), "--out", str(out)]).exit_code == 0
    plan = json.loads((out / "campaign.json").read_text())
    plan["config"]["mcap"] = plan["config"].pop("sinks") == ["mcap"]  # as an older iiwa-wipe wrote it
    (out / "campaign.json").write_text(json.dumps(plan))
    for command in (["report", str(out), "--out", str(tmp_path / "r")], ["replay", str(out)]):
        r = runner.invoke(app, command)
        assert r.exit_code != 0 and "written before `sinks` replaced `mcap`" in r.output and "--resume" in r.output
    assert runner.invoke(app, ["campaign", str(tmp_path / "c.toml"), "--out", str(out), "--resume"]).exit_code == 0
    assert "sinks" in json.loads((out / "campaign.json").read_text())["config"]
    assert runner.invoke(app, ["replay", str(out)]).exit_code == 0
