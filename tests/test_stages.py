"""sim/stages.py: the stages between the physics and the controller, one interface each, and the loop
composing whatever stages it is given."""

import numpy as np
import pytest

from iiwa_wipe.sim.config import TrialConfig
from iiwa_wipe.sim.faults import CommandLink, LinkFaults, SensorFaults, WristSensor
from iiwa_wipe.sim.stages import DirectLink, FaultyLink, IdealSensor, SampledSensor, Stages, trial_stages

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
    ideal = trial_stages(TrialConfig(), n_sub=20, max_ticks=10)
    assert isinstance(ideal.sensor, IdealSensor) and isinstance(ideal.link, DirectLink)
    faulted = trial_stages(TrialConfig(faults={"sensor": {"noise_n": 0.5}, "link": {"delay_ticks": 1}}), 20, 10)
    assert isinstance(faulted.sensor, SampledSensor) and isinstance(faulted.link, FaultyLink)


def test_the_loop_runs_whatever_stages_it_is_given(monkeypatch):
    from iiwa_wipe.sim.trial import loop

    class Holding(DirectLink):  # a link that never delivers: the servo holds the start pose
        def send(self, tick, command, in_contact):
            return None

        def counts(self):
            return {"held_by_test": True}

    monkeypatch.setattr(loop, "trial_stages", lambda cfg, n_sub, max_ticks: Stages(IdealSensor(n_sub), Holding()))
    result = loop.run_trial(TrialConfig.model_validate(SHORT))
    assert result.info["held_by_test"] and result.metrics["time_to_contact"] is None
    moved = np.abs(result.control.q_meas - result.control.q_meas[0]).max()
    assert moved < 1e-3  # the arm stayed where it started
