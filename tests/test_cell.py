"""The cell as a robot knows it (issue 20): per-trial draws, registration errors beside eta, contact seen by
the wrist sensor, the DS on the measured state, the compliances in series with the contact (the sheet,
the elastic joints), the arm's drop test, and the cell preset."""

import json
import math
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from iiwa_wipe.experiments.campaign import load_campaign, plan
from iiwa_wipe.experiments.cli import app
from iiwa_wipe.experiments.configs import ConfigError
from iiwa_wipe.scenes.compliance import Panel, panel_for
from iiwa_wipe.scenes.surfaces import SURFACES
from iiwa_wipe.sim.config import TrialConfig
from iiwa_wipe.sim.trial import build
from iiwa_wipe.sim.trial.build import scene_for, setup_trial
from iiwa_wipe.sim.trial.geometry import trial_surfaces
from iiwa_wipe.sim.trial.loop import run_trial

ROOT = Path(__file__).resolve().parents[1]
runner = CliRunner()
SHORT = {
    "start": {"lateral_m": [0.01, 0.01], "height_min_m": 0.052, "height_max_m": 0.062},
    "approach_timeout_s": 3.0,
    "contact": {"settle_s": 0.1},
    "wipe": {"duration_s": 0.2},
}
DRAWS = """
name = "draws"
trials = 3
sinks = []
[defaults]
approach_timeout_s = 3.0
[defaults.start]
lateral_m = [0.01, 0.01]
height_min_m = 0.052
height_max_m = 0.062
[defaults.contact]
settle_s = 0.1
[defaults.wipe]
duration_s = 0.2
[setups.plate]
scene = "plane"
[draws]
surface_error_m = { uniform = [-0.002, 0.002] }
"faults.sensor.bias_n" = { normal = [0.0, 0.3], clip = [-0.5, 0.5] }
"faults.link.delay_ticks" = { choice = [0, 1] }
[sweep]
"contact.restitution" = [0.3, 0.5]
"""


def _write(tmp_path, text, name="c.toml"):
    path = tmp_path / name
    path.write_text(text)
    return path


def test_draws_give_each_trial_its_own_value_recorded_and_the_same_on_a_rerun(tmp_path):
    cfg_path = _write(tmp_path, DRAWS)
    out = tmp_path / "o"
    r = runner.invoke(app, ["campaign", str(cfg_path), "--out", str(out), "--workers", "1"])
    assert r.exit_code == 0, r.output
    cfg = load_campaign(cfg_path)
    seen = {}
    for run in cfg.runs():
        for i in range(3):
            d = out / "trials" / run / f"{i:04d}"
            config = json.loads((d / "config.json").read_text())
            record = json.loads((d / "metrics.json").read_text())
            drawn = (
                config["surface_error_m"],
                config["faults"]["sensor"]["bias_n"],
                config["faults"]["link"]["delay_ticks"],
            )
            assert record["drawn"] == dict(zip(cfg.draws, drawn, strict=True))
            assert -0.002 <= drawn[0] <= 0.002 and -0.5 <= drawn[1] <= 0.5 and drawn[2] in (0, 1)
            seen.setdefault(i, set()).add(drawn)
    assert all(len(v) == 1 for v in seen.values())  # the sweep's points share their trials' draws
    assert len({next(iter(v)) for v in seen.values()}) == 3  # the trials' draws differ
    summary = json.loads((out / "summary.json").read_text())
    spread = next(iter(summary.values()))["draws"]["surface_error_m"]
    assert spread["min"] < spread["mean"] < spread["max"]
    # a rerun draws the same: the plan's configs are the files'
    again = plan(cfg, out, resume=True, sinks=())
    assert again.to_run == 0 and again.kept == 6


def test_a_fields_draws_do_not_move_with_another_fields():
    from iiwa_wipe.experiments.campaign.draws import Draw, draw

    a = draw({"x": Draw(uniform=(0, 1)), "y": Draw(normal=(0, 1))}, 7)
    b = draw({"x": Draw(uniform=(0, 1)), "y": Draw(normal=(5, 2))}, 7)
    c = draw({"x": Draw(uniform=(0, 1))}, 7)
    assert a[0] == b[0] == c[0] and a[1] != b[1]


def test_bad_draws_are_named(tmp_path):
    for bad, match in (
        ("seed = { uniform = [0, 9] }", "the seed is the plan's"),
        ("surface_error_m = { uniform = [0.002, -0.002] }", "lo < hi"),
        ("surface_error_m = { uniform = [0, 1], normal = [0, 1] }", "exactly one"),
        ('"contact.restitution" = { uniform = [0.2, 0.4] }', "either swept or drawn"),
        ("surface_error_m = { normal = [0.0, 0.5] }", "trial .* with the draws"),  # past |eta| < rho
    ):
        text = DRAWS.split("[draws]")[0] + "[draws]\n" + bad + '\n[sweep]\n"contact.restitution" = [0.3]\n'
        with pytest.raises(ConfigError, match=match):
            c = load_campaign(_write(tmp_path, text))
            plan(c, tmp_path / "p", trials=40)


def test_a_tilted_and_shifted_registration_moves_the_model_and_the_ds_frame():
    cfg = TrialConfig(surface_tilt_deg=2.0, surface_tilt_axis_deg=90.0, surface_shift_t1_m=0.01, **SHORT)
    true_surface, model = trial_surfaces(cfg)
    aim = np.asarray(cfg.surface_spec().position_m)
    n_true, n_model = true_surface.gradient(aim), model.gradient(aim)
    assert float(n_true @ n_model) == pytest.approx(math.cos(math.radians(2.0)), abs=1e-12)
    setup = setup_trial(cfg)
    frame = setup.controller.frame
    np.testing.assert_allclose(frame[:, 2], n_model, atol=1e-12)  # the DS's frame is the model's
    assert abs(model.gamma(aim - 0.01 * frame[:, 0])) < 1e-3  # the model's aim point, 1 cm back along t1
    r = run_trial(cfg)
    assert r.metrics["time_to_contact"] is not None
    plain = setup_trial(TrialConfig(**SHORT))
    np.testing.assert_array_equal(plain.x0, setup_trial(TrialConfig(surface_tilt_deg=0.0, **SHORT)).x0)


def test_contact_seen_by_the_sensor_switches_on_the_tared_force():
    cfg = TrialConfig(contact_detection="sensor", contact_threshold_n=5.0, **SHORT)
    r = run_trial(cfg)
    c, p = r.control, r.physics
    k = int(np.flatnonzero(c.phase > 0)[0])  # the first tick in the press
    assert c.force_meas[k] > 5.0 >= c.force_meas[k - 1]  # the tick the sensor read above the threshold
    first_touch = p.time_s[np.flatnonzero(p.contact_count > 0)[0]]
    assert c.time_s[k] >= first_touch  # never before the tool touches


def test_reset_to_the_measured_state_the_ds_is_the_encoder_tip_and_its_filtered_velocity():
    cfg = TrialConfig(modulation={"state": "reset_to_measured", "velocity_filter_hz": None}, **SHORT)
    r = run_trial(cfg)
    c = r.control
    np.testing.assert_array_equal(c.x_ref, c.x_meas)  # no encoder noise: the encoder tip is the measured tip
    np.testing.assert_allclose(c.v_ref[1:], np.diff(c.x_meas, axis=0) / cfg.control_dt_s, atol=1e-12)
    noisy = TrialConfig(modulation={"state": "reset_to_measured"}, faults={"encoder_noise_rad": 1e-4}, **SHORT)
    noisy = run_trial(noisy)
    assert np.abs(noisy.control.x_ref - noisy.control.x_meas).max() > 1e-5  # the DS sees the noise


def test_the_panel_is_the_handbook_plate_and_the_scene_carries_it():
    p = Panel(thickness_m=0.001, span_m=0.4, loss_factor=0.02)
    d = 207e9 * 1e-9 / (12 * (1 - 0.09))
    assert p.stiffness_n_per_m == pytest.approx(d / (0.00560 * 0.16))
    assert p.omega_per_s == pytest.approx(35.99 / 0.16 * math.sqrt(d / (7850 * 0.001)))
    assert p.mass_kg == pytest.approx(p.stiffness_n_per_m / p.omega_per_s**2)
    assert 0.1 < p.mass_kg / (7850 * 0.001 * 0.16) < 0.2  # about a seventh of the plate's mass
    fender = panel_for("fender", 0.45)
    flat = Panel(thickness_m=SURFACES["fender"].panel["thickness_m"], span_m=0.5, loss_factor=0.01)
    assert fender.stiffness_n_per_m == pytest.approx(math.sqrt(flat.stiffness_n_per_m * flat.shell_bound_n_per_m(0.45)))
    cfg = TrialConfig(scene="fender", tool="plastic", sheet={"model": "panel"}, **SHORT)
    m = scene_for(cfg).model
    import mujoco

    j = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, "sheet")
    assert m.jnt_stiffness[j] == pytest.approx(fender.stiffness_n_per_m)
    assert m.dof_damping[m.jnt_dofadr[j]] == pytest.approx(fender.damping_ns_per_m)
    assert m.body_mass[m.jnt_bodyid[j]] == pytest.approx(fender.mass_kg)


def test_the_sheet_moves_under_the_press_and_the_gap_rule_follows_it():
    r = run_trial(TrialConfig(scene="fender", tool="plastic", controller_surface="tangent_plane",
                              sheet={"model": "panel"}, **SHORT))  # fmt: skip
    offset = r.physics.surface_offset_m
    k = panel_for("fender", 0.45).stiffness_n_per_m
    pressing = r.physics.time_s > r.physics.time_s[-1] - 0.05
    force = np.mean(-r.physics.contact_force_n[pressing] @ r.config.surface_spec().rotation[:, 2])
    assert np.mean(offset[pressing]) == pytest.approx(-force / k, rel=0.1)  # pressed in by F / k
    assert r.metrics["contact_fraction_after_impact"] > 0.9


def test_elastic_joints_put_the_servo_on_rotors_behind_springs():
    import mujoco

    cfg = TrialConfig(joints={"model": "elastic", "stiffness_scale": 2.0}, **SHORT)
    scene = scene_for(cfg)
    m = scene.model
    spec = scene.robot.elastic_joints
    for i, joint in enumerate(scene.robot.joints):
        rotor = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, "rotor_" + joint)
        assert m.actuator_trnid[scene.pos_actuators[i], 0] == rotor
        tendon = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_TENDON, "spring_" + joint)
        assert m.tendon_stiffness[tendon] == pytest.approx(2.0 * spec.stiffness_nm_per_rad[i])  # scaled x2
        assert m.dof_armature[m.jnt_dofadr[rotor]] == pytest.approx(spec.rotor_inertia_kgm2[i])
    assert list(scene.joint_qpos_adr) == list(range(scene.robot.nq))  # the arm's joints keep their addresses
    r = run_trial(cfg)
    assert r.metrics["time_to_contact"] is not None
    with pytest.raises(ValueError, match="no elastic-joint figures"):
        build.elastic_joints(TrialConfig(robot="panda", joints={"model": "elastic"}))


def test_on_the_arm_the_material_alone_keeps_its_restitution():
    """The servoed arm adds no dissipation: the tool rebounds with its pair's e (steel on steel 0.6)."""
    from iiwa_wipe.sim.droptest.arm import arm_drop, drop_config

    for speed in (0.01, 0.1):
        r = arm_drop(drop_config("metal", "plane", "material", speed), speed, "material")
        assert r.speed_in_mps == pytest.approx(speed, rel=0.1)
        assert r.restitution == pytest.approx(0.6, abs=0.1) and r.contact_ms < 3.0


def test_the_cell_presets_load_with_every_figure_drawn_where_they_say():
    cell = load_campaign(ROOT / "experiments" / "campaigns" / "table1_cell.toml")
    assert set(cell.draws) == {"surface_error_m", "surface_tilt_deg", "surface_tilt_axis_deg", "surface_shift_t1_m",
                               "surface_shift_t2_m", "faults.sensor.bias_n"}  # fmt: skip
    t = cell.trial_config("metal_tool_on_plate", 4)
    assert (t.sheet.model, t.joints.model, t.contact_detection) == ("panel", "elastic", "sensor")
    assert t.modulation.eta_bar_m >= abs(t.surface_error_m) and t.faults.link.delay_ticks == 1
    faults = load_campaign(ROOT / "experiments" / "campaigns" / "table1_cell_faults.toml")
    f = faults.trial_config("metal_tool_on_plate", 4)
    assert (f.sheet.model, f.joints.model) == ("rigid", "rigid") and f.surface_error_m == t.surface_error_m
    table1 = load_campaign(ROOT / "experiments" / "campaigns" / "table1.toml").trial_config("metal_tool_on_plate", 4)
    assert (t.seed, t.start) == (table1.seed, table1.start)  # the same trials, in a real cell
    compare = load_campaign(ROOT / "experiments" / "campaigns" / "cell_compare.toml")
    assert len(compare.runs()) == 20
