"""One trial: MuJoCo physics at physics_dt_s, the task controller and the IK at control_rate_hz.

Per control tick:
1. read the measured joint state and compute the measured tip position with Pinocchio (logged; where
   the whole tick is compiled, controllers/compiled.py, MuJoCo's tip sensor at the tick's first physics
   step, the same pose, copied after the loop);
2. the DS state: its own (x, v), advanced by the tick's law (`modulation.integrator = "exact"`,
   controllers/flow.py), or the tip pose and velocity of the last joint command ("semi_implicit", and
   wherever the IK had to scale or clip the joint velocities, so that saturation feeds back into the
   DS); with `modulation.state = "measured"` the robot's measured velocity (the encoders stage) picks
   the branch of (6)-(8) for the tick, and with "reset_to_measured" the state is the encoder tip and
   its velocity;
3. the controller (modulated or nominal DS, then the press; or a baseline's normal-axis law with the
   DS tangentially) gives the tick's law from the DS state and the wrist force F (tared for the tool's
   weight and for m_tool a); the command is the tick's mean velocity along the law's flow;
4. the DLS IK turns it and the tool-axis task into joint velocities qd within the limits;
5. the servo reference is set to q_cmd and ramps at qd through the tick (MuJoCo integrates it at
   physics rate, like the real robot's interpolating position interface); q_cmd += qd dt.
The tick's physics steps run in one mj_step(nstep) call; contact, tip state and forces of every
physics step are read back from MuJoCo's sensor history.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import mujoco
import numpy as np

from iiwa_wipe.controllers.compiled import CompiledTicks
from iiwa_wipe.controllers.flow import advance, bound_speed, zero_order_hold
from iiwa_wipe.controllers.transition import APPROACH
from iiwa_wipe.scenes.builder import Scene
from iiwa_wipe.sim.config import TrialConfig
from iiwa_wipe.sim.physics_record import PhysicsRecord
from iiwa_wipe.sim.record.sinks import live
from iiwa_wipe.sim.result import (
    SCALAR_SIGNALS,
    VEC_SIGNALS,
    ControlRecord,
    TrialDiverged,
    TrialResult,
    signal_widths,
)
from iiwa_wipe.sim.trial.build import Trial, build_trial
from iiwa_wipe.sim.trial.diagnostics import approach_diagnostics
from iiwa_wipe.sim.trial.geometry import trial_metrics_of, trial_signals


def history_index(model: mujoco.MjModel, n: int) -> np.ndarray:
    """Where the last n samples of every sensor sit in mjData.history, oldest first, for each of the n
    possible ring-buffer cursors: an (n, n, nsensordata + 1) index array, each sample's values and then
    its time (one gather a tick reads both).

    MuJoCo keeps, per sensor, [_, cursor, n times, n x dim values] with the cursor on the newest slot.
    """
    if model.nsensor == 0 or np.any(model.sensor_history[:, 0] != n):
        raise ValueError(f"every sensor must keep a history of {n} samples (nsample={n})")
    first = np.zeros(model.nsensordata, dtype=np.intp)  # each value's slot 0 in the history, and its stride
    stride = np.zeros(model.nsensordata, dtype=np.intp)
    for s in range(model.nsensor):
        h, adr, dim = int(model.sensor_historyadr[s]), int(model.sensor_adr[s]), int(model.sensor_dim[s])
        first[adr : adr + dim] = h + 2 + n + np.arange(dim)
        stride[adr : adr + dim] = dim
    slots = np.arange(n)
    order = (slots[:, None] + 1 + slots[None, :]) % n  # (cursor, sample): the slot of each sample, oldest first
    times = int(model.sensor_historyadr[0]) + 2 + order
    return np.concatenate([first + order[:, :, None] * stride, times[:, :, None]], axis=2)


def _index(idx: np.ndarray) -> slice | np.ndarray:
    """`idx` as the cheapest index to assign through: a slice where it is one contiguous run (numpy's
    fancy assignment costs about 1 us a tick, with int32 indices, where a slice costs 0.1 us)."""
    idx = np.asarray(idx, dtype=np.intp)
    if idx.size and np.array_equal(idx, np.arange(idx[0], idx[0] + idx.size)):
        return slice(int(idx[0]), int(idx[0]) + idx.size)
    return idx


def _view(k, d, qpos, q_cmd, ik, qd, force_n, contact_seen, done, dt, contacts) -> TickView:
    kin = ik.kinematics(q_cmd)
    return TickView(
        k=k,
        t_s=(k + 1) * dt,
        q=d.qpos[qpos].copy(),
        qd=d.qvel[qpos].copy(),
        q_cmd=q_cmd.copy(),
        x_cmd=kin.position_m.copy(),
        v_cmd=kin.jacobian[:3] @ qd,
        sensordata=d.sensordata.copy(),
        force_n=force_n,
        contact_seen=contact_seen,
        done=done,
        contacts=contacts.copy(),
        data=d,
    )


@dataclass(frozen=True, kw_only=True)
class TickView:
    """What an outside driver (sim/env.py) sees between two control ticks: the state after tick k (or
    before the first, k = -1). `done`: the trial ends after this tick (its TrialResult follows)."""

    k: int
    t_s: float
    q: np.ndarray  # measured joint positions
    qd: np.ndarray  # measured joint velocities
    q_cmd: np.ndarray  # the commanded joint positions (where the next tick starts)
    x_cmd: np.ndarray  # the commanded tip (the DS state the next tick runs on)
    v_cmd: np.ndarray
    sensordata: np.ndarray  # MuJoCo's sensors now (tip pose and velocity, contact, wrist F/T)
    force_n: float  # the tared normal force the controller reads
    contact_seen: bool
    done: bool
    contacts: np.ndarray  # the tick's tool-surface contact count at every physics step (empty before tick 0)
    data: mujoco.MjData  # the trial's own MjData, live (for a viewer; read it, do not write it)


def run_trial(cfg: TrialConfig, scene: Scene | None = None, trial: Trial | None = None, sinks=()) -> TrialResult:
    """One trial, run to its end: `trial` as `build_trial(cfg, scene)` made it (None: built here).
    `sinks` with live hooks see it tick by tick (sim/record/sinks.py); writing their results is the caller's."""
    try:
        next(trial_ticks(cfg, scene, trial=trial, sinks=sinks))  # with no driver it runs to the end without yielding
    except StopIteration as stop:
        return stop.value
    raise RuntimeError("trial_ticks yielded without a driver")


def trial_ticks(
    cfg: TrialConfig, scene: Scene | None = None, driven: bool = False, trial: Trial | None = None, sinks=()
):
    """The trial loop as a generator. Undriven (run_trial) it never yields and returns the TrialResult.
    Driven (`driven=True`, sim/env.py), it yields a TickView before the first tick and after every tick,
    and takes back the next tick's command: None (the config's controller's own), ("tip_velocity",
    (3,) m/s, the DLS IK's target as for every controller) or ("joint_velocity", (n,) rad/s, clipped to
    the limits). The config's controller runs in every tick either way: its phase, surface and tool
    axis are the trial's bookkeeping and the IK's tool-axis task.

    Long because the 200 Hz tick is one sequence over locals hoisted out of it (column slices, actuator
    indices, the stages, the sensor history's index): split into functions, every tick would pay the calls
    and attribute lookups that bench/loop.py counts against the loop's overhead. Its parts are set off by
    comments: the set-up, the tick (state, law, IK, record, link, physics, sensor, contact), the records."""
    setup = trial or build_trial(cfg, scene)  # built once: the loop reads it, and rebuilds nothing
    if setup.stages is None:
        raise ValueError("the loop runs a trial from build_trial: setup_trial's has no stages")
    scene, controller, ik, q0, x0 = setup.scene, setup.controller, setup.ik, setup.q0, setup.x0
    m = scene.model
    d = mujoco.MjData(m)
    n_sub, dt = cfg.substeps, cfg.control_dt_s
    qpos = slice(int(scene.joint_qpos_adr[0]), int(scene.joint_qpos_adr[-1]) + 1)
    if not np.array_equal(scene.joint_qpos_adr, np.arange(qpos.start, qpos.stop)):
        raise RuntimeError(f"the arm's qpos addresses {scene.joint_qpos_adr.tolist()} are not contiguous")
    pos_act, vel_act, act_adr = _index(scene.pos_actuators), _index(scene.vel_actuators), _index(scene.pos_act_adr)
    d.qpos[qpos] = q0
    if scene.rotor_qpos_adr.size:  # elastic joints: the rotors start at the links' pose (springs relaxed)
        d.qpos[scene.rotor_qpos_adr] = q0
    d.act[act_adr] = q0
    mujoco.mj_forward(m, d)

    max_ticks = setup.max_ticks
    approach_ticks = int(np.ceil(cfg.approach_timeout_s / dt))
    # One mj_step(nstep=n_sub) call per tick; every recorded sensor keeps its last n_sub samples in
    # MuJoCo's sensor history, so each physics step's values are read back without a Python step loop.
    history_at = history_index(m, n_sub)
    cursor_adr = int(m.sensor_historyadr[0]) + 1
    sens = np.empty((max_ticks, n_sub, m.nsensordata + 1))  # every physics step's sensors, then its time
    vec = signal_widths(VEC_SIGNALS, scene.robot.nq)
    cols, col = {}, 0
    for key, width in vec:
        cols[key], col = slice(col, col + width), col + width
    log = np.empty((max_ticks, col + len(SCALAR_SIGNALS)))
    c_qm, c_qc, c_qd, c_xm = cols["q_meas"], cols["q_cmd"], cols["qd_cmd"], cols["x_meas"]
    c_xr, c_vr, c_f, c_q1, c_tg = cols["x_ref"], cols["v_ref"], cols["f"], cols["q1"], cols["target"]
    contact_col = scene.sensor_slices["tool_contact"].start
    # The wrist sensor's axial force (its z axis is the tool axis), read through the stages between the
    # physics and the controller (sim/stages/): the sensor, the tool's load data, the contact detector,
    # the link that carries the commands to the servo, and the encoders where the DS runs on the
    # measured state; the config picks each.
    wrist_z = scene.sensor_slices["wrist_force"].start + 2
    stages = setup.stages
    tip_vel_cols = scene.sensor_slices["tip_linvel"]

    q_cmd = q0.copy()
    qd = np.zeros(scene.robot.nq)
    contact_seen, contact_tick = False, None
    force_n = 0.0
    end_tick = approach_ticks
    drive = None  # the driver's command for the next tick (sim/env.py); None: the controller's own
    # The DS state (docs/modulation.md): "semi_implicit" runs it on the commanded path, one semi-implicit
    # Euler step a tick; "exact" keeps it as its own (x, v), advanced by the law's flow (controllers/flow.py),
    # which the IK makes the commanded tip follow, and resets it to the commanded tip where the IK had
    # to scale or clip (the arm could not follow) or a driver set the command. modulation.state: with
    # "measured" the robot's measured velocity (the encoders stage, sim/stages/encoders.py) picks the
    # branch of (6)-(8), held over the tick, as the authors' CoDs does; "reset_to_measured" runs the DS on
    # the encoder tip and its estimated velocity, reset to them every tick.
    detector = stages.detector  # what switches the controller to its contact phases
    exact = cfg.modulation.integrator == "exact"
    reset = cfg.modulation.state == "reset_to_measured"
    branch_measured = cfg.modulation.state == "measured"
    x_ds = v_ds = None  # the exact flow's own state, None: take the commanded tip
    encoders = stages.encoders
    modulator = controller.modulator
    v_max = cfg.nominal.max_speed_mps  # the DS's commanded speed bounded (the lab's safety bound), None: none
    # engine "numba", a DS controller on a plane model: a tick in one compiled call where it can be
    # (controllers/compiled.py), which also writes the record row but for the measured tip
    compiled = CompiledTicks.of(controller, ik) if exact and not reset and v_max is None else None
    row_cols = np.array([c.start for c in (c_xr, c_vr, c_f, c_q1, c_tg)] + [col, c_qm.start, c_qc.start, c_qd.start])
    watching = live(sinks)  # the sinks that see the trial as it runs (sim/record/sinks.py)
    for sink in watching:
        sink.start(setup, cfg)
    if driven:
        drive = yield _view(-1, d, qpos, q_cmd, ik, qd, 0.0, False, False, dt, np.zeros(0))
    # MjData's arrays, each a fixed view of its buffer, looked up once (an attribute makes a new view)
    arm_qpos, act, ctrl, history = d.qpos[qpos], d.act, d.ctrl, d.history
    loop_start = time.perf_counter()
    for k in range(max_ticks):
        q_meas = arm_qpos.copy()
        if reset:  # the tick's set-point starts where the encoders say the arm is
            q_cmd = encoders.joints(k, q_meas)
        kin = ik.kinematics(q_cmd)
        if reset:
            x_ref = kin.position_m
            v_ref = encoders.velocity(x_ref.copy()).copy()
        elif x_ds is None:
            x_ref = kin.position_m
            v_ref = kin.jacobian[:3] @ qd
        else:
            x_ref, v_ref = x_ds, v_ds
        if branch_measured:  # the robot's velocity along the model's normal at the DS state, held over the tick
            v_enc = encoders.velocity(ik.tip_position(encoders.joints(k, q_meas)))
            modulator.branch_vn = float(controller.surface.normal_frame(x_ref)[1] @ v_enc)
        row = log[k]
        ticked = q_next = None
        if compiled is not None and drive is None:
            ticked = compiled(contact_seen, k * dt, force_n, dt, kin, q_cmd, q_meas, x_ref, v_ref, row_cols, row)
        if ticked is not None:
            qd, q_next, x_next, v_next, clipped = ticked
            x_ds, v_ds = (None, None) if clipped else (x_next, v_next)
        else:
            out = controller.step(x_ref, v_ref, contact_seen, k * dt, force_n, dt)
            s = out.state
            if drive is None and not (exact or reset):
                v_des = v_ref + s.accel * dt
                qd = ik.velocity(q_cmd, kin, v_des if v_max is None else bound_speed(v_des, v_max), x_ref, -s.q1, dt)
            elif drive is None:
                law = controller.tick_law()
                entered = modulator.omega is not None
                if exact:
                    x_next, v_next = (
                        advance(law, x_ref, v_ref, dt) if law else zero_order_hold(x_ref, v_ref, s.accel, dt)
                    )
                    base = x_ref if reset else kin.position_m
                    v_cmd = (x_next - base) / dt  # the tick's mean velocity
                    if v_max is not None:  # the command and the DS's own state, bounded together
                        v_cmd, v_next = bound_speed(v_cmd, v_max), bound_speed(v_next, v_max)
                        x_next = base + v_cmd * dt
                else:  # reset to the measured state, one semi-implicit step
                    x_next, v_next = None, v_ref + s.accel * dt
                    v_cmd = v_next if v_max is None else bound_speed(v_next, v_max)
                qd = ik.velocity(q_cmd, kin, v_cmd, kin.position_m, -s.q1, dt)
                if not reset:
                    x_ds, v_ds = (None, None) if ik.clipped else (x_next, v_next)
                    if ik.clipped and not entered and modulator.omega is not None:
                        modulator.forget_entry()  # entered from a state the arm could not follow
            elif drive[0] == "tip_velocity":
                qd = ik.velocity(q_cmd, kin, np.asarray(drive[1], dtype=float), x_ref, -s.q1, dt)
            else:  # joint velocities, inside the limits
                qd = np.clip(np.asarray(drive[1], dtype=float), -scene.qd_max_radps, scene.qd_max_radps)
            if drive is not None:
                x_ds = v_ds = None  # a driver set the command: the DS state is the commanded tip again
            row[c_xr], row[c_vr], row[c_f], row[c_q1] = x_ref, v_ref, out.f, s.q1
            row[c_tg] = controller.target_m
            scalars = (s.gamma, s.vn, s.n_accel, s.region, out.phase, s.weight, s.omega, out.depth_m, force_n)
            row[col:] = (*scalars, out.mode)
            row[c_qm], row[c_qc], row[c_qd] = q_meas, q_cmd, qd
        if compiled is None:  # compiled: MuJoCo's tip at each tick's first step, copied after the loop
            row[c_xm] = ik.tip_position(q_meas)

        # The servo reference starts the tick at q_cmd and ramps at qd (the robot model's *_pos actuators).
        command = stages.link.send(k, (q_cmd, qd), contact_seen)
        if command is None:  # none arrived: the servo holds its reference
            ctrl[pos_act] = 0.0
            ctrl[vel_act] = 0.0
        else:
            act[act_adr] = command[0]
            ctrl[pos_act] = command[1]
            ctrl[vel_act] = command[1]
        mujoco.mj_step(m, d, nstep=n_sub)
        if compiled is None:
            sens[k] = history[history_at[int(history[cursor_adr])]]
        else:
            compiled.gather_history(history, history_at, cursor_adr, sens, k)
        q_cmd = q_cmd + qd * dt if q_next is None else q_next
        raw_n = stages.sensor.read(k, sens[k, :, wrist_z])
        force_n = stages.load.force(raw_n, sens[k, -1, tip_vel_cols], kin.axis)
        if not math.isfinite(arm_qpos.sum()):
            raise TrialDiverged(f"physics diverged at t={d.time:.4f} s (non-finite state)")
        if not contact_seen and detector.detect(force_n, sens[k, :, contact_col]):
            contact_seen, contact_tick = True, k
            end_tick = k + 1 + int(round(cfg.after_contact_s / dt))
        if driven or watching:
            done = k + 1 >= end_tick
            view = _view(k, d, qpos, q_cmd, ik, qd, force_n, contact_seen, done, dt, sens[k, :, contact_col])
            for sink in watching:
                sink.tick(view)
            if driven:
                drive = yield view
        if k + 1 >= end_tick:
            break
    loop_s = time.perf_counter() - loop_start
    bad = {
        w.name: d.warning[w].number
        for w in (mujoco.mjtWarning.mjWARN_BADQACC, mujoco.mjtWarning.mjWARN_BADQPOS, mujoco.mjtWarning.mjWARN_BADQVEL)
        if d.warning[w].number
    }
    if bad:  # MuJoCo resets the state after these, so the recording past that point is not physics
        raise TrialDiverged(f"physics diverged (MuJoCo warnings {bad}) by t={d.time:.4f} s")
    n_ticks = k + 1
    flat = sens[:n_ticks].reshape(n_ticks * n_sub, -1)
    sl = scene.sensor_slices
    if compiled is not None:  # the tip's sensor at q_meas (the tick's first step), Pinocchio's pose to 1e-14
        log[:n_ticks, c_xm] = sens[:n_ticks, 0, sl["tip_pos"]]
    physics = PhysicsRecord(
        time_s=flat[:, -1].copy(),
        tip_pos_m=flat[:, sl["tip_pos"]],
        tip_vel_mps=flat[:, sl["tip_linvel"]],
        contact_count=flat[:, contact_col],
        contact_force_n=flat[:, contact_col + 1 : contact_col + 4],
        wrist_force_n=flat[:, sl["wrist_force"]],
        wrist_torque_nm=flat[:, sl["wrist_torque"]],
        sensor_reading_n=stages.sensor.readings(n_ticks),
        surface_offset_m=flat[:, sl["sheet_pos"]][:, 0] if "sheet_pos" in sl else None,
    )
    columns = {key: log[:n_ticks, cols[key]] for key, _ in vec}
    for i, key in enumerate(SCALAR_SIGNALS):
        columns[key] = log[:n_ticks, col + i]
    columns["region"] = columns["region"].astype(np.int8)
    columns["phase"] = columns["phase"].astype(np.int8)
    columns["mode"] = columns["mode"].astype(np.int8)
    control = ControlRecord(time_s=np.arange(n_ticks) * dt, **columns)
    surfaces = (setup.true_surface, setup.controller_surface)  # set up once: the metrics and writers read them
    signals = trial_signals(cfg, physics, modulator.params.rho_m, surfaces, setup.rules)
    metrics = trial_metrics_of(cfg, signals)
    limits = setup.limits  # the arm's limits along the normal at the start pose
    info = {
        **approach_diagnostics(control, scene.qd_max_radps, contact_tick),
        "rho_m": modulator.params.rho_m,
        "omega_arm_per_s": limits.omega_arm_per_s,
        "normal_mass_kg": limits.mass_kg,
        "normal_speed_max_mps": limits.speed_max_mps,
        "start_tip_m": x0.tolist(),
        "entry_state": None
        if modulator.entry is None
        else {"gamma_m": modulator.entry[0], "vn_mps": modulator.entry[1]},
        "entry_omega_per_s": modulator.omega,
        "condition_violations": list(modulator.violations),
        "reached_contact_phase": bool(np.any(control.phase != APPROACH)),
        "force_control_switches": None if controller.axis is None else controller.axis.switches,
        **stages.link.counts(),
    }
    return TrialResult(
        config=cfg, metrics=metrics, physics=physics, control=control, info=info, loop_s=loop_s, scene=scene,
        surfaces=surfaces, impact_onsets=signals.impact_onsets,
    )  # fmt: skip
