"""sim/config/fields.py: a config model's fields come from the parameter dataclass it builds (issue 22:
each field declared once), with the dataclass's names, types, defaults and annotated ranges; and the
trial config's parts are made that way."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Annotated, Literal

import pytest
from annotated_types import Ge, Gt, Le, MultipleOf
from pydantic import ValidationError

from iiwa_wipe.controllers.baselines.axis import HysteresisParams, ReachParams, SwitchedParams
from iiwa_wipe.controllers.modulation import ModulationParams
from iiwa_wipe.controllers.transition import ContactParams
from iiwa_wipe.controllers.wipe import WipePattern
from iiwa_wipe.sim import config as C
from iiwa_wipe.sim.config.fields import params_model
from iiwa_wipe.sim.stages.link import LinkFaults
from iiwa_wipe.sim.stages.sensor import SensorFaults


@dataclass(frozen=True, kw_only=True)
class Toy:
    gain: Annotated[float, Gt(0), Le(10)] = 2.0
    ticks: Annotated[int, Ge(0)] = 3
    corner_per_s: Annotated[float | None, Gt(0)] = None
    mode: Literal["a", "b"] = "a"
    dt_s: float = 0.005

    def __post_init__(self):
        if self.mode == "b" and self.corner_per_s is None:
            raise ValueError("mode 'b' needs corner_per_s")


ToyConfig = params_model(Toy, omit=("dt_s",), renamed={"corner_per_s": "corner_hz"})


def test_a_dataclass_field_is_a_config_field_with_its_default_type_and_range():
    assert list(ToyConfig.model_fields) == ["gain", "ticks", "corner_per_s", "mode"]
    cfg = ToyConfig()
    assert (cfg.gain, cfg.ticks, cfg.corner_per_s, cfg.mode) == (2.0, 3, None, "a")
    assert ToyConfig(gain=10.0).params() == Toy(gain=10.0)
    for bad, where in [({"gain": 0.0}, "gain"), ({"gain": 10.5}, "gain"), ({"ticks": -1}, "ticks"),
                       ({"corner_per_s": 0.0}, "corner_per_s"), ({"mode": "c"}, "mode")]:  # fmt: skip
        with pytest.raises(ValidationError, match=where):
            ToyConfig(**bad)


def test_numbers_are_strict_and_the_model_closed():
    for bad in ({"gain": "2.0"}, {"gain": True}, {"ticks": 2.0}, {"gain": math.inf}, {"dt_s": 0.01}, {"other": 1}):
        with pytest.raises(ValidationError):
            ToyConfig(**bad)


def test_an_old_name_still_loads_and_the_omitted_field_comes_from_the_builder():
    cfg = ToyConfig.model_validate({"corner_hz": 4.0, "mode": "b"})
    assert cfg.corner_per_s == 4.0 and "corner_hz" not in cfg.model_dump()
    assert cfg.params().dt_s == 0.005  # the dataclass's default
    assert cfg.params(dt_s=0.001) == Toy(gain=2.0, ticks=3, corner_per_s=4.0, mode="b", dt_s=0.001)


def test_the_dataclass_checks_run_when_the_config_is_read():
    with pytest.raises(ValidationError, match="mode 'b' needs corner_per_s"):
        ToyConfig(mode="b")


def test_what_the_config_cannot_read_is_refused_when_the_model_is_made():
    @dataclass
    class NoDefault:
        x: float

    @dataclass
    class OddRange:
        x: Annotated[float, MultipleOf(2)] = 2.0

    with pytest.raises(TypeError, match="NoDefault.x has no default"):
        params_model(NoDefault)
    with pytest.raises(TypeError, match="OddRange.x: the config reads Gt, Ge, Lt and Le"):
        params_model(OddRange)
    with pytest.raises(TypeError, match="Toy has no field nope"):
        params_model(Toy, omit=("nope",))


# each part of the trial config and the dataclass it builds, less the fields the builder sets
PARTS = [
    (C.ModulationConfig, ModulationParams, {"omega_min_per_s"}),
    (C.ContactConfig, ContactParams, {"wipe"}),
    (C.WipeConfig, WipePattern, set()),
    (C.HysteresisConfig, HysteresisParams, set()),
    (C.SwitchedConfig, SwitchedParams, {"dt_s"}),
    (C.ReachConfig, ReachParams, set()),
    (C.SensorFaultsConfig, SensorFaults, set()),
    (C.LinkFaultsConfig, LinkFaults, set()),
]


@pytest.mark.parametrize("model, params, omitted", PARTS, ids=[p[0].__name__ for p in PARTS])
def test_the_trial_configs_parts_take_their_fields_from_their_dataclasses(model, params, omitted):
    fields = {f.name: f for f in dataclasses.fields(params)}
    own = [name for name in fields if name not in omitted]
    assert list(model.model_fields)[: len(own)] == own  # the dataclass's fields first, in its order
    for name in own:
        assert model.model_fields[name].default == fields[name].default, name
    assert model().params() == params()  # the defaults build the dataclass's defaults
