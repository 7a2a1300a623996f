"""The contact detector: what switches the controller to its contact phases (`contact_detection`).
"simulator": MuJoCo's contact, the first physics step in contact; "sensor": the force the controller
reads (the sensor and load stages' output) above `contact_threshold_n` at a tick, as a robot detects
contact."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from iiwa_wipe.sim.stages.registry import STAGES


class SimulatorContact:
    """The tick is in contact where any of its physics steps found a tool-surface contact."""

    def detect(self, force_n: float, contacts: np.ndarray) -> bool:
        return bool(contacts.max(initial=0.0) > 0)  # any step in contact (np.any costs 2.6 us a tick, this 1)


@dataclass(frozen=True)
class SensorContact:
    """The tick is in contact where the force the controller reads is above the threshold (N)."""

    threshold_n: float

    def detect(self, force_n: float, contacts: np.ndarray) -> bool:
        return force_n > self.threshold_n


@STAGES.register("simulator_contact", slot="detector", default=True)
def simulator_contact(cfg, ctx) -> SimulatorContact:
    return SimulatorContact()


@STAGES.register("sensor_contact", slot="detector")
def sensor_contact(cfg, ctx) -> SensorContact | None:
    return SensorContact(cfg.contact_threshold_n) if cfg.contact_detection == "sensor" else None
