"""The bounce counts' building blocks, as pure functions of the physics-rate contact flag, the tip's
clearance, its position and the wrist sensor's axial force: contact runs and separations, the gap
rule's loss of contact and impact onsets, the strict count, the sensor's samples and count, the
measured and the visible counts, and their thresholds (`BounceRules`). What each count means, and why
its thresholds are what they are: sim/metrics.py's docstring and docs/contact.md; the metrics
themselves (sim/metrics.py) read them through its `TrialSignals`."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:  # for the annotations alone
    from iiwa_wipe.controllers.surfaces import Surface
    from iiwa_wipe.sim.physics_record import PhysicsRecord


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
    """Physics-step indices of the contact onsets that the gap rule counts as impacts: the first contact,
    and each contact after a loss of contact (`is_loss_of_contact`: long and high enough)."""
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


def strict_bounces(contact: np.ndarray) -> tuple[int, bool]:
    """(impacts, stable) counting every physics-rate contact onset."""
    onsets = int(contact_runs(contact)[0].size)
    return onsets, bool(onsets == 1 and contact[-1])


def sensor_axial_force(
    rec: PhysicsRecord, surface: Surface, tool_mass_kg: float, gravity_mps2: np.ndarray
) -> np.ndarray:
    """The wrist sensor's axial force with the tool's load removed: F_z + m (g - a) . axis, axis the
    inward normal of `surface` at the tip, the surface model the controller holds the tool along
    (+ when the surface pushes back). F_z is the faulted sensor's reading where the record has one
    (the same samples the controller read), the simulated sensor's force otherwise."""
    g = surface.gradient(rec.tip_pos_m)
    axis = -g / np.linalg.norm(g, axis=-1, keepdims=True)
    dt = float(rec.time_s[1] - rec.time_s[0]) if rec.time_s.size > 1 else 1.0
    accel = np.diff(rec.tip_vel_mps, axis=0, prepend=rec.tip_vel_mps[:1]) / dt
    raw = rec.wrist_force_n[:, 2] if rec.sensor_reading_n is None else rec.sensor_reading_n
    return raw + tool_mass_kg * np.sum((gravity_mps2 - accel) * axis, axis=-1)


def sensor_samples(wrist_axial_n: np.ndarray, per_sample: int) -> np.ndarray:
    """The sensor's samples: the mean of each whole block of `per_sample` physics steps."""
    n = wrist_axial_n.size // per_sample
    return wrist_axial_n[: n * per_sample].reshape(n, per_sample).mean(axis=1)


def sensor_bounces(
    wrist_axial_n: np.ndarray, first_contact: int | None, dt_s: float, rate_hz: float, threshold_n: float
) -> tuple[int, bool]:
    """(impacts, stable) as the wrist sensor sees them (sim/metrics.py's docstring): `wrist_axial_n` is
    the sensor's force along the tool axis at every physics step (+ pushing the tool back),
    `first_contact` the physics step of the first contact (None: no contact)."""
    if first_contact is None:
        return 0, False
    per = max(1, int(round(1.0 / (rate_hz * dt_s))))
    samples = sensor_samples(wrist_axial_n, per)
    if samples.size == 0:
        return 0, False
    k0 = min(first_contact // per, samples.size - 1)
    bias_window = samples[max(0, k0 - int(round(0.025 * rate_hz))) : max(0, k0 - int(round(0.005 * rate_hz)))]
    bias = float(bias_window.mean()) if bias_window.size else float(samples[0])
    touching = samples - bias >= threshold_n
    starts, ends = contact_runs(touching)
    runs = int(np.sum(ends > k0))
    return runs, bool(runs == 1 and touching[-1])


def measured_bounces(
    tip_pos_m: np.ndarray, normal_velocity, first_contact: int | None, per_tick: int, dt_s: float, threshold_mps: float
) -> tuple[int, bool]:
    """(impacts, stable) as the robot's own velocity measurement shows them (sim/metrics.py's docstring):
    the tip at every `per_tick`-th physics step (the control tick's boundary, what the encoders read),
    differenced over the tick, its normal component (`normal_velocity(positions, velocities)`, the true
    surface's, + away from it); a rebound is a sample after `first_contact` above `threshold_mps`. The
    impacts are the first contact and each run of rebound samples; stable: touched and none."""
    if first_contact is None:
        return 0, False
    idx = np.arange(0, tip_pos_m.shape[0], per_tick)
    if idx.size < 2:
        return 1, True
    x = tip_pos_m[idx]
    v = np.diff(x, axis=0) / (per_tick * dt_s)
    vn = normal_velocity(x[1:], v)
    rebound = (vn > threshold_mps) & (idx[1:] > first_contact)
    runs = int(contact_runs(rebound)[0].size)
    return 1 + runs, runs == 0


def visible_separations(
    contact: np.ndarray, gap_m: np.ndarray, dt_s: float, frame_s: float, visible_gap_m: float
) -> list[tuple[int, int, float]]:
    """The separations after the first contact (`separations`) that a video sees: the gap at or above
    `visible_gap_m` without a break for at least `frame_s` (one frame period)."""
    out = []
    for a, n, g in separations(contact, gap_m):
        if g < visible_gap_m:
            continue
        starts, ends = contact_runs(gap_m[a : a + n] >= visible_gap_m)
        if np.any((ends - starts) * dt_s >= frame_s - 1e-12):
            out.append((a, n, g))
    return out


def visible_bounces(
    contact: np.ndarray, gap_m: np.ndarray, dt_s: float, frame_s: float, visible_gap_m: float
) -> tuple[int, bool]:
    """(impacts, stable) as a video sees them: the first contact and each contact after a visible
    separation; stable: touched, with no visible separation after it (a trailing one included)."""
    if not np.any(contact):
        return 0, False
    seen = visible_separations(contact, gap_m, dt_s, frame_s, visible_gap_m)
    interior = [s for s in seen if s[0] + s[1] < contact.size]
    return 1 + len(interior), not seen


@dataclass(frozen=True, kw_only=True)
class BounceRules:
    """The thresholds of the bounce counts; `bounce_rules` builds them from the config's fields of the
    same names (their one source of defaults). `measured_threshold_mps`: the measured
    count's 3 sigma_v (None: not known, as for the impact markers alone, which need only the gap
    rule); `control_dt_s`: the interval the measured velocity is differenced over."""

    debounce_s: float
    separation_gap_m: float
    sensor_rate_hz: float
    sensor_threshold_n: float
    control_dt_s: float
    visible_gap_m: float
    visible_frame_s: float
    measured_threshold_mps: float | None = None


def bounce_rules(cfg, normal_row: np.ndarray | None = None) -> BounceRules:
    """The bounce counts' thresholds. The sensor's is three times its noise floor, with an injected noise
    (faults.sensor.noise_n) added in quadrature: a robot sets its contact threshold from the noise it
    sees. The measured count's is three times its velocity estimate's noise floor, sqrt(2) sigma_x / h,
    with sigma_x^2 = sum_j J_nj^2 (Delta^2 / 12 + sigma_q^2) through `normal_row` (J_n, the normal row
    of the tip Jacobian at the contact pose: sim/trial/build.py contact_normal_row; None: not known, the measured
    count is then not computed)."""
    noise = math.hypot(cfg.sensor_noise_n, cfg.faults.sensor.noise_n)
    measured = None
    if normal_row is not None:
        per_joint = cfg.encoder_resolution_rad**2 / 12.0 + cfg.faults.encoder_noise_rad**2
        sigma_x = math.sqrt(float(np.sum(np.square(normal_row))) * per_joint)
        measured = 3.0 * math.sqrt(2.0) * sigma_x / cfg.control_dt_s
    return BounceRules(
        debounce_s=cfg.debounce_s,
        separation_gap_m=cfg.separation_gap_m,
        sensor_rate_hz=cfg.sensor_rate_hz,
        sensor_threshold_n=3.0 * noise,
        control_dt_s=cfg.control_dt_s,
        visible_gap_m=cfg.visible_gap_m,
        visible_frame_s=1.0 / cfg.visible_frame_rate_hz,
        measured_threshold_mps=measured,
    )
