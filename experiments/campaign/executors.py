"""Where a campaign's jobs run: in watched worker processes (experiments/campaign/pool.py: every worker
count, one included), or on Ray, each Ray task handing its trial to a watched worker of its own; and
what stops them.

- A stop request (SIGINT, SIGTERM) raises CampaignInterrupted in the parent (`stop_on_signals`, which
  `run_jobs` holds for its whole life): the workers are killed at once, the trials in flight are
  discarded (never recorded: a signal is not a trial's outcome), and the caller writes the partial
  summary. The workers ignore SIGINT (Ctrl-C reaches the whole process group) and die of SIGTERM; no
  plug-in can keep the campaign running, since none runs in the parent.
- A trial's time limit, a stopped worker, a dead one: the watcher's (pool.py).
- A record that says `disk_full` stops the campaign at once (DiskFull).
"""

from __future__ import annotations

import signal
import threading
import time
from collections.abc import Callable, Iterable
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Literal

from iiwa_wipe.experiments.campaign.pool import WORKER_TRIES, WatchedPool
from iiwa_wipe.experiments.campaign.worker import (
    PERF_KEY,
    CampaignInterrupted,
    Job,
    final_record,
    infrastructure_record,
    node_name,
    peak_rss_mb,
    write_failed,
)
from iiwa_wipe.experiments.configs import ConfigError

Executor = Literal["process", "ray"]


class DiskFull(Exception):
    """A trial's files did not fit (ENOSPC, EDQUOT): the campaign stops. The message is the trial's."""


@dataclass(kw_only=True)
class Throughput:
    """Where a campaign's time and memory went, from the PERF_KEY of each record (timings vary from run
    to run: they go to perf.json and the closing line, never into a trial's files or the summary)."""

    workers: int
    executor: str
    started: float = field(default_factory=time.perf_counter)
    trials: int = 0
    loop_s: float = 0.0
    job_s: float = 0.0
    cpu_s: float = 0.0
    timed: int = 0  # trials that ran their loop (a failed trial has none)
    worker_rss_mb: dict = field(default_factory=dict)  # peak RSS by worker, "host:pid"

    def add(self, perf: dict) -> None:
        self.trials += 1
        if "loop_s" in perf:
            self.timed += 1
            self.loop_s += perf["loop_s"]
            self.job_s += perf["job_s"]
            self.cpu_s += perf.get("cpu_s", 0.0)
        if "pid" in perf:
            key = f"{perf.get('node', '')}:{perf['pid']}"
            self.worker_rss_mb[key] = max(self.worker_rss_mb.get(key, 0.0), perf["peak_rss_mb"])

    def report(self) -> dict:
        wall = time.perf_counter() - self.started
        loop = self.loop_s / self.timed if self.timed else None
        outside = (self.job_s - self.loop_s) / self.timed if self.timed else None
        return {
            "trials": self.trials,
            "workers": self.workers,
            "executor": self.executor,
            "wall_s": wall,
            "trials_per_s": self.trials / wall if wall > 0 else None,
            "loop_ms_per_trial": None if loop is None else 1e3 * loop,
            "outside_loop_ms_per_trial": None if outside is None else 1e3 * outside,
            "overhead_outside_loop_ratio": None if not loop else outside / loop,
            # a timed trial's job, wall and CPU (the worker's); and the share of the workers' time the
            # timed jobs filled (the rest: start-up, the pool's hand-offs, failed trials)
            "job_ms_per_trial": 1e3 * self.job_s / self.timed if self.timed else None,
            "job_cpu_ms_per_trial": 1e3 * self.cpu_s / self.timed if self.timed else None,
            "workers_busy_share": self.job_s / (self.workers * wall) if self.timed and wall > 0 else None,
            "nodes": len({key.rsplit(":", 1)[0] for key in self.worker_rss_mb}),
            "worker_processes": len(self.worker_rss_mb),
            "peak_rss_mb_worker": max(self.worker_rss_mb.values(), default=None),
            "peak_rss_mb_parent": peak_rss_mb(),
        }

    def line(self) -> str:
        r = self.report()
        text = f"{r['trials']} trials in {r['wall_s']:.1f} s: {r['trials_per_s']:.2f} trials/s ({r['workers']} workers)"
        if r["loop_ms_per_trial"]:  # none timed, or no time in the loop (a stub): no split to print
            loop, rest = r["loop_ms_per_trial"], r["outside_loop_ms_per_trial"]
            text += f"; a trial: the loop {loop:.0f} ms, the rest {rest:.0f} ms ({100 * rest / loop:.0f} % of the loop)"
        if r["peak_rss_mb_worker"] is not None:
            text += (
                f"; peak memory: {r['peak_rss_mb_worker']:.0f} MB a worker, {r['peak_rss_mb_parent']:.0f} MB the parent"
            )
        return text


def run_jobs(
    jobs: Iterable[Job],
    workers: int,
    executor: Executor = "process",
    address: str | None = None,
    on_result: Callable[[dict], None] | None = None,
    on_note: Callable[[str], None] | None = None,
) -> Throughput:
    """Run the jobs (any iterable: they are drawn as workers free up), handing each finished trial's
    record to `on_result` as it comes (none is kept: the parent's memory does not grow with the
    campaign); `on_note` is told what the watcher sees that is no trial's result (a stopped worker, a
    dead one). Returns where the time and memory went. Raises CampaignInterrupted on SIGINT or SIGTERM
    and DiskFull when a trial's files did not fit; the jobs not yet finished then simply have no record."""
    stats = Throughput(workers=workers, executor=executor)
    if executor == "ray":
        iterator = _run_ray(jobs, workers, address)
    else:
        iterator = WatchedPool(workers, on_note).run(jobs)
    with stop_on_signals():
        try:
            for record in iterator:
                stats.add(record.pop(PERF_KEY, {}))
                if record.get("disk_full"):
                    raise DiskFull(f"trial {record['setup']} #{record['trial']}: {record['reason']}")
                if on_result is not None:
                    on_result(record)
        finally:
            iterator.close()  # the workers are killed at once, whatever ended the loop
    return stats


_STOP: list[int] = []  # the signal that asked the campaign to stop, once one has


_HELD: list[bool] = []  # stop_on_signals is in force (it nests: the CLI holds it around run_jobs')


@contextmanager
def stop_on_signals():
    """SIGINT and SIGTERM raise CampaignInterrupted in the main thread, so that the workers are killed at
    once and the finished trials are summarised; a later signal is only kept (in _STOP), so that a second
    Ctrl-C cannot cut the stopped campaign's summary short (elsewhere than the main thread: nothing). A
    nested use keeps the outer one's handlers."""
    if threading.current_thread() is not threading.main_thread() or _HELD:
        yield
        return

    def handler(signum, _frame):
        _STOP.append(signum)
        if len(_STOP) == 1:
            raise CampaignInterrupted(signum)

    _STOP.clear()
    previous = {sig: signal.signal(sig, handler) for sig in (signal.SIGINT, signal.SIGTERM)}
    _HELD.append(True)
    try:
        yield
    finally:
        _HELD.clear()
        for sig, old in previous.items():
            signal.signal(sig, old)


IN_FLIGHT_PER_WORKER = 2  # Ray tasks out per cluster CPU, ahead of the results: the parent stays flat in the trials
_RAY_POOL: list[WatchedPool] = []  # a Ray worker's own watched worker, kept from task to task


def _ray_task(job: Job) -> dict:
    """A Ray task: the trial in a watched worker of this Ray worker's own (spawned: a Ray worker has
    threads), so that its time limit is kept by a watcher as in a local campaign; the record names
    the Ray node."""
    if not _RAY_POOL:
        _RAY_POOL.append(WatchedPool(1))
    (record,) = list(_RAY_POOL[0].run([job], keep_idle=True))
    record.setdefault(PERF_KEY, {})["node"] = node_name()
    return record


def _run_ray(jobs: Iterable[Job], workers: int, address: str | None) -> Iterable[dict]:
    try:
        # Ray is an optional extra (iiwa-wipe[ray]): only for --executor ray
        import ray
    except ImportError:
        raise ConfigError("--executor ray needs the optional extra: pip install 'iiwa-wipe[ray]'") from None
    started = not ray.is_initialized()
    if started:
        # ray.init puts a SIGTERM handler of its own (sys.exit) in place of stop_on_signals'
        kept = signal.getsignal(signal.SIGTERM) if threading.current_thread() is threading.main_thread() else None
        if address:
            ray.init(address=address, log_to_driver=False)
        else:
            # "local": a Ray of its own, never a cluster another process left running on this machine
            ray.init(address="local", num_cpus=workers, include_dashboard=False, log_to_driver=False)
        if kept is not None:
            signal.signal(signal.SIGTERM, kept)
    pending: dict = {}
    try:
        # Ray retries a task whose Ray worker died (max_retries), as the pool retries a dead worker
        remote = ray.remote(num_cpus=1, max_retries=WORKER_TRIES - 1)(_ray_task)
        # as many tasks out as the cluster has CPUs, and as many again queued (the parent stays flat)
        limit = IN_FLIGHT_PER_WORKER * max(1, int(ray.cluster_resources().get("CPU", workers)))
        source = iter(jobs)
        while True:
            while len(pending) < limit and (job := next(source, None)) is not None:
                pending[remote.remote(job)] = job
            if not pending:
                break
            ready, _ = ray.wait(list(pending), num_returns=1)
            for ref in ready:
                job = pending.pop(ref)
                try:
                    yield ray.get(ref)
                except Exception as exc:  # noqa: BLE001 - the task or its worker died
                    if _STOP:  # not the task: a stop request that Ray's C code wrapped (below)
                        raise CampaignInterrupted(_STOP[0]) from exc
                    record = final_record(job)  # unless it wrote its own end first
                    reason = f"ray task failed: {type(exc).__name__}: {exc}"
                    yield record if record is not None else write_failed(job, infrastructure_record(job, reason))
    except BaseException as exc:
        # Stopped early. A session this function started is shut down below, and Ray kills the tasks
        # of a driver that leaves. No force-cancel: Ray 2.60 aborts the driver (a failed CHECK in
        # task_manager.cc, exit 1) when a force-cancelled task's reply is already on its way.
        if not started:
            for ref in pending:
                ray.cancel(ref)
        if _STOP and not isinstance(exc, CampaignInterrupted):
            # a signal that lands inside ray.wait: Ray's Cython raises our handler's CampaignInterrupted
            # from its check_signals, and its caller turns it into a SystemError ("returned a result
            # with an exception set") whose cause is ours; the stop is still the stop
            raise CampaignInterrupted(_STOP[0]) from exc
        raise
    finally:
        if started:
            ray.shutdown()
