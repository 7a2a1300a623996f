"""The logging interface: a sink sees a trial as it runs and gets its result when it is finished.

A sink has `write(result)`, called once the trial is over (`write_all`; the result carries its scene),
and may have the live hooks `start(trial, cfg)`, before the first tick, and `tick(view)`, after every
control tick with the loop's `TickView` (`run_trial(cfg, sinks=[...])`). The MCAP file is written at the
end, atomically; a Rerun viewer (spawn or connect) is streamed to live, every tick, then given the whole
trial.

The sinks a campaign or `wipe run --out` writes into a trial's folder are named (`sinks = ["mcap",
"rrd"]` in a campaign file; `--no-mcap` and `--rrd` are shorthands) and registered in SINKS: each entry
says its file, whether a failure to write it fails the trial (the MCAP file, which replay and the
reports read) or is noted in info.json (a Rerun recording), its size against trial.mcap's for the
free-space check (sim/record/sizes.py), and makes the sink for a folder. A new sink is its class and
one `SINKS.register` call (docs/architecture.md).

The sinks are off unless asked for, and cost nothing while off: the loop records its signals in memory
either way, and makes a TickView only for a sink with live hooks (bench/log_overhead.py: what they
cost on).

Lazy imports: each sink imports its writer when it starts or writes, so that the loop, which imports
this module, loads neither the MCAP writer nor Rerun for a trial without sinks.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol

from iiwa_wipe.registry import Registry


class TrialSink(Protocol):
    def write(self, result) -> None: ...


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

    def write(self, result) -> None:
        from iiwa_wipe.sim.record.mcap_write import write_trial_mcap

        write_trial_mcap(self.path, result, self.extra)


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

    def write(self, result) -> None:
        if self._live is not None:
            self._live.finish(result)
            return
        from iiwa_wipe.sim.record.rerun import record_trial

        record_trial(self.target, result, self.name)


def write_all(sinks: list[TrialSink], result) -> None:
    for sink in sinks:
        sink.write(result)


@dataclass(frozen=True, kw_only=True)
class SinkKind:
    """A sink a trial's folder can hold: `make(folder, label, meta)` -> the sink (`label` names the
    trial in a viewer, `meta` goes into a file's own metadata: its set-up and trial number)."""

    name: str
    file: str  # the file it writes in the trial's folder
    make: Callable[[Path, str, dict], TrialSink]
    required: bool  # a failure to write it fails the trial (else info.json says `<name>_error`)
    share_of_mcap: float  # its size against the trial's MCAP file (sim/record/sizes.py)


SINKS: Registry[SinkKind] = Registry("sink", lambda name, make, **fields: SinkKind(name=name, make=make, **fields))


@SINKS.register("mcap", file="trial.mcap", required=True, share_of_mcap=1.0)
def mcap_file(folder: Path, label: str, meta: dict) -> McapSink:
    return McapSink(Path(folder) / "trial.mcap", meta)


@SINKS.register("rrd", file="trial.rrd", required=False, share_of_mcap=0.7)  # measured: sim/record/sizes.py
def rrd_file(folder: Path, label: str, meta: dict) -> RerunSink:
    from iiwa_wipe.sim.record.rerun import RerunTarget  # loads Rerun: only where a recording is saved

    return RerunSink(RerunTarget("save", str(Path(folder) / "trial.rrd")), label)


def check_sinks(names) -> tuple[str, ...]:
    """The names, checked against SINKS (a ValueError names an unknown one), in order, each once."""
    names = tuple(dict.fromkeys(names))
    for name in names:
        SINKS[name]  # raises for an unknown sink, naming the known ones
    return names
