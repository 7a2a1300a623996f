"""sim/sinks.py: a finished trial goes to each sink; the MCAP sink's file reads back as the trial, the
Rerun sink saves a recording, and a sink that fails stops the ones after it (the caller decides)."""

import pytest

from iiwa_wipe.sim.config import TrialConfig
from iiwa_wipe.sim.record.mcap_read import read_trial_mcap
from iiwa_wipe.sim.replay import trial_record
from iiwa_wipe.sim.sinks import McapSink, RerunSink, write_all
from iiwa_wipe.sim.trial.build import scene_for
from iiwa_wipe.sim.trial.loop import run_trial

SHORT = {"start": {"lateral_m": [0.01, 0.01], "height_min_m": 0.08, "height_max_m": 0.09},
         "wipe": {"duration_s": 0.2}, "contact": {"settle_s": 0.1}, "seed": 2}  # fmt: skip


@pytest.fixture(scope="module")
def trial():
    cfg = TrialConfig.model_validate(SHORT)
    return run_trial(cfg), scene_for(cfg)


def test_the_mcap_sink_writes_the_trial_and_its_metadata(tmp_path, trial):
    result, scene = trial
    write_all([McapSink(tmp_path / "t.mcap", {"setup": "s", "trial": 7})], result, scene)
    back = read_trial_mcap(tmp_path / "t.mcap")
    assert back.config == result.config and back.meta["setup"] == "s" and back.meta["trial"] == "7"
    record = trial_record(back)
    assert {k: record[k] for k in result.metrics} == result.metrics  # the metrics, from the file alone


def test_the_rerun_sink_saves_a_recording(tmp_path, trial):
    from iiwa_wipe.sim.record.rerun import RerunTarget

    result, scene = trial
    path = tmp_path / "t.rrd"
    write_all([RerunSink(RerunTarget("save", str(path)), "t")], result, scene)
    assert path.stat().st_size > 10_000


def test_a_failing_sink_raises_and_the_later_ones_do_not_run(tmp_path, trial):
    result, scene = trial
    seen = []

    class Broken:
        def write(self, result, scene):
            raise OSError(28, "No space left on device")

    class Later:
        def write(self, result, scene):
            seen.append(result)

    with pytest.raises(OSError):
        write_all([Broken(), Later()], result, scene)
    assert seen == []
