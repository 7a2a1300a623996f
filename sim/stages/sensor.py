"""The force stage: the tick's mean force in the ideal cell; the wrist sensor as the robot reads it
where `faults.sensor` turns its faults on (sim/faults.py WristSensor)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from iiwa_wipe.sim.faults import WristSensor
from iiwa_wipe.sim.stages.registry import stage
from iiwa_wipe.sim.trial import parts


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


@stage("sensor", default=True)
def ideal_sensor(cfg, ctx) -> IdealSensor:
    return IdealSensor(ctx.n_sub)


@stage("sensor")
def faulted_sensor(cfg, ctx) -> SampledSensor | None:
    faults = parts.sensor_faults(cfg)
    if not faults.active:
        return None
    per_tick = ctx.n_sub // int(round(1.0 / (cfg.sensor_rate_hz * cfg.physics_dt_s)))
    sensor = WristSensor(faults, cfg.sensor_rate_hz, cfg.physics_dt_s, cfg.seed, ctx.max_ticks * per_tick)
    return SampledSensor(sensor, ctx.max_ticks, ctx.n_sub)
