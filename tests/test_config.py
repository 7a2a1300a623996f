"""Bad configuration is an error that names the problem."""

import pytest
from pydantic import ValidationError

from iiwa_wipe.experiments.configs import ConfigError, load_mapping, trial_config
from iiwa_wipe.sim.config import TrialConfig


def test_defaults_validate():
    cfg = TrialConfig()
    assert cfg.substeps == 20 and cfg.control_dt_s == pytest.approx(0.005)


@pytest.mark.parametrize(
    "override, needle",
    [
        ({"no_such_key": 1}, "no_such_key: unknown key"),
        ({"modulation": {"rho": 0.05}}, "modulation.rho: unknown key"),
        ({"seed": -1}, "seed"),
        ({"modulation": {"delta_mps": 0.01}}, "delta_mps"),
        ({"modulation": {"rho_m": 0.05, "eta_bar_m": 0.06}}, "eta_bar"),
        ({"control_rate_hz": 300.0}, "whole multiple"),
        ({"physics_dt_s": 0.002}, "physics_dt_s"),
        ({"scene": "torus"}, "scene"),
        ({"contact": {"press_depth_m": 0.5}}, "press_depth_m"),
        ({"contact": {"force_target_n": -1.0}}, "force_target_n"),
        ({"wipe": {"pattern": "zigzag"}}, "wipe.pattern"),
    ],
)
def test_bad_values_name_the_field(override, needle):
    with pytest.raises(ConfigError, match=needle):
        trial_config(override, "test")


def test_configs_are_frozen():
    cfg = TrialConfig()
    with pytest.raises(ValidationError):
        cfg.seed = 3


def test_config_files(tmp_path):
    good = tmp_path / "t.toml"
    good.write_text('scene = "fender"\n[modulation]\nrho_m = 0.04\n')
    cfg = trial_config(load_mapping(good), str(good))
    assert cfg.scene == "fender" and cfg.modulation.rho_m == 0.04
    with pytest.raises(ConfigError, match="not found"):
        load_mapping(tmp_path / "missing.toml")
    bad = tmp_path / "b.toml"
    bad.write_text("scene = \n")
    with pytest.raises(ConfigError, match="cannot parse"):
        load_mapping(bad)
    with pytest.raises(ConfigError, match=r"\.toml or \.json"):
        load_mapping(good.rename(tmp_path / "t.yaml"))


def test_an_engine_is_named_from_the_list_and_the_compiled_one_is_the_default():
    with pytest.raises(ValidationError, match="'python' or 'numba'"):
        TrialConfig(engine="fortran")
    assert TrialConfig().engine == "numba" and TrialConfig(engine="python").engine == "python"
