"""The load stage: the tool's load data, as the robot applies them to its wrist sensor.

The wrist sensor's z axis is the tool axis; it reads the push of the surface as +z (N), minus the
tool's weight along that axis (the joints, not the sensor, compensate gravity): the stage adds the
weight back, as the robot's configured load data do. The sensor also reads the force that accelerates
the tool, m a along the axis: the stage subtracts it, with the tip's acceleration over the tick (the
difference of the tip's velocity at the ends of two ticks), so that free motion reads ~0 N. The load
data's mass is the tool's, times `faults.tool_mass_scale` (a wrong load configuration)."""

from __future__ import annotations

import numpy as np

from iiwa_wipe.sim.stages.registry import STAGES


class ToolLoad:
    """The load data of a tool of `mass_kg` under `gravity_mps2`, at a control tick of `dt_s`."""

    def __init__(self, mass_kg: float, gravity_mps2, dt_s: float):
        self.mass = mass_kg
        self.weight = mass_kg * np.asarray(gravity_mps2)
        self.dt = dt_s
        self.prev_tip_vel = np.zeros(3)

    def force(self, reading_n: float, tip_vel_mps: np.ndarray, axis: np.ndarray) -> float:
        tip_acc = (tip_vel_mps - self.prev_tip_vel) / self.dt
        self.prev_tip_vel = tip_vel_mps
        return float(reading_n + (self.weight - self.mass * tip_acc) @ axis)


@STAGES.register("tool_load", slot="load", default=True)
def tool_load(cfg, ctx) -> ToolLoad:
    return ToolLoad(ctx.tool_mass_kg * cfg.faults.tool_mass_scale, ctx.gravity_mps2, ctx.dt_s)
