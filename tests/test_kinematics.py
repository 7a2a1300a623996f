"""MuJoCo and Pinocchio read the same robot file and must agree on kinematics."""

import re

import mujoco
import numpy as np
import pinocchio as pin
import pytest

from robots import IIWA14_FLANGE, IIWA14_JOINTS, IIWA14_XML
from scenes.builder import ROBOT_PREFIX, build_pinocchio, build_scene
from scenes.surfaces import SurfaceSpec
from scenes.tools import METAL_TOOL, PLASTIC_TOOL


def test_robot_file_avoids_what_pinocchios_parser_drops():
    text = re.sub(r"<!--.*?-->", "", IIWA14_XML.read_text(), flags=re.S)
    assert "<body" in text
    for pattern in (r"<include", r"<frame", r"\beuler=", r"\sref=", r"eulerseq"):
        assert not re.search(pattern, text), f"{pattern} in {IIWA14_XML.name}: Pinocchio's MJCF parser mishandles it"


def test_pinocchio_sees_seven_joints_and_the_flange():
    model = pin.buildModelFromMJCF(str(IIWA14_XML))
    assert model.nq == 7 and model.nv == 7
    assert [model.names[i] for i in range(1, model.njoints)] == list(IIWA14_JOINTS)
    assert model.existFrame(IIWA14_FLANGE)


def test_flange_pose_and_jacobian_agree_at_random_configurations():
    m = mujoco.MjModel.from_xml_path(str(IIWA14_XML))
    d = mujoco.MjData(m)
    pm = pin.buildModelFromMJCF(str(IIWA14_XML))
    pd = pm.createData()
    fid = pm.getFrameId(IIWA14_FLANGE)
    sid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, IIWA14_FLANGE)
    rng = np.random.default_rng(7)
    for _ in range(50):
        q = rng.uniform(pm.lowerPositionLimit, pm.upperPositionLimit)
        d.qpos[:] = q
        mujoco.mj_forward(m, d)
        pin.framesForwardKinematics(pm, pd, q)
        np.testing.assert_allclose(pd.oMf[fid].translation, d.site_xpos[sid], atol=1e-9)
        np.testing.assert_allclose(pd.oMf[fid].rotation, d.site_xmat[sid].reshape(3, 3), atol=1e-9)
        jp, jr = np.zeros((3, 7)), np.zeros((3, 7))
        mujoco.mj_jacSite(m, d, jp, jr, sid)
        jac = pin.computeFrameJacobian(pm, pd, q, fid, pin.LOCAL_WORLD_ALIGNED)
        np.testing.assert_allclose(jac[:3], jp, atol=1e-9)
        np.testing.assert_allclose(jac[3:], jr, atol=1e-9)


def test_limits_come_from_the_file():
    pm = pin.buildModelFromMJCF(str(IIWA14_XML))
    # A1, A3, A5 +-170 deg; A2, A4, A6 +-120 deg; A7 +-175 deg; torques 320/320/176/176/110/40/40 Nm.
    np.testing.assert_allclose(np.rad2deg(pm.upperPositionLimit), [170, 120, 170, 120, 170, 120, 175], atol=1e-6)
    np.testing.assert_allclose(pm.effortLimit, [320, 320, 176, 176, 110, 40, 40])


@pytest.mark.parametrize("tool", [METAL_TOOL, PLASTIC_TOOL], ids=lambda t: t.name)
def test_tool_tip_frame_matches_the_composed_scene(tool):
    scene = build_scene(tool, SurfaceSpec("plane", (0.6, 0.0, 0.2)))
    m, d = scene.model, mujoco.MjData(scene.model)
    pm, tip = build_pinocchio(tool)
    pd = pm.createData()
    fid = pm.getFrameId(tip)
    sid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, ROBOT_PREFIX + "tool/tip")
    rng = np.random.default_rng(3)
    for _ in range(10):
        q = rng.uniform(pm.lowerPositionLimit, pm.upperPositionLimit)
        d.qpos[scene.joint_qpos_adr] = q
        mujoco.mj_forward(m, d)
        pin.framesForwardKinematics(pm, pd, q)
        np.testing.assert_allclose(pd.oMf[fid].translation, d.site_xpos[sid], atol=1e-9)
