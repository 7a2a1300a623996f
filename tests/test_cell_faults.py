"""The fault models of a real cell (sim/faults.py) on signals checked by hand, and in the loop."""

import math

import mujoco
import numpy as np
import pytest

from iiwa_wipe.sim.bounces import bounce_rules
from iiwa_wipe.sim.config import TrialConfig
from iiwa_wipe.sim.stages.link import CommandLink, LinkFaults
from iiwa_wipe.sim.stages.sensor import SensorFaults, WristSensor
from iiwa_wipe.sim.trial import build
from iiwa_wipe.sim.trial.build import scene_for
from iiwa_wipe.sim.trial.geometry import trial_surfaces
from iiwa_wipe.sim.trial.loop import run_trial

RATE, DT = 1000.0, 0.00025  # 4 physics steps a sample


def _sensor(seed=0, n=20000, **faults) -> WristSensor:
    return WristSensor(SensorFaults(**faults), RATE, DT, seed, n)


def test_sensor_noise_has_its_sigma_and_comes_from_the_seed():
    zeros = np.zeros(4 * 20000)
    a = _sensor(noise_n=2.0).feed(zeros)
    assert abs(a.mean()) < 0.05 and a.std() == pytest.approx(2.0, rel=0.03)
    assert np.array_equal(a, _sensor(noise_n=2.0).feed(zeros))  # same seed, same noise
    assert not np.array_equal(a, _sensor(seed=1, noise_n=2.0).feed(zeros))
    chunked = _sensor(noise_n=2.0)
    parts = np.concatenate([chunked.feed(zeros[i : i + 20]) for i in range(0, zeros.size, 20)])
    assert np.array_equal(parts, a)  # fed tick by tick, as the loop does: the same readings


def test_sensor_bias_drift_sampling_and_filter_by_hand():
    steps = np.repeat(np.arange(10.0), 4)  # the true force steps up by 1 N each sample period
    np.testing.assert_array_equal(_sensor(sampled=True).feed(steps), np.arange(10.0))  # period means
    out = _sensor(bias_n=1.0, drift_n_per_s=0.5).feed(np.zeros(4 * 10))
    np.testing.assert_allclose(out, 1.0 + 0.5 * np.arange(1, 11) / RATE, rtol=0, atol=1e-15)
    step = np.concatenate([np.zeros(4), np.ones(4 * 50)])  # a 1 N step after the first sample
    y = _sensor(filter_hz=50.0).feed(step)
    alpha = 1.0 - math.exp(-2 * math.pi * 50.0 / RATE)
    np.testing.assert_allclose(y, 1.0 - (1.0 - alpha) ** np.arange(51), atol=1e-12)
    with pytest.raises(ValueError, match="whole sample periods"):
        _sensor(sampled=True).feed(np.zeros(6))


def _link(**faults) -> CommandLink:
    return CommandLink(LinkFaults(**faults), seed=0, max_ticks=200)


def test_a_delayed_command_arrives_k_ticks_late():
    for k in (1, 3):
        link = _link(delay_ticks=k)
        got = [link.exchange(t, t, False) for t in range(10)]
        assert got == [None] * k + list(range(10 - k))


def test_a_dropped_cycle_holds_and_a_burst_at_contact_holds_five():
    link = _link(drop_rate=0.5)
    got = [link.exchange(t, t, False) for t in range(200)]
    lost = np.flatnonzero(link.lost)
    assert 70 < lost.size < 130 and all(got[t] is None for t in lost)
    assert all(got[t] == t for t in range(200) if t not in set(lost))
    assert link.counts() == {"commands_sent": 200, "commands_lost": lost.size, "ticks_held": lost.size}
    link = _link(drop_burst_at_contact=5)
    got = [link.exchange(t, t, t >= 7) for t in range(20)]
    assert got == list(range(7)) + [None] * 5 + list(range(12, 20))


def test_jitter_delivers_the_newest_command_and_never_an_older_one():
    link = _link(delay_ticks=1, jitter_ticks=2)
    got = [link.exchange(t, t, False) for t in range(200)]
    applied = [g for g in got if g is not None]
    assert applied == sorted(set(applied)) and len(applied) < 200  # in order; superseded ones skipped
    for t, g in enumerate(got):
        assert g is None or 1 <= t - g <= 3


def test_a_held_cycle_keeps_the_servo_reference_where_it_was():
    cfg = TrialConfig()
    scene = scene_for(cfg)
    m, d = scene.model, mujoco.MjData(scene.model)
    d.act[scene.pos_act_adr] = np.linspace(-0.5, 0.5, 7)
    d.ctrl[scene.pos_actuators] = 0.3  # a ramping reference
    mujoco.mj_step(m, d, nstep=cfg.substeps)
    moved = d.act[scene.pos_act_adr].copy()
    assert np.all(np.abs(moved - np.linspace(-0.5, 0.5, 7)) > 1e-3)
    d.ctrl[scene.pos_actuators] = 0.0  # what the loop sets when no command arrived
    d.ctrl[scene.vel_actuators] = 0.0
    mujoco.mj_step(m, d, nstep=cfg.substeps)
    np.testing.assert_array_equal(d.act[scene.pos_act_adr], moved)


def test_eta_moves_the_true_surface_by_exactly_eta():
    rng = np.random.default_rng(0)
    x = rng.uniform([0.4, -0.1, 0.1], [0.8, 0.1, 0.4], size=(50, 3))
    for eta in (-0.01, 0.004):
        true, model = trial_surfaces(TrialConfig(surface_error_m=eta))
        np.testing.assert_allclose(model.gamma(x) - true.gamma(x), eta, atol=1e-15)


def test_eta_moves_the_contact_by_eta_in_the_controllers_frame():
    at_contact = {}
    for eta in (0.0, 0.004):
        cfg = TrialConfig(seed=2, surface_error_m=eta, faults={"eta_bar_known": True})
        r = run_trial(cfg)
        first = int(np.flatnonzero(r.physics.contact_count > 0)[0])
        at_contact[eta] = float(trial_surfaces(cfg)[1].gamma(r.physics.tip_pos_m[first]))
        assert build.modulation_params(r.config).eta_bar_m == eta  # eta_bar = |eta|, known
    assert at_contact[0.004] - at_contact[0.0] == pytest.approx(0.004, abs=5e-5)


def test_faults_are_off_by_default_and_reproducible_when_on():
    clean = TrialConfig()
    assert not clean.faults.sensor.params().active and not clean.faults.link.params().active
    assert build.servo(clean) is None
    cfg = TrialConfig(seed=4, faults={"sensor": {"noise_n": 1.0}, "link": {"drop_rate": 0.02}})
    a, b = run_trial(cfg), run_trial(cfg)
    assert a.metrics == b.metrics and np.array_equal(a.physics.sensor_reading_n, b.physics.sensor_reading_n)
    assert a.info["commands_lost"] > 0 and run_trial(clean).physics.sensor_reading_n is None
    # the sensor count threshold follows the noise the robot sees: 3 sigma, in quadrature with the floor
    assert bounce_rules(cfg).sensor_threshold_n == pytest.approx(3 * math.hypot(clean.sensor_noise_n, 1.0))
    assert bounce_rules(clean).sensor_threshold_n == 3 * clean.sensor_noise_n


def test_model_error_faults_reach_the_scene_and_the_load_data():
    cfg = TrialConfig(faults={"servo_gain_scale": 0.5}, contact={"friction": 0.1})
    scene = scene_for(cfg)
    base = scene_for(TrialConfig())
    kp = scene.model.actuator_gainprm[scene.pos_actuators, 0]
    np.testing.assert_allclose(kp, 0.5 * base.model.actuator_gainprm[base.pos_actuators, 0])
    assert (
        build.contact_pair(cfg).friction[0] == 0.1
        and build.contact_pair(cfg).friction[1:] == build.contact_pair(TrialConfig()).friction[1:]
    )
    with pytest.raises(ValueError, match="whole number of sensor periods"):
        TrialConfig(sensor_rate_hz=1500.0, physics_dt_s=1 / 12000, faults={"sensor": {"noise_n": 1.0}})


def test_one_faults_draws_do_not_move_with_anothers_setting():
    alone = CommandLink(LinkFaults(drop_rate=0.1), seed=3, max_ticks=500)
    with_jitter = CommandLink(LinkFaults(drop_rate=0.1, jitter_ticks=2), seed=3, max_ticks=500)
    assert np.array_equal(alone.lost, with_jitter.lost)
    a = WristSensor(SensorFaults(noise_n=1.0), RATE, DT, 3, 100).disturbance
    b = WristSensor(SensorFaults(noise_n=1.0, bias_n=0.5), RATE, DT, 3, 100).disturbance
    np.testing.assert_allclose(b - a, 0.5, atol=1e-12)
