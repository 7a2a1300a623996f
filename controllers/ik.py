"""Damped-least-squares differential IK on a Pinocchio model.

Task: the tool tip's linear velocity (from the DS) plus a small position correction, and the tool
axis along a desired direction (the inward surface normal); the spin about the tool axis is held.
The redundant seventh degree of freedom goes to a posture term in the task's null space. Joint
velocities are scaled as a whole to the velocity limits (the direction is kept) and each joint is
stopped short of its position limits.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from scipy.linalg import lapack

from iiwa_wipe.controllers.engines import Engine, check_engine


@dataclass(frozen=True, kw_only=True)
class IKParams:
    # lambda in J^T (J J^T + lambda^2 I)^-1. Kept small: the loop's DS state is the commanded path, so
    # any bias of the IK acts on the DS. With lambda = 0.02 the damped null-space projection leaked the
    # posture pull into the task (lambda^2 (J J^T + lambda^2)^-1 J z) and stalled the approach to a
    # tilted plate 0.2 mm above it; 1e-3 removes that, and the velocity scaling bounds joint rates.
    damping: float = 1e-3
    position_gain_hz: float = 20.0  # pulls the commanded tip back onto the DS position
    orientation_gain_hz: float = 10.0  # tool-axis alignment rate
    posture_gain_hz: float = 2.0  # null-space pull toward the posture
    limit_margin_rad: float = 0.02  # stay this far inside the joint range

    def __post_init__(self) -> None:
        for name in ("damping", "position_gain_hz", "orientation_gain_hz", "posture_gain_hz", "limit_margin_rad"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value >= 0):
                raise ValueError(f"IKParams.{name} must be finite and >= 0, got {value}")


def cross3(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a x b for 3-vectors (numpy.cross costs ~40 us a call on the 200 Hz path)."""
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


@dataclass
class KinematicState:
    """Tip position, tool axis (world) and the 6xN LOCAL_WORLD_ALIGNED frame Jacobian at q."""

    position_m: np.ndarray
    axis: np.ndarray
    jacobian: np.ndarray


class DampedLeastSquaresIK:
    def __init__(
        self,
        model: pin.Model,
        frame_name: str,
        qd_max_radps: np.ndarray,
        q_posture: np.ndarray,
        params: IKParams | None = None,
        tool_axis_local: np.ndarray | None = None,
        engine: Engine = "python",
    ) -> None:
        if not model.existFrame(frame_name):
            names = [f.name for f in model.frames]
            raise KeyError(f"frame {frame_name!r} not in the Pinocchio model; frames: {names}")
        self.model = model
        self.data = model.createData()
        self.frame_id = model.getFrameId(frame_name)
        self.params = params or IKParams()
        self.qd_max = np.asarray(qd_max_radps, dtype=float)
        self.q_posture = np.asarray(q_posture, dtype=float)
        self.tool_axis_local = np.array([0.0, 0.0, 1.0]) if tool_axis_local is None else np.asarray(tool_axis_local)
        m = self.params.limit_margin_rad
        self.q_lo = model.lowerPositionLimit + m
        self.q_hi = model.upperPositionLimit - m
        self._inv_qd_max = 1.0 / self.qd_max
        self._rhs = np.empty((6, 2), order="F")  # velocity's right-hand sides [twist, J z]
        self.clipped = False  # whether the last `velocity` had to scale or clip the joint velocities
        # engine "numba": `velocity` runs controllers/kernels.py's dls_velocity (the same arithmetic compiled)
        self._kernel = None
        if check_engine(engine) == "numba":
            from iiwa_wipe.controllers.kernels import dls_velocity  # numba: loaded by the compiled engine only

            self._kernel = dls_velocity
            p = self.params
            self._gains = np.array([p.damping, p.position_gain_hz, p.orientation_gain_hz, p.posture_gain_hz])

    @property
    def compiled(self) -> bool:
        """Whether `velocity` runs the compiled step (engine "numba")."""
        return self._kernel is not None

    def kernel_constants(self) -> np.ndarray:
        """What the compiled step reads besides the tick's state, in its order (compiled only): the gains
        (damping, position, orientation, posture), then the posture, 1 / qd_max and the position limits."""
        return np.concatenate([self._gains, self.q_posture, self._inv_qd_max, self.q_lo, self.q_hi])

    def kinematics(self, q: np.ndarray) -> KinematicState:
        pin.computeJointJacobians(self.model, self.data, q)
        t_world_tip = pin.updateFramePlacement(self.model, self.data, self.frame_id).homogeneous
        jac = pin.getFrameJacobian(self.model, self.data, self.frame_id, pin.LOCAL_WORLD_ALIGNED)
        # the tip's own contiguous copy: the compiled engine's kernels then take one version of it (kernels.warm)
        return KinematicState(t_world_tip[:3, 3].copy(), t_world_tip[:3, :3] @ self.tool_axis_local, jac)

    def tip_position(self, q: np.ndarray) -> np.ndarray:
        """Tip position only (forward kinematics without the Jacobian)."""
        pin.forwardKinematics(self.model, self.data, q)
        return pin.updateFramePlacement(self.model, self.data, self.frame_id).homogeneous[:3, 3]

    def velocity(
        self,
        q: np.ndarray,
        kin: KinematicState,
        v_des_mps: np.ndarray,
        x_des_m: np.ndarray,
        axis_des: np.ndarray,
        dt_s: float,
    ) -> np.ndarray:
        """Joint velocity realising the task at q over one period dt_s, within the limits."""
        if self._kernel is not None:
            qd = np.empty(q.size)
            self.clipped = self._kernel(
                kin.jacobian, kin.position_m, kin.axis, v_des_mps, x_des_m, axis_des, q, self._gains,
                self.q_posture, self._inv_qd_max, self.q_lo, self.q_hi, dt_s, qd,
            )  # fmt: skip
            return qd
        p = self.params
        # The 200 Hz path: the same arithmetic as `_dls` with `cross3`, into preallocated buffers
        # (a new array per intermediate costs more than the arithmetic at these sizes).
        a0, a1, a2 = kin.axis.tolist()
        b0, b1, b2 = axis_des.tolist()
        og = p.orientation_gain_hz
        rhs = self._rhs
        rhs[:3, 0] = v_des_mps + p.position_gain_hz * (x_des_m - kin.position_m)
        rhs[3:, 0] = (og * (a1 * b2 - a2 * b1), og * (a2 * b0 - a0 * b2), og * (a0 * b1 - a1 * b0))
        jac = kin.jacobian
        jjt = jac @ jac.T
        jjt.flat[::7] += p.damping**2  # the diagonal of the 6 x 6 task-space matrix
        if p.posture_gain_hz <= 0:
            qd = jac.T @ lapack.dposv(jjt, rhs[:, 0], overwrite_a=1)[1]
        else:
            z = p.posture_gain_hz * (self.q_posture - q)
            rhs[:, 1] = jac @ z
            y = lapack.dposv(jjt, rhs, overwrite_a=1, overwrite_b=1)[1]
            qd = jac.T @ (y[:, 0] - y[:, 1]) + z
        scale = (np.abs(qd) * self._inv_qd_max).max()
        self.clipped = scale > 1.0  # the arm cannot follow the task this tick (velocity or position limits)
        if scale > 1.0:
            qd /= scale
        q_next = q + qd * dt_s
        if (q_next < self.q_lo).any() or (q_next > self.q_hi).any():
            qd = (np.clip(q_next, self.q_lo, self.q_hi) - q) / dt_s
            self.clipped = True
        return qd

    def _dls(
        self, q: np.ndarray, jac: np.ndarray, twist: np.ndarray, posture_gain: float, damping: float | None = None
    ) -> np.ndarray:
        """qd = J^+ twist + (I - J^+ J) z with J^+ = J^T (J J^T + lambda^2 I)^-1, z the posture pull:
        one 6x6 solve with two right-hand sides."""
        jjt = jac @ jac.T
        jjt.flat[::7] += (self.params.damping if damping is None else damping) ** 2
        # J J^T + lambda^2 I is symmetric positive definite: LAPACK's Cholesky solve (dposv) costs
        # ~2 us here against ~20 us for numpy.linalg.solve's generic path on the 200 Hz loop.
        if posture_gain <= 0:
            return jac.T @ lapack.dposv(jjt, twist)[1]
        z = posture_gain * (self.q_posture - q)
        rhs = np.empty((6, 2), order="F")
        rhs[:, 0] = twist
        rhs[:, 1] = jac @ z
        y = lapack.dposv(jjt, rhs)[1]
        return jac.T @ (y[:, 0] - y[:, 1]) + z

    def solve_pose(
        self, q_init: np.ndarray, x_des_m: np.ndarray, axis_des: np.ndarray, tol_m: float = 1e-7, max_iter: int = 200
    ) -> tuple[np.ndarray, float]:
        """Damped Gauss-Newton to a static pose (tip at x_des, tool axis along axis_des), inside the
        joint limits, from q_init (no posture term: it would bias the solution); returns q and the
        final tip position error (m)."""
        q = np.asarray(q_init, dtype=float).copy()
        err = np.inf
        for _ in range(max_iter):
            kin = self.kinematics(q)
            e = np.concatenate([x_des_m - kin.position_m, cross3(kin.axis, axis_des)])
            err = float(np.linalg.norm(e[:3]))
            if err < tol_m and np.linalg.norm(e[3:]) < 1e-7:
                break
            q = np.clip(q + self._dls(q, kin.jacobian, e, 0.0, damping=1e-3), self.q_lo, self.q_hi)
        return q, err
