"""Where a campaign's jobs run: in the campaign's own process (one worker), on a local process pool,
or on Ray; and what stops them.

- A stop request (SIGINT, SIGTERM) raises CampaignInterrupted in the parent (`stop_on_signals`, which
  `run_jobs` holds for its whole life): the pool is torn down at once, the trials in flight are
  discarded (never recorded: a signal is not a trial's outcome), and the caller writes the partial
  summary. In the campaign's own process the signal lands inside the trial; should a plug-in swallow
  it, the stop still happens after that trial, and its record is discarded.
- A worker that dies breaks only the trials in flight: they run again in a fresh worker (a trial that
  kills its worker on every one of WORKER_TRIES tries is recorded as an infrastructure failure, which
  `--resume` runs again).
- A record that says `disk_full` stops the campaign at once (DiskFull).
"""

from __future__ import annotations

import ctypes
import multiprocessing as mp
import os
import signal
import sys
import threading
import time
from collections import deque
from collections.abc import Callable, Iterable
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from contextlib import contextmanager, suppress
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Literal

from iiwa_wipe.experiments.campaign.worker import PERF_KEY, CampaignInterrupted, Job, peak_rss_mb, run_job
from iiwa_wipe.experiments.configs import ConfigError
from iiwa_wipe.experiments.records import check_record, write_record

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
    timed: int = 0  # trials that ran their loop (a failed trial has none)
    worker_rss_mb: dict = field(default_factory=dict)  # peak RSS by worker, "host:pid"

    def add(self, perf: dict) -> None:
        self.trials += 1
        if "loop_s" in perf:
            self.timed += 1
            self.loop_s += perf["loop_s"]
            self.job_s += perf["job_s"]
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
    jobs: list[Job],
    workers: int,
    executor: Executor = "process",
    address: str | None = None,
    on_result: Callable[[dict], None] | None = None,
) -> Throughput:
    """Run the jobs, handing each finished trial's record to `on_result` as it comes (none is kept:
    the parent's memory does not grow with the campaign); returns where the time and memory went.
    Raises CampaignInterrupted on SIGINT or SIGTERM and DiskFull when a trial's files did not fit; the
    jobs not yet finished then simply have no record."""
    stats = Throughput(workers=workers, executor=executor)
    if not jobs:
        return stats
    if executor == "ray":
        iterator = _run_ray([replace(job, hard_kill=True) for job in jobs], workers, address)
    elif workers <= 1:
        iterator = _in_process(jobs)
    else:
        iterator = _run_pool([replace(job, hard_kill=True) for job in jobs], workers)
    with stop_on_signals():
        try:
            for record in iterator:
                stats.add(record.pop(PERF_KEY, {}))
                if record.get("disk_full"):
                    raise DiskFull(f"trial {record['setup']} #{record['trial']}: {record['reason']}")
                if on_result is not None:
                    on_result(record)
        finally:
            iterator.close()  # a pool's workers are killed at once, whatever ended the loop
    return stats


WORKER_TRIES = 3  # a trial whose worker dies is retried in a fresh worker, twice


_STOP: list[int] = []  # the signal that asked the campaign to stop, once one has


@contextmanager
def stop_on_signals():
    """SIGINT and SIGTERM raise CampaignInterrupted in the main thread, so that the pool is torn down
    at once and the finished trials are summarised; the signal is also kept, for a trial that swallows
    the exception (elsewhere than the main thread: nothing)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(signum, _frame):
        _STOP.append(signum)
        raise CampaignInterrupted(signum)

    _STOP.clear()
    previous = {sig: signal.signal(sig, handler) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for sig, old in previous.items():
            signal.signal(sig, old)


def _record_failure(job: Job, reason: str, infrastructure: bool = False) -> dict:
    """A trial that could not be run (its own exceptions are caught in run_job): recorded as failed.
    `infrastructure`: the worker died, not the trial; `--resume` runs it again. Written if it can be."""
    record = {"setup": job.setup, "trial": job.index, "status": "failed", "reason": reason}
    if infrastructure:
        record["infrastructure"] = True
    with suppress(OSError):
        return write_record(Path(job.out_dir), record)
    return record


def _recorded(job: Job) -> dict | None:
    """The job's final record, if the job wrote one before its worker went (a timeout's hard kill)."""
    state = check_record(Path(job.out_dir), job.setup, job.index)
    return state.record if state.final else None


def _in_process(jobs: list[Job]) -> Iterable[dict]:
    """The jobs one after another in this process. An unexpected error in the worker's own code (not
    the trial's, which run_job records) is an infrastructure failure, as in a pool."""
    for job in jobs:
        try:
            record = run_job(job)
        except Exception as exc:  # noqa: BLE001 - our bug, not the trial's result
            record = _record_failure(job, f"worker error: {type(exc).__name__}: {exc}", infrastructure=True)
        if _STOP:  # a stop request that the trial swallowed: its result is not to be trusted
            (Path(job.out_dir) / "metrics.json").unlink(missing_ok=True)
            raise CampaignInterrupted(_STOP[0])
        yield record


def _die_with_parent(parent_pid: int) -> None:
    """Worker initializer: a worker must not outlive the campaign. On Linux the kernel kills it when the
    parent dies (prctl PR_SET_PDEATHSIG); everywhere a watchdog thread exits once the parent is gone.
    Ctrl-C reaches the whole process group: the parent handles it, so the worker ignores it; a forked
    worker also drops the parent's SIGTERM handler (stop_on_signals') for the default, to die."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    try:
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG = 1
    except (OSError, AttributeError):
        pass

    def watch() -> None:
        while os.getppid() == parent_pid:
            time.sleep(0.5)
        os._exit(1)

    threading.Thread(target=watch, daemon=True).start()
    if os.getppid() != parent_pid:
        os._exit(1)


def _kill_workers(pool: ProcessPoolExecutor, processes: list, in_flight: Iterable[Job] = ()) -> None:
    """Kill the pool's workers; once they are gone, remove the torn files of the trials they ran."""
    for proc in processes:
        if proc.is_alive():
            proc.kill()
    pool.shutdown(wait=False, cancel_futures=True)
    jobs = list(in_flight)
    if jobs:
        for proc in processes:
            proc.join(timeout=1.0)
        for job in jobs:
            for stale in Path(job.out_dir).glob("*.partial"):
                stale.unlink(missing_ok=True)


def _start_method():
    """fork where it is safe, spawn elsewhere. A forked worker starts in milliseconds with the parent's
    imports (spawn: 0.7-0.9 s a worker, re-importing MuJoCo, Pinocchio and SciPy), and it is safe on
    Linux from a process with no other thread (no lock another thread holds is copied). The CLI's
    progress bar runs without its monitor thread for that reason."""
    if sys.platform == "linux" and threading.active_count() == 1:
        return mp.get_context("fork")
    return mp.get_context("spawn")


IN_FLIGHT_PER_WORKER = 2  # jobs handed to the pool ahead of the results: the parent stays flat in the trials


def _hand_out(pool: ProcessPoolExecutor, queue: deque, pending: dict, limit: int) -> bool:
    """Submit queued jobs until `limit` are pending; False if the pool broke meanwhile (a worker died:
    submit refuses, and the job goes back to the queue)."""
    while queue and len(pending) < limit:
        job = queue.popleft()
        try:
            pending[pool.submit(run_job, job)] = job
        except BrokenProcessPool:
            queue.appendleft(job)
            return False
    return True


def _started_since(job: Job, t: float) -> bool:
    """The trial started at or after t (config.json is run_job's first write; the file clock is coarse)."""
    config = Path(job.out_dir) / "config.json"
    return config.is_file() and config.stat().st_mtime >= t - 0.05


def _run_pool(jobs: list[Job], workers: int) -> Iterable[dict]:
    """The jobs on a process pool, at most IN_FLIGHT_PER_WORKER per worker handed out at a time. A
    worker that dies breaks the pool: the finished results are kept, the trials that were in flight
    count a try and run again in a fresh pool (a trial that kills its worker on every one of
    WORKER_TRIES tries is recorded failed, `worker died (signal N)`, and `--resume` tries it again),
    and those that never started are simply queued again.

    Long because the pool's hand-out, its results and its failures (a dead worker, a timeout, a signal) are
    one state machine over the in-flight set: split, the pieces would pass that state back and forth."""
    tries: dict[tuple[str, int], int] = {}
    queue = deque(jobs)
    barren = 0  # pool rounds in a row in which no trial even started
    while queue:
        started_at = time.time()
        pool = ProcessPoolExecutor(
            max_workers=workers,
            mp_context=_start_method(),
            initializer=_die_with_parent,
            initargs=(os.getpid(),),
        )
        pending: dict = {}
        broken = not _hand_out(pool, queue, pending, IN_FLIGHT_PER_WORKER * workers)
        processes = list(pool._processes.values())  # the workers, for their exit codes and to kill them
        finished = False
        try:
            while pending and not broken:
                done, _ = wait(pending, return_when=FIRST_COMPLETED)
                for fut in done:
                    error = fut.exception()
                    if isinstance(error, BrokenProcessPool):
                        broken = True
                        break
                    job = pending.pop(fut)
                    finished = True
                    if error is not None:  # not the pool: an unexpected error in the worker's own code
                        reason = f"worker error: {type(error).__name__}: {error}"
                        yield _record_failure(job, reason, infrastructure=True)
                    else:
                        yield fut.result()
                if not broken:
                    broken = not _hand_out(pool, queue, pending, IN_FLIGHT_PER_WORKER * workers)
        except BaseException:
            _kill_workers(pool, processes, pending.values())
            raise
        if not broken:
            pool.shutdown()
            continue
        _kill_workers(pool, processes)
        signals = sorted({-p.exitcode for p in processes if p.exitcode is not None and p.exitcode < 0})
        reason = "worker died" + (f" (signal {', '.join(map(str, signals))})" if signals else "")
        barren = 0 if finished or any(_started_since(job, started_at) for job in pending.values()) else barren + 1
        if barren >= WORKER_TRIES:  # the workers die before any trial: nothing a retry can change
            raise RuntimeError(
                f"the worker processes {reason.removeprefix('worker ')} before running any trial, "
                f"{WORKER_TRIES} times in a row (exit codes {[p.exitcode for p in processes]})"
            )
        retry = []
        for fut, job in pending.items():
            if fut.done() and fut.exception() is None:
                yield fut.result()  # finished before the pool broke
                continue
            record = _recorded(job)
            if record is not None:  # it wrote its own end before its worker went (a timeout's hard kill)
                yield record
                continue
            if _started_since(job, started_at):
                key = (job.setup, job.index)
                tries[key] = tries.get(key, 0) + 1
                if tries[key] >= WORKER_TRIES:
                    yield _record_failure(job, f"{reason} on each of {WORKER_TRIES} tries", infrastructure=True)
                    continue
            retry.append(job)
        queue.extendleft(reversed(retry))


def _run_ray(jobs: list[Job], workers: int, address: str | None) -> Iterable[dict]:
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
            ray.init(num_cpus=workers, include_dashboard=False, log_to_driver=False)
        if kept is not None:
            signal.signal(signal.SIGTERM, kept)
    pending: dict = {}
    try:
        # Ray retries a task whose worker died (max_retries), as the process pool does
        remote = ray.remote(num_cpus=1, max_retries=WORKER_TRIES - 1)(run_job)
        # as many tasks out as the cluster has CPUs, and as many again queued (the parent stays flat)
        limit = IN_FLIGHT_PER_WORKER * max(1, int(ray.cluster_resources().get("CPU", workers)))
        queue = deque(jobs)
        while queue or pending:
            while queue and len(pending) < limit:
                job = queue.popleft()
                pending[remote.remote(job)] = job
            ready, _ = ray.wait(list(pending), num_returns=1)
            for ref in ready:
                job = pending.pop(ref)
                try:
                    yield ray.get(ref)
                except Exception as exc:  # noqa: BLE001 - the task or its worker died
                    if _STOP:  # not the task: a stop request that Ray's C code wrapped (below)
                        raise CampaignInterrupted(_STOP[0]) from exc
                    record = _recorded(job)  # unless it wrote its own end first (a timeout's hard kill)
                    reason = f"ray task failed: {type(exc).__name__}: {exc}"
                    yield record if record is not None else _record_failure(job, reason, infrastructure=True)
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
