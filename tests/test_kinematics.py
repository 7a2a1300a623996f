"""MuJoCo and Pinocchio read the same robot description and must agree on kinematics, for every arm."""

import re
from pathlib import Path

import mujoco
import numpy as np
import pinocchio as pin
import pytest

from iiwa_wipe.robots import ROBOTS, get_robot
from iiwa_wipe.scenes.builder import build_pinocchio, build_scene, tool_prefix
from iiwa_wipe.scenes.surfaces import SurfaceSpec
from iiwa_wipe.scenes.tools import METAL_TOOL, PLASTIC_TOOL

IIWA = get_robot("iiwa14")


def test_iiwa_file_avoids_what_pinocchios_parser_drops():
    text = re.sub(r"<!--.*?-->", "", IIWA.description.read_text(), flags=re.S)
    assert "<body" in text
    for pattern in (r"<include", r"<frame", r"\beuler=", r"\sref=", r"eulerseq"):
        assert not re.search(pattern, text), f"{pattern} in {IIWA.description.name}: Pinocchio mishandles it"


@pytest.mark.parametrize("name", ROBOTS)
def test_pinocchio_sees_the_joints_and_the_flange(name):
    robot = get_robot(name)
    model = robot.pinocchio()
    assert model.nq == model.nv == robot.nq == len(robot.home_q)
    assert [model.names[i] for i in range(1, model.njoints)] == list(robot.joints)
    assert model.existFrame(robot.flange)


@pytest.mark.parametrize("name", ROBOTS)
def test_flange_pose_and_jacobian_agree_at_random_configurations(name):
    robot = get_robot(name)
    m = mujoco.MjModel.from_xml_string(robot.mjcf_xml())
    d = mujoco.MjData(m)
    pm = robot.pinocchio()
    pd = pm.createData()
    fid = pm.getFrameId(robot.flange)
    sid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, robot.flange)
    n = robot.nq
    rng = np.random.default_rng(7)
    for _ in range(50):
        q = rng.uniform(pm.lowerPositionLimit, pm.upperPositionLimit)
        d.qpos[:] = q
        mujoco.mj_forward(m, d)
        pin.framesForwardKinematics(pm, pd, q)
        np.testing.assert_allclose(pd.oMf[fid].translation, d.site_xpos[sid], atol=1e-9)
        np.testing.assert_allclose(pd.oMf[fid].rotation, d.site_xmat[sid].reshape(3, 3), atol=1e-9)
        jp, jr = np.zeros((3, n)), np.zeros((3, n))
        mujoco.mj_jacSite(m, d, jp, jr, sid)
        jac = pin.computeFrameJacobian(pm, pd, q, fid, pin.LOCAL_WORLD_ALIGNED)
        np.testing.assert_allclose(jac[:3], jp, atol=1e-9)
        np.testing.assert_allclose(jac[3:], jr, atol=1e-9)


@pytest.mark.parametrize("name", ROBOTS)
def test_both_engines_take_limits_and_home_from_the_description(name):
    robot = get_robot(name)
    m = mujoco.MjModel.from_xml_string(robot.mjcf_xml())
    pm = robot.pinocchio()
    jid = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, j) for j in robot.joints]
    np.testing.assert_allclose(m.jnt_range[jid], np.column_stack([pm.lowerPositionLimit, pm.upperPositionLimit]))
    np.testing.assert_allclose(m.jnt_actfrcrange[jid][:, 1], pm.effortLimit)
    vel = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, j + "_vel") for j in robot.joints]
    if np.isfinite(pm.velocityLimit).all():  # a URDF carries them; an MJCF only in the _vel ctrlrange
        np.testing.assert_allclose(m.actuator_ctrlrange[vel][:, 1], pm.velocityLimit, rtol=1e-9)
    assert np.all(robot.home_q >= pm.lowerPositionLimit) and np.all(robot.home_q <= pm.upperPositionLimit)


def test_iiwa_limits_are_kukas():
    pm = IIWA.pinocchio()
    # A1, A3, A5 +-170 deg; A2, A4, A6 +-120 deg; A7 +-175 deg; torques 320/320/176/176/110/40/40 Nm.
    np.testing.assert_allclose(np.rad2deg(pm.upperPositionLimit), [170, 120, 170, 120, 170, 120, 175], atol=1e-6)
    np.testing.assert_allclose(pm.effortLimit, [320, 320, 176, 176, 110, 40, 40])


def test_panda_limits_are_the_urdfs():
    pm = get_robot("panda").pinocchio()
    np.testing.assert_allclose(pm.upperPositionLimit, [2.8973, 1.7628, 2.8973, -0.0698, 2.8973, 3.7525, 2.8973])
    np.testing.assert_allclose(pm.effortLimit, [87, 87, 87, 87, 12, 12, 12])
    np.testing.assert_allclose(pm.velocityLimit, [2.175, 2.175, 2.175, 2.175, 2.61, 2.61, 2.61])


def test_no_module_outside_robots_names_a_robot():
    """The simulator reads every arm from its spec: no robot's name in the code outside robots/."""
    root = Path(__file__).resolve().parents[1]
    names = re.compile(r"\b(" + "|".join(ROBOTS) + r")\b")
    hits = []
    for folder in ("controllers", "scenes", "sim", "experiments"):
        for path in sorted((root / folder).rglob("*.py")):
            for number, line in enumerate(path.read_text().splitlines(), start=1):
                if names.search(line):
                    hits.append(f"{path.relative_to(root)}:{number}: {line.strip()}")
    assert not hits, "robot names outside robots/:\n" + "\n".join(hits)


@pytest.mark.parametrize("name", ROBOTS)
@pytest.mark.parametrize("tool", [METAL_TOOL, PLASTIC_TOOL], ids=lambda t: t.name)
def test_tool_tip_frame_matches_the_composed_scene(tool, name):
    robot = get_robot(name)
    scene = build_scene(tool, SurfaceSpec(kind="plane", position_m=(0.6, 0.0, 0.2)), robot=robot)
    m, d = scene.model, mujoco.MjData(scene.model)
    pm, tip = build_pinocchio(tool, robot)
    pd = pm.createData()
    fid = pm.getFrameId(tip)
    sid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, tool_prefix(robot) + "tip")
    rng = np.random.default_rng(3)
    for _ in range(10):
        q = rng.uniform(pm.lowerPositionLimit, pm.upperPositionLimit)
        d.qpos[scene.joint_qpos_adr] = q
        mujoco.mj_forward(m, d)
        pin.framesForwardKinematics(pm, pd, q)
        np.testing.assert_allclose(pd.oMf[fid].translation, d.site_xpos[sid], atol=1e-9)
