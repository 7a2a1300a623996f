"""Campaign throughput: trials per second with 1 worker and with all workers, the full Table I, and
where a trial's time goes (the control loop against everything else a worker does for it).

Runs, from one process: (1) the first 20 trials of each Table I set-up with 1 worker (a watched worker
process, as every campaign runs), (2) the same 40 trials with all workers, (3) the full 120-trial Table
I with all workers, MCAP on. Each into a fresh temporary directory; the wall time includes the worker
pool's start-up (its forks: the trial's machinery is loaded in this process before anything is timed,
`load_machinery`) and the summary. With `--engines` (default: numba, the default engine, then python), (1)
and (2) run on each engine (`engine`, docs/performance.md) and print its trials per second per core; (3)
runs on the first. With `--ray`, (2) also runs on a Ray cluster of two local nodes of one CPU each
(ray.cluster_utils), per engine. `overhead_outside_loop_ratio`: per trial, the worker's time outside the
control loop (set-up, metrics, trial.mcap, the JSON files) over the loop's, averaged over (3);
`peak_rss_mb_worker`: the largest worker's peak resident memory in (3). `worker_speedup`'s two factors
for (1) and (2): `workers_busy_share`, the share of the workers' wall time their trials' jobs filled (the
rest is the pool: start-up, hand-offs, the summary), and `job_cpu_ratio`, a trial's CPU time with all
workers over its CPU time with one (above 1: the trials slow each other down on the machine's shared
cores and caches, which no pool can help).

Run: python bench/campaign.py [--sample N] [--workers N] [--repeats N] [--engines python numba] [--ray]
"""

from __future__ import annotations

import argparse
import os
import statistics
import tempfile
import time
from pathlib import Path

from iiwa_wipe.controllers.engines import ENGINES
from iiwa_wipe.experiments.campaign import default_workers, load_campaign, plan, run_jobs, with_default, worker
from iiwa_wipe.experiments.campaign.summary import write_summary

TABLE1 = Path(__file__).resolve().parents[1] / "experiments" / "campaigns" / "table1.toml"


def timed(cfg, trials: int, workers: int, address: str | None = None) -> tuple[float, int, dict, dict]:
    """A campaign of `trials` a set-up into a fresh folder: its wall time, trials, summary and perf
    report; on the Ray cluster at `address` where one is given, else on a local process pool."""
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp)
        t0 = time.perf_counter()
        jobs = list(plan(cfg, out, trials).jobs())
        stats = run_jobs(jobs, workers, "ray" if address else "process", address)
        summary = write_summary(cfg, out, trials)
        return time.perf_counter() - t0, len(jobs), summary, stats.report()


def two_node_cluster():
    """A Ray cluster of two nodes of one CPU each on this machine (as tests/test_campaign.py starts one)."""
    from ray.cluster_utils import Cluster

    cluster = Cluster(initialize_head=True, head_node_args={"num_cpus": 1, "include_dashboard": False})
    cluster.add_node(num_cpus=1)
    cluster.wait_for_nodes()
    return cluster


def sample(engine: str, cfg, args, figures: dict[str, list[float]]) -> tuple[float, float]:
    """The 40-trial sample on 1 worker and on all: each one's rate (trials/s), printed and noted in
    `figures` with the speed-up's two factors: how much of the workers' time the jobs filled, and how much
    slower a job ran beside the others (its CPU time: the machine's doing, not the pool's)."""
    wall_1, n_1, _, perf_1 = timed(cfg, args.sample, 1)
    wall_n, n_n, _, perf_n = timed(cfg, args.sample, args.workers)
    rate_1, rate_n = n_1 / wall_1, n_n / wall_n
    print(f"{engine}: 1 worker:  {n_1} trials in {wall_1:.1f} s, {rate_1:.2f} trials/s")
    print(f"{engine}: {args.workers} workers: {n_n} trials in {wall_n:.1f} s, {rate_n:.2f} trials/s")
    cpu_1, cpu_n = perf_1["job_cpu_ms_per_trial"], perf_n["job_cpu_ms_per_trial"]
    print(
        f"{engine}: a trial's job {perf_1['job_ms_per_trial']:.0f} ms ({cpu_1:.0f} ms of CPU) on 1 worker, "
        f"{perf_n['job_ms_per_trial']:.0f} ms ({cpu_n:.0f} ms of CPU) on {args.workers}; the jobs filled "
        f"{perf_1['workers_busy_share']:.0%} and {perf_n['workers_busy_share']:.0%} of the workers' time"
    )
    figures.setdefault(f"job_cpu_ratio[{engine}, {args.workers} workers over 1]", []).append(cpu_n / cpu_1)
    for workers, perf in ((1, perf_1), (args.workers, perf_n)):
        key = f"{engine}, {workers} worker{'s' if workers > 1 else ''}"
        figures.setdefault(f"workers_busy_share[{key}]", []).append(perf["workers_busy_share"])
    figures.setdefault(f"trials_per_s_per_core[{engine}, 1 worker]", []).append(rate_1)
    figures.setdefault(f"trials_per_s_per_core[{engine}, {args.workers} workers]", []).append(
        rate_n / min(args.workers, os.cpu_count() or 1)
    )
    return rate_1, rate_n


def load_machinery(configs: dict) -> None:
    """Load the trial's machinery (MuJoCo, the loop, each engine's kernels) in this process before
    anything is timed. A pool that forks its workers loads it in its own process, once
    (experiments/campaign/pool.py), so that each measurement here pays only its pool's forks: without
    this the first one would also pay the loading (0.6-1.5 s on this machine), which a campaign from
    the CLI pays once, and the others not."""
    with tempfile.TemporaryDirectory() as tmp:
        for cfg in configs.values():
            worker.trial_runner.prepare(next(iter(plan(cfg, Path(tmp), 1).jobs())))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--sample", type=int, default=20, help="trials per set-up for the 1-vs-all comparison")
    parser.add_argument("--workers", type=int, default=default_workers())
    parser.add_argument("--repeats", type=int, default=1, help="runs of the whole measurement (median and range)")
    parser.add_argument("--engines", nargs="+", default=["numba", "python"], choices=ENGINES)
    parser.add_argument("--ray", action="store_true", help="also the sample on a two-node local Ray cluster")
    args = parser.parse_args()
    table1 = load_campaign(TABLE1)
    configs = {engine: with_default(table1, "engine", engine) for engine in args.engines}
    cfg = configs[args.engines[0]]
    cluster = two_node_cluster() if args.ray else None
    load_machinery(configs)

    figures: dict[str, list[float]] = {}
    for _ in range(args.repeats):
        for engine, engine_cfg in configs.items():
            rate_1, rate_n = sample(engine, engine_cfg, args, figures)
            if engine == args.engines[0]:
                speedup = rate_n / rate_1
            if cluster is not None:
                wall_r, n_r, _, _ = timed(engine_cfg, args.sample, 2, cluster.address)
                print(f"{engine}: Ray, 2 nodes: {n_r} trials in {wall_r:.1f} s, {n_r / wall_r:.2f} trials/s")
                figures.setdefault(f"trials_per_s_per_core[{engine}, Ray 2 nodes]", []).append(n_r / wall_r / 2)
        wall_full, n_full, summary, perf = timed(cfg, cfg.trials, args.workers)
        stable = sum(s["stable"] for s in summary.values())
        print(
            f"Table I: {n_full} trials with {args.workers} workers in {wall_full:.1f} s ({stable} stable); a trial: "
            f"the loop {perf['loop_ms_per_trial']:.0f} ms, the rest {perf['outside_loop_ms_per_trial']:.0f} ms"
        )
        for key, value in (
            ("worker_speedup", speedup),
            ("table1_wall_s", wall_full),
            ("overhead_outside_loop_ratio", perf["overhead_outside_loop_ratio"]),
            ("peak_rss_mb_worker", perf["peak_rss_mb_worker"]),
            ("peak_rss_mb_parent", perf["peak_rss_mb_parent"]),
        ):
            figures.setdefault(key, []).append(value)
    if cluster is not None:
        cluster.shutdown()
    if args.repeats > 1:
        for key, values in figures.items():
            median, low, high = statistics.median(values), min(values), max(values)
            print(f"{key} over {args.repeats} runs: median {median:.2f}, range {low:.2f}-{high:.2f}")
    last = {key: values[-1] for key, values in figures.items()}
    print(f"overhead_outside_loop_ratio: {last['overhead_outside_loop_ratio']:.2f}")
    print(f"peak_rss_mb_worker: {last['peak_rss_mb_worker']:.0f}")
    print(f"peak_rss_mb_parent: {last['peak_rss_mb_parent']:.0f}")
    print(f"table1_wall_s: {last['table1_wall_s']:.1f}")
    print(f"worker_speedup: {last['worker_speedup']:.2f} ({args.engines[0]})")
    for key, value in last.items():
        if key.startswith("trials_per_s_per_core"):
            print(f"{key}: {value:.2f}")


if __name__ == "__main__":
    main()
