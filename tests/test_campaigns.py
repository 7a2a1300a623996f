"""Every packaged campaign (experiments/campaigns/) is listed by `wipe campaign --list`, validates, and
runs: a trial of each of its set-ups (its first run MuJoCo can realise), shortened to a 0.1 s press and
a 0.1 s wipe, to its end without an error. Seven of them ran only in experiments/rerun_results.sh
before (issue 29)."""

import pytest
from typer.testing import CliRunner

from iiwa_wipe.experiments.campaign import load_campaign
from iiwa_wipe.experiments.cli import app
from iiwa_wipe.experiments.configs import CAMPAIGNS_DIR, packaged_campaigns
from iiwa_wipe.scenes.materials import RestitutionUnreachable
from iiwa_wipe.sim.config import TrialConfig, merge_tables
from iiwa_wipe.sim.trial.loop import run_trial

CAMPAIGNS = sorted(packaged_campaigns())
SHORT = {"contact": {"settle_s": 0.1}, "wipe": {"duration_s": 0.1}}


def test_every_campaign_file_is_packaged_and_listed():
    assert CAMPAIGNS == sorted(p.stem for p in CAMPAIGNS_DIR.glob("*.toml")) and len(CAMPAIGNS) >= 19
    listed = CliRunner().invoke(app, ["campaign", "--list"])
    assert listed.exit_code == 0
    rows = listed.output.splitlines()[1:-1]  # a header line, then a line a campaign, then the estimate's basis
    assert [line.split()[0] for line in rows] == CAMPAIGNS
    for line in rows:  # its trials are set-ups x sweep points x trials, and it has its estimated time
        cfg = load_campaign(CAMPAIGNS_DIR / f"{line.split()[0]}.toml")
        assert int(line.split()[1]) == len(cfg.runs()) * cfg.trials and "min" in line and cfg.name in line


@pytest.mark.slow
@pytest.mark.parametrize("name", CAMPAIGNS)
def test_every_packaged_campaign_validates_and_runs_a_shortened_trial_of_each_setup(name):
    """Each set-up's first run that MuJoCo can realise: a sweep may plan points it cannot (the sensitivity
    study's restitution 0.2 at a 0.25 ms time constant), which its campaign records as failed trials."""
    cfg = load_campaign(name)
    runs: dict[str, list[str]] = {}
    for run, spec in cfg.runs().items():
        runs.setdefault(spec.setup, []).append(run)
    assert runs, name
    for setup, names in runs.items():
        for run in names:
            trial = cfg.trial_config(run, 0)
            short = TrialConfig.model_validate(merge_tables(trial.model_dump(), SHORT))
            try:
                result = run_trial(short)
            except RestitutionUnreachable:
                continue
            assert result.metrics["scene"] == short.scene and result.config.seed == trial.seed, (name, run)
            break
        else:
            pytest.fail(f"{name}: no run of {setup} can be realised")
