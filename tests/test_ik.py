"""Damped-least-squares IK on the Pinocchio model."""

import numpy as np
import pytest

from iiwa_wipe.controllers.ik import DampedLeastSquaresIK, cross3
from iiwa_wipe.robots import DEFAULT, get_robot
from iiwa_wipe.scenes.builder import build_pinocchio
from iiwa_wipe.scenes.tools import METAL_TOOL

HOME_Q = get_robot(DEFAULT).home_q


@pytest.fixture(scope="module")
def ik():
    model, tip = build_pinocchio(METAL_TOOL)
    qd_max = np.deg2rad([85, 85, 100, 75, 130, 135, 135])
    return DampedLeastSquaresIK(model, tip, qd_max, HOME_Q)


def test_converges_to_reachable_poses(ik):
    rng = np.random.default_rng(0)
    for _ in range(10):
        target = np.array([0.6, 0.0, 0.35]) + rng.uniform(-0.1, 0.1, size=3)
        axis = np.array([0.0, 0.0, -1.0]) + rng.uniform(-0.2, 0.2, size=3)
        axis /= np.linalg.norm(axis)
        q, err = ik.solve_pose(HOME_Q, target, axis)
        kin = ik.kinematics(q)
        assert err < 1e-6
        np.testing.assert_allclose(kin.position_m, target, atol=1e-6)
        np.testing.assert_allclose(kin.axis, axis, atol=1e-6)
        assert np.all(q >= ik.q_lo - 1e-12) and np.all(q <= ik.q_hi + 1e-12)


def test_velocity_respects_velocity_and_position_limits(ik):
    q = HOME_Q.copy()
    kin = ik.kinematics(q)
    qd = ik.velocity(q, kin, np.array([0.0, 0.0, -50.0]), kin.position_m, kin.axis, 0.005)
    assert np.all(np.abs(qd) <= ik.qd_max + 1e-12)
    assert np.isclose(np.max(np.abs(qd) / ik.qd_max), 1.0)  # scaled as a whole, direction kept
    q_edge = HOME_Q.copy()
    q_edge[3] = ik.q_hi[3] - 1e-4
    kin = ik.kinematics(q_edge)
    for v in (np.array([0, 0, 1.0]), np.array([0, 0, -1.0]), np.array([1.0, 0, 0])):
        qd = ik.velocity(q_edge, kin, v, kin.position_m, kin.axis, 0.005)
        q_next = q_edge + qd * 0.005
        assert np.all(q_next <= ik.q_hi + 1e-12) and np.all(q_next >= ik.q_lo - 1e-12)


def test_velocity_tracks_a_feasible_task(ik):
    q = HOME_Q.copy()
    kin = ik.kinematics(q)
    v = np.array([0.05, -0.02, -0.1])
    qd = ik.velocity(q, kin, v, kin.position_m, kin.axis, 0.005)
    np.testing.assert_allclose(kin.jacobian[:3] @ qd, v, atol=2e-3)  # up to the damping
    np.testing.assert_allclose(kin.jacobian[3:] @ qd, 0.0, atol=2e-3)  # tool axis and spin held


def test_cross3_matches_numpy():
    rng = np.random.default_rng(1)
    for _ in range(5):
        a, b = rng.normal(size=3), rng.normal(size=3)
        np.testing.assert_allclose(cross3(a, b), np.cross(a, b))


def test_unknown_frame_lists_the_frames():
    model, _ = build_pinocchio(METAL_TOOL)
    with pytest.raises(KeyError, match="flange"):
        DampedLeastSquaresIK(model, "no_such_frame", np.ones(7), HOME_Q)
