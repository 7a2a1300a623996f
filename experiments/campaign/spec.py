"""Campaigns: many seeded trials of several set-ups, in worker processes or on Ray, resumable.

A campaign file (TOML) holds `trials`, `base_seed`, `[defaults]` (any TrialConfig field) and one
`[setups.NAME]` table per set-up (fields merged over the defaults; `base_seed` there gives the set-up
its own seeds). Trial i of a set-up uses seed base_seed + i. An optional `[sweep]` table maps TrialConfig
field paths to lists of values, `"contact.restitution" = [0.2, 0.4]`: every set-up runs at every point
of their cartesian product, as the run `SETUP@path=value,...` (the set-up's own name without a
sweep), with the set-up's seeds, so the points of one set-up share their start states. `[[sweeps]]`
holds several such tables, each its own product (a fault family swept around the nominal set-up, say),
and the runs are their union (a point two sweeps share runs once, whatever the order of its keys);
`[sweep]` counts as one more. The seed is the plan's: a sweep over it is an error. Optional
`[paper.NAME]` tables give the paper's values for the summary; `trial_timeout_s` limits each trial's
CPU time (default: experiments.campaign.worker.default_timeout_s; the CLI's --trial-timeout has the same
bound, by the same validator: check_trial_timeout).

Each trial writes, atomically, `OUT/trials/RUN/INDEX/{config.json, metrics.json, info.json,
trial.mcap}`, RUN the run's name as a safe folder name (sim.io.slug); the run's full name and point
are in summary.json and campaign.json. What counts as a trial's result, and what does not (a signal,
a file that cannot be written, a dead worker), is experiments/campaign/worker.py's; the record and its check,
experiments/records.py's; one campaign at a time per folder, experiments/campaign/lock.py's.
"""

from __future__ import annotations

import itertools
import json
import math
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import Annotated

from pydantic import BaseModel, ConfigDict, Field, TypeAdapter, ValidationError, field_validator, model_validator

from iiwa_wipe.experiments.campaign.draws import Draw, draw
from iiwa_wipe.experiments.configs import (
    MAX_TRIALS,
    ConfigError,
    find_campaign,
    format_validation_error,
    load_mapping,
    resolve_campaign_plugin_paths,
)
from iiwa_wipe.experiments.records import RecordState, check_record
from iiwa_wipe.sim.config import Int, Num, TrialConfig, merge_paths, merge_tables
from iiwa_wipe.sim.io import slug
from iiwa_wipe.sim.record.sinks import check_sinks

# The largest plan: its runs (set-ups x sweep points) and its trials (runs x trials a run), computed from
# the tables before any point is expanded. Derived from a budget of 60 s of planning (the time from the
# command to the first trial) and 1 GiB of the parent's memory, on the reference machine (the 2-core VM
# of docs/performance.md), from bench/plan.py's figures there: a run costs 0.35-0.39 ms and 0.6-0.8 kB
# of planning, a trial 0.03-0.06 ms and 0.03 kB. 100 000 runs take 36-41 s and 111-127 MB; 500 000
# trials add 15-30 s. Time binds, not memory; a stop takes 0.6-0.7 s at 100 000 runs (--stop).
MAX_CAMPAIGN_RUNS = 100_000
MAX_CAMPAIGN_TRIALS = 500_000
PLAN_OWNED = ("seed",)  # fields the plan sets for every trial: a sweep over them would be overridden
# A trial's limit of CPU time: above zero, and at most a week (a limit past it is no limit: a trial
# needs seconds, experiments.campaign.worker.default_timeout_s), finite.
MAX_TRIAL_TIMEOUT_S = 7 * 86400
TrialTimeoutS = Annotated[Num, Field(gt=0, le=MAX_TRIAL_TIMEOUT_S, allow_inf_nan=False)]


def check_trial_timeout(value: float) -> float:
    """A trial timeout from the command line, by the campaign file's own rule; ConfigError says why."""
    try:
        return TypeAdapter(TrialTimeoutS).validate_python(float(value))
    except ValidationError as exc:
        raise ConfigError(f"the trial timeout must be {_bound_text(exc)}, got {value!r}") from None


def _bound_text(exc: ValidationError) -> str:
    msg = exc.errors()[0]["msg"]
    return msg.removeprefix("Input should be ").removeprefix("input should be ")


class PaperValues(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid", allow_inf_nan=False)
    label: str | None = None
    pre_contact_speed: tuple[Num, Num] | None = None  # mean, std (m/s)
    pre_transition_speed: tuple[Num, Num] | None = None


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

    @property
    def folder(self) -> str:
        """The run's folder under OUT/trials: its name as a safe slug (the name itself where it is one)."""
        return slug(self.name)


class OldPlan(ValueError):
    """A campaign.json written before `sinks` replaced `mcap` (a resume rewrites it)."""


def planned_config(config: dict, path: Path) -> CampaignConfig:
    """The campaign a campaign.json's `config` holds. One written before `sinks` replaced `mcap` is an
    OldPlan that says how to rewrite it."""
    if isinstance(config, dict) and "mcap" in config and "sinks" not in config:
        raise OldPlan(
            f"{path} was written before `sinks` replaced `mcap`: resume the campaign once "
            f"(wipe campaign FILE --out {path.parent} --resume) to rewrite it"
        )
    return CampaignConfig.model_validate(config)


class CampaignConfig(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid", allow_inf_nan=False)
    name: str
    description: str = ""
    trials: Int = Field(60, ge=1, le=MAX_TRIALS)
    base_seed: Int = Field(0, ge=0)
    defaults: dict = {}
    setups: dict[str, dict]
    sweep: dict[str, list] = {}
    sweeps: list[dict[str, list]] = []
    paper: dict[str, PaperValues] = {}
    ranking: bool = False  # summary.md also ranks the controllers (experiments/campaigns/compare.toml)
    # what each trial writes besides its records (sim/record/sinks.py SINKS: "mcap", "rrd"); the CLI's
    # --mcap/--no-mcap and --rrd add or remove one
    sinks: list[str] = ["mcap"]
    # each trial's limit of CPU time (the CLI's --trial-timeout overrides it); None: default_timeout_s
    trial_timeout_s: TrialTimeoutS | None = None
    draws: dict[str, Draw] = {}  # per-trial draws (experiments/campaign/draws.py)

    @field_validator("sinks")
    @classmethod
    def _sinks(cls, v: list[str]) -> list[str]:
        return list(check_sinks(v))

    @field_validator("draws")
    @classmethod
    def _draws(cls, v: dict[str, Draw]) -> dict[str, Draw]:
        for path in v:
            if path in PLAN_OWNED or path.split(".")[0] in PLAN_OWNED:
                raise ValueError(f"[draws] {path!r}: the seed is the plan's; draws are made from it")
        return v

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
        _check_sweep(v, "[sweep]")
        return v

    @field_validator("sweeps")
    @classmethod
    def _sweeps(cls, v: list[dict[str, list]]) -> list[dict[str, list]]:
        for i, table in enumerate(v):
            if not table:
                raise ValueError(f"[[sweeps]] number {i + 1} is empty")
            _check_sweep(table, f"[[sweeps]] number {i + 1}")
        return v

    @model_validator(mode="after")
    def _size(self) -> CampaignConfig:
        check_size(self, self.trials)
        swept = {path for table in self.sweep_tables() for path in table}
        both = sorted(swept & set(self.draws))
        if both:
            raise ValueError(f"{', '.join(both)}: a field is either swept or drawn, not both")
        return self

    def n_points(self) -> int:
        """How many sweep points the tables give at most (before duplicates are merged), from their
        sizes alone."""
        return sum(math.prod(len(v) for v in table.values()) for table in self.sweep_tables()) or 1

    def sweep_tables(self) -> list[dict[str, list]]:
        """Every sweep, each its own cartesian product: `[[sweeps]]`, then `[sweep]` (none: no sweep)."""
        return [*self.sweeps, *([self.sweep] if self.sweep else [])]

    def runs(self) -> dict[str, Run]:
        """Every run, by name: each set-up at each point of the sweep's cartesian product."""
        return self._run_table

    @cached_property
    def _run_table(self) -> dict[str, Run]:  # built once: trial_config looks runs up for every trial
        # A point is the same point whatever the order of its keys: keyed by its sorted (path, value)
        # pairs, each value as JSON (so True and 1 stay apart); the first table to give it names it.
        points: dict[tuple, tuple] = {}
        for table in self.sweep_tables() or [{}]:
            for combo in itertools.product(*table.values()):
                point = tuple(zip(table, combo, strict=True))
                points.setdefault(tuple(sorted((p, json.dumps(v)) for p, v in point)), point)
        runs = {}
        for setup in self.setups:
            for point in points.values():
                run = Run(setup, point)
                runs[run.name] = run
        folders: dict[str, str] = {}
        for name, run in runs.items():  # two names, one folder: only a hash collision could do it
            if folders.setdefault(run.folder, name) != name:
                raise ConfigError(f"runs {folders[run.folder]!r} and {name!r} would share the folder {run.folder!r}")
        return runs

    def setup_seed(self, setup: str) -> int:
        return self.setups[setup].get("base_seed", self.base_seed)

    def check_trial(self, directory: Path, run: str, index: int) -> RecordState:
        """Trial `index` of a run's record in `directory`, checked against the trial: its run, index,
        seed and sweep point (experiments/records.py check_record)."""
        spec = self.runs()[run]
        return check_record(directory, run, index, seed=self.setup_seed(spec.setup) + index, point=spec.point)

    def trial_config(self, run: str, index: int, with_draws: bool = True) -> TrialConfig:
        """Trial `index` of a run: the defaults, the set-up's table, the sweep point, the seed and (unless
        `with_draws` is False) the trial's drawn values."""
        spec = self.runs().get(run) or Run(run)
        if spec.setup not in self.setups:
            raise ConfigError(f"campaign {self.name!r} has no set-up {spec.setup!r}; set-ups: {sorted(self.setups)}")
        table = {k: v for k, v in self.setups[spec.setup].items() if k != "base_seed"}
        merged = merge_tables(self.defaults, table)
        merged = merge_paths(merged, spec.point)
        seed = merged["seed"] = self.setup_seed(spec.setup) + index
        drawn = draw(self.draws, seed) if with_draws else ()
        merged = merge_paths(merged, drawn)
        try:
            return TrialConfig.model_validate(merged)
        except ValidationError as err:
            where = f"campaign {self.name!r}, set-up {spec.setup!r}" + (
                f", sweep point {spec.name!r}" if spec.point else ""
            )
            if drawn:
                where += f", trial {index} with the draws {dict(drawn)}"
            raise ConfigError(format_validation_error(err, where)) from None

    def validate_setups(self) -> None:
        for run in self.runs():
            self.trial_config(run, 0)
        for name in self.paper:
            if name not in self.setups:
                raise ConfigError(f"[paper.{name}] names no set-up; set-ups: {sorted(self.setups)}")


def check_size(cfg: CampaignConfig, trials: int) -> None:
    """Refuse a campaign of more runs than MAX_CAMPAIGN_RUNS or trials than MAX_CAMPAIGN_TRIALS, from the
    tables' sizes (nothing expanded)."""
    runs = len(cfg.setups) * cfg.n_points()
    sizes = f"{len(cfg.setups)} set-up(s) x {cfg.n_points():.3g} sweep point(s)"
    if runs > MAX_CAMPAIGN_RUNS:
        raise ValueError(
            f"the campaign plans {runs:.3g} runs ({sizes}), more than the {MAX_CAMPAIGN_RUNS:,} one campaign may "
            "hold (a budget of 60 s of planning; experiments/campaign/spec.py); split it, or sweep fewer values"
        )
    if runs * trials > MAX_CAMPAIGN_TRIALS:
        raise ValueError(
            f"the campaign plans {runs * trials:.3g} trials ({sizes} x {trials} trials), more than the "
            f"{MAX_CAMPAIGN_TRIALS:,} one campaign may hold; split it, or sweep fewer values"
        )


def _check_sweep(table: dict[str, list], where: str) -> None:
    for path, values in table.items():
        if path in PLAN_OWNED or path.split(".")[0] in PLAN_OWNED:
            raise ValueError(
                f"{where} {path!r}: the seed is the plan's (trial i of a set-up has seed base_seed + i); "
                "to run other seeds, set base_seed (in the file, or in a set-up's table) or trials"
            )
        if not values:
            raise ValueError(f"{where} {path!r} needs at least one value")
        if any(isinstance(x, (dict, list)) for x in values):
            raise ValueError(f"{where} {path!r}: each value must be a number, string or boolean")


def with_default(cfg: CampaignConfig, key: str, value) -> CampaignConfig:
    """The campaign with every set-up's top-level trial field `key` set to `value` (a CLI option that wins
    over the file's: --robot, --engine)."""
    data = cfg.model_dump()
    data["defaults"] = {**data["defaults"], key: value}
    data["setups"] = {name: {k: v for k, v in setup.items() if k != key} for name, setup in data["setups"].items()}
    try:
        return CampaignConfig.model_validate(data)
    except ValidationError as err:
        flag = "--" + key.replace("_", "-")
        raise ConfigError(format_validation_error(err, f"campaign {cfg.name!r} with {flag} {value}")) from None


def load_campaign(path: str | Path) -> CampaignConfig:
    """A campaign file (or a packaged campaign's name), validated; its plug-in file paths resolved
    against its own folder."""
    path = find_campaign(path)
    data = resolve_campaign_plugin_paths(load_mapping(path), path.resolve().parent)
    try:
        cfg = CampaignConfig.model_validate(data)
    except ValidationError as err:
        raise ConfigError(format_validation_error(err, str(path))) from None
    cfg.validate_setups()
    return cfg
