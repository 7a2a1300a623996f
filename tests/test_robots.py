"""Robots as data: the registry, a second arm (the Panda) through the whole pipeline, the scene export."""

import json
from pathlib import Path

import mujoco
import numpy as np
import pytest
from typer.testing import CliRunner

from iiwa_wipe.experiments.campaign import load_campaign, with_default
from iiwa_wipe.experiments.cli import app
from iiwa_wipe.robots import DEFAULT, ROBOTS, get_robot
from iiwa_wipe.scenes.builder import ServoSpec, build_scene
from iiwa_wipe.scenes.surfaces import SurfaceSpec
from iiwa_wipe.scenes.tools import METAL_TOOL
from iiwa_wipe.sim.config import TrialConfig
from iiwa_wipe.sim.record.mcap_read import read_trial_mcap
from iiwa_wipe.sim.trial import build
from iiwa_wipe.sim.trial.build import scene_for
from iiwa_wipe.sim.trial.loop import run_trial
from iiwa_wipe.sim.viewer_meshes import robot_primitives

ROOT = Path(__file__).resolve().parents[1]
runner = CliRunner()


def test_the_registry_names_every_arm_and_rejects_others():
    assert DEFAULT in ROBOTS and set(ROBOTS) >= {"iiwa14", "panda", "ur5"}
    for name in ROBOTS:
        robot = get_robot(name)
        assert robot.name == name and robot.prefix == f"{name}/" and robot.nq == len(robot.home_q)
        assert robot.gains_source and len(robot.kp_nm_per_rad) == robot.nq
    with pytest.raises(ValueError, match="unknown robot 'kr6'; robots: iiwa14, panda, ur5"):
        get_robot("kr6")
    with pytest.raises(ValueError, match="unknown robot 'kr6'"):
        TrialConfig(robot="kr6")


def test_the_servo_takes_the_robots_gains():
    panda = get_robot("panda")
    assert ServoSpec.for_robot(panda).kp_nm_per_rad == (600.0, 600.0, 600.0, 600.0, 250.0, 150.0, 50.0)
    assert ServoSpec.for_robot(panda, 2.0).kv_nms_per_rad[0] == 100.0
    cfg = TrialConfig(robot="panda", faults={"servo_gain_scale": 0.5})
    assert build.servo(cfg).kp_nm_per_rad[4] == 125.0
    with pytest.raises(ValueError, match="7 joints"):
        plane = SurfaceSpec(kind="plane", position_m=(0.6, 0.0, 0.2))
        build_scene(METAL_TOOL, plane, ServoSpec((1.0,) * 6, (1.0,) * 6), robot=panda)


def test_the_iiwas_two_kuka_interfaces_are_servo_models_beside_ours():
    """fri_impedance: one stiffness on every joint and kv = 2 zeta sqrt(k M_jj); position_stiff: each joint
    at the bandwidth w on its inertia, kp = M_jj w^2, kv = 2 zeta M_jj w; M_jj the home pose's joint-space
    inertia with the armature (Pinocchio), which the scene's actuators then carry."""
    import math

    import pinocchio as pin

    iiwa = get_robot("iiwa14")
    model = iiwa.pinocchio()
    inertia = np.diag(pin.crba(model, model.createData(), iiwa.home_q))
    assert inertia[0] > 2.0 and inertia[-1] < 0.1  # A1 carries the arm; A7 little more than its rotor
    fri = TrialConfig(servo={"model": "fri_impedance", "stiffness_nm_per_rad": 300.0, "damping_ratio": 0.7})
    spec = build.servo(fri)
    np.testing.assert_allclose(spec.kp_nm_per_rad, [300.0] * 7)
    np.testing.assert_allclose(spec.kv_nms_per_rad, 2 * 0.7 * np.sqrt(300.0 * inertia), rtol=1e-12)
    stiff = TrialConfig(servo={"model": "position_stiff", "bandwidth_hz": 20.0}, faults={"servo_gain_scale": 2.0})
    w = 2 * math.pi * 20.0
    np.testing.assert_allclose(build.servo(stiff).kp_nm_per_rad, 2.0 * inertia * w * w, rtol=1e-12)
    np.testing.assert_allclose(build.servo(stiff).kv_nms_per_rad, 2.0 * 2 * 0.7 * inertia * w, rtol=1e-12)
    scene = scene_for(fri)
    np.testing.assert_allclose(scene.model.actuator_gainprm[scene.pos_actuators, 0], [300.0] * 7)
    assert build.servo(TrialConfig()) is None  # ours, unscaled: the model's own
    assert iiwa.servo_names == ("ours", "fri_impedance", "position_stiff")
    with pytest.raises(ValueError, match="robot 'panda' has ours"):
        TrialConfig(robot="panda", servo={"model": "fri_impedance"})
    with pytest.raises(ValueError, match="has no servo model 'kuka'"):
        iiwa.servo_gains("kuka", None)


@pytest.mark.parametrize("servo", [{"model": "fri_impedance", "stiffness_nm_per_rad": 150.0},
                                   {"model": "position_stiff", "bandwidth_hz": 50.0}])  # fmt: skip
@pytest.mark.parametrize("joints", ["rigid", "elastic"])
def test_every_servo_model_runs_a_trial_to_its_end(servo, joints):
    cfg = TrialConfig(servo=servo, joints={"model": joints}, seed=1000, wipe={"duration_s": 0.3},
                      contact={"settle_s": 0.1}, start={"lateral_m": [0.0, 0.0], "height_min_m": 0.056,
                                                         "height_max_m": 0.060})  # fmt: skip
    r = run_trial(cfg)  # a diverging servo raises TrialDiverged
    assert r.metrics["time_to_contact"] is not None
    assert r.physics.time_s[-1] >= r.metrics["time_to_contact"] + cfg.after_contact_s - cfg.control_dt_s


def test_a_panda_scene_holds_the_arm_its_meshes_and_its_servo():
    scene = scene_for(TrialConfig(robot="panda"))
    m = scene.model
    names = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT, j) for j in range(m.njnt)]
    assert names[:7] == [f"panda/panda_joint{i}" for i in range(1, 8)]
    np.testing.assert_allclose(m.actuator_gainprm[scene.pos_actuators, 0], get_robot("panda").kp_nm_per_rad)
    np.testing.assert_allclose(scene.qd_max_radps, [2.175] * 4 + [2.61] * 3)
    meshes = [p for p in robot_primitives(m, scene.robot.prefix) if p.kind == "mesh"]
    assert len(meshes) == 9 and all(p.vertices.shape[1] == 3 and p.triangles.max() < len(p.vertices) for p in meshes)
    # the servo holds the home pose under gravity (compensated through the actuators)
    d = mujoco.MjData(m)
    d.qpos[scene.joint_qpos_adr] = d.act[scene.pos_act_adr] = scene.robot.home_q
    for _ in range(2000):
        mujoco.mj_step(m, d)
    assert np.max(np.abs(d.qpos[scene.joint_qpos_adr] - scene.robot.home_q)) < 1e-3


def test_a_panda_trial_is_reproducible_and_logs_its_own_joints(tmp_path):
    cfg = TrialConfig(robot="panda", scene="plane", seed=3, wipe={"duration_s": 0.2})
    a, b = run_trial(cfg), run_trial(cfg)
    assert a.metrics == b.metrics and np.array_equal(a.control.q_meas, b.control.q_meas)
    assert a.info["reached_contact_phase"] and a.control.q_meas.shape[1] == 7
    r = runner.invoke(app, ["run", "--robot", "panda", "--seed", "3", "--out", str(tmp_path / "run")])
    assert r.exit_code == 0, r.output
    assert json.loads((tmp_path / "run" / "config.json").read_text())["robot"] == "panda"
    log = read_trial_mcap(tmp_path / "run" / "trial.mcap")
    assert log.config.robot == "panda" and log.control["q_meas"].shape == (log.control["t"].size, 7)
    from foxglove_schemas_protobuf.JointStates_pb2 import JointStates
    from mcap.reader import make_reader

    with open(tmp_path / "run" / "trial.mcap", "rb") as fh:
        _, channel, message = next(make_reader(fh).iter_messages(topics=["/joints/measured"]))
    js = JointStates()
    js.ParseFromString(message.data)
    assert [j.name for j in js.joints] == [f"panda_joint{i}" for i in range(1, 8)]


def test_campaign_robot_override_wins_over_the_file():
    cfg = with_default(load_campaign(ROOT / "experiments" / "campaigns" / "table1.toml"), "robot", "panda")
    assert {cfg.trial_config(s, 0).robot for s in cfg.setups} == {"panda"}
    mixed = load_campaign(ROOT / "experiments" / "campaigns" / "table1_panda.toml")
    assert mixed.trial_config("metal_tool_on_plate-iiwa_bandwidth", 0).faults.servo_gain_scale == 4.7
    assert with_default(mixed, "robot", "iiwa14").trial_config("metal_tool_on_plate", 0).robot == "iiwa14"


@pytest.mark.parametrize("robot", ROBOTS)
def test_scene_export_writes_one_self_contained_mjcf(tmp_path, robot):
    folder = tmp_path / "x"
    r = runner.invoke(app, ["scene", "export", "--robot", robot, "--scene", "fender", "--out", str(folder)])
    assert r.exit_code == 0, r.output
    out = folder / "scene.xml"
    assert f"wrote {out}" in r.output and all(f"wrote {p}" in r.output for p in folder.iterdir())  # it lists them
    m = mujoco.MjModel.from_xml_path(str(out))
    # the home keyframe holds the arm in plain MuJoCo: its servos' references (act) are the pose
    d = mujoco.MjData(m)
    assert m.nkey == 1 and mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_KEY, "home") == 0  # named as Menagerie's
    mujoco.mj_resetDataKeyframe(m, d, 0)
    q0 = d.qpos[: get_robot(robot).nq].copy()
    mujoco.mj_step(m, d, nstep=int(round(1.0 / m.opt.timestep)))
    assert np.abs(d.qpos[: get_robot(robot).nq] - q0).max() < 0.01
    spec = get_robot(robot)
    joints = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT, j) for j in range(m.njnt)]
    assert [f"{spec.prefix}{j}" for j in spec.joints] == joints[: spec.nq]
    assert f"{spec.prefix}flange" in [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_SITE, i) for i in range(m.nsite)]
    built = scene_for(TrialConfig(robot=robot, scene="fender"))
    assert (m.nbody, m.ngeom, m.nu, m.nsensor, m.nmesh) == (
        built.model.nbody,
        built.model.ngeom,
        built.model.nu,
        built.model.nsensor,
        built.model.nmesh,
    )


def _omega_arm_at_start(robot: str) -> float:
    """The servoed arm's natural frequency along the normal at the middle of Table I's start region,
    averaged over its two set-ups (the figure the UR5's gains are tuned to)."""
    from iiwa_wipe.sim.trial.build import setup_trial, start_axis_limits

    out = []
    for scene, tool in (("plane", "metal"), ("fender", "plastic")):
        start = {"lateral_m": [0.0, 0.0], "height_min_m": 0.085, "height_max_m": 0.085}
        s = setup_trial(TrialConfig(robot=robot, scene=scene, tool=tool, start=start))
        out.append(start_axis_limits(s.scene, s.ik, s.q0, s.controller.frame[:, 2]).omega_arm_per_s)
    return float(np.mean(out))


def test_the_ur5_runs_on_six_joints_at_the_iiwas_bandwidth():
    ur5 = get_robot("ur5")
    assert ur5.nq == 6 and ur5.kp_nm_per_rad[0] / 150.0 == ur5.kp_nm_per_rad[3] / 28.0  # kp in proportion to torque
    assert _omega_arm_at_start("ur5") == pytest.approx(_omega_arm_at_start("iiwa14"), rel=0.01)
    r = run_trial(TrialConfig(robot="ur5", scene="plane", seed=1000, wipe={"duration_s": 0.2}))
    assert r.control.q_meas.shape[1] == 6 and r.info["reached_contact_phase"] and r.metrics["time_to_contact"]


def test_a_robots_meshes_reach_the_mcap_scene_and_rerun(tmp_path):
    from iiwa_wipe.sim.record.mcap_write import _scene_update

    cfg = TrialConfig(robot="panda")
    scene = scene_for(cfg)
    update = _scene_update(scene, cfg)
    meshes = [e for e in update.entities if e.triangles and e.frame_id.startswith("panda/")]
    assert {e.frame_id for e in meshes} >= {"panda/panda_link1", "panda/panda_hand"}
    assert all(len(e.triangles[0].points) % 3 == 0 and len(e.triangles[0].points) > 100 for e in meshes)
    pytest.importorskip("rerun")
    out = tmp_path / "t.rrd"
    r = runner.invoke(app, ["run", "--robot", "panda", "--rerun", f"save={out}", "--config", str(_short(tmp_path))])
    assert r.exit_code == 0, r.output
    from tests.test_logging import _rrd_entities

    entities = _rrd_entities(out)[0]
    links = {e for e in entities if e.startswith("/world/robot/panda_link")}
    assert any(e.startswith("/world/robot/panda_link1/") for e in links)  # the link's mesh, in its frame
    assert "/world/robot/panda_link1" in entities  # and the link's pose over time


def _short(tmp_path: Path) -> Path:
    path = tmp_path / "short.toml"
    path.write_text("[wipe]\nduration_s = 0.2\n")
    return path
