"""The `wipe` application: the Typer app, its shared options and choices (each from its registry),
and the one way a command fails (`fail`: one line on stderr, exit 2).

Lazy imports: here and in every command module, a command imports what it runs when it runs, so that
`wipe --help`, and importing the CLI, load no simulator, plotting or Rerun (tests/test_layers.py)."""

from __future__ import annotations

import json
from enum import StrEnum
from importlib.metadata import version as package_version
from typing import Annotated

import typer

from iiwa_wipe.controllers.engines import ENGINES
from iiwa_wipe.controllers.plugin import check_controller
from iiwa_wipe.controllers.transition import CONTROLLERS
from iiwa_wipe.experiments.configs import ConfigError
from iiwa_wipe.robots import DEFAULT as ROBOT_DEFAULT
from iiwa_wipe.robots import ROBOTS
from iiwa_wipe.scenes.surfaces import ALIASES, SURFACES
from iiwa_wipe.scenes.tools import TOOLS

# A flag takes no value, so its help shows no type (Typer's rich help prints `<bool>` beside every one).
_display_type = typer.core.TyperOption.display_type_rich


def _flag_type(option, ctx):
    return None if option.is_flag else _display_type(option, ctx)


typer.core.TyperOption.display_type_rich = _flag_type

app = typer.Typer(
    help="iiwa-wipe: a KUKA LBR iiwa makes contact with, and wipes, metal surfaces, to test whether "
    "Salehian & Billard's modulated dynamical system does so without bouncing (MuJoCo + Pinocchio).",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)


def _version(value: bool) -> None:
    if value:
        typer.echo(f"iiwa-wipe {package_version('iiwa-wipe')}")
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


def fail(message: str) -> None:
    typer.echo(f"error: {message}", err=True)
    raise typer.Exit(code=2)


ROBOT_HELP = "The arm (robots/): " + ", ".join(ROBOTS) + "."
EngineName = _choices("EngineName", ENGINES)
ENGINE_HELP = (
    "What computes the tick: numba, compiled (the default); python, the reference as written, which it "
    "agrees with to 1e-9 (docs/performance.md)."
)


def check_plugins(controllers) -> None:
    """Import every plug-in controller named, (name, params) pairs (this runs its code, as running the
    trials will), and check its constructor takes the params, so that a missing module, class, argument
    or an import error is one line before the first trial; ConfigError names it."""
    for name, params in sorted({(c, json.dumps(p, sort_keys=True)) for c, p in controllers if c not in CONTROLLERS}):
        try:
            check_controller(name, json.loads(params))
        except ValueError as exc:
            raise ConfigError(str(exc)) from None


PLUGIN_CHECK_S = 120.0  # wall time for a child to import the plug-ins and answer


def check_plugins_apart(controllers) -> None:
    """check_plugins in a child process, for a campaign: its parent, the trials' watcher, never runs a
    plug-in's code (a plug-in's import could hang it, exit it, or change its working folder). The child
    is given PLUGIN_CHECK_S to answer; a child that exits, or is still importing then, is named."""
    from iiwa_wipe.experiments.campaign.pool import start_method

    pairs = [(c, p) for c, p in controllers if c not in CONTROLLERS]
    if not pairs:
        return
    names = ", ".join(sorted({repr(c) for c, _ in pairs}))
    context = start_method()
    ours, theirs = context.Pipe(duplex=False)
    child = context.Process(target=_check_in_child, args=(theirs, pairs), daemon=True)
    child.start()
    theirs.close()
    try:
        if not ours.poll(PLUGIN_CHECK_S):
            raise ConfigError(f"importing the plug-in(s) {names} did not finish in {PLUGIN_CHECK_S:g} s")
        try:
            error = ours.recv()
        except EOFError:
            child.join(timeout=5.0)
            raise ConfigError(
                f"importing the plug-in(s) {names} ended its process (exit code {child.exitcode}) before it answered"
            ) from None
    finally:
        child.kill()
        child.join(timeout=5.0)
        ours.close()
    if error is not None:
        raise ConfigError(error)


def _check_in_child(conn, pairs) -> None:
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the parent's to handle
    try:
        check_plugins(pairs)
        answer = None
    except ConfigError as exc:
        answer = str(exc)
    except BaseException as exc:  # noqa: BLE001 - a plug-in's import that raises anything is named
        answer = f"importing the plug-in(s) raised {type(exc).__name__}: {exc}"
    conn.send(answer)
    conn.close()
