"""iiwa_wipe/rotations.py: every closed form agrees with scipy's Rotation (to a few ulps; the closed
forms are kept for their bits, which the goldens hold)."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from iiwa_wipe import rotations

RNG = np.random.default_rng(7)
ANGLES = [np.zeros(3), np.array([np.pi / 2, 0.0, 0.0]), np.array([-np.pi / 2, 0.0, 0.0]), *RNG.uniform(-3, 3, (20, 3))]


def same_quat(a, b):  # q and -q are one rotation
    return min(np.max(np.abs(a - b)), np.max(np.abs(a + b))) < 1e-15


@pytest.mark.parametrize("rpy", ANGLES)
def test_roll_pitch_yaw_is_scipys_fixed_axis_xyz(rpy):
    expected = Rotation.from_euler("xyz", rpy)
    np.testing.assert_allclose(rotations.rpy_matrix(rpy), expected.as_matrix(), rtol=0, atol=1e-15)
    assert same_quat(rotations.rpy_quat_wxyz(rpy), expected.as_quat()[[3, 0, 1, 2]])
    assert same_quat(rotations.matrix_quat_wxyz(expected.as_matrix()), expected.as_quat()[[3, 0, 1, 2]])


def test_axis_angle_is_scipys_rotation_vector():
    for axis, angle in zip(RNG.normal(size=(20, 3)), RNG.uniform(-np.pi, np.pi, 20), strict=True):
        axis = axis / np.linalg.norm(axis)
        expected = Rotation.from_rotvec(angle * axis).as_matrix()
        np.testing.assert_allclose(rotations.axis_angle_matrix(axis, angle), expected, rtol=0, atol=1e-15)


def test_the_hamilton_product_and_the_conjugate_are_scipys_composition_and_inverse():
    a, b = Rotation.random(30, random_state=1), Rotation.random(30, random_state=2)
    qa, qb = a.as_quat()[:, [3, 0, 1, 2]], b.as_quat()[:, [3, 0, 1, 2]]
    product = rotations.quat_multiply(qa, qb)
    conjugate = rotations.quat_conjugate(qa)
    for i in range(30):
        assert same_quat(product[i], (a[i] * b[i]).as_quat()[[3, 0, 1, 2]])
        assert same_quat(conjugate[i], a[i].inv().as_quat()[[3, 0, 1, 2]])
    np.testing.assert_array_equal(rotations.wxyz_to_xyzw(qa), a.as_quat())  # back to scipy's order
