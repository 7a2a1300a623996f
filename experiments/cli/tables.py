"""Every table and summary the `wipe` commands print, formatted in one place (the commands compute,
these functions lay out)."""

from __future__ import annotations

import json

from iiwa_wipe.controllers.transition import CONTROLLERS
from iiwa_wipe.sim.metrics import METRICS


def _kind(controller: str) -> str:
    return "DS" if controller in ("modulated", "nominal") else "baseline" if controller in CONTROLLERS else "plug-in"


def _fmt_mps(value: float | None) -> str:
    return "n/a" if value is None else f"{value * 1000:+.1f} mm/s"


# The five standards a trial's stability is judged by, strictest physical count first and the paper's
# own standards last (sim/metrics.py's docstring and docs/contact.md say what each sees).
STANDARDS = (
    ("gap", "gap (the headline)"), ("strict", "strict"), ("sensor", "sensor"),
    ("measured", "measured (the paper's robot data)"), ("visible", "visible (the paper's video)"),
)  # fmt: skip


def verdict_line(m: dict) -> str:
    """One line: by which of the five standards the trial is stable, and by which it is not."""
    if m["time_to_contact"] is None:
        return "verdict: no contact, so no standard applies"
    flags = {key: m["stable" if key == "gap" else f"stable_{key}"] for key, _ in STANDARDS}
    by = [label for key, label in STANDARDS if flags[key]]
    not_by = [label for key, label in STANDARDS if flags[key] is False]
    unknown = [label for key, label in STANDARDS if flags[key] is None]
    parts = [f"stable by {len(by)} of {len(STANDARDS)} standards" + (f": {', '.join(by)}" if by else "")]
    if not_by:
        parts.append(f"not by {', '.join(not_by)}")
    if unknown:
        parts.append(f"unknown by {', '.join(unknown)}")
    return "verdict: " + "; ".join(parts)


def summary_lines(result) -> list[str]:
    m, cfg, info = result.metrics, result.config, result.info
    verdict = "STABLE" if m["stable"] else ("no contact" if m["time_to_contact"] is None else "NOT stable")
    start = ", ".join(f"{v:.3f}" for v in info["start_tip_m"])
    lines = [
        f"{cfg.scene} surface, {cfg.tool} tool, {cfg.controller} {_kind(cfg.controller)}, seed {cfg.seed}",
        f"  {verdict_line(m)}",
        f"  start tip ({start}) m; entered the transition region (rho = {cfg.modulation.rho_m} m) at "
        f"{_fmt_mps(m['pre_transition_normal_velocity'])}",
    ]
    if m["time_to_contact"] is not None:
        lines.append(
            f"  contact at t = {m['time_to_contact']:.3f} s with normal velocity "
            f"{_fmt_mps(m['pre_contact_normal_velocity'])} (delta = {_fmt_mps(cfg.modulation.delta_mps)})"
        )
    lines.append(
        f"  impacts {m['impacts']} by the gap rule (>= {cfg.separation_gap_m * 1e6:g} um for >= "
        f"{cfg.debounce_s * 1000:g} ms; largest separation {m['max_separation_m'] * 1e6:.1f} um) -> {verdict}"
    )
    lines.append(
        f"  strict (every physics-rate onset): {m['impacts_strict']} -> "
        f"{'stable' if m['stable_strict'] else 'not stable'}; sensor (wrist F/T at {cfg.sensor_rate_hz:g} Hz, "
        f"threshold {3 * cfg.sensor_noise_n:g} N): {m['impacts_sensor']} -> "
        f"{'stable' if m['stable_sensor'] else 'not stable'}"
    )
    measured = "unknown" if m["stable_measured"] is None else "stable" if m["stable_measured"] else "not stable"
    lines.append(
        f"  the paper's standards: measured (the robot's {1 / cfg.control_dt_s:g} Hz normal velocity, a rebound "
        f"above its noise floor): {m['impacts_measured']} -> {measured}; visible (a video's "
        f"{cfg.visible_gap_m * 1e6:.0f} um pixel for a {1000 / cfg.visible_frame_rate_hz:.0f} ms frame): "
        f"{m['impacts_visible']} -> {'stable' if m['stable_visible'] else 'not stable'}"
    )
    lines.append(
        f"  peak contact force {m['peak_contact_force']:.1f} N; in contact "
        f"{100 * m['contact_fraction_after_impact']:.1f}% of the time after the first impact"
    )
    for key, metric in METRICS.items():  # a metric registered beyond the built-ins (sim/metrics.py)
        if not metric.builtin and key in m:
            lines.append(f"  {key} = {m[key]} ({metric.meaning})")
    if info.get("force_control_switches") is not None:
        lines.append(f"  switches to force control: {info['force_control_switches']}")
    if info["condition_violations"]:
        head = (
            "  Proposition 1's nu = -delta and omega (eq. 10) do not meet Theorem 2's conditions at this entry "
            "(expected when |v_n0| > e |delta|, see docs/modulation.md): "
            if cfg.modulation.omega_rule == "proposition1"
            else "  paper conditions not met at entry: "
        )
        lines.append(head + "; ".join(info["condition_violations"]))
    return lines


def fig4_lines(summary: dict, paper_lowest_mps: float) -> list[str]:
    """`wipe reproduce fig4`: each set's stable share and contact speeds, the paper's lowest, the normal share."""
    lines = []
    lines.append(f"{'set':16} {'stable':>8} {'min v_n':>9} {'mean v_n':>9} {'max v_n':>9}  (m/s at contact)")
    for name, r in summary.items():
        lines.append(
            f"{name:16} {r['stable']:>4}/{r['n']:<3} {r['min_contact_normal_velocity']:9.3f} "
            f"{r['mean_contact_normal_velocity']:9.3f} {r['max_contact_normal_velocity']:9.3f}"
        )
    lowest = min(r["min_contact_normal_velocity"] for k, r in summary.items() if r["law"] == "inelastic")
    lines.append(f"lowest normal velocity at contact (inelastic sets): {lowest:.3f} m/s; paper: {paper_lowest_mps}")
    for name, r in summary.items():
        lines.append(
            f"{name:16} |v_n|/|v| at contact {r['mean_normal_share_at_contact']:.2f} (nominal DS "
            f"{r['nominal_mean_normal_share_at_contact']:.2f}); more tangential than nominal in "
            f"{r['more_tangential_than_nominal']}/{r['n']}"
        )
    return lines


def carloni_lines(result: dict) -> list[str]:
    """`wipe reproduce carloni`: Table I's rows, the worked example, the noise study."""
    lines = []
    lines.append(f"{'k_c':>6} {'k_f':>6} {'x1d mm':>9} {'x2* mm/s':>9} {'H_cl mm':>9} {'disc mm':>9}")
    for r in result["rows"]:
        lines.append(
            f"{r['k_c']:6g} {r['k_f']:6g} {r['x1d_mm']:9.4f} {r['x2star_mmps']:9.4f} "
            f"{r['hcl_farthest_mm']:9.3f} {r['disc_farthest_mm']:9.3f}"
        )
    lines.append(json.dumps(result["example"], indent=2))
    for r in result["noise"]:
        lines.append(
            f"sigma {r['sigma_n']:5} N, noise held {r['noise_period_s'] * 1000:g} ms: bounces in "
            f"{r['trials_with_bounce']}/{r['trials']} trials, {r['switches_mean']:.1f} switches on average"
        )
    return lines


def martino_lines(r: dict) -> list[str]:
    """`wipe reproduce martino`: Section V's example, the ranges, the two-mass plant."""
    lines = []
    g = r["ranges"]
    lines.append(
        f"k_e = k_emax, rho^_e = 10.06 m: impact {r['impact_velocity_mmps']:.3f} mm/s (mu_sw "
        f"{r['mu_sw_mmps']} mm/s), {r['switches']} switch, final force {r['final_force_N']:.2f} N"
    )
    lines.append(
        f"{g['runs']} runs over the ranges: switches {g['switches_min']}-{g['switches_max']}, impact "
        f"{g['impact_velocity_mmps_min']:.3f}-{g['impact_velocity_mmps_max']:.3f} mm/s, final force "
        f"{g['final_force_N_min']:.2f} to {g['final_force_N_max']:.2f} N"
    )
    if "two_mass" in r:
        t = r["two_mass"]
        lines.append(
            f"two-mass plant: {t['switches']} switches (first at {t['first_switch_s']:.2f} s), impact "
            f"{t['impact_velocity_mmps']:.3f} mm/s, final force {t['final_force_N']:.2f} N"
        )
    return lines


def arm_drop_lines(rows: list[dict]) -> list[str]:
    """`wipe droptest --arm`: a row per tool, surface, model and speed."""
    lines = []
    head = f"{'tool':14} {'surface':8} {'model':9} {'v_in m/s':>9} {'v_out m/s':>10} {'e':>6}"
    lines.append(head + f" {'contact ms':>10} {'peak N':>8}")
    for r in rows:
        contact = "stays" if r["contact_ms"] is None else f"{r['contact_ms']:.2f}"
        lines.append(
            f"{r['tool']:14} {r['surface']:8} {r['model']:9} {r['speed_in_mps']:9.4f} {r['speed_out_mps']:10.4f} "
            f"{r['restitution']:6.3f} {contact:>10} {r['peak_force_n']:8.1f}"
        )
    return lines


def drop_lines(rows: list[dict]) -> list[str]:
    """`wipe droptest`: a row per tool, surface and speed."""
    lines = []
    lines.append(
        f"{'tool':14} {'surface':8} {'v_in m/s':>9} {'v_out m/s':>10} {'e':>6} {'e range':>12} {'target':>7} "
        f"{'peak N':>8} {'contact ms':>10} {'Hertz ms':>9}"
    )
    for r in rows:
        target = "-" if r["target_restitution"] is None else f"{r['target_restitution']:.2f}"
        contact = "stays" if r["contact_ms"] is None else f"{r['contact_ms']:.2f}"
        lines.append(
            f"{r['tool']:14} {r['surface']:8} {r['speed_in_mps']:9.3f} {r['speed_out_mps']:10.4f} "
            f"{r['restitution']:6.3f} {r['restitution_min']:5.2f}-{r['restitution_max']:<6.2f} {target:>7} "
            f"{r['peak_force_n']:8.1f} {contact:>10} {r['hertz_contact_ms']:9.2f}"
        )
    return lines
