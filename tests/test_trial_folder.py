"""`wipe run --out` and a campaign's worker write a trial's folder through one writer
(experiments/trial_folder.py): the same files in the same order, and metrics.json in one shape, sealed."""

import json
import os

import pytest
from typer.testing import CliRunner

from iiwa_wipe.experiments.cli import app
from iiwa_wipe.experiments.records import check_record

SHORT = {"start": {"lateral_m": [0.01, 0.01], "height_min_m": 0.08, "height_max_m": 0.09},
         "wipe": {"duration_s": 0.3}, "contact": {"settle_s": 0.1}}  # fmt: skip
CAMPAIGN = """
name = "one"
trials = 1
[defaults]
wipe = { duration_s = 0.3 }
contact = { settle_s = 0.1 }
[defaults.start]
lateral_m = [0.01, 0.01]
height_min_m = 0.08
height_max_m = 0.09
[setups.plate]
scene = "plate"
"""


def _written_in_order(folder, order) -> bool:
    """The folder holds exactly `order`'s files, each written no earlier than the one before (mtimes
    may tie on a coarse file system, so no later is not asked)."""
    times = [os.stat(folder / name).st_mtime_ns for name in order]
    return sorted(p.name for p in folder.iterdir()) == sorted(order) and times == sorted(times)


@pytest.mark.timeout(300)
def test_wipe_run_and_the_worker_write_the_same_folder(tmp_path):
    runner = CliRunner()
    cfg = tmp_path / "trial.json"
    cfg.write_text(json.dumps(SHORT))
    run = tmp_path / "run"
    assert runner.invoke(app, ["run", "--config", str(cfg), "--out", str(run)]).exit_code == 0
    campaign = tmp_path / "one.toml"
    campaign.write_text(CAMPAIGN)
    out = tmp_path / "campaign"
    assert runner.invoke(app, ["campaign", str(campaign), "--out", str(out), "--workers", "1"]).exit_code == 0
    worker = out / "trials" / "plate" / "0000"
    order = ["config.json", "trial.mcap", "info.json", "metrics.json"]
    assert _written_in_order(run, order) and _written_in_order(worker, order)  # metrics.json last
    a, b = (json.loads((d / "metrics.json").read_text()) for d in (run, worker))
    assert list(a) == list(b)  # one shape, key for key
    assert (a["setup"], a["trial"], a["status"]) == ("run", 0, "ok") and (b["setup"], b["trial"]) == ("plate", 0)
    assert check_record(run, "run", 0).final and check_record(worker, "plate", 0).final  # both sealed
    same = {k for k in a if k not in ("setup", "sha256")}
    assert {k: a[k] for k in same} == {k: b[k] for k in same}  # the same trial (seed 0, same config)


def test_a_failed_write_names_its_file(tmp_path, monkeypatch):
    from iiwa_wipe.experiments import trial_folder

    def full(*_args, **_kw):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(trial_folder, "write_json", full)
    with pytest.raises(OSError) as err:
        trial_folder.write_config(tmp_path, {"seed": 0})
    assert err.value.what == "config.json"
    trial_folder.write_log(tmp_path, "")  # nothing printed: no trial.log
    assert not (tmp_path / "trial.log").exists()
