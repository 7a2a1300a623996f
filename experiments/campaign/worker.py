"""One campaign trial, run where a worker runs it: its files, its time limit, and what counts as its
result.

Only a trial's own behaviour is its result:
- an exception from the trial (the controller, a plug-in's `KeyboardInterrupt` or `sys.exit` among them)
  fails the trial, with its reason; the campaign goes on;
- a trial past its time limit fails with `timeout after S s of CPU time`: the limit counts the CPU time
  the trial's worker spent on it, and the worker's watcher enforces it from outside
  (experiments/campaign/pool.py), so a paused or loaded machine never times a trial out; the default,
  `default_timeout_s`, is set far above what the trial's simulated duration needs;
- a stop request (SIGINT, SIGTERM) reaches the campaign's parent, which ends its workers: the trials in
  flight are never recorded (`CampaignInterrupted`, executors.py);
- a file that cannot be written is the machine's failure, not the trial's: the record says
  `infrastructure: true` (`--resume` runs the trial again), and a full disk (ENOSPC, EDQUOT) also says
  `disk_full: true`, on which the campaign stops.

The files, by experiments/trial_folder.py (the same writer as `wipe run --out`): config.json, trial.log
(if the trial printed), trial.mcap, trial.rrd, info.json, and metrics.json last, so a trial with a
verified metrics.json is complete.
"""

from __future__ import annotations

import contextlib
import errno
import gc
import io
import json
import os
import platform
import signal
import sys
import time
import traceback
from dataclasses import dataclass
from pathlib import Path

from iiwa_wipe.experiments.records import RecordState, check_record
from iiwa_wipe.experiments.trial_folder import (
    check_trial_folder,
    write_config,
    write_failure,
    write_log,
    write_metrics,
    write_results,
)
from iiwa_wipe.sim.config import TrialConfig, merge_paths

PERF_KEY = "_perf"
# The default time limit of a trial, in CPU seconds of its worker: this floor plus this many per
# simulated second of its longest possible run. A trial's loop runs 5-15 times faster than real time on
# a loaded 2-core machine (README, Measured), so the limit is some 100-1000 times what a trial needs: it
# catches a controller that never returns, not a slow machine.
TIMEOUT_FLOOR_S = 60.0
TIMEOUT_PER_SIM_S = 10.0
DISK_FULL = (errno.ENOSPC, errno.EDQUOT)


class CampaignInterrupted(BaseException):
    """SIGINT or SIGTERM arrived while the campaign ran (experiments.campaign.stop_on_signals). A
    BaseException: the handlers that turn a trial's exceptions into its result never catch it."""

    def __init__(self, signum: int):
        super().__init__(f"interrupted by {signal.Signals(signum).name}")
        self.signum = signum


def max_sim_s(cfg: TrialConfig) -> float:
    """The longest a trial can run in simulated time: the approach's timeout, then the press and wipe."""
    return cfg.approach_timeout_s + cfg.after_contact_s


def default_timeout_s(cfg: TrialConfig) -> float:
    return TIMEOUT_FLOOR_S + TIMEOUT_PER_SIM_S * max_sim_s(cfg)


@dataclass(frozen=True, kw_only=True)
class Job:
    setup: str  # the run's name (a set-up, at a sweep point)
    index: int
    run_json: str  # the run's TrialConfig as JSON, seed aside: one string shared by the run's jobs
    seed: int
    out_dir: str
    sinks: tuple[str, ...] = ("mcap",)  # the trial's files besides its records (sim/record/sinks.py SINKS)
    timeout_s: float = 0.0  # the trial's limit of CPU time, enforced by its watcher (0: none)
    plugin_sha256: str | None = None  # the plug-in file's hash at planning (the run's identity)
    drawn: tuple = ()  # the trial's drawn values, (path, value) (experiments/campaign/draws.py)
    point: tuple = ()  # the run's sweep point, (path, value); () without a sweep

    def config(self) -> dict:
        """The trial's TrialConfig as plain data (what config.json holds): the run's, its seed and draws."""
        return merge_paths({**json.loads(self.run_json), "seed": self.seed}, self.drawn)


def peak_rss_mb() -> float:
    """This process's peak resident memory so far (MB)."""
    # POSIX only
    import resource

    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return peak / (1024 * 1024 if sys.platform == "darwin" else 1024)  # bytes on macOS, kB elsewhere


def node_name() -> str:
    """Which machine ran the trial: the Ray node (several can share a host), or the host name."""
    ray = sys.modules.get("ray")
    if ray is not None and ray.is_initialized():
        return "ray-" + ray.get_runtime_context().get_node_id()[:12]
    return platform.node()


def run_job(job: Job) -> dict:
    """Run one trial and write its files; never raises for a trial's own failure or a file that cannot
    be written (both are records). The record it returns is metrics.json's plus PERF_KEY: where the
    time went and the worker's peak memory (in no file of the trial: timings differ from run to run,
    results must not)."""
    start, start_cpu = time.perf_counter(), time.process_time()
    record = _run_job(job)
    perf = record.pop(PERF_KEY, {})
    perf.update(
        job_s=time.perf_counter() - start,
        cpu_s=time.process_time() - start_cpu,  # the worker's CPU time in the job: below job_s, it waited
        node=node_name(),
        pid=os.getpid(),
        peak_rss_mb=peak_rss_mb(),
    )
    return {**record, PERF_KEY: perf}


def base_record(job: Job) -> dict:
    """What every record of the job names: its run, trial index and seed, its controller, scene and
    tool, the plug-in's hash and the drawn values."""
    cfg = json.loads(job.run_json)
    base = {"setup": job.setup, "trial": job.index, "seed": job.seed}
    base.update(controller=cfg["controller"], scene=cfg["scene"], tool=cfg["tool"])
    if job.plugin_sha256 is not None:
        base["plugin_sha256"] = job.plugin_sha256
    if job.drawn:
        base["drawn"] = dict(job.drawn)
    if job.point:
        base["point"] = dict(job.point)
    return base


def job_record(job: Job) -> RecordState:
    """The job's metrics.json, checked against the job: its run, index, seed and sweep point."""
    return check_record(Path(job.out_dir), job.setup, job.index, seed=job.seed, point=job.point)


def final_record(job: Job) -> dict | None:
    """The job's final record, if its worker wrote one (before it was ended, or its task lost)."""
    state = job_record(job)
    return state.record if state.final else None


def infrastructure_record(job: Job, reason: str) -> dict:
    """The record of a trial the machine failed (not a result: a resume runs it again)."""
    return {**base_record(job), "status": "failed", "reason": reason, "infrastructure": True}


def write_failed(job: Job, record: dict) -> dict:
    """A failure's record in the job's folder (experiments/trial_folder.py write_failure)."""
    return write_failure(Path(job.out_dir), record)


def io_failure(job: Job, exc: OSError, what: str) -> dict:
    """The record of a trial whose files could not be written: infrastructure, not a result. It is
    written if it fits (it often does where a large file did not); either way it is returned."""
    reason = f"could not write {what}: {exc.strerror or exc}" + (f" (errno {exc.errno})" if exc.errno else "")
    record = infrastructure_record(job, reason)
    if exc.errno in DISK_FULL:
        record["disk_full"] = True
    return write_failed(job, record)


class RealTrial:
    """A job's trial: the MuJoCo trial of its config (sim/trial/), its scene cached per process."""

    def prepare(self, job: Job | None = None) -> None:
        """Load the trial's machinery before the trial's clock starts, so that a worker's first trial is
        timed as its others are: MuJoCo, dm_control and the loop (0.6 s once a worker on this 2-core
        machine, alone, and three times that under load), and the compiled engine's kernels where `job`
        runs on it (numba's import and its kernel cache: 0.7-0.9 s; a first run after an install
        compiles them, about 7 s). A pool that forks its workers runs it in its own process first, and
        each worker inherits it done (pool.py). A failure here is the worker's (an infrastructure
        failure, pool.py), not the trial's."""
        # MuJoCo in the worker, or in the pool's process just before it forks its workers
        import iiwa_wipe.sim.trial.loop  # noqa: F401

        if job is not None and json.loads(job.run_json).get("engine") == "numba":
            from iiwa_wipe.controllers import kernels  # numba: loaded for the compiled engine only

            kernels.warm()
        # What is loaded now (about 100 000 objects: the modules) lives as long as the worker. Frozen,
        # the collector's full passes, which come every 10-20 trials, skip it: on this 2-core VM a pass
        # took 33-77 ms with it and 4-5 ms without, about 2.5 ms a trial (docs/performance.md). No
        # result depends on when the collector runs.
        gc.freeze()

    def __call__(self, cfg: TrialConfig):
        # loaded by prepare(), before the clock; imported here for the names
        from iiwa_wipe.sim.trial.build import scene_for
        from iiwa_wipe.sim.trial.loop import run_trial

        return run_trial(cfg, scene_for(cfg))


# What a job runs to get a trial's result from its config: called with the config, and with
# `prepare()`, where it has one, before the trial's clock starts. The campaign machinery's tests put a
# stub here (tests/stubs.py, the `stub_trials` fixture), so that they pay for no physics; the pool hands
# its workers the one set here when they start (pool.py).
run_real_trial = RealTrial()
trial_runner = run_real_trial


def _run_job(job: Job) -> dict:
    out = Path(job.out_dir)
    base = base_record(job)
    earlier = job_record(job)
    if earlier.final:  # an earlier try of this job in this run finished it (a retried Ray task, say)
        return earlier.record
    config = job.config()
    cfg = TrialConfig.model_validate_json(json.dumps(config))  # as from a file: JSON, strict numbers
    try:
        check_trial_folder(out)  # checked at planning; a link planted since is refused, and nothing written
    except OSError as exc:
        return {**base, "status": "failed", "reason": f"{exc.strerror or exc}", "infrastructure": True}
    try:
        write_config(out, config)
    except OSError as exc:
        return io_failure(job, exc, "config.json")
    printed = io.StringIO()
    try:
        with contextlib.redirect_stdout(printed):
            result = trial_runner(cfg)
    except (Exception, KeyboardInterrupt, SystemExit) as exc:  # noqa: BLE001 - the trial's own failure is data
        result = None
        reason = f"{type(exc).__name__}: {exc}" if str(exc) else type(exc).__name__
        record = {**base, "status": "failed", "reason": reason}
        record["traceback"] = traceback.format_exc(limit=5)
    try:
        write_log(out, printed.getvalue())  # a plug-in's print output: the trial's log, not the campaign's stdout
        loop_s = None
        if result is not None:
            extra = {"plugin_sha256": job.plugin_sha256} if job.plugin_sha256 is not None else {}
            if job.drawn:
                extra["drawn"] = dict(job.drawn)
            if job.point:
                extra["point"] = dict(job.point)
            record, loop_s = write_results(out, result, setup=job.setup, trial=job.index, sinks=job.sinks, extra=extra)
        record = write_metrics(out, record)
    except OSError as exc:
        return io_failure(job, exc, getattr(exc, "what", "metrics.json"))
    return record if loop_s is None else {**record, PERF_KEY: {"loop_s": loop_s}}
