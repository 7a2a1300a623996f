"""`wipe replay DIR`: a campaign's summary recomputed from its trials' MCAP files alone (one trial's
metrics: sim/trial/replay.py).

Every trial the campaign planned (campaign.json: its runs and trial count) is looked for, in its
folder: a trial with a trial.mcap is recomputed from the recorded signals, and its metrics are compared
with its metrics.json; a failed trial (which has no MCAP) comes from its verified metrics.json. A trial
that is missing, damaged, or whose recomputed metrics differ from its record is a problem, named.
Nothing here imports a module that a file names: the configs are validated as data only.
"""

from __future__ import annotations

import json
import sys
from dataclasses import dataclass, field
from pathlib import Path

from tqdm import tqdm

from iiwa_wipe.experiments.campaign import CampaignConfig, trial_dir
from iiwa_wipe.experiments.campaign.spec import OldPlan, planned_config
from iiwa_wipe.experiments.campaign.summary import label_runs, summarize
from iiwa_wipe.experiments.trial_folder import check_trial_folder
from iiwa_wipe.sim.io import UnsafePath, check_real_dir, check_regular, read_regular
from iiwa_wipe.sim.trial.replay import replay_file

# keys of a stored record that a replay does not recompute (bookkeeping, not metrics)
NOT_RECOMPUTED = ("setup", "trial", "status", "sha256", "plugin_sha256")


def load_plan(directory: Path) -> tuple[CampaignConfig, int]:
    """The campaign a folder holds and its trials per run, from its campaign.json (ValueError if none)."""
    path = Path(directory) / "campaign.json"
    try:
        there = check_real_dir(Path(directory) / "trials")
    except OSError as exc:
        raise ValueError(exc.strerror) from None
    if not there:
        raise ValueError(f"{directory} holds no campaign (no trials/ folder)")
    try:
        data = json.loads(read_regular(path))
        return planned_config(data["config"], path), int(data["trials"])
    except OldPlan:
        raise
    except FileNotFoundError:
        raise ValueError(f"{directory} has no campaign.json, so what its campaign planned is unknown") from None
    except (OSError, ValueError, KeyError, TypeError) as exc:
        first = " ".join(str(exc).split())[:200]
        raise ValueError(f"{path} is not a campaign plan ({type(exc).__name__}: {first})") from None


def _differences(replayed: dict, stored: dict) -> list[str]:
    return sorted(k for k, v in replayed.items() if k not in NOT_RECOMPUTED and stored.get(k) != v)


def replay_trial(cfg: CampaignConfig, directory: Path, run: str, index: int) -> tuple[dict | None, str | None, bool]:
    """(record, problem, missing) of one planned trial: its record recomputed from trial.mcap, or its
    failed record; the problem names what is missing, damaged, different, or not what its folder says
    (no link is followed); `missing`: the problem is only that the trial has no result yet (a partial
    campaign: never run, the machine failed it, or the trial.mcap it wrote is gone)."""
    name = f"{run}/{index:04d}"
    mcap = directory / "trial.mcap"
    try:
        check_trial_folder(directory)
        state = cfg.check_trial(directory, run, index)
        has_mcap = check_regular(mcap)
    except OSError as exc:
        return None, str(exc.strerror or exc), False
    if has_mcap:
        try:
            record, damage, _sealed = replay_file(mcap)
        except ValueError as exc:
            return None, str(exc), False
        if damage:
            return record, damage, False
        if (record.get("setup"), record.get("trial")) != (run, index):
            holds = f"{record.get('setup')!r} #{record.get('trial')}"
            return None, f"{mcap} holds the trial {holds}, not {run!r} #{index}", False
        if state.problem is not None:
            return record, state.problem, False
        if state.record is not None:
            changed = _differences(record, state.record)
            if changed:
                return record, f"{mcap}: its recomputed metrics differ from metrics.json in {', '.join(changed)}", False
        return record, None, False
    if state.problem is not None:
        return None, state.problem, False
    if state.record is None:
        return None, f"{name}: missing (no trial.mcap and no metrics.json)", True
    if state.record.get("infrastructure"):
        return None, f"{name}: missing (the machine failed it: {state.record.get('reason')})", True
    if state.record.get("mcap"):
        return None, f"{name}: missing (the trial.mcap it wrote is gone)", True
    if state.record.get("status") != "failed":
        return None, f"{directory}: no result to replay (it has no trial.mcap; run with MCAP logging on)", False
    return state.record, None, False


@dataclass
class CampaignReplay:
    """A campaign recomputed from its files: the summary of the trials there, and what is wrong."""

    summary: dict
    problems: list[str] = field(default_factory=list)  # damaged, different, foreign: never a result
    missing: list[str] = field(default_factory=list)  # planned trials with no result yet (a partial campaign)
    failed: list[str] = field(default_factory=list)  # trials that failed, with their reasons


def replay_campaign(directory: str | Path, progress: bool = False) -> CampaignReplay:
    """Recompute a campaign's summary from its trials' MCAP files (failed trials, which have none, come
    from their metrics.json); every planned trial that is missing, damaged or differs from its record is
    named, and every failed one."""
    directory = Path(directory)
    cfg, trials = load_plan(directory)
    runs = cfg.runs()
    records = []
    result = CampaignReplay(summary={})
    bar = tqdm(total=len(runs) * trials, desc="replay", unit="trial", file=sys.stderr, disable=not progress)
    for run in runs:
        for i in range(trials):
            bar.update()
            record, problem, missing = replay_trial(cfg, trial_dir(directory, run, i), run, i)
            if problem is not None:
                (result.missing if missing else result.problems).append(problem)
            if record is not None:
                records.append(record)
                if record.get("status") == "failed":
                    result.failed.append(f"{run}/{i:04d}: {record.get('reason')}")
    bar.close()
    deltas = {run: cfg.trial_config(run, 0).modulation.delta_mps for run in runs}
    result.summary = summarize(records, deltas)
    label_runs(result.summary, runs)
    return result


def campaign_gaps(directory: str | Path) -> tuple[list[str], list[str]]:
    """(missing, failed) of the campaign a folder holds, from its records alone (no MCAP is read): each
    planned trial with no result (never run, the machine failed it, its record damaged or foreign, or
    the trial.mcap it wrote gone), and each that failed, with its reason."""
    directory = Path(directory)
    cfg, trials = load_plan(directory)
    missing, failed = [], []
    for run in cfg.runs():
        for i in range(trials):
            folder = trial_dir(directory, run, i)
            name = f"{run}/{i:04d}"
            try:
                check_trial_folder(folder)
                state = cfg.check_trial(folder, run, i)
                gone = state.final and state.record.get("mcap") and not check_regular(folder / "trial.mcap")
            except UnsafePath as exc:  # a link or a FIFO in the folder: refused, never taken for a gap
                raise ValueError(exc.strerror) from None
            except OSError as exc:
                missing.append(f"{name}: {exc.strerror or exc}")
                continue
            if not state.final:
                why = state.problem or (state.record or {}).get("reason") or "no result"
                missing.append(f"{name}: {why}")
            elif gone:
                missing.append(f"{name}: the trial.mcap it wrote is gone")
            elif state.record["status"] == "failed":
                failed.append(f"{name}: {state.record.get('reason')}")
    return missing, failed
