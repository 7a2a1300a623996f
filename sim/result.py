"""A trial's records: the control-rate record (ControlRecord), the result (TrialResult) and the signal
layout that the loop, the MCAP file and replay share. Data only, below the trial and the writers: the
loop (sim/trial/loop.py) fills them, the writers (sim/record/) read them."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from iiwa_wipe.controllers.modulation import lambda_first_rows
from iiwa_wipe.sim.config import TrialConfig
from iiwa_wipe.sim.physics_record import PhysicsRecord

if TYPE_CHECKING:  # the scene builder loads MuJoCo: what reads a record needs no simulator
    from iiwa_wipe.scenes.builder import Scene


class TrialDiverged(RuntimeError):
    """The physics or the controller produced non-finite or unstable values."""


@dataclass(kw_only=True)
class ControlRecord:
    """Signals at every control tick (K ticks)."""

    time_s: np.ndarray  # (K,)
    q_meas: np.ndarray  # (K, n joints)
    q_cmd: np.ndarray  # (K, n joints)
    qd_cmd: np.ndarray  # (K, n joints)
    x_meas: np.ndarray  # (K, 3) measured tip (Pinocchio at q_meas)
    x_ref: np.ndarray  # (K, 3) DS state: commanded tip
    v_ref: np.ndarray  # (K, 3)
    f: np.ndarray  # (K, 3) nominal DS acceleration at the DS state
    q1: np.ndarray  # (K, 3) controller's surface normal at the DS state
    target: np.ndarray  # (K, 3) the nominal DS's target (it slides along the wiping pattern)
    gamma_ref: np.ndarray  # (K,) controller's Gamma at the DS state
    vn_ref: np.ndarray  # (K,)
    n_accel: np.ndarray  # (K,) the normal acceleration N imposed
    region: np.ndarray  # (K,) 0 free, 1 transition, 2 contact
    phase: np.ndarray  # (K,) 0 approach, 1 press, 2 wipe
    weight: np.ndarray  # (K,) eq. (3) blend weight (0: unmodulated)
    omega: np.ndarray  # (K,)
    depth: np.ndarray  # (K,) press depth d of the contact phase (m)
    force_meas: np.ndarray  # (K,) wrist-sensor normal force the controller used (N)
    mode: np.ndarray  # (K,) a baseline's control mode, 1: force control (0 for the DS controllers)

    def lam_rows(self) -> np.ndarray:
        """Lambda's first row at every tick (eqs. 3-8), rebuilt from the stored f, q1, N and weight."""
        return lambda_first_rows(self.f, self.q1, self.n_accel, self.weight)


@dataclass(kw_only=True)
class TrialResult:
    config: TrialConfig
    metrics: dict
    physics: PhysicsRecord
    control: ControlRecord
    info: dict = field(default_factory=dict)
    loop_s: float = 0.0  # wall time of the control loop alone (for throughput reports; never logged)
    scene: Scene  # the scene the trial ran in, for the writers (the MCAP's scene, the Rerun primitives)
    surfaces: tuple  # the (true, controller's) surfaces the trial was set up with, for the writers
    # the physics steps where the gap rule's impacts begin, from the signals its metrics were counted
    # from, for the writers' impact markers
    impact_onsets: list[int]


JOINTS = "joints"  # a signal's width: the arm's joint count (`signal_widths`)
VEC_SIGNALS = (
    ("q_meas", JOINTS),
    ("q_cmd", JOINTS),
    ("qd_cmd", JOINTS),
    ("x_meas", 3),
    ("x_ref", 3),
    ("v_ref", 3),
    ("f", 3),
    ("q1", 3),
    ("target", 3),
)
SCALAR_SIGNALS = (
    "gamma_ref",
    "vn_ref",
    "n_accel",
    "region",
    "phase",
    "weight",
    "omega",
    "depth",
    "force_meas",
    "mode",
)


def signal_widths(fields: tuple, n_joints: int) -> tuple[tuple[str, int], ...]:
    """A signal layout with the arm's joint count in place of JOINTS."""
    return tuple((name, n_joints if width == JOINTS else width) for name, width in fields)
