"""sim/trial/build.py: a config's values made into a trial's parts; the config itself holds values only."""

import pytest

from iiwa_wipe.controllers.transition import ContactParams
from iiwa_wipe.scenes.surfaces import SURFACES
from iiwa_wipe.sim.bounces import bounce_rules
from iiwa_wipe.sim.config import TrialConfig
from iiwa_wipe.sim.trial import build

BUILDERS = (
    "panel", "elastic_joints", "servo", "modulation_params", "contact_pair", "contact_params", "normal_axis", "plugin",
)  # fmt: skip


def test_the_config_builds_nothing():
    # every part is made in sim/trial/build.py, none by the config model (config is data)
    for name in BUILDERS:
        assert callable(getattr(build, name))
        assert not hasattr(TrialConfig, name), f"TrialConfig.{name} is back"


def test_a_baseline_holds_the_contact_force_target_or_the_default_where_the_config_holds_a_depth():
    held = build.normal_axis(TrialConfig(controller="switched", contact={"force_target_n": 22.0}))
    assert held.force_target_n == 22.0
    depth = build.normal_axis(TrialConfig(controller="switched", contact={"force_target_n": None}))
    assert depth.force_target_n == ContactParams().force_target_n == build.BASELINE_FORCE_FALLBACK_N
    assert build.normal_axis(TrialConfig(controller="modulated")) is None


def test_a_baseline_table_checks_its_own_tick():
    # Appendix A's force filter at gamma1 x dt > 0.5 is refused, and only while the switched law runs
    fast = {"switched": {"profile": "appendix_a", "gamma1_per_s": 150.0}}
    with pytest.raises(ValueError, match="too fast for Appendix A"):
        TrialConfig(controller="switched", baselines=fast)
    assert TrialConfig(controller="switched", baselines=fast, control_rate_hz=400.0).baselines.switched.gamma1_per_s
    assert TrialConfig(controller="modulated", baselines=fast).controller == "modulated"


def test_each_surface_aims_where_its_registry_entry_says():
    for scene, kind in SURFACES.items():  # no shipped arm's spec moves the aim
        assert TrialConfig(scene=scene).surface_spec().position_m == kind.aim_m
    assert TrialConfig(scene="plate", surface_position_m=(0.5, 0.1, 0.3)).surface_spec().position_m == (0.5, 0.1, 0.3)


def test_the_faults_and_the_rules_follow_the_config():
    clean = TrialConfig()
    assert not clean.faults.sensor.params().active and not clean.faults.link.params().active
    noisy = TrialConfig(faults={"sensor": {"noise_n": 1.0}})
    assert noisy.faults.sensor.params().active
    assert bounce_rules(noisy).sensor_threshold_n > bounce_rules(clean).sensor_threshold_n
    known = TrialConfig(surface_error_m=0.004, faults={"eta_bar_known": True})
    assert build.modulation_params(known).eta_bar_m == 0.004
