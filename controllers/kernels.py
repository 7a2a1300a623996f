"""The 200 Hz tick's arithmetic compiled with numba (`engine = "numba"`, issue 31): the DLS IK's step, a
planar model's law over a tick (into its frame, one RK4 step, back), the RK4 step alone (a tick split at
the entry), the press on a plane, and a DS controller's whole tick made of them (`approach_tick`,
`press_tick`: controllers/compiled.py). Each is its Python reference's arithmetic on scalars
(`DampedLeastSquaresIK.velocity`, `PlaneFrame.advance`, `DSPeer.step`'s press); the rounding differs (a
hand-written Cholesky, sums in another order), so tests/test_engines.py holds the engines to 1e-9 of
each record's scale and every metric to 1e-9, not to the byte.

Compiled on first use and cached on disk (numba's `cache=True`, beside this file or in NUMBA_CACHE_DIR);
`warm` loads them all, and a worker forked from a parent that has loaded them inherits them."""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from iiwa_wipe.controllers.modulation import CONTACT, FREE, TRANSITION, ModulationParams

# The modulation's parameters as the flow kernel reads them, in this order (`modulation_vector`).
RHO, SIGMA, ELASTIC, DELTA, NU, SEARCH, ETA_BAR, OMEGA_FIXED, OMEGA_MIN = range(9)
# The law's kinds as the flow kernel reads them.
KINDS = KIND_NOMINAL, KIND_MODULATED, KIND_PRESS = 0, 1, 2


def modulation_vector(params) -> np.ndarray:
    """ModulationParams as the flow kernel's float vector (NaN: omega not fixed)."""
    fixed = params.omega_rule == "fixed"
    return np.array([
        params.rho_m, params.sigma_m, float(params.law == "elastic"), params.delta_mps, params.nu,
        float(params.beyond_surface == "search"), params.eta_bar_m,
        float(params.omega_per_s) if fixed else math.nan, params.omega_min_per_s,
    ])  # fmt: skip


@njit(cache=True)
def dls_velocity(jac, pos, axis, v_des, x_des, axis_des, q, gains, q_posture, inv_qd_max, q_lo, q_hi, dt, qd):
    """`DampedLeastSquaresIK.velocity` into qd; returns whether it scaled or clipped. gains: (damping,
    position gain, orientation gain, posture gain).

    Long because it is one kernel: J J^T + lambda^2 I, its Cholesky factor, the two solves, the scaling
    and the clip, on scalars."""
    n = jac.shape[1]
    damping, kp, ko, kz = gains[0], gains[1], gains[2], gains[3]
    rhs = np.empty((2, 6))
    for i in range(3):
        rhs[0, i] = v_des[i] + kp * (x_des[i] - pos[i])
    a0, a1, a2 = axis[0], axis[1], axis[2]
    b0, b1, b2 = axis_des[0], axis_des[1], axis_des[2]
    rhs[0, 3] = ko * (a1 * b2 - a2 * b1)
    rhs[0, 4] = ko * (a2 * b0 - a0 * b2)
    rhs[0, 5] = ko * (a0 * b1 - a1 * b0)
    posture = kz > 0.0
    z = np.zeros(n)
    if posture:
        for j in range(n):
            z[j] = kz * (q_posture[j] - q[j])
        for i in range(6):
            s = 0.0
            for j in range(n):
                s += jac[i, j] * z[j]
            rhs[1, i] = s
    chol = np.zeros((6, 6))  # the lower Cholesky factor of J J^T + lambda^2 I
    for i in range(6):
        for k in range(i + 1):
            s = 0.0
            for j in range(n):
                s += jac[i, j] * jac[k, j]
            if i == k:
                s += damping * damping
            for j in range(k):
                s -= chol[i, j] * chol[k, j]
            chol[i, k] = math.sqrt(s) if i == k else s / chol[k, k]
    y = np.zeros(6)
    for c in range(2 if posture else 1):
        w = rhs[c].copy()
        for i in range(6):
            s = w[i]
            for j in range(i):
                s -= chol[i, j] * w[j]
            w[i] = s / chol[i, i]
        for i in range(5, -1, -1):
            s = w[i]
            for j in range(i + 1, 6):
                s -= chol[j, i] * w[j]
            w[i] = s / chol[i, i]
        for i in range(6):
            y[i] = y[i] + w[i] if c == 0 else y[i] - w[i]
    scale = 0.0
    for j in range(n):
        s = 0.0
        for i in range(6):
            s += jac[i, j] * y[i]
        qd[j] = s + z[j]
        scale = max(scale, abs(qd[j]) * inv_qd_max[j])
    clipped = scale > 1.0
    if clipped:
        for j in range(n):
            qd[j] /= scale
    outside = False
    for j in range(n):
        q_next = q[j] + qd[j] * dt
        outside = outside or q_next < q_lo[j] or q_next > q_hi[j]
    if outside:
        for j in range(n):
            q_next = q[j] + qd[j] * dt
            qd[j] = (min(max(q_next, q_lo[j]), q_hi[j]) - q[j]) / dt
    return clipped or outside


@njit(cache=True)
def _normal(kind, y2, u2, f2, w, depth, omega, branch_vn, mp):
    """TickLaw.normal on a plane (kappa = 0): the law's normal acceleration at Gamma = y2, v_n = u2."""
    if kind == KIND_NOMINAL:
        return f2
    if kind == KIND_PRESS:
        return -0.0 - 2.0 * w * u2 - w * w * (y2 + depth)
    rho = mp[RHO]
    weight = 1.0 if y2 <= rho else math.exp((rho - y2) / mp[SIGMA])
    if weight < 1e-12:
        return f2
    if math.isnan(omega):  # not entered: Proposition 1's omega at the state
        omega = _omega_at(y2, u2, mp)
    return f2 + weight * (_law_normal(y2, u2, omega, branch_vn, mp) - f2)


@njit(cache=True)
def _omega_at(y2, u2, mp):
    """ModulationParams.omega_at_entry at Gamma = y2 clamped to rho, v_n = u2 (before the entry)."""
    g0 = max(y2, mp[RHO])
    if not math.isnan(mp[OMEGA_FIXED]):
        return mp[OMEGA_FIXED]
    if mp[ELASTIC] > 0.0:
        return max(abs(u2) / max(g0, 1e-9), mp[OMEGA_MIN])
    return max((mp[DELTA] - u2) / max(g0 - mp[ETA_BAR], 1e-9), mp[OMEGA_MIN])


@njit(cache=True)
def _law_normal(y2, u2, omega, branch_vn, mp):
    """modulation.normal_acceleration on a plane (kappa = 0): N at Gamma = y2, v_n = u2."""
    vb = u2 if math.isnan(branch_vn) else branch_vn
    delta, nu = mp[DELTA], mp[NU]
    if mp[ELASTIC] > 0.0 or vb > 0.0:
        return -0.0 - 2.0 * omega * u2 - omega * omega * y2
    if mp[SEARCH] > 0.0 and abs(y2) < mp[ETA_BAR]:
        return -0.0 + omega * (delta - u2)
    if vb < delta:
        return -0.0 + omega * (-u2 + delta + nu)
    return -0.0 + omega * ((nu / delta) * u2 - omega * (1.0 - u2 / delta) * y2)


@njit(cache=True)
def _deriv(s, t, dk, kind, w, depth, omega, branch_vn, mp, out):
    """(x_dot, v_dot) of the law in the plane's frame at s = (y, u), into out."""
    e0, e1, e2 = s[0] - t[0], s[1] - t[1], s[2] - t[2]
    u0, u1, u2 = s[3], s[4], s[5]
    out[0], out[1], out[2] = u0, u1, u2
    out[3] = -(dk[0] * u0 + dk[1] * u1 + dk[2] * u2) - (dk[9] * e0 + dk[10] * e1 + dk[11] * e2)
    out[4] = -(dk[3] * u0 + dk[4] * u1 + dk[5] * u2) - (dk[12] * e0 + dk[13] * e1 + dk[14] * e2)
    if kind == KIND_PRESS:
        out[5] = _normal(kind, s[2], u2, 0.0, w, depth, omega, branch_vn, mp)
    else:
        f2 = -(dk[6] * u0 + dk[7] * u1 + dk[8] * u2) - (dk[15] * e0 + dk[16] * e1 + dk[17] * e2)
        out[5] = _normal(kind, s[2], u2, f2, w, depth, omega, branch_vn, mp)


@njit(cache=True)
def plane_rk4(s, h, t, dk, kind, w, depth, omega, branch_vn, mp):
    """One RK4 step of length h of the law in a plane's frame from s = (y, u) (6,): the new state.
    t: the DS target in the frame; dk: R^T D R and R^T K R, row-major, one after the other; omega: the
    modulator's fixed omega (NaN: not entered); branch_vn: the velocity that picks the branch of (6)-(8)
    (NaN: the state's own); mp: `modulation_vector`."""
    k1, k2, k3, k4 = np.empty(6), np.empty(6), np.empty(6), np.empty(6)
    p = np.empty(6)
    _deriv(s, t, dk, kind, w, depth, omega, branch_vn, mp, k1)
    g = 0.5 * h
    for i in range(6):
        p[i] = s[i] + g * k1[i]
    _deriv(p, t, dk, kind, w, depth, omega, branch_vn, mp, k2)
    for i in range(6):
        p[i] = s[i] + g * k2[i]
    _deriv(p, t, dk, kind, w, depth, omega, branch_vn, mp, k3)
    for i in range(6):
        p[i] = s[i] + h * k3[i]
    _deriv(p, t, dk, kind, w, depth, omega, branch_vn, mp, k4)
    h6 = h / 6.0
    for i in range(6):
        p[i] = s[i] + h6 * (k1[i] + 2.0 * (k2[i] + k3[i]) + k4[i])
    return p


@njit(cache=True)
def plane_tick(x, v, target, r, o, h, dk, kind, w, depth, omega, branch_vn, mp):
    """One tick of a law that no entry changes (`TickLaw.entering` false): (x, v) into the plane's frame
    (rotation r, row-major, and origin o), one `plane_rk4` step of h, and back; returns (x, v)."""
    y, t = _into_frame(x, v, target, r, o)
    return _out_of_frame(plane_rk4(y, h, t, dk, kind, w, depth, omega, branch_vn, mp), r, o)


@njit(cache=True)
def _into_frame(x, v, target, r, o):
    """(x, v) and the target in the plane's frame: (y, u) (6,) and t (3,)."""
    y, t = np.empty(6), np.empty(3)
    for i in range(3):
        a, b, c = x[0] - o[0], x[1] - o[1], x[2] - o[2]
        y[i] = r[i] * a + r[3 + i] * b + r[6 + i] * c
        y[3 + i] = r[i] * v[0] + r[3 + i] * v[1] + r[6 + i] * v[2]
        a, b, c = target[0] - o[0], target[1] - o[1], target[2] - o[2]
        t[i] = r[i] * a + r[3 + i] * b + r[6 + i] * c
    return y, t


@njit(cache=True)
def _out_of_frame(s, r, o):
    """A state (y, u) in the plane's frame back in the world: (x, v)."""
    x_next, v_next = np.empty(3), np.empty(3)
    for i in range(3):
        x_next[i] = o[i] + r[3 * i] * s[0] + r[3 * i + 1] * s[1] + r[3 * i + 2] * s[2]
        v_next[i] = r[3 * i] * s[3] + r[3 * i + 1] * s[4] + r[3 * i + 2] * s[5]
    return x_next, v_next


@njit(cache=True)
def _ds_accel(x, v, offset, target, damping, stiffness):
    """The linear DS's f at the state with the wiping offset: -D v - K ((x - offset) - target)."""
    f = np.empty(3)
    for i in range(3):
        s = 0.0
        for j in range(3):
            s -= damping[i, j] * v[j]
        e = 0.0
        for j in range(3):
            e += stiffness[i, j] * ((x[j] - offset[j]) - target[j])
        f[i] = s - e
    return f


@njit(cache=True)
def _gamma_vn(x, v, point, normal):
    """Gamma and v_n on a plane model: (x - point) . n and v . n."""
    gamma = (x[0] - point[0]) * normal[0] + (x[1] - point[1]) * normal[1] + (x[2] - point[2]) * normal[2]
    return gamma, normal[0] * v[0] + normal[1] * v[1] + normal[2] * v[2]


@njit(cache=True)
def plane_press(x, v, offset, target, damping, stiffness, point, normal, w, depth):
    """The press on a plane model (`DSPeer.step` in a contact phase, `_press`, `_imposed`): the DS's f at
    the state with the wiping offset, and f with its normal component replaced by the press's law.
    Returns (f, the acceleration, Gamma, v_n, N)."""
    f, accel = _ds_accel(x, v, offset, target, damping, stiffness), np.empty(3)
    gamma, vn = _gamma_vn(x, v, point, normal)
    n_accel = -0.0 - 2.0 * w * vn - w * w * (gamma + depth)
    fn = normal[0] * f[0] + normal[1] * f[1] + normal[2] * f[2]
    for i in range(3):
        accel[i] = f[i] + (n_accel - fn) * normal[i]
    return f, accel, gamma, vn, n_accel


# Where the compiled ticks find each constant in their one vector (`tick_constants`): the DS's gains and target,
# the plane, its frame (`PlaneFrame`'s r, o and dk), rho, then the IK's gains and its four joint vectors.
_DAMP, _STIFF, _TARGET, _POINT, _NORMAL, _ROT, _ORIGIN, _DK, _RHO, _GAINS, _JOINTS = (
    0, 9, 18, 21, 24, 27, 36, 39, 57, 58, 62,
)  # fmt: skip


@njit(cache=True)
def press_tick(
    x, v, offset, target, w, depth, phase, force_n, dt, jac, pos, axis, q, q_meas, consts, cols, qd, q_next, row
):
    """A DS controller's tick in a contact phase on a plane model, in one call: `plane_press` (the
    press's law at the DS state), `plane_tick` (its flow over the tick) and `_command` (the IK's step
    and the record), each the kernel the separate calls run, so that the bits are theirs. Returns (x, v)
    after the tick and whether the IK scaled or clipped."""
    damping = consts[_DAMP:_STIFF].reshape(3, 3)
    stiffness = consts[_STIFF:_TARGET].reshape(3, 3)
    normal = consts[_NORMAL:_ROT]
    f, _, gamma, vn, n_accel = plane_press(
        x, v, offset, consts[_TARGET:_POINT], damping, stiffness, consts[_POINT:_NORMAL], normal, w, depth
    )
    x_next, v_next = plane_tick(
        x, v, target, consts[_ROT:_ORIGIN], consts[_ORIGIN:_DK], dt, consts[_DK:_RHO], KIND_PRESS, w, depth,
        math.nan, math.nan, consts,
    )  # fmt: skip
    scalars = (gamma, vn, n_accel, phase, 1.0, w, depth, force_n)
    clipped = _command(x, v, x_next, f, target, scalars, dt, jac, pos, axis, q, q_meas, consts, cols, qd, q_next, row)
    return x_next, v_next, clipped


@njit(cache=True)
def approach_tick(
    x, v, target, kind, omega, branch_vn, force_n, dt, jac, pos, axis, q, q_meas, consts, mp, cols, qd, q_next, row
):
    """A DS controller's approach tick on a plane model in one call: the modulated (omega fixed at the
    entry, or NaN before) or nominal DS's state (`Modulator.__call__`, `TransitionController._plain`),
    its flow over the tick (`plane_tick`), then `_command`. Returns (x, v after it, whether the IK scaled
    or clipped, done); done False, nothing written, where the tick may enter the transition region (the
    state inside, or the flow reaching rho before the entry): the caller runs it through `step`."""
    rho, normal = consts[_RHO], consts[_NORMAL:_ROT]
    gamma, vn = _gamma_vn(x, v, consts[_POINT:_NORMAL], normal)
    r, o = consts[_ROT:_ORIGIN], consts[_ORIGIN:_DK]
    y, t = _into_frame(x, v, target, r, o)
    entering = kind == KIND_MODULATED and math.isnan(omega)
    # Gamma here is this kernel's sum, the modulator's numpy's: within 1e-12 m of rho the Python path
    # decides whether the state is inside (the frame's coordinate y[2] is the flow's own, to the bit)
    if entering and (gamma <= rho + 1e-12 or y[2] <= rho):
        return x, v, False, False
    s = plane_rk4(y, dt, t, consts[_DK:_RHO], kind, 0.0, 0.0, omega, branch_vn, mp)
    if entering and s[2] <= rho:
        return x, v, False, False
    x_next, v_next = _out_of_frame(s, r, o)
    damping, stiffness = consts[_DAMP:_STIFF].reshape(3, 3), consts[_STIFF:_TARGET].reshape(3, 3)
    f = _ds_accel(x, v, np.zeros(3), consts[_TARGET:_POINT], damping, stiffness)  # no wiping offset yet
    if kind == KIND_MODULATED:
        w_at = _omega_at(gamma, vn, mp) if math.isnan(omega) else omega
        weight = 1.0 if gamma <= rho else math.exp((rho - gamma) / mp[SIGMA])
        n_accel = _law_normal(gamma, vn, w_at, branch_vn, mp)
    else:
        w_at, weight = 0.0, 0.0
        n_accel = normal[0] * f[0] + normal[1] * f[1] + normal[2] * f[2]
    scalars = (gamma, vn, n_accel, 0.0, weight, w_at, 0.0, force_n)
    clipped = _command(x, v, x_next, f, target, scalars, dt, jac, pos, axis, q, q_meas, consts, cols, qd, q_next, row)
    return x_next, v_next, clipped, True


@njit(cache=True)
def _command(x, v, x_next, f, target, scalars, dt, jac, pos, axis, q, q_meas, consts, cols, qd, q_next, row):
    """The end of a compiled tick: the mean velocity from the commanded tip `pos` to the flow's end,
    `dls_velocity` into qd (the tool along the plane's inward normal), q + qd dt into q_next, and the
    record row but for the measured tip, its columns starting at `cols` (x_ref, v_ref, f, q1, target,
    the ten scalars from Gamma to the mode, q_meas, q_cmd = q, qd). Returns whether the IK clipped."""
    n = q.size
    normal = consts[_NORMAL:_ROT]
    v_cmd, axis_des = np.empty(3), np.empty(3)
    for i in range(3):
        v_cmd[i] = (x_next[i] - pos[i]) / dt
        axis_des[i] = -normal[i]
    j = _JOINTS
    clipped = dls_velocity(
        jac, pos, axis, v_cmd, pos, axis_des, q, consts[_GAINS:j], consts[j : j + n], consts[j + n : j + 2 * n],
        consts[j + 2 * n : j + 3 * n], consts[j + 3 * n : j + 4 * n], dt, qd,
    )  # fmt: skip
    for i in range(3):
        row[cols[0] + i] = x[i]
        row[cols[1] + i] = v[i]
        row[cols[2] + i] = f[i]
        row[cols[3] + i] = normal[i]
        row[cols[4] + i] = target[i]
    for i in range(n):
        q_next[i] = q[i] + qd[i] * dt
        row[cols[6] + i] = q_meas[i]
        row[cols[7] + i] = q[i]
        row[cols[8] + i] = qd[i]
    gamma, vn, n_accel, phase, weight, omega, depth, force_n = scalars
    rho = consts[_RHO]
    c = cols[5]
    row[c], row[c + 1], row[c + 2] = gamma, vn, n_accel
    row[c + 3] = CONTACT if gamma <= 0.0 else (TRANSITION if gamma <= rho else FREE)  # region_of
    row[c + 4], row[c + 5], row[c + 6], row[c + 7], row[c + 8], row[c + 9] = phase, weight, omega, depth, force_n, 0.0
    return clipped


@njit(cache=True)
def gather_history(history, index, cursor_adr, out, k):
    """The loop's read of MuJoCo's sensor history after a tick's steps: `out[k] = history[index[cursor]]`,
    the cursor at history[cursor_adr] (sim/trial/loop.py `history_index`); a copy, the same bits."""
    rows = index[int(history[cursor_adr])]
    for i in range(rows.shape[0]):
        for j in range(rows.shape[1]):
            out[k, i, j] = history[rows[i, j]]


def tick_constants(ds, plane, frame, rho_m: float, ik) -> np.ndarray:
    """`press_tick`'s and `approach_tick`'s constants, packed once a trial: the DS, the plane model, its
    `PlaneFrame`, rho and the IK's `DampedLeastSquaresIK.kernel_constants`."""
    parts = (ds.damping.ravel(), ds.stiffness.ravel(), ds.target_m, plane.point_m, plane.normal)
    return np.concatenate([*parts, *frame.kernel_constants(), [rho_m], ik.kernel_constants()])


def warm() -> None:
    """Compile each kernel, or load it from numba's cache, for the types of argument the engine passes
    it (numba makes one version per type: every array the engine passes is contiguous), on placeholder
    values whose results are dropped. A process's first compiled trial otherwise pays it, about 0.4 s
    with the cache (7 s to compile), so a campaign's workers start with it done (experiments/campaign/worker.py
    `RealTrial.prepare`); tests/test_engines.py checks that the trials after it add no version."""
    n = 7
    mp = modulation_vector(ModulationParams())
    consts = np.ones(_JOINTS + 4 * n)
    eye, jac, q = np.eye(3), np.ones((6, n)), np.zeros(n)
    cols = np.arange(9, dtype=np.int64)
    x, v, t = np.zeros(3), np.zeros(3), np.ones(3)
    dls_velocity(jac, x, t, v, x, t, q, np.ones(4), q, np.ones(n), q - 1.0, q + 1.0, 0.005, np.empty(n))
    plane_press(x, v, v, t, eye, eye, v, t, 15.0, 0.003)
    plane_tick(x, v, t, consts[:9], v, 0.005, consts[:18], KIND_PRESS, 15.0, 0.003, 1.0, math.nan, mp)
    rest = (np.empty(n), np.empty(n), np.zeros(40))
    press_tick(x, v, v, t, 15.0, 0.003, 1, 0.0, 0.005, jac, x, t, q, q, consts, cols, *rest)
    approach_tick(x, v, t, KIND_MODULATED, 1.0, math.nan, 0.0, 0.005, jac, x, t, q, q, consts, mp, cols, *rest)
    plane_rk4(np.zeros(6), 0.005, np.ones(3), consts[:18], KIND_MODULATED, 0.0, 0.0, math.nan, math.nan, mp)
    gather_history(np.zeros(8), np.zeros((2, 2, 3), dtype=np.intp), 0, np.empty((1, 2, 3)), 0)
