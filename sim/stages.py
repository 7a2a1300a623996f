"""What stands between the physics and the controller, as stages the loop calls through one small
interface each (sim/trial/loop.py):

- a **force stage** turns a tick's physics-rate samples of the wrist's axial force into the force the
  controller reads (`read`), and gives what it recorded (`readings`: the MCAP's `sensor_reading_n`,
  None if nothing but the physics);
- a **command stage** carries the controller's command to the servo (`send`: the command the servo
  applies now, or None to hold its reference) and gives what it counted (`counts`, into info.json).

In the ideal cell they are `IdealSensor` (the tick's mean force) and `DirectLink` (every command at
once); the faults of sim/faults.py take their place where the config turns them on (`trial_stages`).
A new stage is a class with these methods and a line in `trial_stages`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

from iiwa_wipe.sim.faults import CommandLink, WristSensor
from iiwa_wipe.sim.trial import parts


class ForceStage(Protocol):
    def read(self, tick: int, samples: np.ndarray) -> float: ...
    def readings(self, n_ticks: int) -> np.ndarray | None: ...


class CommandStage(Protocol):
    def send(self, tick: int, command: tuple, in_contact: bool) -> tuple | None: ...
    def counts(self) -> dict: ...


@dataclass(frozen=True)
class IdealSensor:
    """The tick's mean force (sum / n: the converter integrates over the tick)."""

    n_sub: int

    def read(self, tick: int, samples: np.ndarray) -> float:
        return samples.sum() / self.n_sub

    def readings(self, n_ticks: int) -> None:
        return None


class SampledSensor:
    """The wrist sensor as the robot reads it (sim/faults.py WristSensor): the newest 1 kHz reading, every
    physics step holding its sample period's reading for the record."""

    def __init__(self, sensor: WristSensor, max_ticks: int, n_sub: int):
        self.sensor = sensor
        self.recorded = np.empty((max_ticks, n_sub))

    def read(self, tick: int, samples: np.ndarray) -> float:
        new = self.sensor.feed(samples)
        self.recorded[tick] = np.repeat(new, self.sensor.per)
        return new[-1]

    def readings(self, n_ticks: int) -> np.ndarray:
        return self.recorded[:n_ticks].reshape(-1)


class DirectLink:
    """Every command reaches the servo in its own tick."""

    def send(self, tick: int, command: tuple, in_contact: bool) -> tuple:
        return command

    def counts(self) -> dict:
        return {}


class FaultyLink:
    """The position interface with delay, jitter and losses (sim/faults.py CommandLink)."""

    def __init__(self, link: CommandLink):
        self.link = link

    def send(self, tick: int, command: tuple, in_contact: bool) -> tuple | None:
        return self.link.exchange(tick, command, in_contact)

    def counts(self) -> dict:
        return self.link.counts()


@dataclass(frozen=True)
class Stages:
    sensor: ForceStage
    link: CommandStage


def trial_stages(cfg, n_sub: int, max_ticks: int) -> Stages:
    """The trial's stages from its config: the faulted sensor and link where their faults are on."""
    sensor_faults, link_faults = parts.sensor_faults(cfg), parts.link_faults(cfg)
    sensor: ForceStage = IdealSensor(n_sub)
    if sensor_faults.active:
        per_tick = n_sub // int(round(1.0 / (cfg.sensor_rate_hz * cfg.physics_dt_s)))
        faulted = WristSensor(sensor_faults, cfg.sensor_rate_hz, cfg.physics_dt_s, cfg.seed, max_ticks * per_tick)
        sensor = SampledSensor(faulted, max_ticks, n_sub)
    link: CommandStage = (
        FaultyLink(CommandLink(link_faults, cfg.seed, max_ticks)) if link_faults.active else DirectLink()
    )
    return Stages(sensor, link)
