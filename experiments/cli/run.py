"""`wipe run`: one trial, its summary, its folder, its Rerun recording.

Lazy imports: see experiments/cli/app.py; a command imports what it runs when it runs."""

from __future__ import annotations

import contextlib
import io
import json
from pathlib import Path
from typing import Annotated

import typer

from iiwa_wipe.experiments.cli.app import (
    ENGINE_HELP,
    RERUN_OPTION,
    ROBOT_HELP,
    EngineName,
    RobotName,
    SceneName,
    ToolName,
    _rerun_target,
    app,
    check_plugins,
    fail,
)
from iiwa_wipe.experiments.cli.tables import summary_lines
from iiwa_wipe.experiments.configs import ConfigError, load_mapping, resolve_plugin_paths, trial_config
from iiwa_wipe.robots import DEFAULT as ROBOT_DEFAULT

RUN_SETUP = "run"  # the set-up name a `wipe run` folder's records carry (a campaign's: its set-up's)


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
    engine: Annotated[EngineName | None, typer.Option(help=ENGINE_HELP + " \\[default: the config's, numba]")] = None,
    config: Annotated[
        Path | None,
        typer.Option(help="TOML or JSON file with further trial settings (see sim/config/); the options win."),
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
    """Run one trial: the arm approaches the surface, makes contact and presses; prints a summary.

    \f
    Long because its 43-line signature is the command's options (Typer reads them from it); the body
    validates them into one config, runs the trial and prints it."""
    try:
        target = _rerun_target(rerun)
        base = resolve_plugin_paths(load_mapping(config), config.resolve().parent) if config else {}
        given = {"robot": robot, "scene": scene, "tool": tool, "controller": controller, "seed": seed, "engine": engine}
        base.update({key: getattr(value, "value", value) for key, value in given.items() if value is not None})
        cfg = trial_config(base, str(config) if config else "command-line options")
        check_plugins([(cfg.controller, cfg.controller_params)])
        if out is not None:
            from iiwa_wipe.experiments.campaign.worker import max_sim_s
            from iiwa_wipe.sim.io import check_output_dir
            from iiwa_wipe.sim.record.sizes import trial_output_bytes

            check_output_dir(
                out, trial_output_bytes(max_sim_s(cfg), cfg.control_rate_hz, cfg.physics_dt_s, ("mcap",) * mcap)
            )
    except (ConfigError, ValueError) as exc:
        fail(str(exc))

    from iiwa_wipe.experiments import trial_folder
    from iiwa_wipe.sim.trial.loop import run_trial

    if out is not None:  # the trial folder as a campaign's worker writes it (experiments/trial_folder.py)
        trial_folder.write_config(out, json.loads(cfg.model_dump_json()))
    from iiwa_wipe.sim.record.sinks import RerunSink, write_all

    # a viewer (spawn, connect) is streamed to as the trial runs; a saved .rrd is written at the end
    sinks = [] if rerun is None else [RerunSink(target, f"{cfg.scene}-{cfg.tool}-{cfg.controller}-{cfg.seed}")]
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
                result = run_trial(cfg, sinks=sinks)
    except ValueError as exc:
        fail(str(exc))
    finally:
        if printed.getvalue() and out is not None:
            trial_folder.write_log(out, printed.getvalue())
        elif printed.getvalue():
            typer.echo(printed.getvalue(), err=True, nl=False)
    for line in summary_lines(result):
        typer.echo(line)
    if out is not None:  # the results first: a viewer that fails must not lose them
        record, _ = trial_folder.write_results(out, result, setup=RUN_SETUP, trial=0, sinks=("mcap",) * mcap)
        trial_folder.write_metrics(out, record)
        typer.echo(f"  wrote {out / 'metrics.json'}" + (f" and {out / 'trial.mcap'}" if mcap else ""))
    if rerun is not None:
        from iiwa_wipe.sim.record.rerun import RerunUnavailable

        try:
            write_all(sinks, result)
        except RerunUnavailable as exc:
            typer.echo(f"warning: {exc}", err=True)
            raise typer.Exit(code=1) from None
