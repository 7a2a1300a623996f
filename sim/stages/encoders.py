"""The state stage: the robot's measured state where the loop reads it (`modulation.state =
"measured"`, where its velocity picks the branch of (6)-(8), and "reset_to_measured", where the DS
state is reset to it), the encoders at the control rate with `faults.encoder_noise_rad`, and the tip's
velocity estimated from them through `modulation.velocity_filter_hz` (`Encoders`). Empty
where the DS runs on its own state alone ("commanded"). The encoder noise is drawn from the trial's
seed on a stream of its own (ENCODER_STREAM)."""

from __future__ import annotations

import math

import numpy as np

from iiwa_wipe.sim.stages.registry import STAGES

ENCODER_STREAM = (
    0xE7C0  # seed streams: default_rng([seed, stream, ...]), apart from the start state's default_rng(seed)
)


class Encoders:
    """The measured state as the robot's position interface gives it at the control rate: the joint
    positions with white noise (1 sigma `noise_rad` a joint, on a stream of its own), and the tip's
    velocity estimated from them by finite differences of the encoder tip over the tick, through a
    first-order low-pass of corner `filter_hz` (None: none), as `modulation.state = "measured"` feeds
    the DS. The estimate starts at rest (the trial starts at rest)."""

    def __init__(self, noise_rad: float, n_joints: int, seed: int, max_ticks: int, dt_s: float, filter_hz):
        rng = np.random.default_rng([seed, ENCODER_STREAM])
        self.noise = noise_rad * rng.standard_normal((max_ticks, n_joints)) if noise_rad else None
        self.dt = dt_s
        self.alpha = 1.0 if filter_hz is None else 1.0 - math.exp(-2.0 * math.pi * filter_hz * dt_s)
        self.x_prev: np.ndarray | None = None
        self.v = np.zeros(3)

    def joints(self, tick: int, q: np.ndarray) -> np.ndarray:
        return q if self.noise is None else q + self.noise[tick]

    def velocity(self, x_tip: np.ndarray) -> np.ndarray:
        """The filtered finite-difference velocity, given this tick's encoder tip position."""
        if self.x_prev is not None:
            self.v = self.v + self.alpha * ((x_tip - self.x_prev) / self.dt - self.v)
        self.x_prev = x_tip
        return self.v


@STAGES.register("measured_state", slot="encoders")
def measured_state(cfg, ctx) -> Encoders | None:
    if cfg.modulation.state == "commanded":
        return None
    noise, filter_hz = cfg.faults.encoder_noise_rad, cfg.modulation.velocity_filter_hz
    return Encoders(noise, ctx.n_joints, cfg.seed, ctx.max_ticks, ctx.dt_s, filter_hz)
