"""sim/record/sinks.py: a finished trial goes to each sink; the MCAP sink's file reads back as the trial, the
Rerun sink saves a recording or streams to a viewer as the trial runs, and a sink that fails stops the
ones after it (the caller decides)."""

import pytest

from iiwa_wipe.sim.config import TrialConfig
from iiwa_wipe.sim.record.mcap_read import read_trial_mcap
from iiwa_wipe.sim.record.sinks import McapSink, RerunSink, write_all
from iiwa_wipe.sim.trial.build import scene_for
from iiwa_wipe.sim.trial.loop import run_trial
from iiwa_wipe.sim.trial.replay import trial_record

SHORT = {"start": {"lateral_m": [0.01, 0.01], "height_min_m": 0.08, "height_max_m": 0.09},
         "wipe": {"duration_s": 0.2}, "contact": {"settle_s": 0.1}, "seed": 2}  # fmt: skip


@pytest.fixture(scope="module")
def trial():
    cfg = TrialConfig.model_validate(SHORT)
    return run_trial(cfg), scene_for(cfg)


def test_the_mcap_sink_writes_the_trial_and_its_metadata(tmp_path, trial):
    result, scene = trial
    write_all([McapSink(tmp_path / "t.mcap", {"setup": "s", "trial": 7})], result)
    back = read_trial_mcap(tmp_path / "t.mcap")
    assert back.config == result.config and back.meta["setup"] == "s" and back.meta["trial"] == "7"
    record = trial_record(back)
    assert {k: record[k] for k in result.metrics} == result.metrics  # the metrics, from the file alone


def test_the_rerun_sink_saves_a_recording(tmp_path, trial):
    from iiwa_wipe.sim.record.rerun import RerunTarget

    result, scene = trial
    path = tmp_path / "t.rrd"
    write_all([RerunSink(RerunTarget("save", str(path)), "t")], result)
    assert path.stat().st_size > 10_000


def test_a_failing_sink_raises_and_the_later_ones_do_not_run(tmp_path, trial):
    result, scene = trial
    seen = []

    class Broken:
        def write(self, result):
            raise OSError(28, "No space left on device")

    class Later:
        def write(self, result):
            seen.append(result)

    with pytest.raises(OSError):
        write_all([Broken(), Later()], result)
    assert seen == []


def test_a_viewer_is_streamed_to_while_the_trial_runs(monkeypatch, tmp_path):
    # spawn and connect see every control tick as it happens, then the whole trial in the same recording
    import rerun as rr
    from rerun.chunk import RrdReader

    from iiwa_wipe.sim.record import rerun as rerun_module
    from iiwa_wipe.sim.record import sinks as sinks_module
    from iiwa_wipe.sim.record.rerun import RerunTarget

    streams, seen, received = [], [], []

    def in_memory(target, name):  # a viewer stand-in: the recording kept in memory, read when it closes
        rec = rr.RecordingStream("iiwa-wipe", recording_id=name)
        streams.append(rec.memory_recording())
        rec.disconnect = lambda: received.append(streams[-1].drain_as_bytes())
        return rec

    monkeypatch.setattr(rerun_module, "open_recording", in_memory)
    cfg = TrialConfig.model_validate(SHORT)
    sink = sinks_module.RerunSink(RerunTarget("spawn"), "live")
    real_tick = sink.tick
    sink.tick = lambda view: (seen.append(len(streams)), real_tick(view))  # opened before the first tick
    result = run_trial(cfg, sinks=[sink])
    assert sink._live.ticks == result.control.time_s.size == len(seen) and set(seen) == {1}
    sinks_module.write_all([sink], result)
    path = tmp_path / "live.rrd"
    path.write_bytes(received[0])
    rows = {}
    for chunk in RrdReader(path).stream():
        rows[chunk.entity_path] = rows.get(chunk.entity_path, 0) + chunk.num_rows
    assert rows["/world/tip_live"] == result.control.time_s.size  # one a tick, live
    assert rows["/plots/force/read"] == result.control.time_s.size
    assert rows["/plots/normal_velocity/measured"] > result.control.time_s.size  # and the whole trial after


def test_an_unreachable_viewer_leaves_the_trial_and_fails_after_it():
    from iiwa_wipe.sim.record.rerun import RerunTarget, RerunUnavailable

    cfg = TrialConfig.model_validate(SHORT)
    sink = RerunSink(RerunTarget("connect", "rerun+http://127.0.0.1:9/proxy"), "nobody")  # the discard port
    result = run_trial(cfg, sinks=[sink])  # the trial runs whole
    assert result.control.time_s.size > 10 and sink._live.error is not None
    with pytest.raises(RerunUnavailable, match="no Rerun viewer"):
        sink.write(result)
