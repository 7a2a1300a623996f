"""The compiled engine's whole tick (engine "numba"): a DS controller on a plane model, its law, its flow
over the tick, the IK's step and the tick's record row in one compiled call a tick
(controllers/kernels.py `approach_tick` before the contact, `press_tick` after). Each is made of the
kernels the separate calls run (the controller's press, the flow's `plane_tick`, the IK's
`dls_velocity`), so that a trial's bits are theirs (tests/test_engines.py); what it saves is the Python
between them: the controller's step, the law, the flow, the IK's step and the record row took 21 µs a
tick on this machine, the one call 7-9 µs (docs/performance.md).

The phase logic stays the controller's (`TransitionController.advance_phase`), and so does every entry
into the transition region: a tick whose flow may enter it runs through `TransitionController.step`
(the modulator makes the entry), once a trial.

Lazy imports: numba's kernels, in `CompiledTicks.of`, for the compiled engine only."""

from __future__ import annotations

import math

import numpy as np

from iiwa_wipe.controllers.transition import APPROACH, DSPeer


class CompiledTicks:
    """The whole tick of `controller` (a DS one on a plane model, engine "numba") with `ik` (its step
    compiled), its constants packed once a trial (`kernels.tick_constants`)."""

    def __init__(self, controller, ik, kernels) -> None:
        self.controller, self.kernels = controller, kernels
        self.frame = controller.plane_frame()
        rho = controller.modulation.rho_m
        self.consts = kernels.tick_constants(controller.ds, controller.surface, self.frame, rho, ik)
        self.approach_kind = kernels.KIND_MODULATED if controller.kind == "modulated" else kernels.KIND_NOMINAL
        self.gather_history = kernels.gather_history  # the loop's read of the tick's sensor history, compiled

    @classmethod
    def of(cls, controller, ik) -> CompiledTicks | None:
        """The whole tick of `controller` with `ik`, or None where it does not run: it takes a DS
        controller (modulated or nominal) on engine "numba" whose surface model is a plane, and the
        IK's step compiled."""
        if controller.engine != "numba" or not isinstance(controller.peer, DSPeer) or not ik.compiled:
            return None
        if controller.plane_frame() is None:
            return None
        from iiwa_wipe.controllers import kernels  # numba

        return cls(controller, ik, kernels)

    def __call__(self, contact, t_s, force_n, dt_s, kin, q, q_meas, x, v, cols, row) -> tuple | None:
        """One tick, as `TransitionController.step`, `tick_law`, controllers/flow.py `advance` over the
        tick from the DS state (x, v) and `DampedLeastSquaresIK.velocity` from joints q (kinematics
        `kin`) toward the flow's end would make it. Returns (qd, the next tick's joint command q + qd
        dt, x and v after the tick, whether the IK scaled or clipped), with the tick's record row
        written but for the measured tip (`cols`: where its columns start, x_ref, v_ref, f, q1,
        target, the scalars, the measured joints q_meas, q and qd); or None, with nothing changed, for
        an approach tick whose flow may enter the transition region: the caller runs it through
        `step`."""
        c = self.controller
        c.advance_phase(contact, t_s, floats=True)
        qd, q_next = np.empty(q.size), np.empty(q.size)
        if c.phase == APPROACH:
            mod = c.modulator
            x_next, v_next, clipped, done = self.kernels.approach_tick(
                x, v, c.target_m, self.approach_kind, math.nan if mod.omega is None else mod.omega,
                math.nan if mod.branch_vn is None else mod.branch_vn, force_n, dt_s, kin.jacobian, kin.position_m,
                kin.axis, q, q_meas, self.consts, self.frame.modulation_vector(mod.params), cols, qd, q_next, row,
            )  # fmt: skip
            return (qd, q_next, x_next, v_next, clipped) if done else None
        c.integrate_depth(force_n, dt_s)
        x_next, v_next, clipped = self.kernels.press_tick(
            x, v, c.offset_m, c.target_m, c.contact.press_omega_per_s, c.depth_m, c.phase, force_n, dt_s,
            kin.jacobian, kin.position_m, kin.axis, q, q_meas, self.consts, cols, qd, q_next, row,
        )  # fmt: skip
        return qd, q_next, x_next, v_next, clipped
