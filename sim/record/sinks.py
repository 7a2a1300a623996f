"""The logging interface: a sink sees a trial as it runs and gets its result when it is finished.

A sink has `write(result, scene)`, called once the trial is over (`write_all`), and may have the live
hooks `start(trial, cfg)`, before the first tick, and `tick(view)`, after every control tick with the
loop's `TickView` (`run_trial(cfg, sinks=[...])`). The MCAP file is written at the end, atomically; a
Rerun viewer (spawn or connect) is streamed to live, every tick, then given the whole trial.

The sinks are off unless asked for (`wipe run --out/--rerun`, `wipe campaign`, which writes MCAP by
default and Rerun on `--rrd`), and cost nothing while off: the loop records its signals in memory
either way, and makes a TickView only for a sink with live hooks (bench/log_overhead.py: what they
cost on).

Lazy imports: each sink imports its writer when it starts or writes, so that the loop, which imports
this module, loads neither the MCAP writer nor Rerun for a trial without sinks.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Protocol


class TrialSink(Protocol):
    def write(self, result, scene) -> None: ...


class LiveSink(TrialSink, Protocol):
    def start(self, trial, cfg) -> None: ...
    def tick(self, view) -> None: ...


def live(sinks) -> list:
    """The sinks that see the trial as it runs."""
    return [s for s in sinks if hasattr(s, "tick") and hasattr(s, "start")]


@dataclass(frozen=True)
class McapSink:
    """trial.mcap (sim/record/mcap_write.py), written atomically; `extra` goes into its `trial` metadata."""

    path: Path
    extra: dict | None = None

    def write(self, result, scene) -> None:
        from iiwa_wipe.sim.record.mcap_write import write_trial_mcap

        write_trial_mcap(self.path, result, scene, self.extra)


class RerunSink:
    """A Rerun recording (sim/record/rerun.py): a spawned or connected viewer is streamed to live
    (`LiveRecording`), a saved .rrd is written whole at the end."""

    def __init__(self, target, name: str = "trial"):
        self.target, self.name = target, name  # target: sim.record.rerun.RerunTarget
        self._live = None

    def start(self, trial, cfg) -> None:
        if self.target.kind in ("spawn", "connect"):
            from iiwa_wipe.sim.record.rerun import LiveRecording

            self._live = LiveRecording(self.target, self.name)
            self._live.start(trial, cfg)

    def tick(self, view) -> None:
        if self._live is not None:
            self._live.tick(view)

    def write(self, result, scene) -> None:
        if self._live is not None:
            self._live.finish(result, scene)
            return
        from iiwa_wipe.sim.record.rerun import record_trial

        record_trial(self.target, result, scene, self.name)


def write_all(sinks: list[TrialSink], result, scene) -> None:
    for sink in sinks:
        sink.write(result, scene)
