"""Trial metrics as pure functions of the recorded physics-rate signals.

The same function runs on a live recording and on one read back from a log, so both give the same
numbers. Conventions: SI units; normal velocities are signed, negative toward the surface.

- pre_transition_normal_velocity: tip normal velocity (controller's surface model) at the first physics
  step where the controller's Gamma(tip) drops below rho.
- pre_contact_normal_velocity: tip normal velocity (true surface) at the first physics step with
  tool-surface contact.
- impacts: contact onsets, where a separation is a loss of contact only if it lasts at least
  `debounce_s` AND the tip rises at least `separation_gap_m` off the surface; shorter or shallower
  separations belong to the same impact. The gap rule exists because MuJoCo's soft contact resolves
  penetration and rebound at the micrometre scale: a metal tool touching down at a few mm/s leaves the
  surface by 1-5 um for several milliseconds (a real contact would not separate by less than the
  sheet's roughness, Rz ~ 10 um). `contact_onsets` (every physics-rate onset) and
  `max_separation_m` are reported beside it, so the strict count is never hidden.
- stable: exactly one impact and contact kept to the end (the last contact step is within
  `debounce_s` of the end, or the trailing separation stays below `separation_gap_m`).
- peak_contact_force: the largest tool-surface normal force (N).
- time_to_contact: time of the first contact from the trial start (s).
- contact_fraction_after_impact: fraction of physics steps in contact from the first contact on.
- mean_wipe_force, wipe_force_std: the true normal contact force (N) over the wipe, from `settle_s`
  after the first contact to the end (0 where out of contact).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from controllers.surfaces import Surface


@dataclass
class PhysicsRecord:
    """Signals at every physics step (N steps)."""

    time_s: np.ndarray  # (N,)
    tip_pos_m: np.ndarray  # (N, 3) tool tip, world
    tip_vel_mps: np.ndarray  # (N, 3) tool tip linear velocity, world
    contact_count: np.ndarray  # (N,) tool-surface contacts found
    contact_force_n: np.ndarray  # (N, 3) net tool-surface contact force, world frame (MuJoCo sensor)
    wrist_force_n: np.ndarray  # (N, 3) wrist F/T force, sensor frame
    wrist_torque_nm: np.ndarray  # (N, 3)


def normal_velocity(surface: Surface, pos: np.ndarray, vel: np.ndarray) -> np.ndarray:
    g = surface.gradient(pos)
    return np.sum(g * vel, axis=-1) / np.linalg.norm(g, axis=-1)


def normal_force(surface: Surface, pos: np.ndarray, force_world: np.ndarray) -> np.ndarray:
    """Normal force magnitude (N, >= 0 when pressing) from the sensor's world-frame net force."""
    g = surface.gradient(pos)
    return -np.sum(g * force_world, axis=-1) / np.linalg.norm(g, axis=-1)


def contact_signals(surface: Surface, rec: PhysicsRecord) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Per physics step: in contact, Gamma of the tip, its normal velocity, and the normal contact force
    (0 out of contact), all against `surface`."""
    contact = rec.contact_count > 0
    gap = surface.gamma(rec.tip_pos_m)
    vn = normal_velocity(surface, rec.tip_pos_m, rec.tip_vel_mps)
    force = np.where(contact, normal_force(surface, rec.tip_pos_m, rec.contact_force_n), 0.0)
    return contact, gap, vn, force


def contact_runs(contact: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Start and end (exclusive) indices of each run of consecutive contact steps."""
    c = np.concatenate([[False], contact.astype(bool), [False]])
    edges = np.flatnonzero(c[1:] != c[:-1])
    return edges[0::2], edges[1::2]


def separations(contact: np.ndarray, gap_m: np.ndarray) -> list[tuple[int, int, float]]:
    """(first step, steps, largest gap in m) of every no-contact stretch after the first contact,
    including a trailing one."""
    starts, ends = contact_runs(contact)
    out = []
    if ends.size == 0:
        return out
    for a, b in zip(ends, list(starts[1:]) + [contact.size], strict=True):
        if b > a:
            out.append((int(a), int(b - a), float(np.max(gap_m[a:b]))))
    return out


def is_loss_of_contact(steps: int, gap: float, dt_s: float, debounce_s: float, separation_gap_m: float) -> bool:
    return steps * dt_s >= debounce_s - 1e-12 and gap >= separation_gap_m


def impact_onsets(
    contact: np.ndarray, gap_m: np.ndarray, dt_s: float, debounce_s: float, separation_gap_m: float
) -> list[int]:
    """Physics-step indices of the contact onsets that count as impacts (see `count_impacts`)."""
    starts, _ = contact_runs(contact)
    if starts.size == 0:
        return []
    onsets = [int(starts[0])]
    interior = [s for s in separations(contact, gap_m) if s[0] + s[1] < contact.size]
    for a, n, g in interior:
        if is_loss_of_contact(n, g, dt_s, debounce_s, separation_gap_m):
            onsets.append(a + n)
    return onsets


def count_impacts(
    contact: np.ndarray, gap_m: np.ndarray, dt_s: float, debounce_s: float, separation_gap_m: float
) -> int:
    return len(impact_onsets(contact, gap_m, dt_s, debounce_s, separation_gap_m))


def compute_metrics(
    rec: PhysicsRecord,
    true_surface: Surface,
    controller_surface: Surface,
    rho_m: float,
    debounce_s: float,
    separation_gap_m: float,
    settle_s: float = 0.0,
) -> dict:
    contact, gap, _, force = contact_signals(true_surface, rec)
    n = contact.size
    dt = float(rec.time_s[1] - rec.time_s[0]) if n > 1 else 0.0
    seps = separations(contact, gap)
    out: dict = {
        "pre_transition_normal_velocity": None,
        "pre_contact_normal_velocity": None,
        "impacts": count_impacts(contact, gap, dt, debounce_s, separation_gap_m),
        "stable": False,
        "peak_contact_force": 0.0,
        "time_to_contact": None,
        "contact_fraction_after_impact": 0.0,
        "mean_wipe_force": None,
        "wipe_force_std": None,
        "contact_onsets": int(contact_runs(contact)[0].size),
        "max_separation_m": max((g for _, _, g in seps), default=0.0),
    }
    gamma_ctrl = controller_surface.gamma(rec.tip_pos_m)
    below = np.flatnonzero(gamma_ctrl < rho_m)
    if below.size:
        i = below[0]
        out["pre_transition_normal_velocity"] = float(
            normal_velocity(controller_surface, rec.tip_pos_m[i], rec.tip_vel_mps[i])
        )
    on = np.flatnonzero(contact)
    if on.size:
        i0 = on[0]
        out["pre_contact_normal_velocity"] = float(
            normal_velocity(true_surface, rec.tip_pos_m[i0], rec.tip_vel_mps[i0])
        )
        out["time_to_contact"] = float(rec.time_s[i0])
        out["contact_fraction_after_impact"] = float(np.mean(contact[i0:]))
        out["peak_contact_force"] = float(np.max(force))
        wipe = rec.time_s >= rec.time_s[i0] + settle_s
        if np.any(wipe):
            out["mean_wipe_force"] = float(np.mean(force[wipe]))
            out["wipe_force_std"] = float(np.std(force[wipe]))
        trailing = [sp for sp in seps if sp[0] + sp[1] == n]
        kept = not trailing or not is_loss_of_contact(trailing[0][1], trailing[0][2], dt, debounce_s, separation_gap_m)
        out["stable"] = bool(out["impacts"] == 1 and kept)
    return out
