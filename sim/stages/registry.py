"""The stage registry: what each slot between the physics and the controller takes, the factories
that offer a stage for it, and `trial_stages`, which asks them for a trial (see the package's
docstring)."""

from __future__ import annotations

import functools
import importlib
import pkgutil
from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from iiwa_wipe.registry import Registry


class ForceStage(Protocol):
    """The force the controller reads: `read` turns a tick's physics-rate samples of the wrist's axial
    force into one reading; `readings` gives what it recorded (the MCAP's `sensor_reading_n`, None if
    nothing but the physics)."""

    def read(self, tick: int, samples: np.ndarray) -> float: ...
    def readings(self, n_ticks: int) -> np.ndarray | None: ...


class CommandStage(Protocol):
    """The link to the servo: `send` gives the command the servo applies now (None: hold its
    reference); `counts` what it counted (into info.json)."""

    def send(self, tick: int, command: tuple, in_contact: bool) -> tuple | None: ...
    def counts(self) -> dict: ...


class LoadStage(Protocol):
    """The tool's load data: `force` is the normal force the controller reads, from the sensor's
    reading, the tip's velocity at the tick's end and the tool axis, with the tool's weight and
    inertia removed."""

    def force(self, reading_n: float, tip_vel_mps: np.ndarray, axis: np.ndarray) -> float: ...


class DetectorStage(Protocol):
    """What switches the controller to its contact phases: `detect` from the force the controller reads
    and the tick's physics-rate contact counts."""

    def detect(self, force_n: float, contacts: np.ndarray) -> bool: ...


class StateStage(Protocol):
    """The robot's measured state (`modulation.state = "measured"` or "reset_to_measured"): the joints
    as the encoders give them, and the tip's velocity estimated from the encoder tip."""

    def joints(self, tick: int, q: np.ndarray) -> np.ndarray: ...
    def velocity(self, x_tip: np.ndarray) -> np.ndarray: ...


@dataclass(frozen=True, kw_only=True)
class StageContext:
    """What a stage factory knows of the trial beyond its config."""

    n_sub: int  # physics steps a control tick
    max_ticks: int
    dt_s: float  # the control tick
    n_joints: int
    tool_mass_kg: float
    gravity_mps2: tuple[float, float, float]


# The slots, in the order the loop meets them; a slot marked optional may stay empty.
SLOTS = {"sensor": False, "load": False, "detector": False, "link": False, "encoders": True}


@dataclass(frozen=True, kw_only=True)
class StageFactory:
    """A stage on offer for a slot: `make(cfg, ctx)` returns it where the config turns it on, else None.
    The slot takes the stage of the one factory that offers one; where none does, the slot's default
    factory's (the ideal cell's). Two factories offering a stage for one slot are refused: stages do not
    compose yet."""

    name: str
    make: Callable  # (cfg, StageContext) -> a stage, or None where the config does not ask for it
    slot: str
    default: bool = False

    def __post_init__(self) -> None:
        if self.slot not in SLOTS:
            raise ValueError(f"stage {self.name!r}: unknown stage slot {self.slot!r}; slots: {', '.join(SLOTS)}")


# The stage factories by name: `@STAGES.register(name, slot=...)` on `make(cfg, ctx) -> stage | None`
# (`default=True` for a slot's ideal-cell stage, one a slot).
STAGES: Registry[StageFactory] = Registry(
    "stage", lambda name, make, **fields: StageFactory(name=name, make=make, **fields)
)


def factories(slot: str) -> list[StageFactory]:
    return [f for f in STAGES.values() if f.slot == slot]


@dataclass(frozen=True, kw_only=True)
class Stages:
    sensor: ForceStage
    link: CommandStage
    load: LoadStage
    detector: DetectorStage
    encoders: StateStage | None = None  # None: the loop reads no measured state (the DS's own alone)


@functools.cache
def discover() -> None:
    """Import every module of this package, so that each registers its stages: a new stage is a module
    here, and no list names it. Once a process: the package's modules do not change while it runs."""
    package = importlib.import_module(__package__)
    for info in pkgutil.iter_modules(package.__path__):
        importlib.import_module(f"{__package__}.{info.name}")


def trial_stages(cfg, ctx: StageContext) -> Stages:
    """The trial's stage in each slot, from its config: the faulted sensor, the faulty link, the load
    data, the encoders, each where the config turns it on; the ideal cell's otherwise."""
    discover()
    chosen = {}
    for slot, optional in SLOTS.items():
        offered = [(f, s) for f in factories(slot) if not f.default for s in [f.make(cfg, ctx)] if s is not None]
        if len(offered) > 1:
            names = ", ".join(f.name for f, _ in offered)
            raise ValueError(f"the config turns on {len(offered)} stages for the {slot} ({names}); one at a time")
        if not offered:
            defaults = [f for f in factories(slot) if f.default]
            if len(defaults) > 1:
                raise RuntimeError(f"stage slot {slot!r} has {len(defaults)} defaults: {[f.name for f in defaults]}")
            offered = [(f, f.make(cfg, ctx)) for f in defaults]
        if not offered and not optional:
            raise RuntimeError(f"no stage for the {slot}: its default module did not register")
        chosen[slot] = offered[0][1] if offered else None
    return Stages(**chosen)
