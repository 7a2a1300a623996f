"""`wipe campaign`: plan, run (with a progress bar, under the folder's lock) and summarise a campaign;
`_run_campaign` is what the reproductions that are campaigns call (experiments/cli/reproduce.py).

Lazy imports: see experiments/cli/app.py; a command imports what it runs when it runs."""

from __future__ import annotations

import json
from dataclasses import dataclass
from enum import StrEnum
from pathlib import Path
from typing import Annotated

import typer

from iiwa_wipe.experiments.cli.app import (
    ENGINE_HELP,
    ROBOT_HELP,
    EngineName,
    RobotName,
    app,
    check_plugins_apart,
    fail,
)
from iiwa_wipe.experiments.configs import MAX_TRIALS, ConfigError
from iiwa_wipe.sim.io import OutputError


class ExecutorName(StrEnum):
    process = "process"
    ray = "ray"


def _trial_timeout(value: float | None) -> float | None:
    """--trial-timeout through the campaign file's own validator (one bound for both)."""
    from iiwa_wipe.experiments.campaign.spec import check_trial_timeout

    try:
        return None if value is None else check_trial_timeout(value)
    except ConfigError as exc:
        raise typer.BadParameter(str(exc)) from None


@app.command()
def campaign(
    config: Annotated[
        str | None,
        typer.Argument(
            help="A campaign file (TOML), or a packaged campaign's name (table1, compare, ...: see --list)."
        ),
    ] = None,
    out: Annotated[Path | None, typer.Option(help="Output directory (trials/, summary.json, summary.md).")] = None,
    list_: Annotated[
        bool, typer.Option("--list", help="List the packaged campaigns, each with its title, and exit.")
    ] = False,
    workers: Annotated[int | None, typer.Option(min=1, help="Worker processes. \\[default: all cores]")] = None,
    trials: Annotated[
        int | None, typer.Option(min=1, max=MAX_TRIALS, help="Trials per set-up (overrides the file).")
    ] = None,
    resume: Annotated[bool, typer.Option(help="Keep finished trials in OUT and run only the rest.")] = False,
    executor: Annotated[
        ExecutorName, typer.Option(help="process: a local process pool; ray: a Ray cluster (needs the 'ray' extra).")
    ] = ExecutorName.process,
    address: Annotated[str | None, typer.Option(help="Ray cluster address (default: start a local Ray).")] = None,
    mcap: Annotated[
        bool | None,
        typer.Option(
            help="Write each trial's trial.mcap (for `wipe replay`, `wipe report`): adds or removes the "
            '"mcap" sink. \\[default: the file\'s `sinks`, ["mcap"]]'
        ),
    ] = None,
    rrd: Annotated[
        bool, typer.Option(help='Also save each trial\'s Rerun recording, trial.rrd (the "rrd" sink).')
    ] = False,
    robot: Annotated[
        RobotName | None, typer.Option(help=ROBOT_HELP + " Every set-up runs on it (overrides the file).")
    ] = None,
    engine: Annotated[
        EngineName | None, typer.Option(help=ENGINE_HELP + " Every set-up runs on it (overrides the file).")
    ] = None,
    trial_timeout: Annotated[
        float | None,
        typer.Option(
            callback=_trial_timeout,
            help="Limit of each trial's CPU time, s (0 < S <= 604800, the file's trial_timeout_s bound); a "
            "trial past it fails as `timeout after S s of CPU time`. "
            "\\[default: the file's trial_timeout_s, else 60 s + 10 s per simulated second]",
        ),
    ] = None,
) -> None:
    """Run a campaign of seeded trials in parallel; writes per-trial results and the summary. A campaign
    file that names a controller plug-in runs that plug-in's code, as a Makefile runs its recipes (its
    path is relative to the campaign file's folder).

    \f
    Long because its signature is the command's options (Typer reads them from it); the body is 21 lines."""
    from iiwa_wipe.experiments.campaign import load_campaign, with_default

    if list_:
        _list_packaged()
        return
    if config is None or out is None:
        fail("give a campaign (a file or a packaged name, see --list) and --out DIR")
    try:
        cfg = load_campaign(config)
        for key, option in (("robot", robot), ("engine", engine)):
            if option is not None:
                cfg = with_default(cfg, key, option.value)
    except ConfigError as exc:
        fail(str(exc))
    # --mcap/--no-mcap and --rrd add or remove a sink of the file's (plan() drops a repeated one)
    sinks = [s for s in cfg.sinks if s != "mcap" or mcap is not False] + ["mcap"] * bool(mcap) + ["rrd"] * rrd
    options = CampaignOptions(workers=workers, trials=trials, resume=resume, executor=executor.value, address=address,
                              sinks=tuple(sinks), trial_timeout=trial_timeout)  # fmt: skip
    _run_campaign(cfg, out, options)
    typer.echo((out / "summary.md").read_text())
    typer.echo(f"wrote {out / 'summary.json'} and {out / 'summary.md'}")


# A trial's CPU time per simulated second of its longest possible run, measured: `make run`'s Table I
# campaign, 120 trials of at most 7.3 simulated s each, took 36-39 s on this project's 2-core VM (2
# workers), 0.6 s of a worker a trial. Trials that end early (most touch within 1-2 s) cost less.
CPU_S_PER_MAX_SIM_S = 0.082


def _list_packaged() -> None:
    """Each packaged campaign's name, its trials (set-ups x sweep points x trials) and an estimate of its
    time on two cores, then its title."""
    from iiwa_wipe.experiments.campaign import load_campaign
    from iiwa_wipe.experiments.campaign.worker import max_sim_s
    from iiwa_wipe.experiments.configs import packaged_campaigns

    typer.echo(f"{'name':24} {'trials':>7} {'2 cores':>8}  title")
    for name, path in packaged_campaigns().items():
        cfg = load_campaign(path)
        runs = cfg.runs()
        sim_s = sum(max_sim_s(cfg.trial_config(run, 0, with_draws=False)) for run in runs) * cfg.trials
        minutes = sim_s * CPU_S_PER_MAX_SIM_S / 2 / 60
        estimate = f"~{minutes:.0f} min" if minutes >= 1 else "<1 min"
        typer.echo(f"{name:24} {len(runs) * cfg.trials:>7} {estimate:>8}  {cfg.name}")
    typer.echo(
        f"(the time, an estimate: {CPU_S_PER_MAX_SIM_S} s of a core per simulated second of each trial's longest "
        "possible run, Table I's rate on a 2-core VM)"
    )


@dataclass(frozen=True, kw_only=True)
class CampaignOptions:
    """How a campaign runs, beside what it runs (its file) and where (`--out`): the command's options as
    one record. `workers` None: one a core; `trials` None: the file's; `executor` "process" or "ray"
    (`address`: a Ray cluster's); `sinks`: what each trial writes besides its records (sim/record/sinks.py
    SINKS; None: the campaign file's); `trial_timeout` None: each trial's default limit of CPU time."""

    workers: int | None = None
    trials: int | None = None
    resume: bool = False
    executor: str = "process"
    address: str | None = None
    sinks: tuple[str, ...] | None = None
    trial_timeout: float | None = None


def _run_campaign(cfg, out: Path, options: CampaignOptions) -> dict:
    """Plan, run (with a progress bar) and summarise a campaign, holding OUT's lock throughout; returns
    the summary. Exits 2 on bad input before any trial, 128 + N on signal N, 1 when the disk is full or
    trials are left without a result (the machine failed them: --resume runs them)."""
    import os

    from iiwa_wipe.experiments.campaign.lock import campaign_lock
    from iiwa_wipe.sim.io import check_output_dir

    # absolute before any worker starts: nothing a worker does to its working folder moves the outputs
    # (abspath, not resolve: a link in the path above OUT is the user's, and stays as given)
    out = Path(os.path.abspath(out))
    try:
        check_output_dir(out)
        with campaign_lock(out) as note:
            if note:
                typer.echo(f"note: {note}", err=True)
            return _run_locked(cfg, out, options)
    except (ConfigError, OutputError) as exc:
        fail(str(exc))


def _run_locked(cfg, out: Path, options: CampaignOptions) -> dict:
    """The campaign with its output folder locked: plan it (with --resume, keep what verifies), check the
    free space, run the jobs with a progress bar, and write the summary; an interrupt (at any moment, up
    to the summary's last byte), a full disk or a bad config stops it with a partial summary and the
    resume hint.

    Long because each way a campaign can end (planned, finished, interrupted, out of disk, refused) is
    a branch that must leave the folder in a state `--resume` can take up, and they share the plan,
    the progress bar and the tally."""
    import sys

    from tqdm import tqdm

    from iiwa_wipe.experiments.campaign import CampaignInterrupted, DiskFull, default_workers, plan, run_jobs
    from iiwa_wipe.experiments.campaign import write_plan as write_campaign_json
    from iiwa_wipe.experiments.campaign.executors import stop_on_signals
    from iiwa_wipe.experiments.campaign.summary import write_stopped_summary, write_summary
    from iiwa_wipe.sim.io import check_output_dir, write_json

    notes: list[str] = []
    the_plan, bar, ran = None, None, [0]

    def stopped(why: str) -> None:
        """The stopped campaign's summary, from the tally (no record read: bounded time), and the hint."""
        try:
            done = write_stopped_summary(cfg, out, the_plan.trials, the_plan.tally)
        except OSError as exc:
            typer.echo(f"{why}; the partial summary could not be written either ({exc.strerror or exc})", err=True)
            return
        typer.echo(
            f"{why}: {done} of {the_plan.total} trials finished and kept, the ones in flight discarded; "
            f"{out / 'summary.json'} is partial (counts only). To finish: the same command with --resume",
            err=True,
        )

    with stop_on_signals():
        try:
            try:
                the_plan = plan(cfg, out, options.trials, options.resume, sinks=options.sinks,
                                trial_timeout_s=options.trial_timeout, notes=notes)  # fmt: skip
                check_plugins_apart((c, json.loads(p)) for c, p in the_plan.controllers)
                check_output_dir(out, the_plan.needed_bytes)
                write_campaign_json(cfg, out, the_plan.trials, the_plan.plugins)
            except (ConfigError, OutputError) as exc:
                fail(str(exc))
            except OSError as exc:
                fail(f"cannot write to {out}: {exc.strerror or exc}")
            for line in notes:
                typer.echo(f"note: {line}", err=True)
            if the_plan.kept:
                typer.echo(
                    f"resuming: {the_plan.kept} of {the_plan.total} trials already finished, {the_plan.to_run} to run"
                )
            counts = {"stable": sum(t[1] for t in the_plan.tally.values()),
                      "failed": sum(t[2] for t in the_plan.tally.values())}  # fmt: skip
            tqdm.monitor_interval = 0  # no monitor thread: the pool forks its workers from a single-threaded parent
            bar = tqdm(total=the_plan.total, initial=the_plan.kept, desc=cfg.name, unit="trial",
                       dynamic_ncols=True)  # fmt: skip
            bar.set_postfix(counts)

            def progress(record: dict) -> None:
                the_plan.count(record)
                ran[0] += 1
                counts["stable"] += bool(record.get("stable")) and record["status"] == "ok"
                counts["failed"] += record["status"] == "failed"
                bar.set_postfix(counts, refresh=False)
                bar.update()

            def note(text: str) -> None:  # what the watcher sees that is no trial's result, above the bar
                bar.write(f"note: {text}", file=sys.stderr)

            try:
                stats = run_jobs(the_plan.jobs(), options.workers or default_workers(), options.executor,
                                 options.address, on_result=progress, on_note=note)  # fmt: skip
            except ConfigError as exc:
                bar.close()
                fail(str(exc))
            bar.close()
            problems: list[str] = []
            try:
                summary = write_summary(cfg, out, the_plan.trials, problems=problems)
                if stats.trials:  # this run's timings and memory (they vary; results don't); none ran: keep the last
                    write_json(out / "perf.json", stats.report())
                    typer.echo(stats.line(), err=True)
            except OSError as exc:
                fail(f"cannot write the summary in {out}: {exc.strerror or exc}")
        except CampaignInterrupted as stop:  # a second signal meanwhile is only kept (stop_on_signals)
            if bar is not None:
                bar.close()
            if the_plan is None:
                typer.echo(f"{stop} while planning: nothing was run", err=True)
            else:
                stopped(str(stop))
            raise typer.Exit(code=128 + stop.signum) from None
        except DiskFull as exc:
            bar.close()
            left = the_plan.needed_bytes * (1 - ran[0] / max(1, the_plan.to_run))
            typer.echo(
                f"error: no space left in {out} ({exc}); the trials left need about {left / 1e6:.0f} MB", err=True
            )
            stopped("stopped: the disk is full")
            raise typer.Exit(code=1) from None
    for problem in problems[:20]:
        typer.echo(f"note: not counted: {problem}", err=True)
    if len(problems) > 20:
        typer.echo(f"note: and {len(problems) - 20} more records not counted", err=True)
    missing = sum(entry.get("missing", 0) for entry in summary.values())
    if missing:
        typer.echo((out / "summary.md").read_text())
        typer.echo(
            f"error: {missing} trial(s) have no result: the machine failed them (their metrics.json says why, "
            f"`infrastructure: true`); {out / 'summary.json'} is partial. The same command with --resume runs them",
            err=True,
        )
        raise typer.Exit(code=1)
    return summary
