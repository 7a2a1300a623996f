"""What stands between the physics and the controller, as stages the loop calls through one small
interface a slot (sim/trial/loop.py):

- **sensor** (`ForceStage`): a tick's physics-rate samples of the wrist's axial force into the reading
  the controller gets (`read`), and what it recorded (`readings`: the MCAP's `sensor_reading_n`);
- **load** (`LoadStage`): the tool's load data, the reading into the normal force (`force`);
- **link** (`CommandStage`): the controller's command to the servo (`send`: the command the servo
  applies now, or None to hold its reference), and what it counted (`counts`, into info.json);
- **detector** (`DetectorStage`): what switches the controller to its contact phases (`detect`):
  MuJoCo's contact, or the read force above a threshold (`contact_detection = "sensor"`);
- **encoders** (`StateStage`): the measured state where the DS runs on it (`joints`, `velocity`).

Each module of this package registers its stages with `@STAGES.register(name, slot=...)`: a factory `make(cfg, ctx)`
that returns a stage where the config turns it on, or None. `trial_stages` imports every module here
and gives each slot the stage of the one factory that offers one, or its default, the ideal cell's
(`IdealSensor`, `ToolLoad`, `SimulatorContact`, `DirectLink`, none). A new fault is a module here and its config model
(sim/config/models.py `FaultsConfig`); no list names it.
"""

from __future__ import annotations

from iiwa_wipe.sim.stages.detection import SensorContact, SimulatorContact
from iiwa_wipe.sim.stages.encoders import measured_state
from iiwa_wipe.sim.stages.link import DirectLink, FaultyLink
from iiwa_wipe.sim.stages.load import ToolLoad
from iiwa_wipe.sim.stages.registry import (
    SLOTS,
    STAGES,
    CommandStage,
    DetectorStage,
    ForceStage,
    LoadStage,
    StageContext,
    Stages,
    StateStage,
    discover,
    factories,
    trial_stages,
)
from iiwa_wipe.sim.stages.sensor import IdealSensor, SampledSensor

__all__ = [
    "SLOTS", "STAGES", "CommandStage", "DetectorStage", "DirectLink", "FaultyLink", "ForceStage", "IdealSensor",
    "LoadStage", "SampledSensor", "SensorContact", "SimulatorContact", "StageContext", "Stages", "StateStage",
    "ToolLoad", "discover", "factories", "measured_state", "trial_stages",
]  # fmt: skip
