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
from iiwa_wipe.sim.io import OutputError, read_regular

PARTIAL_HELP = "Accept a partial campaign (trials without a result): listed, and not an error."


def _list_gaps(missing: list[str], failed: list[str], partial: bool) -> None:
    """The missing and the failed trials of a campaign, one line each, on stderr (the first 50 of each)."""
    for kind, lines in (("missing", missing), ("failed", failed)):
        for line in lines[:50]:
            typer.echo(f"{kind}: {line}", err=True)
        if len(lines) > 50:
            typer.echo(f"{kind}: ... and {len(lines) - 50} more", err=True)
    if missing:
        typer.echo(f"{len(missing)} trial(s) missing" + (" (--partial: accepted)" if partial else ""), err=True)


@app.command()
def report(
    directory: Annotated[Path, typer.Argument(help="A campaign's output directory.")],
    out: Annotated[
        Path | None, typer.Option(help="Where to write the figures. \\[default: the campaign's directory]")
    ] = None,
    partial: Annotated[bool, typer.Option(help=PARTIAL_HELP)] = False,
) -> None:
    """PNG plots of a campaign: normal velocity against time and Gamma, speed histograms, wipe force."""
    from iiwa_wipe.experiments.replay import campaign_gaps
    from iiwa_wipe.experiments.report import write_report
    from iiwa_wipe.sim.io import UnsafePath, check_output_dir

    try:
        missing, failed = campaign_gaps(directory)
    except ValueError as exc:
        fail(str(exc))
    _list_gaps(missing, failed, partial)
    if missing and not partial:
        typer.echo(
            f"error: {directory} is a partial campaign ({len(missing)} trial(s) without a result): nothing drawn; "
            "--resume the campaign, or draw what there is with --partial",
            err=True,
        )
        raise typer.Exit(code=1)
    warnings: list[str] = []
    try:
        if out is not None:
            check_output_dir(out)
        paths = write_report(directory, warnings, out=out, progress=True)
    except (ConfigError, OutputError) as exc:
        fail(str(exc))
    except UnsafePath as exc:  # a link, a FIFO or a folder where the report reads or writes (sim/io.py)
        fail(exc.strerror)
    except OSError as exc:  # a file that cannot be written
        fail(f"cannot write the report: {exc.strerror or exc}")
    for w in warnings:
        typer.echo(f"warning: {w}", err=True)
    for p in paths:
        typer.echo(f"wrote {p}")


@app.command()
def replay(
    path: Annotated[Path, typer.Argument(help="A trial.mcap file, or a campaign directory.")],
    rerun: Annotated[str | None, RERUN_OPTION] = None,
    partial: Annotated[bool, typer.Option(help=PARTIAL_HELP)] = False,
) -> None:
    """Recompute a trial's metrics (or a campaign's summary) from MCAP files alone; replay into Rerun."""
    try:
        target = _rerun_target(rerun)
    except ConfigError as exc:
        fail(str(exc))
    if path.is_dir():
        _replay_campaign(path, partial)
    if not path.is_file():
        fail(f"no such file or directory: {path}")
    _replay_file(path, target)


def _replay_campaign(path: Path, partial: bool) -> None:
    """A campaign's summary recomputed from its trials' MCAP files, compared with its summary.json;
    exits 1 on a difference, a trial missing (unless `partial`) or a file that cannot be read."""
    from iiwa_wipe.experiments.replay import replay_campaign

    try:
        result = replay_campaign(path, progress=True)
    except ValueError as exc:
        fail(str(exc))
    typer.echo(json.dumps(result.summary, indent=2))
    _list_gaps(result.missing, result.failed, partial)
    problems = result.problems + ([] if partial else result.missing)
    stored = path / "summary.json"
    if partial and result.missing:
        typer.echo(f"partial: the recomputed summary is of the trials there; not compared with {stored}", err=True)
    else:
        try:
            same = json.loads(read_regular(stored)) == json.loads(json.dumps(result.summary))
        except FileNotFoundError:
            problems.append(f"{stored} is missing: nothing to compare the recomputed summary with")
        except (OSError, ValueError) as exc:
            same = False
            problems.append(f"{stored} cannot be read ({getattr(exc, 'strerror', None) or exc})")
        else:
            if same:
                typer.echo(f"matches {stored}", err=True)
            else:
                problems.append(f"the recomputed summary DIFFERS FROM {stored}")
    for p in problems:
        typer.echo(f"error: {p}", err=True)
    if result.missing and not partial:
        typer.echo(
            "the campaign's own command with --resume runs the missing trials again (one whose trial.mcap is "
            "gone included); --partial replays the trials there",
            err=True,
        )
    raise typer.Exit(code=1 if problems else 0)


def _replay_file(path: Path, target) -> None:
    """One trial's metrics recomputed from its MCAP file (and drawn into Rerun where `target` is given);
    exits 1 where the file is damaged or differs from what it recorded."""
    from iiwa_wipe.sim.trial.replay import replay_file

    try:
        metrics, damage, sealed = replay_file(path)
    except ValueError as exc:
        fail(str(exc))
    typer.echo(json.dumps(metrics, indent=2))
    if not sealed:
        typer.echo(f"warning: {path} was written before metadata seals: its config cannot be verified", err=True)
    if target is not None and damage is None:
        from iiwa_wipe.sim.record.mcap_read import read_trial_mcap
        from iiwa_wipe.sim.record.rerun import RerunUnavailable, record
        from iiwa_wipe.sim.trial.build import scene_for
        from iiwa_wipe.sim.trial.geometry import trial_impact_onsets, trial_surfaces
        from iiwa_wipe.sim.trial.replay import control_record

        trial = read_trial_mcap(path)
        if trial.control is None:
            fail(f"{path}: no /control/ticks messages, so there is nothing to draw the controller's signals from")
        cfg, surfaces = trial.config, trial_surfaces(trial.config)  # the trial's, from its config
        onsets = trial_impact_onsets(cfg, trial.physics, surfaces)
        try:
            record(target, path.stem, cfg, scene_for(cfg), trial.physics, control_record(trial), onsets, surfaces[0])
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
    from iiwa_wipe.sim.io import check_output_dir
    from iiwa_wipe.sim.scene_export import export_scene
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
