"""The force stage: the tick's mean force in the ideal cell; the wrist sensor as the robot reads it
where `faults.sensor` turns its faults on (`SensorFaults`, `WristSensor`: the fault's model, its
parameters and its stage in this one module). Its noise is drawn from the trial's seed on a stream of
its own (SENSOR_STREAM), so that a faulted trial is as reproducible as a clean one and its draws do not
move with another fault's settings."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Annotated

import numpy as np
from annotated_types import Ge, Gt, Le

from iiwa_wipe.sim.stages.registry import STAGES

SENSOR_STREAM = 0x5E75  # seed streams: default_rng([seed, stream, ...]), apart from the start state's default_rng(seed)


@dataclass(frozen=True, kw_only=True)
class SensorFaults:
    """The wrist sensor's axial channel. noise_n: white noise on each sample (1 sigma, N); bias_n: a
    constant offset (N); drift_n_per_s: an offset growing from 0 at the trial's start (N/s); filter_hz:
    the corner of the sensor's own first-order low-pass (None: none); sampled: read the newest sample
    instead of the mean over the control tick (on whenever any other field is set). The ranges in the
    annotations, here and in link.py LinkFaults, are what a config file may set (sim/config/ reads them)."""

    noise_n: Annotated[float, Ge(0), Le(20)] = 0.0
    bias_n: Annotated[float, Ge(-50), Le(50)] = 0.0
    drift_n_per_s: Annotated[float, Ge(-50), Le(50)] = 0.0
    filter_hz: Annotated[float | None, Gt(0), Le(5000)] = None
    sampled: bool = False

    @property
    def active(self) -> bool:
        return bool(self.sampled or self.noise_n or self.bias_n or self.drift_n_per_s or self.filter_hz is not None)


class WristSensor:
    """The axial force as the robot reads it, sample by sample: the mean of the true force over each
    sample period (an integrating converter), low-passed by the sensor's filter, plus bias, drift and
    noise. `feed` takes a whole number of sample periods of physics-rate force and returns their
    readings; the disturbance of sample i is fixed by the seed, whatever the feeding."""

    def __init__(self, faults: SensorFaults, rate_hz: float, physics_dt_s: float, seed: int, max_samples: int):
        self.per = int(round(1.0 / (rate_hz * physics_dt_s)))
        self.alpha = None if faults.filter_hz is None else 1.0 - math.exp(-2.0 * math.pi * faults.filter_hz / rate_hz)
        t = np.arange(1, max_samples + 1) / rate_hz  # each sample's time: the end of its period
        noise = np.random.default_rng([seed, SENSOR_STREAM]).standard_normal(max_samples)
        self.disturbance = faults.bias_n + faults.drift_n_per_s * t + faults.noise_n * noise
        self.state: float | None = None
        self.count = 0

    def feed(self, force_n: np.ndarray) -> np.ndarray:
        if force_n.size % self.per:
            raise ValueError(f"feed whole sample periods: {force_n.size} steps, {self.per} a sample")
        means = force_n.reshape(-1, self.per).mean(axis=1)
        out = np.empty(means.size)
        for j, x in enumerate(means.tolist()):
            y = x if self.alpha is None or self.state is None else self.state + self.alpha * (x - self.state)
            self.state = y
            if self.count >= self.disturbance.size:
                raise ValueError(f"more than the {self.disturbance.size} samples the sensor was made for")
            out[j] = y + self.disturbance[self.count]
            self.count += 1
        return out


@dataclass(frozen=True)
class IdealSensor:
    """The tick's mean force (sum / n: the converter integrates over the tick)."""

    n_sub: int

    def read(self, tick: int, samples: np.ndarray) -> float:
        return samples.sum() / self.n_sub

    def readings(self, n_ticks: int) -> None:
        return None


class SampledSensor:
    """The wrist sensor as the robot reads it (`WristSensor`): the newest 1 kHz reading, every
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


@STAGES.register("ideal_sensor", slot="sensor", default=True)
def ideal_sensor(cfg, ctx) -> IdealSensor:
    return IdealSensor(ctx.n_sub)


@STAGES.register("faulted_sensor", slot="sensor")
def faulted_sensor(cfg, ctx) -> SampledSensor | None:
    faults = cfg.faults.sensor.params()
    if not faults.active:
        return None
    per_tick = ctx.n_sub // int(round(1.0 / (cfg.sensor_rate_hz * cfg.physics_dt_s)))
    sensor = WristSensor(faults, cfg.sensor_rate_hz, cfg.physics_dt_s, cfg.seed, ctx.max_ticks * per_tick)
    return SampledSensor(sensor, ctx.max_ticks, ctx.n_sub)
