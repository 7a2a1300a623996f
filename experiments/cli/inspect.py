"""`wipe report`, `wipe replay` and `wipe scene export`: what reads records or writes scenes, running no
trial.

Lazy imports: see experiments/cli/app.py; a command imports what it runs when it runs."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated

import typer

from iiwa_wipe.experiments.cli.app import (
    DEFAULT_ROBOT,
    DEFAULT_SCENE,
    DEFAULT_TOOL,
    RERUN_OPTION,
    ROBOT_HELP,
    RobotName,
    SceneName,
    ToolName,
    _rerun_target,
    app,
    fail,
)
from iiwa_wipe.experiments.configs import ConfigError, trial_config
from iiwa_wipe.sim.io import OutputError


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
    from iiwa_wipe.sim.record.replay import replay_file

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
        from iiwa_wipe.sim.record.mcap_read import read_trial_mcap
        from iiwa_wipe.sim.record.replay import control_record
        from iiwa_wipe.sim.record.rerun import RerunUnavailable, record
        from iiwa_wipe.sim.trial.build import scene_for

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
    from iiwa_wipe.sim.io import check_output_dir, export_scene
    from iiwa_wipe.sim.trial.build import scene_for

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
