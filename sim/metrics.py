"""Trial metrics as pure functions of the recorded physics-rate signals, each registered in METRICS
(`@METRICS.register(key, meaning=...)`): a new metric is one function, which metrics.json, the
summary, `wipe run` and replay read.

The same function runs on a live recording and on one read back from a log, so both give the same
numbers. Conventions: SI units; normal velocities are signed, negative toward the surface.

- pre_transition_normal_velocity: tip normal velocity (controller's surface model) at the first physics
  step where the controller's Gamma(tip) drops below rho.
- pre_contact_normal_velocity: tip normal velocity (true surface) at the first physics step with
  tool-surface contact.
Bounces are counted five ways, side by side (docs/contact.md); `impacts` / `stable` are the gap
rule's, the headline (the physical rule); measured and visible are the paper's own standards of
observation:
- strict (`impacts_strict`, `stable_strict`): every contact onset at physics rate is an impact;
  stable = one onset and in contact at the last step. Nothing a simulator resolves is forgiven.
- gap (`impacts_gap`, `stable_gap`, = `impacts`, `stable`): a separation is a loss of contact only if
  it lasts at least `debounce_s` AND the tip sphere rises at least `separation_gap_m` off the surface
  (its clearance, `tip_clearance`);
  shorter or shallower separations belong to the same impact. Its default, 10 um, is the roughness
  height of a cold-rolled sheet (Rz about 4-10 um): a smaller lift leaves the tip among the asperities
  it rests on; it is also far below what the paper's video inspection could see. stable = one impact
  and contact kept to the end (the last contact step is within `debounce_s` of the end, or the
  trailing separation stays below `separation_gap_m`).
- sensor (`impacts_sensor`, `stable_sensor`): what the robot could detect with its wrist F/T sensor.
  The sensor's axial force, with the tool's weight and inertia removed as a robot does with its load
  data (m (g - a) along the tool axis, a from the tip's velocity; the axis is the inward normal the
  controller holds the tool along), is sampled at `sensor_rate_hz` (each sample the mean over its
  period, as an integrating converter gives), tared by its mean over 5-25 ms before the first contact
  (a robot biases its sensor in free motion), and in contact where it is at least `sensor_threshold_n` (three
  times the sensor's noise floor: below that a real sensor cannot tell contact from noise). A loss of
  contact is one sample below the threshold; the impacts are the runs of samples at or above it that
  end after the first contact; stable = one such run, holding at the last sample.
- measured (`impacts_measured`, `stable_measured`): what the paper's "measurements" (its Fig. 3, the
  robot's normal velocity) could show. The tip at each control tick's boundary (what the encoders read,
  through the kinematics), differenced over the tick, v_k = (x_k - x_{k-1})/h, its component along the
  true surface's normal; a rebound is a sample after the first contact moving away from the surface
  faster than 3 sigma_v, the velocity estimate's noise floor: sigma_v = sqrt(2) sigma_x / h with
  sigma_x^2 = sum_j J_nj^2 (Delta^2/12 + sigma_q^2), Delta the interface's joint resolution
  (`encoder_resolution_rad`, a uniform quantization error), sigma_q the cell's injected encoder noise
  (`faults.encoder_noise_rad`) and J_n the normal row of the tip Jacobian at the contact pose.
  impacts = the first contact + each run of rebound samples; stable = touched with none.
- visible (`impacts_visible`, `stable_visible`): what the paper's video could show. A visible
  separation keeps the tip sphere at least `visible_gap_m` (one pixel) off the surface for at least
  one frame period (1/`visible_frame_rate_hz`) without a break; impacts = the first contact + each
  contact after a visible separation; stable = touched with no visible separation after it.
  docs/contact.md derives both counts' figures (a 20-bit-a-turn joint resolution; 156 um a pixel of a
  1080p frame 0.3 m across, 30 frames a second), which are assumptions, swept in docs/cell.md.
By construction stable_strict implies stable_gap (one onset and contact at the end leave the gap rule
nothing to count). `contact_onsets` (= impacts_strict) and `max_separation_m` are kept.
- peak_contact_force: the largest tool-surface normal force (N).
- time_to_contact: time of the first contact from the trial start (s).
- contact_fraction_after_impact: fraction of physics steps in contact from the first contact on.
- mean_wipe_force, wipe_force_std: the true normal contact force (N) over the wipe, from `settle_s`
  after the first contact to the end (0 where out of contact).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from iiwa_wipe.controllers.surfaces import Surface
from iiwa_wipe.registry import Registry
from iiwa_wipe.sim.bounces import (
    BounceRules,
    contact_runs,
    impact_onsets,
    is_loss_of_contact,
    measured_bounces,
    sensor_axial_force,
    sensor_bounces,
    separations,
    strict_bounces,
    visible_bounces,
)
from iiwa_wipe.sim.physics_record import PhysicsRecord


def normal_velocity(surface: Surface, pos: np.ndarray, vel: np.ndarray) -> np.ndarray:
    g = surface.gradient(pos)
    return np.sum(g * vel, axis=-1) / np.linalg.norm(g, axis=-1)


def normal_force(surface: Surface, pos: np.ndarray, force_world: np.ndarray) -> np.ndarray:
    """Normal force magnitude (N, >= 0 when pressing) from the sensor's world-frame net force."""
    g = surface.gradient(pos)
    return -np.sum(g * force_world, axis=-1) / np.linalg.norm(g, axis=-1)


def contact_force(surface: Surface, rec: PhysicsRecord) -> tuple[np.ndarray, np.ndarray]:
    """Per physics step: in contact, and the normal contact force against `surface` (0 out of contact)."""
    contact = rec.contact_count > 0
    return contact, np.where(contact, normal_force(surface, rec.tip_pos_m, rec.contact_force_n), 0.0)


def contact_signals(surface: Surface, rec: PhysicsRecord) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Per physics step: in contact, Gamma of the tip, its normal velocity, and the normal contact force
    (0 out of contact), all against `surface`."""
    contact, force = contact_force(surface, rec)
    return contact, surface.gamma(rec.tip_pos_m), normal_velocity(surface, rec.tip_pos_m, rec.tip_vel_mps), force


def tip_clearance(
    true_surface: Surface, controller_surface: Surface, tip_pos_m: np.ndarray, tip_radius_m: float
) -> np.ndarray:
    """The tip sphere's clearance above the true surface, Gamma(centre) - r: the gap the gap rule
    measures. The tip point is the sphere's lowest point along the tool axis, which the controller
    holds along its own surface model's inward normal; where that model is a tangent plane of a curved
    surface, the sphere touches off-axis and the tip point itself hovers r (1 - cos theta) above it
    (70 um at the fender's stroke ends, 5.3 deg), which is no separation."""
    if tip_radius_m <= 0:
        return true_surface.gamma(tip_pos_m)
    g = controller_surface.gradient(tip_pos_m)
    centre = tip_pos_m + tip_radius_m * g / np.linalg.norm(g, axis=-1, keepdims=True)
    return true_surface.gamma(centre) - tip_radius_m


@dataclass(frozen=True, kw_only=True)
class Metric:
    """A per-trial metric: its `metrics.json` key, its physical meaning (with the unit), the function
    that computes it from a trial's `TrialSignals`, and what the rest of the tool does with it:
    - `summary`: how a campaign's summary.json gathers it over a run's trials, None (not at all),
      "stats" (mean, sample std, min, max of the trials' values that are not None) or "count" (the
      trials where it is true); the built-in metrics' figures are the summary's own Table I block
      (experiments/campaign/summary.py), so theirs is None;
    - `among`: which trials the summary reads, "ok" (every trial that ran) or "contact" (those that
      touched);
    - `unknown_when_partial`: a record cut short (a damaged MCAP file) cannot tell it, so replay
      reports it as None (sim/trial/replay.py);
    - `builtin`: one of this module's (the CLI's trial table prints the others after its own lines)."""

    key: str
    meaning: str
    compute: Callable[[TrialSignals], object]
    summary: str | None = None
    among: str = "contact"
    unknown_when_partial: bool = False
    builtin: bool = False

    def __post_init__(self) -> None:
        if self.summary not in (None, "stats", "count"):
            raise ValueError(f"metric {self.key!r}: its summary is None, 'stats' or 'count'; got {self.summary!r}")
        if self.among not in ("ok", "contact"):
            raise ValueError(f"metric {self.key!r}: its summary reads 'ok' or 'contact' trials; got {self.among!r}")


# The metrics by key, in the order of metrics.json. `@METRICS.register(key, meaning=..., summary=...,
# among=..., unknown_when_partial=...)` registers the decorated `f(signals: TrialSignals) -> value`: a
# new metric is this one function, which `metrics_of` puts in every trial's metrics.json (and so in
# replay's), the summary gathers by `summary`, and `wipe run` prints.
METRICS: Registry[Metric] = Registry("metric", lambda key, fn, **fields: Metric(key=key, compute=fn, **fields))


@dataclass(kw_only=True)
class TrialSignals:
    """What every metric reads, computed once a trial from its physics record: the contact flag, the
    true normal force and the tip's clearance at every physics step, the separations, the first contact;
    the three bounce counts and the gap rule's stability, each computed when first read. `true_surface`
    is where the contact is, `controller_surface` the controller's model of it (for the transition's
    Gamma < rho_m); `rules` the bounce counts' thresholds; `settle_s` the press before the wipe; the
    tool's mass, gravity and the tip's radius for the sensor count and the clearance."""

    rec: PhysicsRecord
    true_surface: Surface
    controller_surface: Surface
    rho_m: float | None  # None: not known, for the impact onsets alone (no metric is computed)
    rules: BounceRules
    settle_s: float = 0.0
    tool_mass_kg: float = 0.0
    gravity_mps2: tuple[float, float, float] = (0.0, 0.0, -9.81)
    tip_radius_m: float = 0.0

    def __post_init__(self) -> None:
        rec = self.rec
        self.contact, self.force = contact_force(self.true_surface, rec)
        gap = tip_clearance(self.true_surface, self.controller_surface, rec.tip_pos_m, self.tip_radius_m)
        if rec.surface_offset_m is not None:  # a compliant sheet: the gap to the sheet where it is now
            gap = gap - rec.surface_offset_m
        self.gap = gap
        self.n = self.contact.size
        self.dt = float(rec.time_s[1] - rec.time_s[0]) if self.n > 1 else 0.0
        self.seps = separations(self.contact, gap)
        self.on = np.flatnonzero(self.contact)
        self.first_contact = int(self.on[0]) if self.on.size else None

    @cached_property
    def impact_onsets(self) -> list[int]:
        """The physics steps where the gap rule's impacts begin: what `impacts` counts, and where the
        MCAP and Rerun logs put their impact markers."""
        r = self.rules
        return impact_onsets(self.contact, self.gap, self.dt, r.debounce_s, r.separation_gap_m)

    @cached_property
    def impacts(self) -> int:
        return len(self.impact_onsets)

    @cached_property
    def stable(self) -> bool:
        """The gap rule's stability: one impact, and contact kept to the end (a trailing separation that
        is no loss of contact)."""
        if self.first_contact is None:
            return False
        trailing = [sp for sp in self.seps if sp[0] + sp[1] == self.n]
        r = self.rules
        kept = not trailing or not is_loss_of_contact(*trailing[0][1:], self.dt, r.debounce_s, r.separation_gap_m)
        return bool(self.impacts == 1 and kept)

    @cached_property
    def strict(self) -> tuple[int, bool]:
        return strict_bounces(self.contact) if self.n else (0, False)

    @cached_property
    def sensor(self) -> tuple[int, bool]:
        # the tool axis is the controller's surface normal (it holds the tool along it), as in tip_clearance
        gravity = np.asarray(self.gravity_mps2, dtype=float)
        axial = sensor_axial_force(self.rec, self.controller_surface, self.tool_mass_kg, gravity)
        r = self.rules
        return sensor_bounces(axial, self.first_contact, self.dt, r.sensor_rate_hz, r.sensor_threshold_n)

    @cached_property
    def measured(self) -> tuple[int, bool] | None:
        """(impacts, stable) by the robot's own velocity measurement; None where its noise floor is not
        known (`rules.measured_threshold_mps`)."""
        r = self.rules
        if r.measured_threshold_mps is None or self.n < 2:
            return None
        per_tick = max(1, int(round(r.control_dt_s / self.dt)))

        def outward(pos, vel):  # + away from the true surface
            return normal_velocity(self.true_surface, pos, vel)

        return measured_bounces(
            self.rec.tip_pos_m, outward, self.first_contact, per_tick, self.dt, r.measured_threshold_mps
        )

    @cached_property
    def visible(self) -> tuple[int, bool]:
        r = self.rules
        return visible_bounces(self.contact, self.gap, self.dt, r.visible_frame_s, r.visible_gap_m)

    @cached_property
    def wipe(self) -> np.ndarray | None:
        """The physics steps of the wipe (settle_s after the first contact on), None before a contact."""
        if self.first_contact is None:
            return None
        time_s = self.rec.time_s
        return time_s >= time_s[self.first_contact] + self.settle_s


def metrics_of(signals: TrialSignals) -> dict:
    """Every registered metric (METRICS), in its order, of one trial's signals."""
    return {key: m.compute(signals) for key, m in METRICS.items()}


def _builtin(key: str | None = None, **fields):
    """METRICS.register for this module's own metrics: `builtin`, keyed by the function's name
    unless `key` is given."""

    def register(fn):
        return METRICS.register(key or fn.__name__, builtin=True, **fields)(fn)

    return register


@_builtin(meaning="tip normal velocity (controller's model, m/s) at the first step with Gamma < rho")
def pre_transition_normal_velocity(s: TrialSignals) -> float | None:
    below = np.flatnonzero(s.controller_surface.gamma(s.rec.tip_pos_m) < s.rho_m)
    if not below.size:
        return None
    i = below[0]
    return float(normal_velocity(s.controller_surface, s.rec.tip_pos_m[i], s.rec.tip_vel_mps[i]))


@_builtin(meaning="tip normal velocity (true surface, m/s) at the first step in contact")
def pre_contact_normal_velocity(s: TrialSignals) -> float | None:
    if s.first_contact is None:
        return None
    i0 = s.first_contact
    return float(normal_velocity(s.true_surface, s.rec.tip_pos_m[i0], s.rec.tip_vel_mps[i0]))


@_builtin("impacts", meaning="impacts by the gap rule (the headline count)")
def _impacts(s: TrialSignals) -> int:
    return s.impacts


@_builtin(meaning="one impact by the gap rule and contact kept to the end", unknown_when_partial=True)
def stable(s: TrialSignals) -> bool:
    return s.stable


@_builtin(meaning="contact onsets at physics rate (the strict count)")
def impacts_strict(s: TrialSignals) -> int:
    return s.strict[0]


@_builtin(meaning="one onset and in contact at the last step", unknown_when_partial=True)
def stable_strict(s: TrialSignals) -> bool:
    return s.strict[1]


@_builtin(meaning="runs of the tared wrist sensor's samples at or above its threshold (the sensor count)")
def impacts_sensor(s: TrialSignals) -> int:
    return s.sensor[0]


@_builtin(meaning="one such run, holding at the last sample", unknown_when_partial=True)
def stable_sensor(s: TrialSignals) -> bool:
    return s.sensor[1]


@_builtin(meaning="the first contact and each rebound the robot's 200 Hz velocity shows (the measured count)")
def impacts_measured(s: TrialSignals) -> int | None:
    return None if s.measured is None else s.measured[0]


@_builtin(meaning="touched, with no rebound above the velocity's noise floor after", unknown_when_partial=True)
def stable_measured(s: TrialSignals) -> bool | None:
    return None if s.measured is None else s.measured[1]


@_builtin(meaning="the first contact and each contact after a separation a video sees (the visible count)")
def impacts_visible(s: TrialSignals) -> int:
    return s.visible[0]


@_builtin(meaning="touched, with no separation a video sees after", unknown_when_partial=True)
def stable_visible(s: TrialSignals) -> bool:
    return s.visible[1]


@_builtin(meaning="the largest tool-surface normal force (N)")
def peak_contact_force(s: TrialSignals) -> float:
    return float(np.max(s.force)) if s.first_contact is not None else 0.0


@_builtin(meaning="time of the first contact from the trial's start (s)")
def time_to_contact(s: TrialSignals) -> float | None:
    return None if s.first_contact is None else float(s.rec.time_s[s.first_contact])


@_builtin(meaning="share of physics steps in contact from the first contact on", unknown_when_partial=True)
def contact_fraction_after_impact(s: TrialSignals) -> float:
    return 0.0 if s.first_contact is None else float(np.mean(s.contact[s.first_contact :]))


@_builtin(meaning="mean true normal force over the wipe (N)")
def mean_wipe_force(s: TrialSignals) -> float | None:
    return float(np.mean(s.force[s.wipe])) if s.wipe is not None and np.any(s.wipe) else None


@_builtin(meaning="its standard deviation (N)")
def wipe_force_std(s: TrialSignals) -> float | None:
    return float(np.std(s.force[s.wipe])) if s.wipe is not None and np.any(s.wipe) else None


@_builtin(meaning="contact onsets (= impacts_strict)")
def contact_onsets(s: TrialSignals) -> int:
    return int(contact_runs(s.contact)[0].size)


@_builtin(meaning="the largest separation's clearance (m)")
def max_separation_m(s: TrialSignals) -> float:
    return max((g for _, _, g in s.seps), default=0.0)


@_builtin(meaning="= impacts (the gap rule under its own name)")
def impacts_gap(s: TrialSignals) -> int:
    return s.impacts


@_builtin(meaning="= stable", unknown_when_partial=True)
def stable_gap(s: TrialSignals) -> bool:
    return s.stable
