"""`wipe replay`: a trial's metrics, or a campaign's summary, recomputed from MCAP files alone."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from sim.loop import SCALAR_SIGNALS, VEC_SIGNALS, ControlRecord, trial_metrics
from sim.mcap_log import McapDamaged, McapTrial, read_trial_mcap

UNKNOWN_WHEN_PARTIAL = ("stable", "stable_strict", "stable_gap", "stable_sensor", "contact_fraction_after_impact")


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


def replay_file(path: str | Path) -> tuple[dict, str | None]:
    """(metrics, damage): damage is None for a sound file; for a damaged one, the metrics of what was
    read before the damage (marked `partial`), or a ValueError if nothing usable was."""
    try:
        trial = read_trial_mcap(path)
    except McapDamaged as exc:
        trial = exc.trial
        if trial.config is None or trial.physics is None:
            raise ValueError(f"{exc}; nothing to recompute metrics from") from None
        record = trial_record(trial)
        record["partial"] = True
        record["recorded_until_s"] = float(trial.physics.time_s[-1])
        # Whether contact was kept to the end lies in the missing tail: unknown, not stable. The impact
        # counts are those up to the damage (at least that many).
        for key in UNKNOWN_WHEN_PARTIAL:
            record[key] = None
        record["unknown"] = list(UNKNOWN_WHEN_PARTIAL)
        return record, str(exc)
    return trial_record(trial), None


def replay_campaign(directory: str | Path) -> tuple[dict, list[str]]:
    """Recompute a campaign's summary from its trials' MCAP files (failed trials, which have none,
    come from their metrics.json). Returns (summary, problems)."""
    from experiments.summary import label_runs, summarize
    from sim.config import TrialConfig

    directory = Path(directory)
    root = directory / "trials"
    if not root.is_dir():
        raise ValueError(f"{directory} holds no campaign (no trials/ folder)")
    records, deltas, problems = [], {}, []
    for trial_dir in sorted(p for p in root.glob("*/*") if p.is_dir()):
        setup = trial_dir.parent.name
        mcap = trial_dir / "trial.mcap"
        if mcap.is_file():
            try:
                record, damage = replay_file(mcap)
            except ValueError as exc:
                problems.append(str(exc))
                continue
            if damage:
                problems.append(damage)
            records.append(record)
        elif (trial_dir / "metrics.json").is_file():
            record = json.loads((trial_dir / "metrics.json").read_text())
            if record.get("status") != "failed":
                problems.append(f"{trial_dir}: finished but has no trial.mcap (run with MCAP logging on)")
                continue
            records.append(record)
        else:
            continue
        if setup not in deltas and (trial_dir / "config.json").is_file():
            deltas[setup] = TrialConfig.model_validate_json(
                (trial_dir / "config.json").read_text()
            ).modulation.delta_mps
    order = [s.name for s in sorted(root.iterdir()) if s.name in deltas]
    campaign = directory / "campaign.json"
    runs = None
    if campaign.is_file():
        from experiments.campaign import CampaignConfig

        runs = CampaignConfig.model_validate(json.loads(campaign.read_text())["config"]).runs()
        order = [s for s in runs if s in deltas]
    summary = summarize(records, {s: deltas[s] for s in order})
    if runs is not None:
        label_runs(summary, runs)
    return summary, problems
