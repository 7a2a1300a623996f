"""The logging interface: a trial's result goes to any number of sinks once it is finished.

Both sinks are off unless asked for (`wipe run --out/--rerun`, `wipe campaign`, which writes MCAP by
default and Rerun on `--rrd`), and cost nothing while off: the loop records its signals in memory
either way, and a sink only reads the finished result (see bench/log_overhead.py for what they cost on).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Protocol


class TrialSink(Protocol):
    def write(self, result, scene) -> None: ...


@dataclass(frozen=True)
class McapSink:
    """trial.mcap (sim/record/mcap_write.py), written atomically; `extra` goes into its `trial` metadata."""

    path: Path
    extra: dict | None = None

    def write(self, result, scene) -> None:
        from iiwa_wipe.sim.record.mcap_write import write_trial_mcap

        write_trial_mcap(self.path, result, scene, self.extra)


@dataclass(frozen=True)
class RerunSink:
    """A Rerun recording (sim/record/rerun.py): spawn, connect or save."""

    target: object  # sim.record.rerun.RerunTarget
    name: str = "trial"

    def write(self, result, scene) -> None:
        from iiwa_wipe.sim.record.rerun import record_trial

        record_trial(self.target, result, scene, self.name)


def write_all(sinks: list[TrialSink], result, scene) -> None:
    for sink in sinks:
        sink.write(result, scene)
