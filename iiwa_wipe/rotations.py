"""Rotations, in one place: roll-pitch-yaw to a matrix or a quaternion, a rotation about an axis, a
matrix to a quaternion, the Hamilton product, and the two quaternion orders.

Conventions: roll, pitch, yaw are URDF's and MJCF's fixed (extrinsic) x-y-z angles, R = Rz(yaw) Ry(pitch)
Rx(roll); quaternions are MuJoCo's w, x, y, z (Foxglove's field order too), except where Rerun takes
x, y, z, w (`wxyz_to_xyzw`).

The closed forms are written here rather than called from scipy's `Rotation` or Pinocchio: both
agree with them to 2e-16 (tests/test_rotations.py checks every function against scipy's), but not
to the last bit, and these are the forms the scenes, the registration error and the MCAP poses were
computed with, bit for bit (tests/golden). A matrix becomes a quaternion through MuJoCo's own
`mju_mat2Quat`.

Lazy imports: MuJoCo is imported where a matrix is turned into a quaternion, so that reading a
config, which imports the surfaces' registry, loads no simulator (tests/test_layers.py).
"""

from __future__ import annotations

import math

import numpy as np


def wxyz_to_xyzw(q: np.ndarray) -> np.ndarray:
    """w, x, y, z quaternions to x, y, z, w (Rerun's and scipy's order); (4,) or (..., 4)."""
    return np.asarray(q, dtype=float)[..., [1, 2, 3, 0]]


def rpy_matrix(rpy_rad) -> np.ndarray:
    """The rotation matrix of fixed-axis roll, pitch, yaw (rad): Rz(yaw) Ry(pitch) Rx(roll)."""
    r, p, y = rpy_rad
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    return rz @ ry @ rx


def rpy_quat_wxyz(rpy_rad) -> np.ndarray:
    """The w, x, y, z quaternion of fixed-axis roll, pitch, yaw (rad)."""
    r, p, y = (v / 2 for v in rpy_rad)
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    return np.array(
        [
            cr * cp * cy + sr * sp * sy,
            sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy,
        ]
    )


def axis_angle_matrix(axis: np.ndarray, angle_rad: float) -> np.ndarray:
    """The rotation by `angle_rad` about the unit `axis`, right-handed (Rodrigues' formula)."""
    u = np.asarray(axis, dtype=float)
    ux = np.array([[0.0, -u[2], u[1]], [u[2], 0.0, -u[0]], [-u[1], u[0], 0.0]])
    return np.eye(3) + math.sin(angle_rad) * ux + (1.0 - math.cos(angle_rad)) * (ux @ ux)


def matrix_quat_wxyz(rot: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    """The w, x, y, z quaternion of a rotation matrix (MuJoCo's mju_mat2Quat), into `out` if given."""
    import mujoco  # where a quaternion is made: the surfaces' registry, which the config reads, loads none

    q = np.zeros(4) if out is None else out
    mujoco.mju_mat2Quat(q, np.asarray(rot, dtype=float).reshape(-1))
    return q


def quat_multiply(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton products of w, x, y, z quaternions, (..., 4) x (..., 4)."""
    aw, ax, ay, az = np.moveaxis(a, -1, 0)
    bw, bx, by, bz = np.moveaxis(b, -1, 0)
    return np.stack(
        [
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ],
        axis=-1,
    )


def quat_conjugate(q: np.ndarray) -> np.ndarray:
    """The conjugate (for a unit quaternion, the inverse) of w, x, y, z quaternions, (..., 4)."""
    return q * np.array([1.0, -1.0, -1.0, -1.0])
