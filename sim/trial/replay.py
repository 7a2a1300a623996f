"""`wipe replay`: a trial's metrics recomputed from its MCAP file alone (a campaign's summary:
experiments/replay.py)."""

from __future__ import annotations

from pathlib import Path
from typing import NamedTuple

import numpy as np

from iiwa_wipe.sim.metrics import METRICS
from iiwa_wipe.sim.record.mcap_read import McapDamaged, McapTrial, read_trial_mcap
from iiwa_wipe.sim.result import SCALAR_SIGNALS, VEC_SIGNALS, ControlRecord
from iiwa_wipe.sim.trial.build import trial_metrics


def unknown_when_partial() -> list[str]:
    """The metrics a record cut short cannot tell (the registry's flag, sim/metrics.py)."""
    return [key for key, m in METRICS.items() if m.unknown_when_partial]


def trial_record(trial: McapTrial) -> dict:
    """The campaign record of a trial (as `metrics.json`) from its MCAP file's signals and config."""
    record = trial_metrics(trial.config, trial.physics)
    if "setup" in trial.meta:
        record.update(setup=trial.meta["setup"], trial=int(trial.meta["trial"]), status="ok")
    return record


def control_record(trial: McapTrial) -> ControlRecord:
    c = trial.control
    fields = {name: c[name] for name, _ in VEC_SIGNALS}
    fields.update({name: c[name] for name in SCALAR_SIGNALS})
    fields["region"] = fields["region"].astype(np.int8)
    fields["phase"] = fields["phase"].astype(np.int8)
    return ControlRecord(time_s=c["t"], **fields)


class Replayed(NamedTuple):
    record: dict  # the metrics recomputed from the file's signals (and its setup, trial, status)
    problem: str | None  # the file's damage, or how the recomputed metrics differ from the recorded ones
    sealed: bool  # the file's metadata is sealed (files written before the seals are not)


def replay_file(path: str | Path) -> Replayed:
    """The trial's metrics recomputed from its file. For a sound file, compared with the metrics the
    trial recorded in it (its sealed 'metrics' metadata): a difference is the problem. For a damaged one,
    the metrics of what was read before the damage (marked `partial`), the damage the problem; a
    ValueError if nothing usable was read (a damaged seal among them: the config cannot be trusted)."""
    try:
        trial = read_trial_mcap(path)
    except McapDamaged as exc:
        trial = exc.trial
        if trial.config is None or trial.physics is None or exc.seal:
            raise ValueError(f"{exc}; nothing to recompute metrics from") from None
        record = trial_record(trial)
        record["partial"] = True
        record["recorded_until_s"] = float(trial.physics.time_s[-1])
        # Whether contact was kept to the end lies in the missing tail: unknown, not stable. The impact
        # counts are those up to the damage (at least that many).
        unknown = unknown_when_partial()
        for key in unknown:
            record[key] = None
        record["unknown"] = unknown
        return Replayed(record, str(exc), trial.sealed)
    if trial.physics is None:
        raise ValueError(f"{path}: no /physics/samples messages, so nothing to recompute the metrics from")
    record = trial_record(trial)
    if trial.metrics is not None:
        changed = sorted(k for k, v in trial.metrics.items() if k in record and record[k] != v)
        if changed:
            return Replayed(record, f"{path}: its recomputed metrics differ from those it recorded in {changed}", True)
    return Replayed(record, None, trial.sealed)
