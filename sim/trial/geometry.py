"""The trial's surfaces: the true one, the controller's model (registration errors, the tangent plane),
their frame; the metrics and impact onsets measured against them; the transition depth rho."""

from __future__ import annotations

import math

import numpy as np

from iiwa_wipe.controllers.surfaces import rigid_transformed, tangent_plane_at
from iiwa_wipe.rotations import axis_angle_matrix
from iiwa_wipe.scenes.tools import get_tool
from iiwa_wipe.sim.bounces import bounce_rules
from iiwa_wipe.sim.config import TrialConfig
from iiwa_wipe.sim.metrics import TrialSignals, metrics_of
from iiwa_wipe.sim.physics_record import PhysicsRecord


def _surface_frame(surface, aim: np.ndarray, rot: np.ndarray) -> np.ndarray:
    """Columns [t1, t2, n] at the aim point: the spec's frame with n replaced by the true normal."""
    n = surface.gradient(aim)
    n = n / np.linalg.norm(n)
    t1 = rot[:, 0] - (rot[:, 0] @ n) * n
    t1 /= np.linalg.norm(t1)
    return np.column_stack([t1, np.cross(n, t1), n])


def registration(cfg: TrialConfig, true_surface, aim: np.ndarray, frame: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The registration error as a rigid motion T(p) = aim + R (p - aim) + s that takes the controller's
    model onto the true surface: R tilts by `surface_tilt_deg` about the tangent axis at
    `surface_tilt_axis_deg` from t1 (through the aim point, right-handed), s shifts by
    `surface_shift_t1_m` and `surface_shift_t2_m` along t1 and t2. Returns (R, s); identity and zero
    without a tilt or shift. (The offset along the normal, eta = `surface_error_m`, is applied to the
    model's Gamma apart: `trial_surfaces`.)"""
    tilt, axis_deg = math.radians(cfg.surface_tilt_deg), math.radians(cfg.surface_tilt_axis_deg)
    u = math.cos(axis_deg) * frame[:, 0] + math.sin(axis_deg) * frame[:, 1]
    rot = axis_angle_matrix(u, tilt)
    return rot, frame[:, :2] @ np.array([cfg.surface_shift_t1_m, cfg.surface_shift_t2_m])


def _registered(cfg: TrialConfig) -> bool:
    return bool(cfg.surface_tilt_deg or cfg.surface_shift_t1_m or cfg.surface_shift_t2_m)


def trial_surfaces(cfg: TrialConfig):
    """(true surface, controller's surface model): the model is the true one or its tangent plane at
    the aim point, moved by the inverse of the registration error (a tilt and a lateral shift,
    `registration`) and `surface_error_m` away from the robot (the true surface lies that far closer)."""
    spec = cfg.surface_spec()
    true_surface = spec.distance_function()
    aim = np.asarray(spec.position_m, dtype=float)
    model = tangent_plane_at(true_surface, aim) if cfg.controller_surface == "tangent_plane" else true_surface
    if _registered(cfg):
        rot, shift = registration(cfg, true_surface, aim, _surface_frame(true_surface, aim, spec.rotation))
        model = rigid_transformed(model, rot.T, aim - rot.T @ (aim + shift))  # T^-1: the model from the truth
    return true_surface, model.offset(-cfg.surface_error_m)


def trial_signals(
    cfg: TrialConfig, physics: PhysicsRecord, rho_m: float | None = None, surfaces=None, rules=None
) -> TrialSignals:
    """What every metric reads, from the trial's config and physics record (sim/metrics.py TrialSignals).
    `rho_m`: the transition region's depth in force (None: not known; enough for the impact onsets);
    `surfaces`, the trial's (true, controller's) surfaces, and `rules`, its bounce rules, where the
    caller has them (the loop, from its Trial; None: made from the config without the arm, so without
    the measured count's threshold: enough for the impact onsets; build.py `trial_metrics` makes them whole)."""
    true_surface, controller_surface = surfaces or trial_surfaces(cfg)
    tool = get_tool(cfg.tool)
    return TrialSignals(
        rec=physics,
        true_surface=true_surface,
        controller_surface=controller_surface,
        rho_m=rho_m,
        rules=bounce_rules(cfg) if rules is None else rules,
        settle_s=cfg.contact.settle_s,
        tool_mass_kg=tool.mass_kg * cfg.faults.tool_mass_scale,  # the robot's load data
        tip_radius_m=tool.tip_radius_m,
    )


def trial_metrics_of(cfg: TrialConfig, signals: TrialSignals) -> dict:
    """The trial's metrics record: every registered metric of its signals, and what the trial was."""
    metrics = metrics_of(signals)
    metrics.update(controller=cfg.controller, scene=cfg.scene, tool=cfg.tool, seed=cfg.seed)
    return metrics


def trial_impact_onsets(cfg: TrialConfig, physics: PhysicsRecord, surfaces=None) -> list[int]:
    """The physics steps where the headline (gap-rule) impacts begin, from the signals that the metrics
    count them from: for the impact markers of a replay's Rerun log."""
    return trial_signals(cfg, physics, None, surfaces).impact_onsets


def result_impact_onsets(result) -> list[int]:
    """A trial result's impact onsets: those its metrics counted, or for a result made elsewhere
    (without them), derived from its config and physics record."""
    if result.impact_onsets is not None:
        return result.impact_onsets
    return trial_impact_onsets(result.config, result.physics, result.surfaces)
