"""sim/stages/: the stages between the physics and the controller, one interface a slot, registered by
their modules and found without a list; the loop composing whatever stages it is given."""

from dataclasses import replace

import numpy as np
import pytest

from iiwa_wipe.sim.config import TrialConfig
from iiwa_wipe.sim.stages import (
    STAGES,
    DirectLink,
    FaultyLink,
    IdealSensor,
    SampledSensor,
    StageContext,
    ToolLoad,
    trial_stages,
)
from iiwa_wipe.sim.stages.link import CommandLink, LinkFaults
from iiwa_wipe.sim.stages.sensor import SensorFaults, WristSensor
from iiwa_wipe.sim.trial.build import build_trial

CTX = StageContext(n_sub=20, max_ticks=10, dt_s=0.005, n_joints=7, tool_mass_kg=0.5, gravity_mps2=(0, 0, -9.81))
SHORT = {"start": {"lateral_m": [0.01, 0.01], "height_min_m": 0.08, "height_max_m": 0.09},
         "wipe": {"duration_s": 0.2}, "contact": {"settle_s": 0.1}, "approach_timeout_s": 0.5}  # fmt: skip


def test_the_ideal_stages_are_the_tick_mean_and_every_command_at_once():
    s = IdealSensor(20)
    assert s.read(0, np.arange(20.0)) == pytest.approx(9.5) and s.readings(3) is None
    assert DirectLink().send(4, ("q", "qd"), False) == ("q", "qd") and DirectLink().counts() == {}


def test_the_sampled_sensor_records_each_reading_for_its_sample_period():
    sensor = WristSensor(SensorFaults(sampled=True, bias_n=1.0), 1000.0, 0.00025, seed=0, max_samples=10)
    stage = SampledSensor(sensor, max_ticks=2, n_sub=20)
    assert stage.read(0, np.full(20, 2.0)) == pytest.approx(3.0)  # the newest reading, with its bias
    assert np.allclose(stage.readings(1), 3.0) and stage.readings(1).size == 20


def test_the_faulty_link_delays_and_counts():
    link = FaultyLink(CommandLink(LinkFaults(delay_ticks=1), seed=0, max_ticks=5))
    assert link.send(0, "a", False) is None  # nothing has arrived yet: hold
    assert link.send(1, "b", False) == "a"
    assert link.counts() == {"commands_sent": 2, "commands_lost": 0, "ticks_held": 1}


def test_the_config_picks_the_stages():
    ideal = trial_stages(TrialConfig(), CTX)
    assert isinstance(ideal.sensor, IdealSensor) and isinstance(ideal.link, DirectLink)
    assert isinstance(ideal.load, ToolLoad) and ideal.load.mass == 0.5 and ideal.encoders is None
    faulted = trial_stages(TrialConfig(faults={"sensor": {"noise_n": 0.5}, "link": {"delay_ticks": 1}}), CTX)
    assert isinstance(faulted.sensor, SampledSensor) and isinstance(faulted.link, FaultyLink)
    measured = trial_stages(TrialConfig(modulation={"state": "measured"}, faults={"tool_mass_scale": 2.0}), CTX)
    assert measured.encoders is not None and measured.load.mass == 1.0
    assert type(ideal.detector).__name__ == "SimulatorContact"
    sensed = trial_stages(TrialConfig(contact_detection="sensor", contact_threshold_n=3.0), CTX).detector
    assert sensed.detect(3.5, np.zeros(20)) and not sensed.detect(2.5, np.ones(20))  # the force, not MuJoCo's
    assert ideal.detector.detect(99.0, np.zeros(20)) is False and ideal.detector.detect(0.0, np.eye(1)[0]) is True


def test_the_load_data_remove_the_tools_weight_and_inertia():
    load = ToolLoad(0.5, (0.0, 0.0, -9.81), dt_s=0.005)
    axis = np.array([0.0, 0.0, -1.0])  # the tool points down
    assert load.force(-4.905, np.zeros(3), axis) == pytest.approx(0.0)  # at rest: the weight tared away
    # accelerating down (along the axis) at 2 m/s^2 over a tick: the sensor carries m a = 1 N less of the
    # weight, and the stage takes that off too
    assert load.force(-4.905 + 1.0, np.array([0.0, 0.0, -0.01]), axis) == pytest.approx(0.0)
    assert load.force(-4.905, np.array([0.0, 0.0, -0.01]), axis) == pytest.approx(0.0)  # steady speed: no inertia


@pytest.fixture
def extra_link():
    """A fault registered as a new module of sim/stages/ would register it (removed after the test)."""
    held = []

    @STAGES.register("never_delivers", slot="link")
    def never_delivers(cfg, ctx):  # on for one seed only (a test's own switch)
        return Holding() if cfg.seed == 4242 else None

    class Holding(DirectLink):
        def send(self, tick, command, in_contact):
            held.append(tick)

    yield held
    STAGES.unregister("never_delivers")


def test_a_registered_stage_is_found_without_a_list_and_two_for_one_slot_are_refused(extra_link):
    link = trial_stages(TrialConfig(seed=4242), CTX).link
    assert type(link).__name__ == "Holding" and link.send(3, "c", False) is None and extra_link == [3]
    assert isinstance(trial_stages(TrialConfig(), CTX).link, DirectLink)  # off: the ideal link
    with pytest.raises(ValueError, match="2 stages for the link"):  # with the faulty link on too
        trial_stages(TrialConfig(seed=4242, faults={"link": {"delay_ticks": 1}}), CTX)
    with pytest.raises(ValueError, match="unknown stage slot"):
        STAGES.register("camera", lambda cfg, ctx: None, slot="camera")


def test_the_loop_runs_whatever_stages_it_is_given():
    from iiwa_wipe.sim.trial import loop

    class Holding(DirectLink):  # a link that never delivers: the servo holds the start pose
        def send(self, tick, command, in_contact):
            return None

        def counts(self):
            return {"held_by_test": True}

    cfg = TrialConfig.model_validate(SHORT)
    built = build_trial(cfg)
    result = loop.run_trial(cfg, trial=replace(built, stages=replace(built.stages, link=Holding())))
    assert result.info["held_by_test"] and result.metrics["time_to_contact"] is None
    moved = np.abs(result.control.q_meas - result.control.q_meas[0]).max()
    assert moved < 1e-3  # the arm stayed where it started
