"""`wipe reproduce fig4`: the paper's 2-D study (Sec. V.A, Fig. 4) with experiments/papers/salehian/planar.py."""

from __future__ import annotations

import dataclasses
import io
import itertools
import multiprocessing as mp
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np
from tqdm import tqdm

from iiwa_wipe.experiments.papers.salehian.planar import PlanarTrial, fig4_sets, simulate, start_states
from iiwa_wipe.sim.io import write_atomic, write_json

PAPER_LOWEST_MPS = -0.47
DRAWN = 30  # trajectories drawn per panel


def _chunk(args: tuple[int, int, int, int, float]) -> list[tuple[int, tuple[PlanarTrial, PlanarTrial]]]:
    """Trials start..stop of one set: (modulated, nominal DS from the same start)."""
    set_index, start, stop, n, seed = args
    pset = fig4_sets()[set_index]
    x0, v0 = start_states(pset.surface, pset.params.rho_m, n, seed)
    return [
        (
            i,
            (
                simulate(pset, x0[i], v0[i], keep_path=i < DRAWN),
                simulate(pset, x0[i], v0[i], keep_path=i < DRAWN, modulated=False),
            ),
        )
        for i in range(start, stop)
    ]


def _mapped(fn, jobs: list, workers: int, what: str) -> list:
    """fn over jobs, in order, on `workers` processes, with a progress bar (on stderr)."""
    bar = tqdm(total=len(jobs), desc=what, unit="job", dynamic_ncols=True)
    try:
        if workers > 1:
            with ProcessPoolExecutor(max_workers=workers, mp_context=mp.get_context("spawn")) as pool:
                parts = []
                for part in pool.map(fn, jobs):
                    parts.append(part)
                    bar.update()
                return parts
        parts = []
        for job in jobs:
            parts.append(fn(job))
            bar.update()
        return parts
    finally:
        bar.close()


def run_fig4(trials: int = 200, seed: int = 0, workers: int = 1) -> dict[str, list[tuple[PlanarTrial, PlanarTrial]]]:
    sets = fig4_sets()
    step = max(1, trials // max(1, workers * 2))
    jobs = [(k, a, min(a + step, trials), trials, seed) for k in range(len(sets)) for a in range(0, trials, step)]
    parts = _mapped(_chunk, jobs, workers, "Fig. 4 trials")
    out: dict[str, list] = {s.name: [None] * trials for s in sets}
    for (k, *_), part in zip(jobs, parts, strict=True):
        for i, trial in part:
            out[sets[k].name][i] = trial
    return out


def _mean(values: list[float | None]) -> float | None:
    values = [v for v in values if v is not None]
    return float(np.mean(values)) if values else None


def summarize_fig4(results: dict[str, list[tuple[PlanarTrial, PlanarTrial]]]) -> dict:
    """Per set: the issue's keys, plus how the modulation turns the motion along the surface: the
    normal share |v_n|/|v| of the velocity at contact, against the nominal DS's from the same starts."""
    out = {}
    for pset in fig4_sets():
        trials = [m for m, _ in results[pset.name]]
        nominal = [n for _, n in results[pset.name]]
        vn = [t.contact_normal_velocity for t in trials if t.contact]
        nominal_vn = [t.contact_normal_velocity for t in nominal if t.contact]
        both = [(m, n) for m, n in results[pset.name] if m.contact and n.contact]
        out[pset.name] = {
            "n": len(trials),
            "stable": sum(t.stable for t in trials),
            "min_contact_normal_velocity": min(vn) if vn else None,
            "mean_contact_normal_velocity": float(np.mean(vn)) if vn else None,
            "max_contact_normal_velocity": max(vn) if vn else None,
            "contacts": len(vn),
            "mean_normal_share_at_entry": _mean([t.entry_normal_share for t in trials]),
            "mean_normal_share_at_contact": _mean([t.contact_normal_share for t in trials]),
            "nominal_mean_normal_share_at_contact": _mean([t.contact_normal_share for t in nominal]),
            "more_tangential_than_nominal": sum(m.contact_normal_share < n.contact_normal_share for m, n in both),
            "nominal_min_contact_normal_velocity": min(nominal_vn) if nominal_vn else None,
            "nominal_stable": sum(t.stable for t in nominal),
            "law": pset.params.law,
            "delta_mps": pset.params.delta_mps,
            "nu_mps": pset.params.nu if pset.params.law == "inelastic" else None,
            "omega_per_s": pset.params.omega_per_s,
            "rho_m": pset.params.rho_m,
            "sigma_m": pset.params.sigma_m,
            "k_hz": pset.k_hz,
            "entries_breaking_5": sum(any(v.startswith("(5)") for v in t.violations) for t in trials),
            "entries_breaking_9": sum(any(v.startswith("(9)") for v in t.violations) for t in trials),
        }
    return out


def plot_fig4(results: dict[str, list[tuple[PlanarTrial, PlanarTrial]]], path: Path) -> Path:

    # matplotlib (heavy) only when a figure is drawn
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
        for m, n in results[pset.name][:DRAWN]:
            if n.path.size:
                ax.plot(n.path[:, 0], n.path[:, 1], color="0.6", ls=":", lw=0.6)
            if m.path.size:
                ax.plot(m.path[:, 0], m.path[:, 1], lw=0.8, alpha=0.9)
        ax.plot(*pset.target_m, "k*", ms=9)
        ax.set_aspect("equal")
        ax.set_xlim(-3.2, 3.2)
        ax.set_ylim(-3.2, 3.2)
        ax.set_title(f"{pset.name} ({pset.params.law})")
        vn = [m.contact_normal_velocity for m, _ in results[pset.name] if m.contact]
        bx.plot(range(len(vn)), vn, ".", ms=3)
        bx.axhline(pset.params.delta_mps, color="k", ls="--", lw=1, label=f"δ = {pset.params.delta_mps}")
        bx.axhline(0, color="0.5", lw=0.8)
        bx.set_ylim(-0.6, 0.05)
        bx.set_xlabel("trial")
        bx.set_ylabel("normal velocity at contact (m/s)")
        bx.legend(loc="lower right", fontsize=8)
    fig.suptitle(
        "Fig. 4 reproduced: modulated trajectories (colour, first 30) and the nominal DS from the same starts "
        "(grey dotted); surface (black), transition boundary Γ = ρ (blue dashed), target x* (star)"
    )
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


SWEEP = {"rho_m": (0.25, 0.5, 1.0), "sigma_m": (0.05, 0.2), "omega_per_s": (2.0, 10.0, 50.0)}


def _sweep_chunk(args: tuple[float, float, float, int, int]) -> dict:
    rho, sigma, omega, n, seed = args
    base = fig4_sets()[1]  # the ellipse, Theorem 2
    params = dataclasses.replace(base.params, rho_m=rho, sigma_m=sigma, omega_per_s=omega)
    pset = dataclasses.replace(base, params=params)
    x0, v0 = start_states(pset.surface, rho, n, seed)
    trials = [simulate(pset, x0[i], v0[i], keep_path=False) for i in range(n)]
    vn = [t.contact_normal_velocity for t in trials if t.contact]
    return {
        "rho_m": rho,
        "sigma_m": sigma,
        "omega_per_s": omega,
        "n": n,
        "stable": sum(t.stable for t in trials),
        "no_contact": n - len(vn),
        "below_delta": sum(v < params.delta_mps - 1e-3 for v in vn),
        "min_contact_normal_velocity": min(vn) if vn else None,
        "entries_breaking_5": sum(any(v.startswith("(5)") for v in t.violations) for t in trials),
        "entries_breaking_9": sum(any(v.startswith("(9)") for v in t.violations) for t in trials),
    }


def sensitivity(trials: int = 30, seed: int = 0, workers: int = 1) -> list[dict]:
    """Theorem 2 on the ellipse over a grid of rho, sigma, omega (delta, nu as in Fig. 4)."""
    jobs = [(r, s, w, trials, seed) for r, s, w in itertools.product(*SWEEP.values())]
    return _mapped(_sweep_chunk, jobs, workers, "Fig. 4 sensitivity grid")


def sensitivity_markdown(rows: list[dict]) -> str:
    lines = [
        "| ρ (m) | σ (m) | ω (1/s) | stable | no contact | faster than δ | lowest v_n at contact | "
        "entries breaking (5) | entries breaking (9) |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        low = "n/a" if r["min_contact_normal_velocity"] is None else f"{r['min_contact_normal_velocity']:.3f}"
        lines.append(
            f"| {r['rho_m']} | {r['sigma_m']} | {r['omega_per_s']} | {r['stable']}/{r['n']} | {r['no_contact']} | "
            f"{r['below_delta']} | {low} | {r['entries_breaking_5']} | {r['entries_breaking_9']} |"
        )
    return "\n".join(lines) + "\n"
