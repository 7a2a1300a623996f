"""`wipe reproduce carloni`: Carloni et al.'s design procedure checked against their worked example,
their Table I recomputed, and the phase planes of Figs. 7 and 9 (docs/baselines.md)."""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np
from tqdm import tqdm

from iiwa_wipe.controllers.baselines.carloni import CarloniDesign, design, kf_interval_q_positive
from iiwa_wipe.experiments.papers.carloni.plant import farthest_start, max_impact_velocity, simulate
from iiwa_wipe.sim.io import write_atomic, write_json

B_C, F_CD = 0.3, 5.0  # Ns/mm, N
TABLE1_KF = {1: 430.0, 5: 80.0, 10: 16.0, 20: 20.0, 50: 8.0, 100: 4.0, 200: 2.0, 500: 0.8}
# The worked example of Section VII as printed: P_f, k_f, the picks, and the numbers it reports.
EXAMPLE = {"kc": 10.0, "kf": 40.0, "a": 2.0, "b": 0.01, "c": 0.06, "x1d": 1.58, "gamma1": 0.61, "gamma2": 1.98}
EXAMPLE_PRINTED = {
    "gamma1_max": 0.71,
    "x1d_min": 0.79,
    "gamma2_min": 1.32,
    "gamma2_max": 2.64,
    "r_max": 0.18,
    "x2star_mmps": 4.4,
}
# b = 0.0068 is the value of b that makes a)-e) give the printed numbers (docs/baselines.md)
B_THAT_FITS = 0.0068
NOISE_SIGMAS = (0.01, 0.5, 1.0, 2.0)
FIG_START_MM = -1.0


def _t_end(kf: float) -> float:
    """Long enough for the slowest force loop of Table I (decay rate k_f b_c / 2) to settle to 2%."""
    return 20.0 + 12.0 / (kf * B_C / 2)


def example_design(b: float = EXAMPLE["b"]) -> CarloniDesign:
    e = EXAMPLE
    return design(
        e["kc"],
        B_C,
        F_CD,
        e["kf"],
        p=(e["a"], b, e["c"]),
        x1d=e["x1d"],
        gamma1=e["gamma1"],
        gamma2=e["gamma2"],
        strict=False,
    )


def worked_example() -> dict:
    """Every printed number of the example against a)-e), (12), r_max and a simulated x_2^*, for the
    printed b = 0.01 and for b = 0.0068."""
    out = {"printed": EXAMPLE_PRINTED, "kf_table1_for_kc10": TABLE1_KF[10]}
    for label, b in (("b_0.01", EXAMPLE["b"]), ("b_0.0068", B_THAT_FITS)):
        d = example_design(b)
        e2_printed = d.kc * min(d.kp / (d.kp + d.kc) * d.x1d_min, d.x1f)  # e) read literally
        interval = kf_interval_q_positive(d.a, d.b, d.c, d.kc, d.bc)
        run = simulate(d, [FIG_START_MM], t_end=15.0, dt=5e-4)
        out[label] = {
            "gamma1_max": d.gamma1_max,
            "x1d_min": d.x1d_min,
            "gamma2_min": d.gamma2_min,
            "gamma2_max_with_x1d": d.gamma2_max,
            "gamma2_max_with_x1d_min": e2_printed,
            "kf_bound_12": d.kf_bound_12,
            "kf_interval_q_positive": list(interval) if interval else None,
            "q_positive_at_kf": d.q_positive,
            "condition_13": d.condition_13,
            "eigen_misalignment_deg": d.eigen_misalignment_deg,
            "r_max": d.r_max,
            "half_r_max": d.r_max / 2,
            "x2star_mmps": max_impact_velocity(d),
            "broken": list(d.broken),
            "fig7_impact_velocity_mmps": float(run.impact_velocity[0]),
            "fig7_onsets": int(run.onsets[0]),
            "fig7_settled": bool(run.settled[0]),
        }
    return out


# Table I as printed (k_c: x_1^d mm, x_2^* mm/s, k_f, farthest x_1^0 for H_cl and for the discontinuous law, mm).
TABLE1_PRINTED = {
    1: (14.5581, 16.1757, 430, -4.526, -0.6),
    5: (4.1208, 9.8115, 80, -4.13, -0.1),
    10: (1.5843, 4.4007, 16, -2.44, -0.08),
    20: (0.4530, 1.3727, 20, -0.83, -0.06),
    50: (0.0736, 0.2360, 8, -0.32, -0.055),
    100: (0.0182, 0.0596, 4, -0.11, -0.051),
    200: (0.0045, 0.0149, 2, -0.05, -0.03),
    500: (0.0007, 0.0024, 0.8, -0.03, -0.02),
}


def _printed(kc: float) -> dict:
    x1d, x2s, _, hcl, disc = TABLE1_PRINTED[kc]
    return {"x1d_mm": x1d, "x2star_mmps": x2s, "hcl_farthest_mm": -hcl, "disc_farthest_mm": -disc}


def table1_designs(kfs: dict[float, float] | None = None) -> list[tuple[float, float, CarloniDesign, str]]:
    """(k_c, k_f, design, picks) of Table I's rows: our picks (x_1^d = 2 x_1min^d, gamma at mid-range,
    the P_f of docs/baselines.md) for every k_c, then (with `kfs` None) the k_c = 10 row with the
    paper's own worked-example picks (x_1^d = 1.58 mm, gamma_1 = 0.61 N, gamma_2 = 1.98 N,
    P_f = (2, 0.01, 0.06)) at k_f = 16 (the table's) and 40 (the example's), so that the comparison
    with the printed -2.44 / -0.08 mm is like for like."""
    designs = [(float(kc), kf, design(float(kc), B_C, F_CD, kf), "ours") for kc, kf in (kfs or TABLE1_KF).items()]
    if kfs is None:
        e = EXAMPLE
        for kf in (TABLE1_KF[10], e["kf"]):
            d = design(
                e["kc"],
                B_C,
                F_CD,
                kf,
                p=(e["a"], e["b"], e["c"]),
                x1d=e["x1d"],
                gamma1=e["gamma1"],
                gamma2=e["gamma2"],
                strict=False,
            )
            designs.append((e["kc"], kf, d, "paper"))
    return designs


def table1_rows(kfs: dict[float, float] | None = None) -> list[dict]:
    """Table I's rows (table1_designs): "farthest" is a distance (mm); `printed` holds the paper's row
    (its x_1^0 < 0 as a distance too)."""
    designs = table1_designs(kfs)
    rows = []
    for kc, kf, d, picks in tqdm(designs, desc="Carloni Table I rows", unit="row", dynamic_ncols=True):
        te = _t_end(kf)
        hcl = farthest_start(d, "hybrid", t_end=te)
        disc = farthest_start(d, "disc", t_end=te)
        rows.append(
            {
                "k_c": float(kc),
                "picks": picks,
                "x1d_mm": d.x1d,
                "x2star_mmps": max_impact_velocity(d),
                "k_f": kf,
                "hcl_farthest_mm": hcl,
                "disc_farthest_mm": disc,
                "farthest_capped_at_mm": 1000.0 if max(hcl, disc) >= 1000.0 else None,
                "a": d.a,
                "b": d.b,
                "c": d.c,
                "gamma1": d.gamma1,
                "gamma2": d.gamma2,
                "x1d_min_mm": d.x1d_min,
                "kf_bound_12": d.kf_bound_12,
                "q_positive": d.q_positive,
                "broken": list(d.broken),
                "printed": _printed(kc) if kc in TABLE1_PRINTED else None,
            }
        )
    return rows


def noise_study(d: CarloniDesign, trials: int = 20, seed: int = 0, t_end: float = 10.0) -> list[dict]:
    """Fig. 9: Gaussian noise on the measured f_c (held for 1 ms, a 1 kHz sensor; and for 10 ms), from
    (x_1, x_2) = (-1 mm, 0), `trials` noise seeds each: bounces and controller switches counted."""
    rows = []
    bar = tqdm(total=2 * len(NOISE_SIGMAS), desc="Carloni Fig. 9 noise", unit="case", dynamic_ncols=True)
    for period in (1e-3, 1e-2):
        for sigma in NOISE_SIGMAS:
            run = simulate(
                d, np.full(trials, FIG_START_MM), sigma=sigma, noise_period=period, seed=seed, t_end=t_end, dt=5e-4
            )
            bar.update()
            bounces = np.maximum(run.onsets - 1, 0)
            rows.append(
                {
                    "sigma_n": sigma,
                    "noise_period_s": period,
                    "trials": trials,
                    "trials_with_bounce": int((bounces > 0).sum()),
                    "bounces_mean": float(bounces.mean()),
                    "bounces_max": int(bounces.max()),
                    "switches_mean": float(run.switches.mean()),
                }
            )
    bar.close()
    return rows


def _phase_axes(ax, d: CarloniDesign, xlim, ylim):
    # scipy only for the figures' Lyapunov level sets
    from scipy.linalg import solve_continuous_lyapunov

    x1 = np.linspace(*xlim, 300)
    x2 = np.linspace(*ylim, 300)
    g1, g2 = np.meshgrid(x1, x2)
    z1 = g1 - d.x1f
    vf = d.a * z1**2 + 2 * d.c * z1 * g2 + d.b * g2**2
    ax.contour(g1, g2, vf, levels=[d.r_max * f for f in (0.25, 0.5, 1.0)], colors="tab:green", linewidths=0.8)
    ax.contour(g1, g2, vf, levels=[d.r_max], colors="tab:green", linewidths=1.8)
    # V_P of the free-motion position loop (14), P_P from A^T P + P A = -I
    a_p = np.array([[0.0, 1.0], [-d.kp, -d.kd]])
    pp = solve_continuous_lyapunov(a_p.T, -np.eye(2))
    w1 = g1 - d.x1d
    vp = pp[0, 0] * w1**2 + 2 * pp[0, 1] * w1 * g2 + pp[1, 1] * g2**2
    ax.contour(g1, g2, vp, levels=5, colors="tab:gray", linewidths=0.5, linestyles="dotted")
    for gamma, name, color in (
        (d.gamma1, r"$\ell_{\gamma_1}$", "tab:blue"),
        (d.gamma2, r"$\ell_{\gamma_2}$", "tab:red"),
    ):
        ax.plot(x1, (gamma - d.kc * x1) / d.bc, color=color, lw=1, label=name)
    ax.axvline(0.0, color="k", lw=0.8)
    ax.plot([d.x1f], [0], "k*", ms=9, label=r"$(x_1^F, 0)$")
    ax.set_xlim(*xlim)
    ax.set_ylim(*ylim)
    ax.set_xlabel(r"$x_1$ (mm)")
    ax.set_ylabel(r"$x_2$ (mm/s)")
    ax.grid(alpha=0.3)


def _save(fig, path: Path) -> Path:
    # matplotlib (heavy) only when a figure is drawn
    import matplotlib.pyplot as plt

    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=100)
    plt.close(fig)
    return write_atomic(path, buf.getvalue())


def figures(d: CarloniDesign, out: Path, seed: int = 0, t_end: float = 10.0) -> list[Path]:
    # matplotlib (heavy) only when a figure is drawn
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    nominal = simulate(d, [FIG_START_MM], t_end=t_end, dt=5e-4, trace_every=2).trace
    xlim = (-1.2, 1.8)
    span = float(np.abs(nominal["x2"]).max())
    ylim = (-1.3 * span, 1.3 * span)
    fig, ax = plt.subplots(figsize=(7, 5))
    _phase_axes(ax, d, xlim, ylim)
    q = nominal["q"]
    ax.plot(nominal["x1"][q == 0], nominal["x2"][q == 0], ".", ms=1.5, color="tab:purple", label="q = 0 (position)")
    ax.plot(nominal["x1"][q == 1], nominal["x2"][q == 1], ".", ms=1.5, color="tab:orange", label="q = 1 (force)")
    ax.set_title("Fig. 7: H_cl from (-1 mm, 0); green: level sets of V_F (bold: r_max)")
    ax.legend(loc="lower left", fontsize=8)
    paths = [_save(fig, out / "carloni_fig7.png")]

    fig, ax = plt.subplots(figsize=(7, 5))
    _phase_axes(ax, d, xlim, (-2.0 * span, 2.0 * span))
    ax.plot(nominal["x1"], nominal["x2"], "k--", lw=1.2, label="no noise")
    for i, sigma in enumerate(NOISE_SIGMAS):
        tr = simulate(d, [FIG_START_MM], sigma=sigma, seed=seed + i, t_end=t_end, dt=5e-4, trace_every=2).trace
        ax.plot(tr["x1"], tr["x2"], lw=0.7, label=f"sigma = {sigma} N")
    ax.set_title("Fig. 9: Gaussian noise on the measured f_c (1 kHz)")
    ax.legend(loc="lower left", fontsize=8)
    paths.append(_save(fig, out / "carloni_fig9.png"))
    return paths


def reproduce_carloni(
    out: Path, seed: int = 0, kfs: dict[float, float] | None = None, noise_trials: int = 20, t_end: float = 10.0
) -> dict:
    """Writes carloni.json (Table I rows, for `kfs` {k_c: k_f}; None: the paper's eight),
    carloni_example.json, carloni_noise.json, carloni_fig7.png and carloni_fig9.png. `t_end`: the
    duration of the noise study and of the figures' runs (s)."""
    example = worked_example()
    rows = table1_rows(kfs)
    d = example_design(B_THAT_FITS)
    noise = noise_study(d, trials=noise_trials, seed=seed, t_end=t_end)
    write_json(out / "carloni.json", rows)
    write_json(out / "carloni_example.json", example)
    write_json(out / "carloni_noise.json", noise)
    figures(d, out, seed, t_end)
    return {"rows": rows, "example": example, "noise": noise}
