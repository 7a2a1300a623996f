"""`wipe reproduce fig4`: the paper's 2-D study (Sec. V.A, Fig. 4) with sim/planar.py."""

from __future__ import annotations

import multiprocessing as mp
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from sim.io import write_atomic, write_json
from sim.planar import PlanarTrial, fig4_sets, simulate, start_states

PAPER_LOWEST_MPS = -0.47
DRAWN = 30  # trajectories drawn per panel


def _chunk(args: tuple[int, int, int, int, float]) -> list[tuple[int, PlanarTrial]]:
    set_index, start, stop, n, seed = args
    pset = fig4_sets()[set_index]
    x0, v0 = start_states(pset.surface, pset.params.rho_m, n, seed)
    return [(i, simulate(pset, x0[i], v0[i], keep_path=i < DRAWN)) for i in range(start, stop)]


def run_fig4(trials: int = 200, seed: int = 0, workers: int = 1) -> dict[str, list[PlanarTrial]]:
    sets = fig4_sets()
    step = max(1, trials // max(1, workers * 2))
    jobs = [(k, a, min(a + step, trials), trials, seed) for k in range(len(sets)) for a in range(0, trials, step)]
    if workers > 1:
        with ProcessPoolExecutor(max_workers=workers, mp_context=mp.get_context("spawn")) as pool:
            parts = list(pool.map(_chunk, jobs))
    else:
        parts = [_chunk(j) for j in jobs]
    out: dict[str, list[PlanarTrial]] = {s.name: [None] * trials for s in sets}
    for (k, *_), part in zip(jobs, parts, strict=True):
        for i, trial in part:
            out[sets[k].name][i] = trial
    return out


def summarize_fig4(results: dict[str, list[PlanarTrial]]) -> dict:
    out = {}
    for pset in fig4_sets():
        trials = results[pset.name]
        vn = [t.contact_normal_velocity for t in trials if t.contact]
        ratio = [abs(t.contact_normal_velocity) / t.contact_speed for t in trials if t.contact and t.contact_speed]
        out[pset.name] = {
            "n": len(trials),
            "stable": sum(t.stable for t in trials),
            "min_contact_normal_velocity": min(vn) if vn else None,
            "mean_contact_normal_velocity": float(np.mean(vn)) if vn else None,
            "max_contact_normal_velocity": max(vn) if vn else None,
            "contacts": len(vn),
            "mean_normal_share_of_speed_at_contact": float(np.mean(ratio)) if ratio else None,
            "law": pset.params.law,
            "delta_mps": pset.params.delta_mps,
            "nu_mps": pset.params.nu if pset.params.law == "inelastic" else None,
            "omega_hz": pset.params.omega_hz,
            "rho_m": pset.params.rho_m,
            "sigma_m": pset.params.sigma_m,
            "k_hz": pset.k_hz,
            "entries_breaking_5": sum(any(v.startswith("(5)") for v in t.violations) for t in trials),
            "entries_breaking_9": sum(any(v.startswith("(9)") for v in t.violations) for t in trials),
        }
    return out


def plot_fig4(results: dict[str, list[PlanarTrial]], path: Path) -> Path:
    import io

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    sets = fig4_sets()
    fig, axes = plt.subplots(2, len(sets), figsize=(4.2 * len(sets), 8.2), gridspec_kw={"height_ratios": [3, 1.4]})
    for col, pset in enumerate(sets):
        ax, bx = axes[0, col], axes[1, col]
        s, rho = pset.surface, pset.params.rho_m
        xs = np.linspace(-3.2, 3.2, 300)
        gx, gy = np.meshgrid(xs, xs)
        grid = np.stack([gx, gy], axis=-1)
        gamma = s.gamma(grid)
        ax.contourf(gx, gy, gamma, levels=[-10, 0], colors=["0.75"])
        ax.contour(gx, gy, gamma, levels=[0], colors="k", linewidths=1.5)
        ax.contour(gx, gy, gamma, levels=[rho], colors="tab:blue", linestyles="--", linewidths=1)
        for t in results[pset.name][:DRAWN]:
            if t.path.size:
                ax.plot(t.path[:, 0], t.path[:, 1], lw=0.7, alpha=0.8)
        ax.plot(*pset.target_m, "k*", ms=9)
        ax.set_aspect("equal")
        ax.set_xlim(-3.2, 3.2)
        ax.set_ylim(-3.2, 3.2)
        ax.set_title(f"{pset.name} ({pset.params.law})")
        vn = [t.contact_normal_velocity for t in results[pset.name] if t.contact]
        bx.plot(range(len(vn)), vn, ".", ms=3)
        bx.axhline(pset.params.delta_mps, color="k", ls="--", lw=1, label=f"δ = {pset.params.delta_mps}")
        bx.axhline(0, color="0.5", lw=0.8)
        bx.set_ylim(-0.6, 0.05)
        bx.set_xlabel("trial")
        bx.set_ylabel("normal velocity at contact (m/s)")
        bx.legend(loc="lower right", fontsize=8)
    fig.suptitle("Fig. 4 reproduced: trajectories (first 30), surface (black), transition boundary Γ = ρ (blue dashed)")
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=100)
    plt.close(fig)
    return write_atomic(path, buf.getvalue())


def reproduce_fig4(out: Path, trials: int = 200, seed: int = 0, workers: int = 1) -> dict:
    results = run_fig4(trials, seed, workers)
    summary = summarize_fig4(results)
    write_json(out / "fig4.json", summary)
    plot_fig4(results, out / "fig4.png")
    return summary
