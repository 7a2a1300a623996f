"""Full iiwa trials: the modulated DS meets the surface at |delta| (the exact flow realises Proposition
1's design; the contact's restitution then decides whether it bounces); the nominal DS hits harder."""

import mujoco
import numpy as np
import pytest

from iiwa_wipe.sim.config import TrialConfig
from iiwa_wipe.sim.trial.build import setup_trial
from iiwa_wipe.sim.trial.loop import run_trial

METRIC_KEYS = {
    "pre_transition_normal_velocity",
    "pre_contact_normal_velocity",
    "impacts",
    "stable",
    "peak_contact_force",
    "time_to_contact",
    "contact_fraction_after_impact",
    "controller",
    "scene",
    "tool",
    "seed",
}


@pytest.fixture(scope="module")
def plate_trials():
    return {
        c: run_trial(TrialConfig(scene="plane", tool="metal", controller=c, seed=0)) for c in ("modulated", "nominal")
    }


def test_modulated_trial_on_the_plate_with_the_metal_tool_touches_at_delta(plate_trials):
    r = plate_trials["modulated"]
    m = r.metrics
    delta = r.config.modulation.delta_mps
    assert METRIC_KEYS <= set(m)
    assert abs(m["pre_contact_normal_velocity"] - delta) < 0.002  # Proposition 1 meets delta at Gamma = 0
    assert m["pre_transition_normal_velocity"] < 20 * delta  # it entered fast and was slowed down
    assert m["contact_fraction_after_impact"] > 0.95
    assert (m["controller"], m["scene"], m["tool"], m["seed"]) == ("modulated", "plate", "metal", 0)


def test_the_semi_implicit_loop_arrives_early_and_touches_slower_than_delta():
    """The loop before the exact flow (docs/modulation.md): its reference reaches delta some Gamma0 omega
    dt early and law (7) brakes it further, so the same trial touches at a fraction of |delta|."""
    r = run_trial(TrialConfig(scene="plane", tool="metal", seed=0, modulation={"integrator": "semi_implicit"}))
    assert 0.5 * r.config.modulation.delta_mps < r.metrics["pre_contact_normal_velocity"] < 0


def test_nominal_ds_hits_much_faster_and_harder(plate_trials):
    mod, nom = plate_trials["modulated"].metrics, plate_trials["nominal"].metrics
    delta = plate_trials["modulated"].config.modulation.delta_mps
    assert nom["pre_contact_normal_velocity"] < 3 * delta
    assert abs(nom["pre_contact_normal_velocity"]) > 3 * abs(mod["pre_contact_normal_velocity"])
    assert nom["peak_contact_force"] > 3 * mod["peak_contact_force"]
    assert not nom["stable"]


def test_normal_velocity_stays_in_delta_zero_once_slowed():
    """Theorem 2 on the arm: after the DS state reaches delta in the transition region, its normal
    velocity stays in [delta, 0] until contact: with eta_bar = 3 mm it reaches delta at Gamma = 3 mm, and
    the true surface lies 1 cm beyond the model, so that the reference's whole way to Gamma = 0 is seen
    (on the surface the tool, ahead of its reference, touches first)."""
    r = run_trial(TrialConfig(scene="plane", tool="metal", seed=0, surface_error_m=-0.01, approach_timeout_s=2.0,
                              modulation={"eta_bar_m": 0.003}))  # fmt: skip
    c = r.control
    delta = r.config.modulation.delta_mps
    approach = (c.phase == 0) & (c.gamma_ref <= 0.05) & (c.gamma_ref > 1e-4)  # up to the modelled surface
    vn = c.vn_ref[approach]
    first = np.argmax(vn >= delta)
    assert first > 0
    assert np.all(vn[first:] >= delta - 1e-6) and np.all(vn[first:] <= 1e-6)


def test_lambda_rows_reproduce_the_imposed_normal_acceleration(plate_trials):
    c = plate_trials["modulated"].control
    lam = c.lam_rows()
    from iiwa_wipe.controllers.modulation import householder_basis

    for k in np.flatnonzero(c.weight > 1e-3)[::25]:
        q = householder_basis(c.q1[k])
        first_row_times_qtf = float(lam[k] @ (q.T @ c.f[k]))
        expected = c.weight[k] * c.n_accel[k] + (1 - c.weight[k]) * float(c.q1[k] @ c.f[k])
        assert first_row_times_qtf == pytest.approx(expected, rel=1e-9, abs=1e-9)


def test_ds_state_is_the_commanded_tip(plate_trials):
    """The exact flow's DS state is its own, which the commanded tip follows to within the IK's
    linearisation over a tick (micrometres); the semi-implicit loop's is the commanded tip itself."""
    r = plate_trials["modulated"]
    ik = setup_trial(r.config).ik
    c = r.control
    for k in (0, len(c.time_s) // 2, len(c.time_s) - 1):
        np.testing.assert_allclose(c.x_ref[k], ik.kinematics(c.q_cmd[k]).position_m, atol=5e-5)
        np.testing.assert_allclose(c.x_meas[k], ik.kinematics(c.q_meas[k]).position_m, atol=1e-12)
    semi = run_trial(r.config.model_copy(update={"modulation": r.config.modulation.model_copy(
        update={"integrator": "semi_implicit"})}))  # fmt: skip
    for k in (0, len(semi.control.time_s) // 2, len(semi.control.time_s) - 1):
        np.testing.assert_allclose(semi.control.x_ref[k], ik.kinematics(semi.control.q_cmd[k]).position_m, atol=1e-12)


def test_sensor_history_gives_every_physics_step(plate_trials):
    """The loop steps n_sub physics steps per call and reads them back from MuJoCo's sensor history;
    replaying its commands one mj_step at a time and reading mjData.sensordata gives the same record."""
    r = plate_trials["modulated"]
    setup = setup_trial(r.config)
    scene, q0 = setup.scene, setup.q0
    m, d = scene.model, mujoco.MjData(scene.model)
    d.qpos[scene.joint_qpos_adr] = q0
    d.act[scene.pos_act_adr] = q0
    mujoco.mj_forward(m, d)
    c, n_sub = r.control, r.config.substeps
    n = len(c.time_s) * n_sub
    sens, times = np.empty((n, m.nsensordata)), np.empty(n)
    j = 0
    for k in range(len(c.time_s)):
        d.act[scene.pos_act_adr] = c.q_cmd[k]
        d.ctrl[scene.pos_actuators] = c.qd_cmd[k]
        d.ctrl[scene.vel_actuators] = c.qd_cmd[k]
        for _ in range(n_sub):
            times[j] = d.time
            mujoco.mj_step(m, d)
            sens[j] = d.sensordata
            j += 1
    np.testing.assert_array_equal(times, r.physics.time_s)
    np.testing.assert_array_equal(sens[:, scene.sensor_slices["tip_pos"]], r.physics.tip_pos_m)
    np.testing.assert_array_equal(sens[:, scene.sensor_slices["tool_contact"]][:, 0], r.physics.contact_count)
    np.testing.assert_array_equal(sens[:, scene.sensor_slices["wrist_force"]], r.physics.wrist_force_n)
    assert np.all(np.diff(r.physics.time_s) > 0)


def test_same_seed_same_result_and_seeds_differ():
    a = run_trial(TrialConfig(seed=5, approach_timeout_s=1.0))
    b = run_trial(TrialConfig(seed=5, approach_timeout_s=1.0))
    c = run_trial(TrialConfig(seed=6, approach_timeout_s=1.0))
    assert a.metrics == b.metrics
    np.testing.assert_array_equal(a.physics.tip_pos_m, b.physics.tip_pos_m)
    assert a.info["start_tip_m"] != c.info["start_tip_m"]


@pytest.mark.parametrize("scene, tool", [("fender", "plastic"), ("plane", "plastic"), ("fender", "metal")])
def test_other_scenes_touch_at_delta(scene, tool):
    r = run_trial(TrialConfig(scene=scene, tool=tool, seed=0))
    assert abs(r.metrics["pre_contact_normal_velocity"] - r.config.modulation.delta_mps) < 0.002, r.metrics


@pytest.mark.parametrize(
    "scene, rpy, fast", [("plane", (0.0, -15.0, 30.0), False), ("plane", (20.0, 10.0, 0.0), False),
                         ("fender", (-10.0, 10.0, 45.0), True)]
)  # fmt: skip
def test_tilted_surfaces(scene, rpy, fast):
    """Regression: with IK damping 0.02 the damped null-space projection leaked the posture pull into
    the task and the DS stalled 0.2 mm above the (0, -15, 30) deg plate, or hit a (20, 10, 0) deg plate
    at -20 mm/s; the surface pose comes from config and any tilt must work like the level plate. The
    tilted fender's entry is 1.2 m/s, where the servo's lag lets the tool run ahead of its braking
    reference and touch at some 0.2 m/s (docs/cell.md): a tracking error Proposition 1 does not cover."""
    r = run_trial(TrialConfig(scene=scene, surface_rpy_deg=rpy, seed=1))
    m = r.metrics
    assert m["time_to_contact"] is not None and m["contact_fraction_after_impact"] > 0.6
    if fast:
        assert m["pre_transition_normal_velocity"] < -1.0 and m["pre_contact_normal_velocity"] < -0.1
    else:
        assert r.config.modulation.delta_mps - 0.002 <= m["pre_contact_normal_velocity"] < 0
