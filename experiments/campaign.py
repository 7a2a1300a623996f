"""Campaigns: many seeded trials of several set-ups, in worker processes or on Ray, resumable.

A campaign file (TOML) holds `trials`, `base_seed`, `[defaults]` (any TrialConfig field) and one
`[setups.NAME]` table per set-up (fields merged over the defaults; `base_seed` there gives the set-up
its own seeds). Trial i of a set-up uses seed base_seed + i. An optional `[sweep]` table maps TrialConfig
field paths to lists of values, `"contact.restitution" = [0.2, 0.4]`: every set-up runs at every point
of their cartesian product, as the run `SETUP@path=value,...` (the set-up's own name without a
sweep), with the set-up's seeds, so the points of one set-up share their start states. Optional
`[paper.NAME]` tables give the paper's values for the summary. Each trial writes, atomically,
`OUT/trials/RUN/INDEX/{config.json, metrics.json, info.json, trace.npz, trial.mcap}`; a trial that
raises is recorded with status "failed" and its reason, and the others go on.
"""

from __future__ import annotations

import itertools
import json
import os
import traceback
from collections.abc import Callable, Iterable
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator

from experiments.configs import ConfigError, format_validation_error, load_mapping
from sim.config import TrialConfig
from sim.io import write_atomic, write_json
from sim.loop import scene_for
from sim.sinks import McapSink, RerunSink, write_all


class PaperValues(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid")
    label: str | None = None
    pre_contact_speed: tuple[float, float] | None = None  # mean, std (m/s)
    pre_transition_speed: tuple[float, float] | None = None


@dataclass(frozen=True)
class Run:
    """One set-up at one sweep point (no sweep: the point is empty)."""

    setup: str
    point: tuple[tuple[str, object], ...] = ()

    @property
    def name(self) -> str:
        if not self.point:
            return self.setup
        return self.setup + "@" + ",".join(f"{path}={json.dumps(value)}" for path, value in self.point)


class CampaignConfig(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid")
    name: str
    description: str = ""
    trials: int = Field(60, ge=1, le=100_000)
    base_seed: int = Field(0, ge=0)
    defaults: dict = {}
    setups: dict[str, dict]
    sweep: dict[str, list] = {}
    paper: dict[str, PaperValues] = {}
    ranking: bool = False  # summary.md also ranks the controllers (experiments/compare.toml)

    @field_validator("setups")
    @classmethod
    def _names(cls, v: dict[str, dict]) -> dict[str, dict]:
        if not v:
            raise ValueError("a campaign needs at least one [setups.NAME] table")
        for name, table in v.items():
            if not name.replace("_", "").replace("-", "").isalnum():
                raise ValueError(f"set-up name {name!r} must be letters, digits, '_' or '-'")
            seed = table.get("base_seed", 0)
            if not isinstance(seed, int) or isinstance(seed, bool) or seed < 0:
                raise ValueError(f"[setups.{name}] base_seed must be an integer >= 0, got {seed!r}")
        return v

    @field_validator("sweep")
    @classmethod
    def _sweep(cls, v: dict[str, list]) -> dict[str, list]:
        for path, values in v.items():
            if not values:
                raise ValueError(f"[sweep] {path!r} needs at least one value")
            if any(isinstance(x, (dict, list)) for x in values):
                raise ValueError(f"[sweep] {path!r}: each value must be a number, string or boolean")
        return v

    def runs(self) -> dict[str, Run]:
        """Every run, by name: each set-up at each point of the sweep's cartesian product."""
        points = [tuple(zip(self.sweep, combo, strict=True)) for combo in itertools.product(*self.sweep.values())]
        runs = [Run(setup, point) for setup in self.setups for point in points]
        return {r.name: r for r in runs}

    def setup_seed(self, setup: str) -> int:
        return self.setups[setup].get("base_seed", self.base_seed)

    def trial_config(self, run: str, index: int) -> TrialConfig:
        spec = self.runs().get(run) or Run(run)
        if spec.setup not in self.setups:
            raise ConfigError(f"campaign {self.name!r} has no set-up {spec.setup!r}; set-ups: {sorted(self.setups)}")
        table = {k: v for k, v in self.setups[spec.setup].items() if k != "base_seed"}
        merged = _merge(self.defaults, table)
        for path, value in spec.point:
            merged = _merge(merged, _nested(path, value))
        merged["seed"] = self.setup_seed(spec.setup) + index
        try:
            return TrialConfig.model_validate(merged)
        except ValidationError as err:
            where = f"campaign {self.name!r}, set-up {spec.setup!r}" + (
                f", sweep point {spec.name!r}" if spec.point else ""
            )
            raise ConfigError(format_validation_error(err, where)) from None

    def validate_setups(self) -> None:
        for run in self.runs():
            self.trial_config(run, 0)
        for name in self.paper:
            if name not in self.setups:
                raise ConfigError(f"[paper.{name}] names no set-up; set-ups: {sorted(self.setups)}")


def _nested(path: str, value) -> dict:
    """{"a": {"b": value}} from "a.b"."""
    out: dict = value
    for key in reversed(path.split(".")):
        out = {key: out}
    return out


def _merge(base: dict, over: dict) -> dict:
    out = dict(base)
    for key, value in over.items():
        out[key] = _merge(out[key], value) if isinstance(value, dict) and isinstance(out.get(key), dict) else value
    return out


def load_campaign(path: str | Path) -> CampaignConfig:
    data = load_mapping(path)
    try:
        cfg = CampaignConfig.model_validate(data)
    except ValidationError as err:
        raise ConfigError(format_validation_error(err, str(path))) from None
    cfg.validate_setups()
    return cfg


@dataclass(frozen=True)
class Job:
    setup: str
    index: int
    config_json: str  # TrialConfig as JSON: plain data, so the job pickles small and runs anywhere
    out_dir: str
    write_trace: bool = True
    write_mcap: bool = True
    write_rrd: bool = False


def trial_dir(out: Path, setup: str, index: int) -> Path:
    return Path(out) / "trials" / setup / f"{index:04d}"


def write_trace(path: Path, result) -> None:
    """Physics-rate signals the report plots (float32): time, true Gamma, normal velocity, force."""
    import io

    from sim.metrics import contact_signals

    p = result.physics
    contact, gap, vn, force = contact_signals(result.config.surface_spec().distance_function(), p)
    buf = io.BytesIO()
    np.savez_compressed(
        buf,
        time_s=p.time_s.astype(np.float32),
        gamma_m=gap.astype(np.float32),
        vn_mps=vn.astype(np.float32),
        force_n=force.astype(np.float32),
        contact=contact,
        ctrl_time_s=result.control.time_s.astype(np.float32),
        phase=result.control.phase,
    )
    write_atomic(path, buf.getvalue())


def run_job(job: Job) -> dict:
    """Run one trial and write its files; never raises for a trial's own failure."""
    from sim.loop import run_trial

    out = Path(job.out_dir)
    cfg = TrialConfig.model_validate_json(job.config_json)
    base = {
        "setup": job.setup,
        "trial": job.index,
        "seed": cfg.seed,
        "controller": cfg.controller,
        "scene": cfg.scene,
        "tool": cfg.tool,
    }
    write_json(out / "config.json", json.loads(job.config_json))
    try:
        result = run_trial(cfg, scene_for(cfg))
    except Exception as exc:  # noqa: BLE001 - a failed trial is data, the campaign goes on
        record = {
            **base,
            "status": "failed",
            "reason": f"{type(exc).__name__}: {exc}",
            "traceback": traceback.format_exc(limit=5),
        }
        write_json(out / "metrics.json", record)
        return record
    if job.write_trace:
        write_trace(out / "trace.npz", result)
    sinks = []
    if job.write_mcap:
        sinks.append(McapSink(out / "trial.mcap", {"setup": job.setup, "trial": job.index}))
    if job.write_rrd:
        from sim.rerun_log import RerunTarget

        sinks.append(RerunSink(RerunTarget("save", str(out / "trial.rrd")), f"{job.setup}-{job.index}"))
    write_all(sinks, result, scene_for(cfg))
    write_json(out / "info.json", result.info)
    record = {**result.metrics, "setup": job.setup, "trial": job.index, "status": "ok"}
    write_json(out / "metrics.json", record)
    return record


def read_record(directory: Path) -> dict | None:
    """A finished trial's metrics, or None if it has none (never started, or killed before the end)."""
    path = directory / "metrics.json"
    if not path.is_file():
        return None
    try:
        record = json.loads(path.read_text())
    except json.JSONDecodeError as exc:
        raise ConfigError(f"{path} is not valid JSON ({exc}); delete it to run that trial again") from None
    return record if record.get("status") in ("ok", "failed") else None


Executor = Literal["process", "ray"]


def plan(
    cfg: CampaignConfig,
    out: Path,
    trials: int | None = None,
    resume: bool = False,
    write_trace_files: bool = True,
    write_mcap: bool = True,
    write_rrd: bool = False,
) -> tuple[list[Job], list[dict]]:
    """The jobs still to run and the records already finished (with --resume)."""
    n = cfg.trials if trials is None else trials
    todo, done = [], []
    existing = (out / "trials").is_dir() and any((out / "trials").rglob("metrics.json"))
    if existing and not resume:
        raise ConfigError(
            f"{out} already holds trial results: pass --resume to finish that campaign, or choose another --out"
        )
    for setup in cfg.runs():
        for i in range(n):
            tcfg = cfg.trial_config(setup, i)
            directory = trial_dir(out, setup, i)
            config_json = tcfg.model_dump_json()
            record = read_record(directory) if resume else None
            if record is not None:
                saved = json.loads((directory / "config.json").read_text())
                if saved != json.loads(config_json):
                    raise ConfigError(
                        f"{directory} was run with a different configuration than {cfg.name!r} "
                        "gives now; resume with the same campaign file or use another --out"
                    )
                done.append(record)
                continue
            for stale in directory.glob("*.partial"):
                stale.unlink()
            todo.append(Job(setup, i, config_json, str(directory), write_trace_files, write_mcap, write_rrd))
    return todo, done


def run_jobs(
    jobs: list[Job],
    workers: int,
    executor: Executor = "process",
    address: str | None = None,
    on_result: Callable[[dict], None] | None = None,
) -> list[dict]:
    results = []
    if not jobs:
        return results
    if executor == "ray":
        iterator = _run_ray(jobs, workers, address)
    elif workers <= 1:
        iterator = (run_job(job) for job in jobs)
    else:
        iterator = _run_pool(jobs, workers)
    for record in iterator:
        results.append(record)
        if on_result is not None:
            on_result(record)
    return results


def _record_failure(job: Job, reason: str) -> dict:
    """A trial whose worker died (its own exceptions are caught in run_job): recorded as failed."""
    record = {"setup": job.setup, "trial": job.index, "status": "failed", "reason": reason}
    write_json(Path(job.out_dir) / "metrics.json", record)
    return record


def _run_pool(jobs: list[Job], workers: int) -> Iterable[dict]:
    import multiprocessing as mp

    with ProcessPoolExecutor(max_workers=workers, mp_context=mp.get_context("spawn")) as pool:
        futures = {pool.submit(run_job, job): job for job in jobs}
        for fut in as_completed(futures):
            job = futures[fut]
            try:
                yield fut.result()
            except Exception as exc:  # noqa: BLE001 - the worker process itself died
                yield _record_failure(job, f"worker process failed: {type(exc).__name__}: {exc}")


def _run_ray(jobs: list[Job], workers: int, address: str | None) -> Iterable[dict]:
    try:
        import ray
    except ImportError:
        raise ConfigError("--executor ray needs the optional extra: pip install 'iiwa-wipe[ray]'") from None
    started = not ray.is_initialized()
    if started:
        if address:
            ray.init(address=address, log_to_driver=False)
        else:
            ray.init(num_cpus=workers, include_dashboard=False, log_to_driver=False)
    try:
        remote = ray.remote(num_cpus=1)(run_job)
        pending = {remote.remote(job): job for job in jobs}
        while pending:
            ready, _ = ray.wait(list(pending), num_returns=1)
            for ref in ready:
                job = pending.pop(ref)
                try:
                    yield ray.get(ref)
                except Exception as exc:  # noqa: BLE001 - the task or its worker died
                    yield _record_failure(job, f"ray task failed: {type(exc).__name__}: {exc}")
    finally:
        if started:
            ray.shutdown()


def default_workers() -> int:
    return max(1, len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1))
