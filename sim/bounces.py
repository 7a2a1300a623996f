"""The bounce counts' building blocks, as pure functions of the physics-rate contact flag, the tip's
clearance and the wrist sensor's axial force: contact runs and separations, the gap rule's loss of
contact and impact onsets, the strict count, the sensor's samples and count, and their thresholds
(`BounceRules`). What each count means, and why its thresholds are what they are: sim/metrics.py's
docstring and docs/contact.md; the metrics themselves (sim/metrics.py) read them through its
`TrialSignals`."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:  # for the annotations alone: sim.metrics imports this module
    from iiwa_wipe.controllers.surfaces import Surface
    from iiwa_wipe.sim.metrics import PhysicsRecord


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


@dataclass(frozen=True)
class BounceRules:
    """The thresholds of the gap and sensor counts; sim.trial.parts.bounce_rules builds them from its
    fields of the same names (their one source of defaults)."""

    debounce_s: float
    separation_gap_m: float
    sensor_rate_hz: float
    sensor_threshold_n: float
