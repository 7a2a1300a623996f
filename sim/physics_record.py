"""What a trial records at every physics step: the signals every metric, bounce count and replay reads
(sim/metrics.py, sim/bounces.py, sim/record/), whether live or from an MCAP file."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(kw_only=True)
class PhysicsRecord:
    """Signals at every physics step (N steps)."""

    time_s: np.ndarray  # (N,)
    tip_pos_m: np.ndarray  # (N, 3) tool tip, world
    tip_vel_mps: np.ndarray  # (N, 3) tool tip linear velocity, world
    contact_count: np.ndarray  # (N,) tool-surface contacts found
    contact_force_n: np.ndarray  # (N, 3) net tool-surface contact force, world frame (MuJoCo sensor)
    wrist_force_n: np.ndarray  # (N, 3) wrist F/T force, sensor frame
    wrist_torque_nm: np.ndarray  # (N, 3)
    # (N,) the faulted sensor's axial reading of each step's sample period (sim/stages/sensor.py), None: ideal
    sensor_reading_n: np.ndarray | None = None
    # (N,) a compliant sheet's displacement along its outward normal (m), None: a rigid surface
    surface_offset_m: np.ndarray | None = None
