"""The state stage: where the DS runs on the measured state (`modulation.state = "measured"`), the
encoders at the control rate with `faults.encoder_noise_rad`, and the tip's velocity estimated from
them through `modulation.velocity_filter_hz` (sim/faults.py Encoders). Empty on the commanded path."""

from __future__ import annotations

from iiwa_wipe.sim.faults import Encoders
from iiwa_wipe.sim.stages.registry import stage


@stage("encoders")
def measured_state(cfg, ctx) -> Encoders | None:
    if cfg.modulation.state != "measured":
        return None
    noise, filter_hz = cfg.faults.encoder_noise_rad, cfg.modulation.velocity_filter_hz
    return Encoders(noise, ctx.n_joints, cfg.seed, ctx.max_ticks, ctx.dt_s, filter_hz)
