"""The `wipe` command line."""

from __future__ import annotations

import json
import sys
from enum import StrEnum
from pathlib import Path
from typing import Annotated

import typer
from iiwa_wipe.controllers.transition import CONTROLLERS
from iiwa_wipe.experiments.configs import MAX_TRIALS, ConfigError, load_mapping, resolve_plugin_paths, trial_config
from iiwa_wipe.robots import DEFAULT as ROBOT_DEFAULT
from iiwa_wipe.robots import ROBOTS
from iiwa_wipe.scenes.surfaces import ALIASES, SURFACES
from iiwa_wipe.scenes.tools import TOOLS
from iiwa_wipe.sim.config import TrialConfig
from iiwa_wipe.sim.io import OutputError

app = typer.Typer(
    help="iiwa-wipe: a KUKA LBR iiwa makes contact with, and wipes, metal surfaces without bouncing "
    "(Salehian & Billard's modulated dynamical system, in MuJoCo + Pinocchio).",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)


def _version(value: bool) -> None:
    if value:
        from importlib.metadata import version

        typer.echo(f"iiwa-wipe {version('iiwa-wipe')}")
        raise typer.Exit()


@app.callback()
def main(
    version: Annotated[
        bool, typer.Option("--version", callback=_version, is_eager=True, help="Print the version and exit.")
    ] = False,
) -> None:
    """iiwa-wipe: a KUKA LBR iiwa makes contact with, and wipes, metal surfaces without bouncing."""


def _kind(controller: str) -> str:
    return "DS" if controller in ("modulated", "nominal") else "baseline" if controller in CONTROLLERS else "plug-in"


def _choices(name: str, names) -> type[StrEnum]:
    """A CLI choice from a registry's names (one list of names per kind: robots.ROBOTS, scenes.tools.TOOLS,
    scenes.surfaces.SURFACES, controllers.transition.CONTROLLERS)."""
    return StrEnum(name, {n: n for n in names})


SceneName = _choices("SceneName", [*SURFACES, *ALIASES])  # an alias is accepted, and the config normalises it
ToolName = _choices("ToolName", TOOLS)
ControllerName = _choices("ControllerName", CONTROLLERS)
RobotName = _choices("RobotName", ROBOTS)
DEFAULT_ROBOT, DEFAULT_SCENE, DEFAULT_TOOL = RobotName(ROBOT_DEFAULT), SceneName("plate"), ToolName("metal")


RERUN_OPTION = typer.Option(
    "--rerun", help="Send the trial to Rerun: spawn (a new viewer), connect[=URL] (a running one), or save=FILE.rrd."
)


def _rerun_target(text: str | None):
    if text is None:
        return None
    from iiwa_wipe.sim.record.rerun import RerunTarget

    try:
        return RerunTarget.parse(text)
    except ValueError as exc:
        raise ConfigError(str(exc)) from None


def check_output_file(path: Path) -> None:
    """An output file's path can take the file: not a folder, and its folder can be made and written
    (a probe file, since permission bits do not stop root); OutputError names the problem."""
    from iiwa_wipe.sim.io import check_output_dir

    if path.is_dir():
        raise OutputError(f"{path} is a directory; give the path of the file to write")
    check_output_dir(path.parent if str(path.parent) else Path("."))


def fail(message: str) -> None:
    typer.echo(f"error: {message}", err=True)
    raise typer.Exit(code=2)


def _fmt_mps(value: float | None) -> str:
    return "n/a" if value is None else f"{value * 1000:+.1f} mm/s"


def summary_lines(result) -> list[str]:
    m, cfg, info = result.metrics, result.config, result.info
    verdict = "STABLE" if m["stable"] else ("no contact" if m["time_to_contact"] is None else "NOT stable")
    start = ", ".join(f"{v:.3f}" for v in info["start_tip_m"])
    lines = [
        f"{cfg.scene} surface, {cfg.tool} tool, {cfg.controller} {_kind(cfg.controller)}, seed {cfg.seed}",
        f"  start tip ({start}) m; entered the transition region (rho = {cfg.modulation.rho_m} m) at "
        f"{_fmt_mps(m['pre_transition_normal_velocity'])}",
    ]
    if m["time_to_contact"] is not None:
        lines.append(
            f"  contact at t = {m['time_to_contact']:.3f} s with normal velocity "
            f"{_fmt_mps(m['pre_contact_normal_velocity'])} (delta = {_fmt_mps(cfg.modulation.delta_mps)})"
        )
    lines.append(
        f"  impacts {m['impacts']} by the gap rule (>= {cfg.separation_gap_m * 1e6:g} um for >= "
        f"{cfg.debounce_s * 1000:g} ms; largest separation {m['max_separation_m'] * 1e6:.1f} um) -> {verdict}"
    )
    lines.append(
        f"  strict (every physics-rate onset): {m['impacts_strict']} -> "
        f"{'stable' if m['stable_strict'] else 'not stable'}; sensor (wrist F/T at {cfg.sensor_rate_hz:g} Hz, "
        f"threshold {3 * cfg.sensor_noise_n:g} N): {m['impacts_sensor']} -> "
        f"{'stable' if m['stable_sensor'] else 'not stable'}"
    )
    lines.append(
        f"  peak contact force {m['peak_contact_force']:.1f} N; in contact "
        f"{100 * m['contact_fraction_after_impact']:.1f}% of the time after the first impact"
    )
    if info.get("force_control_switches") is not None:
        lines.append(f"  switches to force control: {info['force_control_switches']}")
    if info["condition_violations"]:
        head = (
            "  Proposition 1's nu = -delta and omega (eq. 10) do not meet Theorem 2's conditions at this entry "
            "(expected when |v_n0| > e |delta|, see docs/modulation.md): "
            if cfg.modulation.omega_rule == "proposition1"
            else "  paper conditions not met at entry: "
        )
        lines.append(head + "; ".join(info["condition_violations"]))
    return lines


ROBOT_HELP = "The arm (robots/): " + ", ".join(ROBOTS) + "."


@app.command()
def run(
    robot: Annotated[
        RobotName | None, typer.Option(help=f"{ROBOT_HELP} \\[default: the config's, {ROBOT_DEFAULT}]")
    ] = None,
    scene: Annotated[
        SceneName | None,
        typer.Option(help="Surface: the metal plate or the convex fender (plane: the plate). \\[default: plate]"),
    ] = None,
    tool: Annotated[
        ToolName | None,
        typer.Option(help="Tool on the flange; *_wrist: on Heck et al.'s compliant wrist. \\[default: metal]"),
    ] = None,
    controller: Annotated[
        str | None,
        typer.Option(
            help="modulated: the paper's modulated DS (Theorem 2 with Proposition 1's omega); "
            "nominal: the same DS without modulation; hysteresis (Carloni et al.), switched (Heck et al.; "
            "use --tool metal_wrist for their compliant wrist), reach (Martino & Broucke): the baselines on "
            "the normal axis, the DS tangentially; or a plug-in, module:Class or path/file.py:Class "
            "(controllers/plugin.py). \\[default: modulated]"
        ),
    ] = None,
    seed: Annotated[
        int | None, typer.Option(min=0, help="Seed of the random start state (same seed, same trial). \\[default: 0]")
    ] = None,
    out: Annotated[
        Path | None,
        typer.Option(help="Directory for config.json, metrics.json, info.json and (unless --no-mcap) trial.mcap."),
    ] = None,
    config: Annotated[
        Path | None,
        typer.Option(help="TOML or JSON file with further trial settings (see sim/config.py); the options above win."),
    ] = None,
    rerun: Annotated[str | None, RERUN_OPTION] = None,
    mcap: Annotated[bool, typer.Option(help="With --out: also write trial.mcap.")] = True,
    viewer: Annotated[
        bool, typer.Option(help="Watch the trial in MuJoCo's viewer, in real time (needs a display).")
    ] = False,
    speed: Annotated[
        float, typer.Option(min=0.01, max=100.0, help="With --viewer: times real time (0.1: ten times slower).")
    ] = 1.0,
) -> None:
    """Run one trial: the arm approaches the surface, makes contact and presses; prints a summary."""
    try:
        target = _rerun_target(rerun)
        base = resolve_plugin_paths(load_mapping(config), config.resolve().parent) if config else {}
        given = {"robot": robot, "scene": scene, "tool": tool, "controller": controller, "seed": seed}
        base.update({key: getattr(value, "value", value) for key, value in given.items() if value is not None})
        cfg = trial_config(base, str(config) if config else "command-line options")
        check_plugins([(cfg.controller, cfg.controller_params)])
        if out is not None:
            from iiwa_wipe.experiments.worker import max_sim_s
            from iiwa_wipe.sim.io import check_output_dir, trial_output_bytes

            check_output_dir(
                out, trial_output_bytes(max_sim_s(cfg), cfg.control_rate_hz, cfg.physics_dt_s, mcap, False)
            )
    except (ConfigError, ValueError) as exc:
        fail(str(exc))
    import contextlib
    import io

    from iiwa_wipe.sim.io import write_atomic, write_json
    from iiwa_wipe.sim.loop import run_trial

    printed = io.StringIO()  # a plug-in's print output: the trial's log, not the summary's stdout
    try:
        with contextlib.redirect_stdout(printed):
            if viewer:
                from iiwa_wipe.sim.viewer import ViewerUnavailable, view_trial

                try:
                    result = view_trial(cfg, speed)
                except ViewerUnavailable as exc:
                    fail(str(exc))
            else:
                result = run_trial(cfg)
    except ValueError as exc:
        fail(str(exc))
    finally:
        if printed.getvalue() and out is not None:
            write_atomic(out / "trial.log", printed.getvalue().encode())
        elif printed.getvalue():
            typer.echo(printed.getvalue(), err=True, nl=False)
    for line in summary_lines(result):
        typer.echo(line)
    from iiwa_wipe.sim.loop import scene_for
    from iiwa_wipe.sim.sinks import McapSink, RerunSink, write_all

    if out is not None:  # the results first: a viewer that fails must not lose them
        write_json(out / "config.json", json.loads(cfg.model_dump_json()))
        write_json(out / "metrics.json", result.metrics)
        write_json(out / "info.json", result.info)
        if mcap:
            write_all([McapSink(out / "trial.mcap")], result, scene_for(cfg))
        typer.echo(f"  wrote {out / 'metrics.json'}" + (f" and {out / 'trial.mcap'}" if mcap else ""))
    if rerun is not None:
        from iiwa_wipe.sim.record.rerun import RerunUnavailable

        try:
            write_all(
                [RerunSink(target, f"{cfg.scene}-{cfg.tool}-{cfg.controller}-{cfg.seed}")], result, scene_for(cfg)
            )
        except RerunUnavailable as exc:
            typer.echo(f"warning: {exc}", err=True)
            raise typer.Exit(code=1) from None


class ExecutorName(StrEnum):
    process = "process"
    ray = "ray"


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
            help="Write each trial's trial.mcap (for `wipe replay`, `wipe report`). "
            "\\[default: the file's `mcap`, true]"
        ),
    ] = None,
    rrd: Annotated[bool, typer.Option(help="Also save each trial's Rerun recording, trial.rrd.")] = False,
    robot: Annotated[
        RobotName | None, typer.Option(help=ROBOT_HELP + " Every set-up runs on it (overrides the file).")
    ] = None,
    trial_timeout: Annotated[
        float | None,
        typer.Option(
            min=0.001,
            help="Wall-clock limit of each trial, s; a trial past it fails as `timeout after S s`. "
            "\\[default: the file's trial_timeout_s, else 60 s + 10 s per simulated second]",
        ),
    ] = None,
) -> None:
    """Run a campaign of seeded trials in parallel; writes per-trial results and the summary. A campaign
    file that names a controller plug-in runs that plug-in's code, as a Makefile runs its recipes (its
    path is relative to the campaign file's folder)."""
    from iiwa_wipe.experiments.campaign import load_campaign, with_robot

    if list_:
        from iiwa_wipe.experiments.configs import packaged_campaigns

        for name, path in packaged_campaigns().items():
            title = load_mapping(path).get("name", "")
            typer.echo(f"{name:28} {title}")
        return
    if config is None or out is None:
        fail("give a campaign (a file or a packaged name, see --list) and --out DIR")
    try:
        cfg = load_campaign(config)
        if robot is not None:
            cfg = with_robot(cfg, robot.value)
    except ConfigError as exc:
        fail(str(exc))
    mcap = cfg.mcap if mcap is None else mcap
    _run_campaign(cfg, out, workers, trials, resume, executor.value, address, mcap, rrd, trial_timeout)
    typer.echo((out / "summary.md").read_text())
    typer.echo(f"wrote {out / 'summary.json'} and {out / 'summary.md'}")


def check_plugins(controllers) -> None:
    """Import every plug-in controller named, (name, params) pairs (this runs its code, as running the
    trials will), and check its constructor takes the params, so that a missing module, class, argument
    or an import error is one line before the first trial; ConfigError names it."""
    from iiwa_wipe.controllers.plugin import check_controller

    for name, params in sorted({(c, json.dumps(p, sort_keys=True)) for c, p in controllers if c not in CONTROLLERS}):
        try:
            check_controller(name, json.loads(params))
        except ValueError as exc:
            raise ConfigError(str(exc)) from None


def _run_campaign(
    cfg,
    out: Path,
    workers: int | None,
    trials: int | None,
    resume: bool,
    executor: str = "process",
    address: str | None = None,
    mcap: bool = True,
    rrd: bool = False,
    trial_timeout: float | None = None,
) -> dict:
    """Plan, run (with a progress bar) and summarise a campaign, holding OUT's lock throughout; returns
    the summary. Exits 2 on bad input before any trial, 128 + N on signal N, 1 when the disk is full or
    trials are left without a result (the machine failed them: --resume runs them)."""
    from iiwa_wipe.experiments.lock import campaign_lock
    from iiwa_wipe.sim.io import OutputError, check_output_dir

    try:
        check_output_dir(out)
        with campaign_lock(out) as note:
            if note:
                typer.echo(f"note: {note}", err=True)
            return _run_locked(cfg, out, workers, trials, resume, executor, address, mcap, rrd, trial_timeout)
    except (ConfigError, OutputError) as exc:
        fail(str(exc))


def _run_locked(cfg, out, workers, trials, resume, executor, address, mcap, rrd, trial_timeout) -> dict:
    import json as _json

    from iiwa_wipe.experiments.campaign import (
        CampaignInterrupted,
        DiskFull,
        default_workers,
        plan,
        run_jobs,
        write_plan,
    )
    from iiwa_wipe.experiments.summary import write_summary
    from iiwa_wipe.experiments.worker import max_sim_s
    from iiwa_wipe.sim.io import OutputError, check_output_dir, trial_output_bytes, write_json
    from tqdm import tqdm

    n_trials = trials or cfg.trials
    notes: list[str] = []
    try:
        todo, done = plan(cfg, out, trials, resume, write_mcap=mcap, write_rrd=rrd, trial_timeout_s=trial_timeout,
                          notes=notes)  # fmt: skip
        runs = [_json.loads(run_json) for run_json in {job.run_json for job in todo}]  # a config a run, not a job
        check_plugins((c["controller"], c.get("controller_params", {})) for c in runs)

        def needed(jobs) -> float:
            sizes: dict[str, float] = {}  # a run's trials share their config: one estimate a run
            for job in jobs:
                if job.setup not in sizes:
                    c = TrialConfig.model_validate_json(job.run_json)
                    sizes[job.setup] = trial_output_bytes(max_sim_s(c), c.control_rate_hz, c.physics_dt_s, mcap, rrd)
                yield sizes[job.setup]

        check_output_dir(out, sum(needed(todo)))
        write_plan(cfg, out, n_trials)
    except (ConfigError, OutputError) as exc:
        fail(str(exc))
    except OSError as exc:
        fail(f"cannot write to {out}: {exc.strerror or exc}")
    for line in notes:
        typer.echo(f"note: {line}", err=True)
    n_total = len(todo) + len(done)
    n_workers = workers or default_workers()
    counts = {"stable": sum(bool(r.get("stable")) for r in done), "failed": sum(r["status"] == "failed" for r in done)}
    if done:
        typer.echo(f"resuming: {len(done)} of {n_total} trials already finished, {len(todo)} to run")
    tqdm.monitor_interval = 0  # no monitor thread: the pool forks its workers from a single-threaded parent
    bar = tqdm(total=n_total, initial=len(done), desc=cfg.name[:40], unit="trial", dynamic_ncols=True)
    bar.set_postfix(counts)
    finished: set[tuple[str, int]] = set()

    def progress(record: dict) -> None:
        finished.add((record["setup"], record["trial"]))
        counts["stable"] += bool(record.get("stable"))
        counts["failed"] += record["status"] == "failed"
        bar.set_postfix(counts)
        bar.update()

    def partial_summary(why: str) -> None:
        try:
            write_summary(cfg, out, n_trials, partial=True)
        except OSError as exc:
            typer.echo(f"{why}; the partial summary could not be written either ({exc.strerror or exc})", err=True)
            return
        done_now = sum(1 for _ in (out / "trials").glob("*/*/metrics.json"))
        typer.echo(
            f"{why}: {done_now} of {n_total} trials finished and kept, the ones in flight discarded; "
            f"{out / 'summary.json'} is partial. To finish: the same command with --resume",
            err=True,
        )

    try:
        stats = run_jobs(todo, n_workers, executor, address, on_result=progress)
    except ConfigError as exc:
        bar.close()
        fail(str(exc))
    except CampaignInterrupted as stop:
        bar.close()
        partial_summary(str(stop))
        raise typer.Exit(code=128 + stop.signum) from None
    except DiskFull as exc:
        bar.close()
        left = sum(needed(job for job in todo if (job.setup, job.index) not in finished))
        typer.echo(f"error: no space left in {out} ({exc}); the trials left need about {left / 1e6:.0f} MB", err=True)
        partial_summary("stopped: the disk is full")
        raise typer.Exit(code=1) from None
    bar.close()
    try:
        summary = write_summary(cfg, out, n_trials)
        if stats.trials:  # this run's timings and memory (they vary; results don't); none ran: keep the last
            write_json(out / "perf.json", stats.report())
            typer.echo(stats.line(), err=True)
    except OSError as exc:
        fail(f"cannot write the summary in {out}: {exc.strerror or exc}")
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


@app.command()
def report(
    directory: Annotated[Path, typer.Argument(help="A campaign's output directory.")],
    out: Annotated[
        Path | None, typer.Option(help="Where to write the figures. \\[default: the campaign's directory]")
    ] = None,
) -> None:
    """PNG plots of a campaign: normal velocity against time and Gamma, speed histograms, wipe force."""
    from iiwa_wipe.experiments.report import write_report
    from iiwa_wipe.sim.io import check_output_dir

    warnings: list[str] = []
    try:
        if out is not None:
            check_output_dir(out)
        paths = write_report(directory, warnings, out=out, progress=True)
    except (ConfigError, OutputError) as exc:
        fail(str(exc))
    for w in warnings:
        typer.echo(f"warning: {w}", err=True)
    for p in paths:
        typer.echo(f"wrote {p}")


@app.command()
def replay(
    path: Annotated[Path, typer.Argument(help="A trial.mcap file, or a campaign directory.")],
    rerun: Annotated[str | None, RERUN_OPTION] = None,
) -> None:
    """Recompute a trial's metrics (or a campaign's summary) from MCAP files alone; replay into Rerun."""
    from iiwa_wipe.experiments.replay import replay_campaign
    from iiwa_wipe.sim.replay import replay_file

    try:
        target = _rerun_target(rerun)
    except ConfigError as exc:
        fail(str(exc))
    if path.is_dir():
        try:
            summary, problems = replay_campaign(path, progress=True)
        except ValueError as exc:
            fail(str(exc))
        typer.echo(json.dumps(summary, indent=2))
        stored = path / "summary.json"
        if not stored.is_file():
            problems.append(f"{stored} is missing: nothing to compare the recomputed summary with")
        else:
            try:
                same = json.loads(stored.read_text()) == json.loads(json.dumps(summary))
            except ValueError as exc:
                same = False
                problems.append(f"{stored} is not valid JSON ({exc})")
            if same:
                typer.echo(f"matches {stored}", err=True)
            else:
                problems.append(f"the recomputed summary DIFFERS FROM {stored}")
        for p in problems:
            typer.echo(f"error: {p}", err=True)
        raise typer.Exit(code=1 if problems else 0)
    if not path.is_file():
        fail(f"no such file or directory: {path}")
    try:
        metrics, damage = replay_file(path)
    except ValueError as exc:
        fail(str(exc))
    typer.echo(json.dumps(metrics, indent=2))
    if target is not None and damage is None:
        from iiwa_wipe.sim.loop import scene_for
        from iiwa_wipe.sim.record.mcap_read import read_trial_mcap
        from iiwa_wipe.sim.record.rerun import RerunUnavailable, record
        from iiwa_wipe.sim.replay import control_record

        trial = read_trial_mcap(path)
        if trial.control is None:
            fail(f"{path}: no /control/ticks messages, so there is nothing to draw the controller's signals from")
        try:
            record(target, path.stem, trial.config, scene_for(trial.config), trial.physics, control_record(trial))
        except RerunUnavailable as exc:
            typer.echo(f"warning: {exc}", err=True)
            raise typer.Exit(code=1) from None
    if damage is not None:
        typer.echo(f"error: {damage}", err=True)
        raise typer.Exit(code=1)


scene_app = typer.Typer(help="Composed scenes.", no_args_is_help=True)
app.add_typer(scene_app, name="scene")


@scene_app.command("export")
def scene_export_cmd(
    out: Annotated[Path, typer.Option(help="Output directory: scene.xml and the mesh files it names.")],
    robot: Annotated[RobotName, typer.Option(help=ROBOT_HELP)] = DEFAULT_ROBOT,
    scene: Annotated[SceneName, typer.Option(help="The surface.")] = DEFAULT_SCENE,
    tool: Annotated[ToolName, typer.Option(help="The tool on the flange.")] = DEFAULT_TOOL,
) -> None:
    """Write the composed scene (arm, tool, surface, contact pairs, sensors, the `home` keyframe that holds
    the arm) as OUT/scene.xml, self-contained with its meshes beside it, which MuJoCo's `simulate` and
    `mujoco.MjModel.from_xml_path` open."""
    from iiwa_wipe.sim.io import OutputError, check_output_dir, export_scene
    from iiwa_wipe.sim.loop import scene_for

    cfg = trial_config({"robot": robot.value, "scene": scene.value, "tool": tool.value}, "command-line options")
    try:
        if out.suffix == ".xml" and not out.is_dir():
            raise OutputError(f"--out {out} names a file: --out is the folder scene.xml is written into")
        check_output_dir(out)
        written = export_scene(scene_for(cfg), out / "scene.xml")
    except OutputError as exc:
        fail(str(exc))
    except OSError as exc:
        fail(f"cannot write {out}: {exc.strerror or exc}")
    for path in written:
        typer.echo(f"wrote {path}")
    if len(written) == 1:
        typer.echo("  (no mesh files: the arm, the tool and the surface are MuJoCo primitives)")


reproduce_app = typer.Typer(help="Reproduce the papers' own results.", no_args_is_help=True)
app.add_typer(reproduce_app, name="reproduce")


@reproduce_app.command("fig4")
def reproduce_fig4_cmd(
    out: Annotated[Path, typer.Option(help="Output directory for fig4.json and fig4.png.")],
    trials: Annotated[int, typer.Option(min=1, help="Trials per set.")] = 200,
    seed: Annotated[int, typer.Option(min=0, help="Seed of the start states.")] = 0,
    workers: Annotated[int | None, typer.Option(min=1, help="Worker processes. \\[default: all cores]")] = None,
    sweep: Annotated[
        int,
        typer.Option(
            min=0, help="Also sweep rho, sigma, omega with this many trials each (sweep.json, sweep.md); 0: no sweep."
        ),
    ] = 0,
) -> None:
    """Salehian & Billard's 2-D study (Fig. 4): circle, ellipse and oval, 200 trials each, plus the
    elastic modulation on the ellipse."""
    from iiwa_wipe.experiments.campaign import default_workers
    from iiwa_wipe.experiments.papers.salehian.fig4 import (
        PAPER_LOWEST_MPS,
        reproduce_fig4,
        sensitivity,
        sensitivity_markdown,
    )
    from iiwa_wipe.sim.io import write_atomic, write_json

    n_workers = workers or default_workers()
    summary = reproduce_fig4(out, trials, seed, n_workers)
    if sweep:
        rows = sensitivity(sweep, seed, n_workers)
        write_json(out / "sweep.json", rows)
        write_atomic(out / "sweep.md", sensitivity_markdown(rows).encode())
        typer.echo(sensitivity_markdown(rows))
    typer.echo(f"{'set':16} {'stable':>8} {'min v_n':>9} {'mean v_n':>9} {'max v_n':>9}  (m/s at contact)")
    for name, r in summary.items():
        typer.echo(
            f"{name:16} {r['stable']:>4}/{r['n']:<3} {r['min_contact_normal_velocity']:9.3f} "
            f"{r['mean_contact_normal_velocity']:9.3f} {r['max_contact_normal_velocity']:9.3f}"
        )
    lowest = min(r["min_contact_normal_velocity"] for k, r in summary.items() if r["law"] == "inelastic")
    typer.echo(f"lowest normal velocity at contact (inelastic sets): {lowest:.3f} m/s; paper: {PAPER_LOWEST_MPS}")
    for name, r in summary.items():
        typer.echo(
            f"{name:16} |v_n|/|v| at contact {r['mean_normal_share_at_contact']:.2f} (nominal DS "
            f"{r['nominal_mean_normal_share_at_contact']:.2f}); more tangential than nominal in "
            f"{r['more_tangential_than_nominal']}/{r['n']}"
        )
    typer.echo(f"wrote {out / 'fig4.json'} and {out / 'fig4.png'}")


@reproduce_app.command("heck")
def reproduce_heck_cmd(
    out: Annotated[Path, typer.Option(help="Output directory for heck.json and the figures.")],
) -> None:
    """Heck et al.: Theorem 1's Lambda (closed form and integrated), the wrist bound b_t, Figs. 3, 4, 6."""
    from iiwa_wipe.experiments.papers.heck.reproduce import reproduce_heck

    numbers = reproduce_heck(out)
    typer.echo(json.dumps(numbers, indent=2))
    typer.echo(f"wrote {out / 'heck.json'} and heck_fig3.png, heck_fig4.png, heck_fig6.png")


@reproduce_app.command("carloni")
def reproduce_carloni_cmd(
    out: Annotated[Path, typer.Option(help="Output directory for carloni.json and the figures.")],
    seed: Annotated[int, typer.Option(min=0, help="Seed of the measurement noise (Fig. 9).")] = 0,
) -> None:
    """Carloni et al.: the design procedure against the worked example, Table I, Figs. 7 and 9."""
    from iiwa_wipe.experiments.papers.carloni.reproduce import reproduce_carloni

    result = reproduce_carloni(out, seed)
    typer.echo(f"{'k_c':>6} {'k_f':>6} {'x1d mm':>9} {'x2* mm/s':>9} {'H_cl mm':>9} {'disc mm':>9}")
    for r in result["rows"]:
        typer.echo(
            f"{r['k_c']:6g} {r['k_f']:6g} {r['x1d_mm']:9.4f} {r['x2star_mmps']:9.4f} "
            f"{r['hcl_farthest_mm']:9.3f} {r['disc_farthest_mm']:9.3f}"
        )
    typer.echo(json.dumps(result["example"], indent=2))
    for r in result["noise"]:
        typer.echo(
            f"sigma {r['sigma_n']:5} N, noise held {r['noise_period_s'] * 1000:g} ms: bounces in "
            f"{r['trials_with_bounce']}/{r['trials']} trials, {r['switches_mean']:.1f} switches on average"
        )
    typer.echo(
        f"wrote {out / 'carloni.json'}, carloni_example.json, carloni_noise.json, carloni_fig7.png, carloni_fig9.png"
    )


@reproduce_app.command("arm-design")
def reproduce_arm_design_cmd(
    out: Annotated[Path, typer.Option(help="Output directory for arm_design.json and arm_design.md.")],
) -> None:
    """The baselines designed for this arm: the iiwa's normal axis measured at the start pose, Carloni's
    Section V with its x_2^* and basin, Heck's b_f from Theorem 1 (docs/baselines.md)."""
    from iiwa_wipe.experiments.arm_design import markdown, write_arm_design

    typer.echo(markdown(write_arm_design(out)))
    typer.echo(f"wrote {out / 'arm_design.json'} and {out / 'arm_design.md'}")


@reproduce_app.command("martino")
def reproduce_martino_cmd(
    out: Annotated[Path, typer.Option(help="Output directory for martino.json and martino_fig8.png.")],
    two_mass: Annotated[bool, typer.Option(help="Also run the full two-mass plant (about 80 s).")] = True,
) -> None:
    """Martino and Broucke: Section V's example, Theorem 4.1 over the k_e and rho^_e ranges, Fig. 8."""
    from iiwa_wipe.experiments.papers.martino.reproduce import reproduce_martino

    r = reproduce_martino(out, two_mass=two_mass)
    g = r["ranges"]
    typer.echo(
        f"k_e = k_emax, rho^_e = 10.06 m: impact {r['impact_velocity_mmps']:.3f} mm/s (mu_sw "
        f"{r['mu_sw_mmps']} mm/s), {r['switches']} switch, final force {r['final_force_N']:.2f} N"
    )
    typer.echo(
        f"{g['runs']} runs over the ranges: switches {g['switches_min']}-{g['switches_max']}, impact "
        f"{g['impact_velocity_mmps_min']:.3f}-{g['impact_velocity_mmps_max']:.3f} mm/s, final force "
        f"{g['final_force_N_min']:.2f} to {g['final_force_N_max']:.2f} N"
    )
    if "two_mass" in r:
        t = r["two_mass"]
        typer.echo(
            f"two-mass plant: {t['switches']} switches (first at {t['first_switch_s']:.2f} s), impact "
            f"{t['impact_velocity_mmps']:.3f} mm/s, final force {t['final_force_N']:.2f} N"
        )
    typer.echo(f"wrote {out / 'martino.json'} and {out / 'martino_fig8.png'}")


@reproduce_app.command("sensitivity")
def reproduce_sensitivity_cmd(
    out: Annotated[Path, typer.Option(help="Output directory: the campaign, sensitivity.json and sensitivity.png.")],
    trials: Annotated[
        int | None, typer.Option(min=1, max=MAX_TRIALS, help="Trials per set-up and point. \\[default: 60, the file's]")
    ] = None,
    workers: Annotated[int | None, typer.Option(min=1, help="Worker processes. \\[default: all cores]")] = None,
    resume: Annotated[bool, typer.Option(help="Keep the finished trials in OUT and run only the rest.")] = False,
) -> None:
    """How Table I depends on the contact: restitution 0.2-0.8 x time constant x0.5/x1/x2, both set-ups,
    the modulated DS, the nominal DS and reach (experiments/sensitivity.toml)."""
    from iiwa_wipe.experiments.campaign import load_campaign
    from iiwa_wipe.experiments.sensitivity import CAMPAIGN, sensitivity_figure, sensitivity_markdown, sensitivity_rows
    from iiwa_wipe.sim.io import write_atomic, write_json

    cfg = load_campaign(CAMPAIGN)
    summary = _run_campaign(cfg, out, workers, trials, resume, mcap=False)
    rows = sensitivity_rows(cfg, summary)
    write_json(out / "sensitivity.json", rows)
    sensitivity_figure(rows, out / "sensitivity.png")
    text = sensitivity_markdown(rows)
    write_atomic(out / "sensitivity.md", text.encode())
    typer.echo(text)
    typer.echo(f"wrote {out / 'sensitivity.json'}, sensitivity.md and sensitivity.png")


@reproduce_app.command("cell")
def reproduce_cell_cmd(
    out: Annotated[Path, typer.Option(help="Output directory: a campaign folder each, cell.json, cell.md, cell.png.")],
    trials: Annotated[
        int | None, typer.Option(min=1, max=MAX_TRIALS, help="Trials per set-up and row. \\[default: 60, the files']")
    ] = None,
    workers: Annotated[int | None, typer.Option(min=1, help="Worker processes. \\[default: all cores]")] = None,
    resume: Annotated[bool, typer.Option(help="Keep the finished trials in OUT and run only the rest.")] = False,
) -> None:
    """Table I beside the paper's, one modelling choice at a time up to the real cell (docs/cell.md): the
    integrator, the DS's state, the dissipation, the servo, eta_bar covering the tracking error, the
    cell's faults, the whole cell (experiments/cell.py)."""
    from iiwa_wipe.experiments.campaign import load_campaign
    from iiwa_wipe.experiments.cell import (
        CELL,
        CELL_FAULTS,
        COMPARE,
        cell_figure,
        cell_markdown,
        cell_rows,
        etabar_campaign,
        tip_leads,
        tracking_eta_bar,
    )
    from iiwa_wipe.sim.io import write_atomic, write_json

    folders = {"compare": out / "compare", "cell_faults": out / "cell_faults", "cell": out / "cell"}
    compare = load_campaign(COMPARE)
    _run_campaign(compare, folders["compare"], workers, trials, resume, mcap=False)
    n = trials or compare.trials
    leads = tip_leads(folders["compare"], compare, [r for r in compare.runs() if r.startswith("exact-")], n)
    eta_bar = tracking_eta_bar(leads)
    folders["etabar"] = out / "etabar"
    _run_campaign(etabar_campaign(eta_bar), folders["etabar"], workers, trials, resume, mcap=False)
    for key, path in (("cell_faults", CELL_FAULTS), ("cell", CELL)):
        _run_campaign(load_campaign(path), folders[key], workers, trials, resume, mcap=False)
    rows = cell_rows(folders)
    write_json(out / "cell.json", {"eta_bar_m": eta_bar, "rows": rows})
    text = cell_markdown(rows, eta_bar)
    write_atomic(out / "cell.md", text.encode())
    cell_figure(rows, out / "cell.png")
    typer.echo(text)
    typer.echo(
        f"eta_bar covering the tracking error: {eta_bar * 1000:g} mm (the largest lead, {max(leads) * 1000:.2f} mm)"
    )
    typer.echo(f"wrote {out / 'cell.json'}, cell.md and cell.png")


class GravityName(StrEnum):
    on = "on"
    off = "off"


def _speeds(text: str) -> list[float]:
    try:
        speeds = [float(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise ConfigError(f"--speeds must be comma-separated numbers (m/s), got {text!r}") from None
    bad = [v for v in speeds if not 0 < v <= 5.0]
    if not speeds or bad:
        raise ConfigError(f"--speeds must be in (0, 5] m/s, got {text!r}")
    return speeds


DROP_SPEEDS = "0.005,0.01,0.03,0.1,0.3,1"
DROP_PAIRS = len(TOOLS) * len(SURFACES)  # tools x surfaces (experiments/droptest.py drop_rows)


@app.command()
def droptest(
    speeds: Annotated[
        str, typer.Option(help="Impact speeds, m/s, comma-separated; each drop starts at the surface at that speed.")
    ] = DROP_SPEEDS,
    gravity: Annotated[
        GravityName,
        typer.Option(help="off: the contact model alone (what the calibration targets); on: with the tool's weight."),
    ] = GravityName.on,
    out: Annotated[
        Path | None,
        typer.Option(help="Output directory for droptest.json (the rows) and droptest.png (e against speed)."),
    ] = None,
    arm: Annotated[
        bool,
        typer.Option(
            help="Carry the tool with the servoed arm instead (sim/arm_drop.py), once per compliance model: "
            "material, +sheet, +joints, +both; speeds default to 0.002,0.005,0.01,0.03,0.1,0.3."
        ),
    ] = False,
) -> None:
    """Coefficient of restitution of every tool on every surface (the tool alone, tip first; --arm: the
    tool's effective restitution on the servoed arm)."""
    from iiwa_wipe.experiments.droptest import arm_plot, arm_rows, drop_plot, drop_rows
    from iiwa_wipe.sim.io import write_json

    if arm and speeds == DROP_SPEEDS:
        from iiwa_wipe.sim.arm_drop import SPEEDS_MPS

        speeds = ",".join(f"{v:g}" for v in SPEEDS_MPS)
    from iiwa_wipe.sim.io import check_output_dir

    try:
        values = _speeds(speeds)
        if out is not None:  # before the drops, not after them
            check_output_dir(out)
    except (ConfigError, OutputError) as exc:
        fail(str(exc))
    stem = "droptest_arm" if arm else "droptest"
    json_path, plot = (None, None) if out is None else (out / f"{stem}.json", out / f"{stem}.png")
    if arm:
        from iiwa_wipe.scenes.tools import TOOLS
        from iiwa_wipe.sim.arm_drop import MODELS
        from iiwa_wipe.sim.config import DEFAULT_AIM
        from tqdm import tqdm

        with tqdm(total=len(TOOLS) * len(DEFAULT_AIM) * len(MODELS) * len(values), desc="arm drops", unit="drop",
                  file=sys.stderr) as bar:  # fmt: skip
            rows = arm_rows(values, bar.update)
        head = f"{'tool':14} {'surface':8} {'model':9} {'v_in m/s':>9} {'v_out m/s':>10} {'e':>6}"
        typer.echo(head + f" {'contact ms':>10} {'peak N':>8}")
        for r in rows:
            contact = "stays" if r["contact_ms"] is None else f"{r['contact_ms']:.2f}"
            typer.echo(
                f"{r['tool']:14} {r['surface']:8} {r['model']:9} {r['speed_in_mps']:9.4f} {r['speed_out_mps']:10.4f} "
                f"{r['restitution']:6.3f} {contact:>10} {r['peak_force_n']:8.1f}"
            )
        if json_path is not None:
            write_json(json_path, rows)
            typer.echo(f"wrote {json_path}")
        if plot is not None:
            arm_plot(rows, plot)
            typer.echo(f"wrote {plot}")
        return
    from tqdm import tqdm

    with tqdm(total=len(values) * DROP_PAIRS, desc="drops", unit="drop", file=sys.stderr) as bar:
        rows = drop_rows(values, gravity is GravityName.on, bar.update)
    typer.echo(
        f"{'tool':14} {'surface':8} {'v_in m/s':>9} {'v_out m/s':>10} {'e':>6} {'e range':>12} {'target':>7} "
        f"{'peak N':>8} {'contact ms':>10} {'Hertz ms':>9}"
    )
    for r in rows:
        target = "-" if r["target_restitution"] is None else f"{r['target_restitution']:.2f}"
        contact = "stays" if r["contact_ms"] is None else f"{r['contact_ms']:.2f}"
        typer.echo(
            f"{r['tool']:14} {r['surface']:8} {r['speed_in_mps']:9.3f} {r['speed_out_mps']:10.4f} "
            f"{r['restitution']:6.3f} {r['restitution_min']:5.2f}-{r['restitution_max']:<6.2f} {target:>7} "
            f"{r['peak_force_n']:8.1f} {contact:>10} {r['hertz_contact_ms']:9.2f}"
        )
    if json_path is not None:
        write_json(json_path, rows)
        typer.echo(f"wrote {json_path}")
    if plot is not None:
        drop_plot(rows, plot)
        typer.echo(f"wrote {plot}")


if __name__ == "__main__":
    app()
