"""`wipe droptest`: the restitution of every tool on every surface, alone or carried by the arm.

Lazy imports: see experiments/cli/app.py; a command imports what it runs when it runs."""

from __future__ import annotations

import sys
from enum import StrEnum
from pathlib import Path
from typing import Annotated

import typer

from iiwa_wipe.experiments.cli.app import (
    app,
    fail,
)
from iiwa_wipe.experiments.cli.tables import arm_drop_lines, drop_lines
from iiwa_wipe.experiments.configs import ConfigError
from iiwa_wipe.scenes.surfaces import SURFACES
from iiwa_wipe.scenes.tools import TOOLS
from iiwa_wipe.sim.io import OutputError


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
DROP_PAIRS = len(TOOLS) * len(SURFACES)  # tools x surfaces (experiments/studies/droptest.py drop_rows)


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
            help="Carry the tool with the servoed arm instead (sim/droptest/arm.py), once per compliance model: "
            "material, +sheet, +joints, +both; speeds default to 0.002,0.005,0.01,0.03,0.1,0.3."
        ),
    ] = False,
) -> None:
    """Coefficient of restitution of every tool on every surface (the tool alone, tip first; --arm: the
    tool's effective restitution on the servoed arm)."""
    from iiwa_wipe.experiments.studies.droptest import arm_plot, arm_rows, drop_plot, drop_rows
    from iiwa_wipe.sim.io import write_json

    if arm and speeds == DROP_SPEEDS:
        from iiwa_wipe.sim.droptest.arm import SPEEDS_MPS

        speeds = ",".join(f"{v:g}" for v in SPEEDS_MPS)
    from iiwa_wipe.sim.io import check_output_dir

    try:
        values = _speeds(speeds)
        if out is not None:  # before the drops, not after them
            check_output_dir(out)
    except (ConfigError, OutputError) as exc:
        fail(str(exc))
    stem = "droptest_arm" if arm else "droptest"
    from tqdm import tqdm

    if arm:
        from iiwa_wipe.sim.droptest.arm import MODELS

        with tqdm(total=len(TOOLS) * len(SURFACES) * len(MODELS) * len(values), desc="arm drops", unit="drop",
                  file=sys.stderr) as bar:  # fmt: skip
            rows = arm_rows(values, bar.update)
        lines, plotter = arm_drop_lines(rows), arm_plot
    else:
        with tqdm(total=len(values) * DROP_PAIRS, desc="drops", unit="drop", file=sys.stderr) as bar:
            rows = drop_rows(values, gravity is GravityName.on, bar.update)
        lines, plotter = drop_lines(rows), drop_plot
    for line in lines:
        typer.echo(line)
    if out is not None:
        write_json(out / f"{stem}.json", rows)
        typer.echo(f"wrote {out / f'{stem}.json'}")
        plotter(rows, out / f"{stem}.png")
        typer.echo(f"wrote {out / f'{stem}.png'}")
