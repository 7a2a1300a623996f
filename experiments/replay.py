"""`wipe replay DIR`: a campaign's summary recomputed from its trials' MCAP files alone (one trial's
metrics: sim/record/replay.py).

Every trial the campaign planned (campaign.json: its runs and trial count) is looked for, in its
folder: a trial with a trial.mcap is recomputed from the recorded signals, and its metrics are compared
with its metrics.json; a failed trial (which has no MCAP) comes from its verified metrics.json. A trial
that is missing, damaged, or whose recomputed metrics differ from its record is a problem, named.
Nothing here imports a module that a file names: the configs are validated as data only.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

from tqdm import tqdm

from iiwa_wipe.experiments.campaign import CampaignConfig, trial_dir
from iiwa_wipe.experiments.campaign.summary import label_runs, summarize
from iiwa_wipe.experiments.records import check_record
from iiwa_wipe.sim.record.replay import replay_file

# keys of a stored record that a replay does not recompute (bookkeeping, not metrics)
NOT_RECOMPUTED = ("setup", "trial", "status", "sha256", "plugin_sha256")


def load_plan(directory: Path) -> tuple[CampaignConfig, int]:
    """The campaign a folder holds and its trials per run, from its campaign.json (ValueError if none)."""
    path = Path(directory) / "campaign.json"
    if not (Path(directory) / "trials").is_dir():
        raise ValueError(f"{directory} holds no campaign (no trials/ folder)")
    try:
        data = json.loads(path.read_text())
        return CampaignConfig.model_validate(data["config"]), int(data["trials"])
    except FileNotFoundError:
        raise ValueError(f"{directory} has no campaign.json, so what its campaign planned is unknown") from None
    except (OSError, ValueError, KeyError, TypeError) as exc:
        first = " ".join(str(exc).split())[:200]
        raise ValueError(f"{path} is not a campaign plan ({type(exc).__name__}: {first})") from None


def _differences(replayed: dict, stored: dict) -> list[str]:
    return sorted(k for k, v in replayed.items() if k not in NOT_RECOMPUTED and stored.get(k) != v)


def replay_trial(directory: Path, run: str, index: int) -> tuple[dict | None, str | None]:
    """(record, problem) of one planned trial: its record recomputed from trial.mcap, or its failed
    record; the problem names what is missing, damaged or different."""
    mcap = directory / "trial.mcap"
    state = check_record(directory, run, index)
    if mcap.is_file():
        try:
            record, damage = replay_file(mcap)
        except ValueError as exc:
            return None, str(exc)
        if damage:
            return record, damage
        if (record.get("setup"), record.get("trial")) != (run, index):
            return None, f"{mcap} holds the trial {record.get('setup')!r} #{record.get('trial')}, not {run!r} #{index}"
        if state.problem is not None:
            return record, state.problem
        if state.record is not None:
            changed = _differences(record, state.record)
            if changed:
                return record, f"{mcap}: its recomputed metrics differ from metrics.json in {', '.join(changed)}"
        return record, None
    if state.problem is not None:
        return None, state.problem
    if state.record is None:
        return None, f"{directory}: missing (no trial.mcap and no metrics.json)"
    if state.record.get("status") != "failed" or state.record.get("infrastructure"):
        what = "the machine failed it" if state.record.get("infrastructure") else "it has no trial.mcap"
        return None, f"{directory}: no result to replay ({what}; run with MCAP logging on, or --resume)"
    return state.record, None


def replay_campaign(directory: str | Path, progress: bool = False) -> tuple[dict, list[str]]:
    """Recompute a campaign's summary from its trials' MCAP files (failed trials, which have none, come
    from their metrics.json). Returns (summary, problems): every planned trial that is missing, damaged
    or differs from its record is one problem."""
    directory = Path(directory)
    cfg, trials = load_plan(directory)
    runs = cfg.runs()
    records, problems = [], []

    bar = tqdm(total=len(runs) * trials, desc="replay", unit="trial", file=sys.stderr, disable=not progress)
    for run in runs:
        for i in range(trials):
            bar.update()
            record, problem = replay_trial(trial_dir(directory, run, i), run, i)
            if problem is not None:
                problems.append(problem)
            if record is not None:
                records.append(record)
    bar.close()
    deltas = {run: cfg.trial_config(run, 0).modulation.delta_mps for run in runs}
    summary = summarize(records, deltas)
    label_runs(summary, runs)
    return summary, problems
