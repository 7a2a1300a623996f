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
        self.weight = tuple((mass_kg * np.asarray(gravity_mps2, dtype=float)).tolist())
        self.dt = dt_s
        self.prev_tip_vel = (0.0, 0.0, 0.0)

    def force(self, reading_n: float, tip_vel_mps: np.ndarray, axis: np.ndarray) -> float:
        """The reading plus the weight less m a along `axis`, a = (v - v_prev) / dt, on floats (the
        200 Hz path: numpy's calls on 3-vectors cost more than their arithmetic)."""
        (v0, v1, v2), (p0, p1, p2) = tip_vel_mps.tolist(), self.prev_tip_vel
        (w0, w1, w2), (x0, x1, x2) = self.weight, axis.tolist()
        m, dt = self.mass, self.dt
        self.prev_tip_vel = (v0, v1, v2)
        f0, f1, f2 = w0 - m * ((v0 - p0) / dt), w1 - m * ((v1 - p1) / dt), w2 - m * ((v2 - p2) / dt)
        return float(reading_n + (f0 * x0 + f1 * x1 + f2 * x2))


@STAGES.register("tool_load", slot="load", default=True)
def tool_load(cfg, ctx) -> ToolLoad:
    return ToolLoad(ctx.tool_mass_kg * cfg.faults.tool_mass_scale, ctx.gravity_mps2, ctx.dt_s)
