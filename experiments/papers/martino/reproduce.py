"""`wipe reproduce martino`: Martino and Broucke's Section V example, the guarantees of Theorem 4.1 over
the whole ranges of k_e and rho^_e, and the state-space figure like Fig. 8 (docs/baselines.md)."""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np
from tqdm import tqdm

from iiwa_wipe.controllers.baselines.martino import (
    SIMPLICES,
    VERTICES,
    MartinoParams,
    ReachController,
    algorithm_4_1,
    lemma_4_2,
    q1_corrected,
    vertex_checks,
)
from iiwa_wipe.experiments.papers.martino.plant import simulate
from iiwa_wipe.sim.io import write_atomic, write_json

K_E_NOMINAL, RHO_HAT_NOMINAL = 1e6, 10.06
K_BAR_MAX_PRINTED = 9.901e5


def nominal(model: str = "reduced", t_end: float = 120.0, trace_every: int = 0):
    return simulate([K_E_NOMINAL], [RHO_HAT_NOMINAL], model=model, t_end=t_end, trace_every=trace_every)


def ranges(n_ke: int = 10, n_rho: int = 5, t_end: float = 150.0) -> dict:
    """The reduced model over a grid of k_e in [k_emin, k_emax] (log-spaced) and rho^_e in its range."""
    p = MartinoParams()
    ke = np.geomspace(p.k_e_min, p.k_e_max, n_ke)
    rho = np.linspace(p.rho_hat_min, p.rho_hat_max, n_rho)
    g_ke, g_rho = (a.ravel() for a in np.meshgrid(ke, rho, indexing="ij"))
    run = simulate(g_ke, g_rho, t_end=t_end)
    v = run.impact_velocity * 1000
    return {
        "k_e": ke.tolist(),
        "rho_hat_e": rho.tolist(),
        "runs": int(g_ke.size),
        "switches_min": int(run.switches.min()),
        "switches_max": int(run.switches.max()),
        "impact_velocity_mmps_min": float(np.nanmin(v)),
        "impact_velocity_mmps_max": float(np.nanmax(v)),
        "all_touched": bool(np.isfinite(v).all()),
        "all_one_switch": bool((run.switches == 1).all()),
        "all_impact_below_mu_sw": bool(np.nanmax(v) <= p.mu_sw * 1000),
        "final_force_N_min": float(run.final_force.min()),
        "final_force_N_max": float(run.final_force.max()),
        "grid": [
            {"k_e": float(a), "rho_hat_e": float(b), "switches": int(s), "impact_velocity_mmps": float(w)}
            for a, b, s, w in zip(g_ke, g_rho, run.switches, v, strict=True)
        ],
    }


def design_checks() -> dict:
    p = MartinoParams()
    corrected = q1_corrected(p)
    return {
        "algorithm_4_1": algorithm_4_1(p),
        "k_bar_max": p.k_bar(p.k_e_max),
        "k_bar_max_printed": K_BAR_MAX_PRINTED,
        "lemma_4_2_printed_q1": [lemma_4_2(p, ke) for ke in (p.k_e_min, p.k_e_max)],
        "lemma_4_2_corrected_q1": [lemma_4_2(p, ke, corrected) for ke in (p.k_e_min, p.k_e_max)],
        "vertex_values": vertex_checks(p),
    }


def _figure(trace: dict, path: Path, p: MartinoParams) -> Path:
    # matplotlib (heavy) only when a figure is drawn
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ctl = ReachController(p)
    fig, axes = plt.subplots(1, 2, figsize=(12, 5))
    for ax, (xlim, ylim, n) in zip(
        axes, (((-0.2, 11.3), (-0.37, 0.37), 26), ((9.75, 10.05), (-0.001, 0.0075), 22)), strict=True
    ):
        for idx, (verts, region) in SIMPLICES.items():
            tri = VERTICES[list(verts) + [verts[0]]]
            ax.plot(tri[:, 0], tri[:, 1], color="0.6", lw=0.7)
            cx, cy = VERTICES[list(verts)].mean(axis=0)
            if xlim[0] < cx < xlim[1] and ylim[0] < cy < ylim[1]:
                ax.text(cx, cy, f"S{idx} (P{region})", fontsize=7, ha="center", color="0.4")
        gx, gy = np.meshgrid(np.linspace(*xlim, n), np.linspace(*ylim, n))
        pts = np.column_stack([gx.ravel(), gy.ravel()])
        acc = ctl.u_rcp(pts) / p.m1
        # normalise the arrows per axis so both components show
        dx, dy = pts[:, 1] / (xlim[1] - xlim[0]), acc / (ylim[1] - ylim[0])
        norm = np.hypot(dx, dy) + 1e-12
        ax.quiver(pts[:, 0], pts[:, 1], dx / norm, dy / norm, angles="uv", color="tab:blue", alpha=0.4, width=0.002)
        f = trace["force"].astype(bool)
        ax.plot(trace["x1"][~f], trace["v1"][~f], ".", ms=1.5, color="tab:purple", label="reach control")
        ax.plot(trace["x1"][f], trace["v1"][f], ".", ms=1.5, color="tab:orange", label="force control (6e)")
        rho_e = RHO_HAT_NOMINAL - p.r_s
        ax.axvline(rho_e, color="k", ls="--", lw=0.8, label=r"$\rho_e$")
        ax.axvspan(p.rho_hat_min - p.r_s, p.rho_hat_max - p.r_s, color="tab:green", alpha=0.12, lw=0)
        ax.axhline(p.mu_sw, color="tab:red", lw=0.8, ls=":", label=r"$\mu_{sw}$")
        ax.set_xlim(*xlim)
        ax.set_ylim(*ylim)
        ax.set_xlabel(r"$\xi_1$ (m)")
        ax.set_ylabel(r"$\xi_2$ (m/s)")
        ax.grid(alpha=0.3)
    axes[0].set_title("Fig. 8(a): u_rcp vector field, trajectory from rest")
    axes[1].set_title("Fig. 8(b): P^3 in detail (green: range of rho_e)")
    axes[1].legend(loc="upper left", fontsize=8)
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=100)
    plt.close(fig)
    return write_atomic(path, buf.getvalue())


def reproduce_martino(out: Path, *, two_mass: bool = True, n_ke: int = 10, n_rho: int = 5) -> dict:
    """Writes martino.json and martino_fig8.png. `two_mass` also runs the nominal case on the full
    two-mass plant (about 80 s)."""
    p = MartinoParams()
    bar = tqdm(total=3 + two_mass, desc="Martino: nominal, ranges, checks, two-mass", unit="stage", dynamic_ncols=True)
    run = nominal(trace_every=20)
    bar.update()
    result = {
        "model": "reduced (6a)-(6c), k_e = k_emax, rho^_e = 10.06 m, from rest at xi = (0, 0)",
        "impact_velocity_mmps": float(run.impact_velocity[0] * 1000),
        "switches": int(run.switches[0]),
        "final_force_N": float(run.final_force[0]),
        "contact_time_s": float(run.t_contact[0]),
        "mu_sw_mmps": p.mu_sw * 1000,
        "ranges": ranges(n_ke, n_rho),
    }
    bar.update()
    result["design"] = design_checks()
    bar.update()
    if two_mass:
        full = nominal("two_mass", t_end=100.0)
        bar.update()
        result["two_mass"] = {
            "impact_velocity_mmps": float(full.impact_velocity[0] * 1000),
            "impact_xi2_mmps": float(full.impact_xi2[0] * 1000),
            "switches": int(full.switches[0]),
            "first_switch_s": float(full.t_first_switch[0]),
            "contact_time_s": float(full.t_contact[0]),
            "final_force_N": float(full.final_force[0]),
        }
    bar.close()
    write_json(out / "martino.json", result)
    _figure(run.trace, out / "martino_fig8.png", p)
    return result
