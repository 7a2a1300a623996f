"""Validated trial configuration (pydantic: unknown keys and out-of-range values are errors that name
the field). Units are in the field names. Everything a trial does follows from this config and its seed.

`trial` holds TrialConfig, `parts` its parts' models, `fields` the strict numbers, the base model and
`params_model` (a part's fields from the parameter dataclass it builds);
every name is here too. Importing it loads no simulator (tests/test_layers.py)."""

from iiwa_wipe.sim.config.fields import Int, Num, Strict, Vec3, merge_paths, merge_tables, params_model
from iiwa_wipe.sim.config.models import (
    BaselinesConfig,
    ContactConfig,
    FaultsConfig,
    HysteresisConfig,
    JointsConfig,
    LinkFaultsConfig,
    ModulationConfig,
    NominalConfig,
    ReachConfig,
    SensorFaultsConfig,
    ServoConfig,
    SheetConfig,
    StartRegion,
    SwitchedConfig,
    WipeConfig,
)
from iiwa_wipe.sim.config.trial import TrialConfig

__all__ = [
    "BaselinesConfig", "ContactConfig", "FaultsConfig",
    "HysteresisConfig", "Int", "JointsConfig", "LinkFaultsConfig", "ModulationConfig", "NominalConfig", "Num",
    "ReachConfig", "SensorFaultsConfig", "ServoConfig", "SheetConfig", "StartRegion", "Strict", "SwitchedConfig",
    "TrialConfig", "Vec3", "WipeConfig", "merge_paths", "merge_tables", "params_model",
]  # fmt: skip
