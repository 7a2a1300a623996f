"""Campaigns: many seeded trials of several set-ups, in worker processes or on Ray, resumable
(`wipe campaign FILE`). Its parts, in the order a campaign uses them:

- `spec`: the campaign file (`CampaignConfig`: set-ups, sweeps, draws, the paper's values) and
  `load_campaign`;
- `draws`: a field drawn anew for every trial (`[draws]`);
- `planning`: the plan (the trials, their folders, campaign.json) and what `--resume` keeps;
- `lock`: one campaign at a time in an output folder;
- `executors`: where the jobs run (watched worker processes, or Ray) and what stops them;
- `pool`: the watched worker processes: each trial's limit of CPU time, and what a worker's end means;
- `worker`: one trial as a worker runs it, and what counts as its result;
- `summary`: summary.json, summary.md and the ranking.

A trial's folder and its sealed record are `experiments/trial_folder.py` and `experiments/records.py`,
which `wipe run --out` writes too. The names below are what the CLI, the reproductions, the bench and
the tests take from `iiwa_wipe.experiments.campaign`, the module this package replaced.
"""

from iiwa_wipe.experiments.campaign.executors import DiskFull, Executor, Throughput, run_jobs, stop_on_signals
from iiwa_wipe.experiments.campaign.planning import Plan, default_workers, plan, planned_trials, trial_dir, write_plan
from iiwa_wipe.experiments.campaign.spec import (
    MAX_CAMPAIGN_RUNS,
    MAX_CAMPAIGN_TRIALS,
    PLAN_OWNED,
    CampaignConfig,
    PaperValues,
    Run,
    check_size,
    load_campaign,
    with_default,
)
from iiwa_wipe.experiments.campaign.worker import PERF_KEY, CampaignInterrupted, Job, peak_rss_mb, run_job
from iiwa_wipe.experiments.records import read_record

__all__ = [
    "MAX_CAMPAIGN_RUNS", "MAX_CAMPAIGN_TRIALS", "PERF_KEY", "PLAN_OWNED", "CampaignConfig", "CampaignInterrupted",
    "DiskFull", "Executor", "Job", "PaperValues", "Plan", "Run", "Throughput", "check_size", "default_workers",
    "load_campaign", "peak_rss_mb", "plan", "planned_trials", "read_record", "run_job", "run_jobs", "stop_on_signals",
    "trial_dir", "with_default", "write_plan",
]  # fmt: skip
