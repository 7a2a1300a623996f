"""Campaign throughput: trials per second with 1 worker and with all workers, and the full Table I.

Runs, in one process: (1) the first 20 trials of each Table I set-up with 1 worker, (2) the same 40
trials with all workers, (3) the full 120-trial Table I with all workers. Each into a fresh temporary
directory; the wall time includes the worker pool's start-up.

Run: python bench/campaign.py [--sample N] [--workers N]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

from experiments.campaign import default_workers, load_campaign, plan, run_jobs
from experiments.summary import write_summary

TABLE1 = Path(__file__).resolve().parents[1] / "experiments" / "table1.toml"


def timed(cfg, trials: int, workers: int) -> tuple[float, int, dict]:
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp)
        t0 = time.perf_counter()
        jobs, _ = plan(cfg, out, trials)
        run_jobs(jobs, workers)
        summary = write_summary(cfg, out, trials)
        return time.perf_counter() - t0, len(jobs), summary


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--sample", type=int, default=20, help="trials per set-up for the 1-vs-all comparison")
    parser.add_argument("--workers", type=int, default=default_workers())
    args = parser.parse_args()
    cfg = load_campaign(TABLE1)

    wall_1, n_1, _ = timed(cfg, args.sample, 1)
    wall_n, n_n, _ = timed(cfg, args.sample, args.workers)
    rate_1, rate_n = n_1 / wall_1, n_n / wall_n
    print(f"1 worker:  {n_1} trials in {wall_1:.1f} s, {rate_1:.2f} trials/s")
    print(f"{args.workers} workers: {n_n} trials in {wall_n:.1f} s, {rate_n:.2f} trials/s")
    wall_full, n_full, summary = timed(cfg, cfg.trials, args.workers)
    stable = sum(s["stable"] for s in summary.values())
    print(f"Table I: {n_full} trials with {args.workers} workers in {wall_full:.1f} s ({stable} stable)")
    print(f"table1_wall_s: {wall_full:.1f}")
    print(f"worker_speedup: {rate_n / rate_1:.2f}")


if __name__ == "__main__":
    main()
