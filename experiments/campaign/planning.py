"""A campaign's plan: the trials it holds, their folders, campaign.json, and what `--resume` keeps (each
kept trial's config and record checked against the plan and its folder; experiments/campaign/spec.py has
the file format). The plan is checked in one pass that keeps a byte a trial, and its jobs are made again
as the workers take them, so that the parent's memory does not grow with the plan."""

from __future__ import annotations

import json
import os
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path

from iiwa_wipe.controllers.plugin import plugin_digest
from iiwa_wipe.controllers.transition import CONTROLLERS
from iiwa_wipe.experiments.campaign.draws import draw
from iiwa_wipe.experiments.campaign.spec import CampaignConfig, check_size
from iiwa_wipe.experiments.campaign.worker import Job, default_timeout_s, job_record, max_sim_s
from iiwa_wipe.experiments.configs import ConfigError
from iiwa_wipe.experiments.trial_folder import check_trial_folder, remove_torn
from iiwa_wipe.sim.config import TrialConfig
from iiwa_wipe.sim.io import check_real_dir, check_regular, read_regular, slug, write_json
from iiwa_wipe.sim.record.sinks import check_sinks
from iiwa_wipe.sim.record.sizes import trial_output_bytes


def trial_dir(out: Path, run: str, index: int) -> Path:
    """A trial's folder: OUT/trials/<the run's name as a slug>/<index, 4 digits>."""
    return Path(out) / "trials" / slug(run) / f"{index:04d}"


def planned_trials(cfg: CampaignConfig, trials: int) -> Iterable[tuple[str, int, Path]]:
    """(run name, index, folder relative to OUT) of every trial the campaign plans, in order."""
    for run in cfg.runs():
        for i in range(trials):
            yield run, i, trial_dir(Path("."), run, i)


# What makes a campaign this campaign: a resume into a folder whose campaign.json differs in any of these
# is refused before anything is written (the name, the description, the paper's values, the ranking, the
# MCAP and timeout settings are not its identity: they change no trial).
IDENTITY_KEYS = ("defaults", "setups", "sweep", "sweeps", "draws", "base_seed")
# The files a campaign writes at the top of its folder (and the lock, experiments/campaign/lock.py).
CAMPAIGN_FILES = ("campaign.json", "summary.json", "summary.md", "perf.json", "ranking.json", "compare.png")


def check_campaign_files(out: Path) -> None:
    """Every file the campaign writes at the top of OUT, and its `.partial`, is a regular file where it is
    there (a link, a FIFO, a folder: UnsafePath, naming it), checked before anything is written."""
    for name in CAMPAIGN_FILES:
        check_regular(out / name)
        check_regular(out / f"{name}.partial")


def identity(cfg: CampaignConfig, trials: int, plugins: dict[str, str | None]) -> dict:
    """The campaign's identity as campaign.json keeps it: its trials a run, the tables that make its
    trials (IDENTITY_KEYS) and the SHA-256 of each plug-in's file."""
    config = json.loads(cfg.model_dump_json())
    return {"trials": trials, **{k: config[k] for k in IDENTITY_KEYS}, "plugins": dict(sorted(plugins.items()))}


def write_plan(cfg: CampaignConfig, out: Path, trials: int, plugins: dict[str, str | None] | None = None) -> None:
    """campaign.json: the campaign's config, its trial count and its runs (name, folder), so that
    `wipe replay` and `wipe report` know every trial it planned, whatever happens later, and its
    identity, which a resume must match."""
    runs = cfg.runs()
    plugins = plugins if plugins is not None else _plugins(cfg)
    write_json(
        out / "campaign.json",
        {
            "name": cfg.name,
            "trials": trials,
            "runs": list(runs),
            "folders": {name: run.folder for name, run in runs.items()},
            "config": json.loads(cfg.model_dump_json()),
            "identity": identity(cfg, trials, plugins),
        },
    )


def _plugins(cfg: CampaignConfig) -> dict[str, str | None]:
    """Each plug-in controller the campaign names, with its file's SHA-256."""
    names = {cfg.trial_config(run, 0, with_draws=False).controller for run in cfg.runs()}
    return {name: _plugin_identity(name) for name in sorted(names) if name not in CONTROLLERS}


def check_same_campaign(out: Path, mine: dict, skip: tuple[str, ...] = ()) -> None:
    """A resume's campaign must be the folder's: refused, naming what differs, if campaign.json's
    identity differs from `mine` in any key (but `skip`), if campaign.json is missing though trials are
    there, or if it cannot be read. Nothing is written before."""
    path = out / "campaign.json"
    try:
        text = read_regular(path)
    except FileNotFoundError:
        if check_real_dir(out / "trials") and any((out / "trials").iterdir()):
            raise ConfigError(
                f"{out} holds trials but no campaign.json: what they belong to is unknown; use another --out"
            ) from None
        return
    except OSError as exc:
        raise ConfigError(f"{path} cannot be read: {exc.strerror or exc}") from None
    try:
        theirs = json.loads(text)["identity"]
        if not isinstance(theirs, dict):
            raise TypeError("not a table")
    except (ValueError, KeyError, TypeError) as exc:
        raise ConfigError(f"{path} holds no campaign identity ({type(exc).__name__}): use another --out") from None
    differ = [key for key in {**theirs, **mine} if key not in skip and theirs.get(key) != mine.get(key)]
    if differ:
        what = "; ".join(_difference(key, theirs.get(key), mine.get(key)) for key in differ)
        raise ConfigError(
            f"--resume into {out}, whose campaign differs from this one ({what}): resume it with its own campaign "
            "file and options, or use another --out"
        )


def _difference(key: str, theirs, mine) -> str:
    if key == "trials":
        return f"it plans {theirs} trials a run, this {mine} (--trials)"
    if key == "plugins":
        changed = sorted(k for k in {**(theirs or {}), **(mine or {})} if (theirs or {}).get(k) != (mine or {}).get(k))
        return "the plug-in file(s) " + ", ".join(repr(k) for k in changed) + " differ (SHA-256) or are not both used"
    if isinstance(theirs, dict) and isinstance(mine, dict):
        keys = sorted(k for k in {**theirs, **mine} if theirs.get(k) != mine.get(k))
        return f"[{key}] differs in " + ", ".join(keys)
    return f"{key}: {json.dumps(theirs)[:80]} there, {json.dumps(mine)[:80]} here"


def _plugin_identity(controller: str) -> str | None:
    """The SHA-256 of a plug-in controller's file (None for a built-in); ConfigError if it has none."""
    if controller in CONTROLLERS:
        return None
    digest = plugin_digest(controller)
    if digest is None:
        raise ConfigError(f"controller plug-in {controller!r}: its file cannot be found or read")
    return digest


def _saved_config(directory: Path) -> dict:
    """The config a finished trial ran with, as a dict; ConfigError naming what is wrong with it."""
    path = directory / "config.json"
    try:
        return TrialConfig.model_validate_json(read_regular(path)).model_dump()
    except FileNotFoundError:
        raise ConfigError(
            f"{path} is missing, though the trial's record is there: restore it, or delete {directory} to run "
            "that trial again"
        ) from None
    except (OSError, ValueError) as exc:
        first = " ".join(str(exc).split())[:200]
        raise ConfigError(
            f"{path} is not a readable trial config ({first}); delete {directory} to run it again"
        ) from None


@dataclass(kw_only=True)
class Plan:
    """A checked plan: how many trials run and how many are kept, without a job or a record a trial in
    memory. `jobs()` makes the jobs again, one at a time, as the workers take them (the parent's memory is
    flat in the plan's size); `count(record)` adds a finished trial to the tally a stopped campaign's
    summary is written from."""

    cfg: CampaignConfig
    out: Path
    trials: int
    resume: bool
    sinks: tuple[str, ...]  # what each trial writes besides its records (sim/record/sinks.py SINKS)
    trial_timeout_s: float | None
    notes: list[str]
    to_run: int = 0
    needed_bytes: float = 0.0  # what the trials to run write, estimated (sim/record/sizes.py trial_output_bytes)
    tally: dict[str, list[int]] = field(default_factory=dict)  # run -> [finished, stable, failed]
    plugins: dict[str, str | None] = field(default_factory=dict)  # each plug-in's SHA-256
    controllers: set[tuple[str, str]] = field(default_factory=set)  # (controller, params as JSON) to run
    todo: bytearray = field(default_factory=bytearray)  # a byte a trial, in plan order: 1 = to run

    @property
    def total(self) -> int:
        return len(self.cfg.runs()) * self.trials

    @property
    def kept(self) -> int:
        return sum(t[0] for t in self.tally.values())

    def count(self, record: dict) -> None:
        t = self.tally.setdefault(record["setup"], [0, 0, 0])
        t[0] += 1
        t[1] += bool(record.get("stable")) and record["status"] == "ok"
        t[2] += record["status"] == "failed"

    def _run(self, run: str):
        """A run's one validated config (its trials differ in the seed and the draws), as JSON, its plug-in's
        hash and its trials' time limit."""
        base = self.cfg.trial_config(run, 0, with_draws=False)
        if base.controller not in CONTROLLERS and base.controller not in self.plugins:
            self.plugins[base.controller] = _plugin_identity(base.controller)
        timeout = self.trial_timeout_s or self.cfg.trial_timeout_s or default_timeout_s(base)
        return base, base.model_dump_json(), self.plugins.get(base.controller), timeout

    def _job(self, run: str, i: int, base: TrialConfig, run_json: str, digest: str | None, timeout: float) -> Job:
        seed = base.seed + i
        return Job(
            setup=run,
            index=i,
            run_json=run_json,
            seed=seed,
            out_dir=str(trial_dir(self.out, run, i)),
            sinks=self.sinks,
            timeout_s=timeout,
            plugin_sha256=digest,
            drawn=draw(self.cfg.draws, seed),
            point=self.cfg.runs()[run].point,
        )

    def check(self) -> None:
        """The first pass: every run's config validated, every trial's folder checked (no link, no
        foreign file), and with --resume every finished trial verified and kept or marked to run again.
        Raises ConfigError (or UnsafePath, naming the path) before anything is written."""
        n = self.trials
        for run in self.cfg.runs():
            base, run_json, digest, timeout = self._run(run)
            per_trial = trial_output_bytes(max_sim_s(base), base.control_rate_hz, base.physics_dt_s, self.sinks)
            expected = base.model_dump() if self.resume else None  # a finished trial's config, seed aside
            run_dir = trial_dir(self.out, run, 0).parent
            run_there = check_real_dir(run_dir.parent) and check_real_dir(run_dir)
            to_run = self.to_run
            for i in range(n):
                job = self._job(run, i, base, run_json, digest, timeout)
                exists = run_there and check_trial_folder(Path(job.out_dir), above=False)
                expected_i = expected
                if job.drawn:  # the drawn config must be a config: checked now, for every trial, before any runs
                    this = self.cfg.trial_config(run, i).model_dump()
                    expected_i = {k: v for k, v in this.items() if k != "seed"}
                if self.resume and exists and self._kept(job, expected_i):
                    self.todo.append(0)
                    continue
                self.todo.append(1)
                self.to_run += 1
                self.needed_bytes += per_trial
            if self.to_run > to_run:  # the run has trials to run: its controller is checked before they do
                self.controllers.add((base.controller, json.dumps(base.controller_params, sort_keys=True)))

    def jobs(self) -> Iterator[Job]:
        """The trials to run, made again one at a time; with --resume, each one's torn files and stale
        record (an infrastructure failure, a damaged or foreign record) removed just before it is handed out."""
        n = self.trials
        for r, run in enumerate(self.cfg.runs()):
            if not any(self.todo[r * n : (r + 1) * n]):
                continue
            context = self._run(run)
            for i in range(n):
                if not self.todo[r * n + i]:
                    continue
                job = self._job(run, i, *context)
                if self.resume:
                    remove_torn(Path(job.out_dir))
                    (Path(job.out_dir) / "metrics.json").unlink(missing_ok=True)
                yield job

    def _kept(self, job: Job, expected: dict) -> bool:
        """Whether a resumed campaign keeps the trial's finished record (counted in the tally)."""
        directory = Path(job.out_dir)
        state = job_record(job)
        if state.record is None or state.record.get("infrastructure") and state.problem is None:
            return False  # never finished, or the machine failed it: run it
        if state.problem is not None:
            if (
                "mcap" in self.sinks
                and state.record.get("status") == "ok"
                and not check_regular(directory / "trial.mcap")
            ):
                raise ConfigError(
                    f"{state.problem}, and its trial.mcap is gone too: the folder was changed by hand; delete "
                    f"{directory} to run that trial again"
                )
            self.notes.append(f"{state.problem}: running that trial again")
            return False
        record = state.record
        # compared as configs, so that a field added since (at its default) is no difference
        if _saved_config(directory) != {**expected, "seed": job.seed}:
            raise ConfigError(
                f"{directory} was run with a different configuration than the campaign gives now; resume with "
                "the same campaign file or use another --out"
            )
        if record.get("plugin_sha256") != job.plugin_sha256:
            raise ConfigError(
                f"the controller plug-in {json.loads(job.run_json)['controller']!r} has changed since {directory} "
                f"ran (SHA-256 {str(record.get('plugin_sha256'))[:12]} then, {str(job.plugin_sha256)[:12]} now): "
                "resume with the plug-in as it was, or use another --out"
            )
        if record.get("mcap") and not check_regular(directory / "trial.mcap"):
            self.notes.append(f"{directory / 'trial.mcap'}, which the trial wrote, is gone: running that trial again")
            return False
        if "timeout_s" in record and record["timeout_s"] < job.timeout_s:
            self.notes.append(
                f"{directory} timed out at {record['timeout_s']:g} s; the limit is {job.timeout_s:g} s now: "
                "running it again"
            )
            return False
        self.count(record)
        return True


def plan(
    cfg: CampaignConfig,
    out: Path,
    trials: int | None = None,
    resume: bool = False,
    *,
    sinks: tuple[str, ...] | None = None,
    trial_timeout_s: float | None = None,
    notes: list[str] | None = None,
) -> Plan:
    """The campaign's checked plan (Plan). A finished trial is kept only if its record verifies
    (experiments/records.py) and names its folder's run, index, seed and point, its config.json is the
    config the campaign gives now, its plug-in file (if any) has the hash it ran with, and the trial.mcap
    it wrote is there; a record that does not verify is named in `notes` and run again (refused where
    its trial.mcap, which a sound trial of an MCAP campaign has, is gone too), a timeout under a shorter
    limit than now is run again, and any other difference is a ConfigError. `sinks` None: the campaign
    file's (`sinks`, default ["mcap"]). A resume into a folder
    whose campaign.json holds another campaign is refused before anything else (check_same_campaign)."""
    n = cfg.trials if trials is None else trials
    try:
        check_size(cfg, n)
    except ValueError as exc:
        raise ConfigError(str(exc)) from None
    out = Path(out)
    check_campaign_files(out)
    check_real_dir(out / "trials")
    if not resume and (out / "trials").is_dir() and any((out / "trials").rglob("metrics.json")):
        raise ConfigError(
            f"{out} already holds trial results: pass --resume to finish that campaign, or choose another --out"
        )
    the_plan = Plan(
        cfg=cfg,
        out=out,
        trials=n,
        resume=resume,
        sinks=check_sinks(cfg.sinks if sinks is None else sinks),
        trial_timeout_s=trial_timeout_s,
        notes=[] if notes is None else notes,
    )
    if resume:  # the tables first (cheap), the plug-ins' hashes once the check has read every run
        check_same_campaign(out, identity(cfg, n, {}), skip=("plugins",))
    the_plan.check()
    if resume:
        check_same_campaign(out, identity(cfg, n, the_plan.plugins))
    return the_plan


def default_workers() -> int:
    return max(1, len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1))
