"""What each trial's info.json says about its approach: the IK's saturation, the entry, the tip's lag
against its reference."""

from __future__ import annotations

import numpy as np

from iiwa_wipe.sim.result import (
    ControlRecord,
)


def approach_diagnostics(control: ControlRecord, qd_max_radps: np.ndarray, contact_tick: int | None) -> dict:
    """Why an approach touched fast: the entry into the transition region, the IK's joint-velocity
    saturation (a tick where some joint is at its limit: the arm cannot follow the DS there), and how
    far the measured tip lags the DS reference (the commanded tip) along the normal, up to contact."""
    end = control.time_s.size if contact_tick is None else contact_tick + 1
    saturated = np.max(np.abs(control.qd_cmd[:end]) / qd_max_radps, axis=1) >= 1.0 - 1e-9
    transition = control.region[:end] == 1
    # + when the measured tip is farther from the surface than the reference (the arm lags behind)
    lag = np.sum((control.x_meas[:end] - control.x_ref[:end]) * control.q1[:end], axis=1)
    entered = np.flatnonzero(transition)
    return {
        "ik_saturated_ticks": int(saturated.sum()),
        "ik_saturated_ticks_in_transition": int((saturated & transition).sum()),
        "entry_time_s": float(control.time_s[entered[0]]) if entered.size else None,
        "reference_normal_velocity_at_contact_mps": None
        if contact_tick is None
        else float(control.vn_ref[contact_tick]),
        "tip_lag_at_contact_m": None if contact_tick is None else float(lag[contact_tick]),
        "max_tip_lag_in_transition_m": float(lag[transition].max()) if transition.any() else None,
    }
