"""A pool of worker processes watched by the process that started them: the campaign's parent (`wipe
campaign`, every worker count) or, on Ray, the task that hands a trial to its own worker.

Every trial runs in a worker process; the watcher never runs one, and never imports a plug-in. It
enforces a trial's time limit on the CPU time the worker has spent on it (psutil: the kernel's count,
which a paused machine, a Ctrl-Z or a loaded machine does not advance), and it is the only judge of
what a worker's end means:
- a trial past its CPU time is killed with its worker and recorded `failed: timeout after S s of CPU
  time`, the trial's own result (a plug-in stuck in C code, holding the GIL, or swallowing every
  exception, is ended all the same: SIGKILL);
- a worker that exits before it returns its trial, with any exit code, 0 included, is the machine's
  failure: the trial runs again in a fresh worker, and after WORKER_TRIES such tries it is recorded
  `infrastructure: true`, which `--resume` runs again;
- a worker that is stopped (SIGSTOP, state T) is reported and waited for: its CPU time does not move, so
  its trial keeps its budget;
- a worker awake but silent for NOT_RESPONDING_FACTOR times its trial's limit of wall time (at least
  NOT_RESPONDING_FLOOR_S), counted only while both it and the watcher run, without spending the limit of
  CPU time (asleep, waiting on a lock
  that never comes), does not respond: it is killed and its trial recorded as an infrastructure
  failure, never as the trial's result.

Why psutil: it reads the kernel's own count (/proc/PID/stat on Linux, the task info on macOS), the
same on every platform the project runs on, and it reads a process's state (T: stopped) the same way;
RLIMIT_CPU, the alternative, would have the kernel end the worker itself, but it counts the worker's
whole life (its set-up and all its earlier trials), cannot be reset for each trial, and its SIGXCPU can
be caught by the very code it is meant to stop.

Messages on each worker's pipe: the watcher sends a Job (or None: exit); the worker answers
("started", cpu_s) once its machinery is loaded and the trial's clock starts (its CPU time so far),
then ("done", record), or ("error", text) for a failure of the worker's own code.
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
from collections.abc import Callable, Iterable, Iterator
from contextlib import suppress
from dataclasses import dataclass, field
from multiprocessing.connection import Connection, wait
from pathlib import Path

import psutil

from iiwa_wipe.experiments.campaign import worker
from iiwa_wipe.experiments.campaign.worker import Job
from iiwa_wipe.experiments.trial_folder import remove_torn

WORKER_TRIES = 3  # a trial whose worker dies is retried in a fresh worker, twice
POLL_S = 0.05  # how often the watcher reads its workers' CPU time and state
# A gap between two polls longer than this is the watcher itself paused (SIGSTOP, a suspended machine):
# that wall time is nobody's.
PAUSE_GAP_S = 1.0
# Wall time awake, in units of the trial's CPU limit and at least the floor (a loaded machine can keep a
# worker waiting for a core for seconds), before a silent worker is ended.
NOT_RESPONDING_FACTOR = 10.0
NOT_RESPONDING_FLOOR_S = 10.0
# Wall time awake a fresh worker has to load the trial's machinery (0.6 s alone on a 2-core machine,
# some 2 s under load; a spawned one re-imports everything: 1-3 s) before it counts as not starting.
SETUP_LIMIT_S = 300.0


def _die_with_parent(parent_pid: int) -> None:
    """A worker must not outlive its watcher. On Linux the kernel kills it when the watcher dies
    (prctl PR_SET_PDEATHSIG); everywhere a thread exits once the watcher is gone. Ctrl-C reaches the
    whole process group: the watcher handles it, so the worker ignores it; a forked worker also drops
    the watcher's SIGTERM handler (stop_on_signals') for the default, to die."""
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


def _serve(conn: Connection, parent_pid: int, runner) -> None:
    """A worker's life: take a job, load the trial's machinery (once, off the trial's clock), say it has
    started, run it, return its record; until told to stop or the pipe closes. `runner` is the
    watcher's worker.trial_runner (a test's stub, say), inherited by a fork and pickled for a spawn."""
    _die_with_parent(parent_pid)
    worker.trial_runner = runner
    prepared = False
    while True:
        try:
            job = conn.recv()
        except (EOFError, OSError):
            return
        if job is None:
            return
        try:
            if not prepared:
                prepare = getattr(worker.trial_runner, "prepare", None)
                if prepare is not None:
                    prepare(job)  # MuJoCo's import (0.6 s and more), and numba's: the worker's, not the trial's
                prepared = True
            conn.send(("started", time.process_time()))
            record = worker.run_job(job)
        except Exception as exc:  # noqa: BLE001 - the worker's own code, not the trial's (run_job records those)
            conn.send(("error", f"worker error: {type(exc).__name__}: {exc}"))
            continue
        conn.send(("done", record))


def start_method():
    """fork where it is safe, spawn elsewhere. A forked worker starts in milliseconds with the watcher's
    imports (spawn: 0.7-0.9 s a worker, re-importing MuJoCo, Pinocchio and SciPy), and it is safe on
    Linux from a process with no other thread (no lock another thread holds is copied). The CLI's
    progress bar runs without its monitor thread for that reason."""
    if sys.platform == "linux" and threading.active_count() == 1:
        return mp.get_context("fork")
    return mp.get_context("spawn")


def cpu_s(proc: psutil.Process) -> float | None:
    """The worker's CPU time so far (user + system, s); None once it is gone."""
    try:
        t = proc.cpu_times()
    except (psutil.NoSuchProcess, psutil.ZombieProcess, psutil.AccessDenied):
        return None
    return t.user + t.system


def stopped(proc: psutil.Process) -> bool:
    try:
        return proc.status() in (psutil.STATUS_STOPPED, psutil.STATUS_TRACING_STOP)
    except (psutil.NoSuchProcess, psutil.ZombieProcess, psutil.AccessDenied):
        return False


def timeout_record(job: Job, used_s: float) -> dict:
    """The record of a trial its watcher ended at its CPU time limit: the trial's own result."""
    reason = f"timeout after {job.timeout_s:g} s of CPU time (the trial used {used_s:.2f} s; its worker was ended)"
    return {**worker.base_record(job), "status": "failed", "reason": reason, "timeout_s": job.timeout_s}


@dataclass(kw_only=True)
class Slot:
    """One worker process and what it is doing."""

    process: mp.Process
    conn: Connection
    ps: psutil.Process
    job: Job | None = None
    started: bool = False
    cpu_at_start: float = 0.0
    awake_s: float = 0.0  # wall time since the trial started, while the worker and the watcher both ran
    reported: bool = False  # its stopped state has been reported
    history: list = field(default_factory=list)


class WatchedPool:
    """`workers` watched worker processes (the module's docstring). `run(jobs)` yields each job's record
    as it comes; `close()` kills the workers. `note(text)` is told what the watcher sees that is no
    trial's result (a stopped worker, a dead one, a silent one)."""

    def __init__(self, workers: int, note: Callable[[str], None] | None = None, context=None):
        self.workers = max(1, int(workers))
        self.note = note or (lambda _text: None)
        self.context = context or start_method()
        self.slots: list[Slot] = []
        self.tries: dict[tuple[str, int], int] = {}
        self.barren = 0  # workers in a row that died before starting any trial
        self.retry: deque[Job] = deque()  # jobs to hand out again before the next new one
        self.prepared_here = False  # the runner's `prepare` has run in this process (`_prepare_here`)

    def _spawn(self) -> Slot:
        ours, theirs = self.context.Pipe(duplex=True)
        args = (theirs, os.getpid(), worker.trial_runner)
        process = self.context.Process(target=_serve, args=args, daemon=True)
        process.start()
        theirs.close()
        return Slot(process=process, conn=ours, ps=psutil.Process(process.pid))

    def _prepare_here(self, job: Job) -> None:
        """Where the workers are forked, run the runner's `prepare` for the first job in this process,
        once, before the first fork: each worker then inherits the trial's machinery loaded (MuJoCo's
        and numba's imports, the compiled kernels: 1.2-1.5 s a worker on this 2-core machine) instead of
        loading it itself, and its own `prepare` finds it done. A failure here is left to the workers,
        whose own `prepare` meets and reports it."""
        if self.prepared_here or self.context.get_start_method() != "fork":
            return
        self.prepared_here = True
        prepare = getattr(worker.trial_runner, "prepare", None)
        if prepare is not None:
            with suppress(Exception):
                prepare(job)

    def _retire(self, slot: Slot, torn: bool = False) -> None:
        """Kill the slot's worker and reap it; with `torn`, then remove its trial's torn files."""
        with suppress(Exception):
            slot.process.kill()
        slot.process.join(timeout=5.0)
        with suppress(Exception):
            slot.conn.close()
        if slot in self.slots:
            self.slots.remove(slot)
        if torn and slot.job is not None:
            remove_torn(Path(slot.job.out_dir))

    def close(self) -> None:
        """Kill every worker (each trial in flight is discarded, its torn files removed)."""
        for slot in list(self.slots):
            self._retire(slot, torn=True)

    def run(self, jobs: Iterable[Job], keep_idle: bool = False) -> Iterator[dict]:
        """Run the jobs, yielding each one's record (the trial's, or the watcher's where it ended the
        worker). The jobs are drawn from `jobs` one at a time, as a worker is free: a plan can be a
        stream. Once done, or stopped (the generator closed, an exception), the workers are killed, but
        with `keep_idle` an idle one is kept for the next call (a Ray task's pool)."""
        source = iter(jobs)
        exhausted = False
        try:
            while True:
                while not exhausted or self.retry:
                    slot = next((s for s in self.slots if s.job is None), None)
                    if slot is None and len(self.slots) >= self.workers:
                        break
                    job = self.retry.popleft() if self.retry else next(source, None)
                    if job is None:
                        exhausted = True
                        break
                    if slot is None:
                        self._prepare_here(job)
                        slot = self._spawn()
                        self.slots.append(slot)
                    if not self._hand(slot, job):
                        self.retry.appendleft(job)
                        break
                if exhausted and not self.retry and not self._busy():
                    return
                yield from self._wait()
        finally:
            if keep_idle:
                for slot in [s for s in self.slots if s.job is not None]:
                    self._retire(slot, torn=True)
            else:
                self.close()

    def _hand(self, slot: Slot, job: Job) -> bool:
        # The slot holds the job before the worker can see it: a stop that lands at any point after
        # this line finds which folder the killed worker may have torn.
        slot.job, slot.started, slot.awake_s, slot.reported = job, False, 0.0, False
        try:
            slot.conn.send(job)
        except (BrokenPipeError, OSError):
            slot.job = None
            return False  # the worker is gone: its death is seen at the next poll
        return True

    def _busy(self) -> int:
        return sum(slot.job is not None for slot in self.slots)

    def _wait(self) -> Iterator[dict]:
        """One poll: the messages that came, the workers that died, the limits that passed."""
        before = time.monotonic()
        ready = wait([s.conn for s in self.slots] + [s.process.sentinel for s in self.slots], timeout=POLL_S)
        elapsed = time.monotonic() - before
        counted = elapsed if elapsed < PAUSE_GAP_S else 0.0  # the watcher itself was paused: nobody's time
        for slot in list(self.slots):
            if slot.conn in ready:
                yield from self._message(slot)
            if slot not in self.slots:
                continue
            if not slot.process.is_alive():
                yield from self._died(slot)
                continue
            yield from self._check_limits(slot, counted)

    def _message(self, slot: Slot) -> Iterator[dict]:
        try:
            kind, payload = slot.conn.recv()
        except (EOFError, OSError):
            return  # the pipe closed: the worker is going; its death is handled below
        if kind == "started":
            slot.started = True
            slot.cpu_at_start = payload
            self.barren = 0
            return
        job, slot.job = slot.job, None
        if kind == "error":
            yield worker.write_failed(job, worker.infrastructure_record(job, payload))
        else:
            yield payload

    def _died(self, slot: Slot) -> Iterator[dict]:
        """A worker that exited with a job in hand: the machine's failure (or a plug-in's os._exit): the
        job runs again, until WORKER_TRIES tries have each lost their worker."""
        job, code = slot.job, slot.process.exitcode
        self._retire(slot)
        if job is None:
            return
        how = f"signal {-code}" if code is not None and code < 0 else f"exit code {code}"
        earlier = worker.job_record(job)
        if earlier.final:  # it wrote its own end before it went
            yield earlier.record
            return
        if not slot.started:
            self._lost_before_start(job, f"died ({how})")
            return
        key = (job.setup, job.index)
        self.tries[key] = self.tries.get(key, 0) + 1
        self.note(f"the worker of {job.setup} #{job.index} died ({how}) before returning it; try {self.tries[key]}")
        if self.tries[key] >= WORKER_TRIES:
            reason = f"worker died ({how}) before returning the trial, on each of {WORKER_TRIES} tries"
            yield worker.write_failed(job, worker.infrastructure_record(job, reason))
            return
        remove_torn(Path(job.out_dir))
        self.retry.appendleft(job)

    def _lost_before_start(self, job: Job, how: str) -> None:
        """A worker lost before it started its trial: the job is handed out again, unless the workers
        keep failing so (nothing a retry can change: a broken install, say)."""
        self.barren += 1
        if self.barren >= WORKER_TRIES:
            raise RuntimeError(f"the worker processes {how} before running any trial, {WORKER_TRIES} times in a row")
        self.retry.appendleft(job)

    def _check_limits(self, slot: Slot, counted: float) -> Iterator[dict]:
        job = slot.job
        if job is None:
            return
        if stopped(slot.ps):
            if not slot.reported:
                self.note(f"the worker of {job.setup} #{job.index} (pid {slot.process.pid}) is stopped: waiting for it")
                slot.reported = True
            return
        if slot.reported:
            self.note(f"the worker of {job.setup} #{job.index} (pid {slot.process.pid}) runs again")
            slot.reported = False
        slot.awake_s += counted
        if not slot.started:
            if slot.awake_s > SETUP_LIMIT_S:
                self.note(f"a worker did not load the trial's machinery in {SETUP_LIMIT_S:g} s awake: replaced")
                self._retire(slot)
                self._lost_before_start(job, f"did not start in {SETUP_LIMIT_S:g} s")
            return
        if job.timeout_s <= 0:
            return
        used = cpu_s(slot.ps)
        if used is None:
            return  # gone: its death is seen at the next poll
        used -= slot.cpu_at_start
        if used > job.timeout_s:
            self._retire(slot)
            # it may have written its end between its last message and this poll
            yield worker.final_record(job) or worker.write_failed(job, timeout_record(job, used))
        elif slot.awake_s > max(NOT_RESPONDING_FACTOR * job.timeout_s, NOT_RESPONDING_FLOOR_S):
            self._retire(slot)
            reason = (
                f"the worker did not respond: {slot.awake_s:.0f} s awake with {used:.2f} s of CPU time of the "
                f"trial's {job.timeout_s:g} s (asleep or blocked); ended"
            )
            self.note(f"{job.setup} #{job.index}: {reason}")
            yield worker.write_failed(job, worker.infrastructure_record(job, reason))
