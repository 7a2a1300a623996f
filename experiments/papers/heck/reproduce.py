"""`wipe reproduce heck`: Heck et al.'s Theorem 1 numbers and Figs. 3, 4 and 6 (docs/baselines.md)."""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np

from iiwa_wipe.controllers.baselines.heck import (
    bt_min,
    heck_rigid_example,
    lambda_closed_form,
    lambda_numeric,
    visible_eigenvector,
)
from iiwa_wipe.experiments.papers.heck.plant import HeckPlant, simulate
from iiwa_wipe.sim.io import write_atomic, write_json

M_T, K_T, B_F = 0.05, 5e4, 5.0


def heck_numbers() -> dict:
    out = {}
    for b_f in (5.0, 9000.0):
        g = heck_rigid_example(b_f)
        key = f"lambda_bf{int(b_f)}"
        out[key] = lambda_closed_form(g)
        out[key + "_numeric"] = lambda_numeric(g)
        out[key.replace("lambda", "visible_eigenvector")] = visible_eigenvector(g)
    out["bt_min"] = bt_min(k_t=K_T, b_f=B_F)
    return out


def _figure(series: dict, title: str, path: Path) -> Path:
    # matplotlib (heavy) only when a figure is drawn
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(3, 1, figsize=(7, 7.5), sharex=True)
    t, c = series["t"], series["contact"].astype(bool)
    axes[0].plot(t, series["x"] * 1000, label="x (arm)")
    if not np.allclose(series["x_tip"], series["x"]):
        axes[0].plot(t, series["x_tip"] * 1000, label="x_t (tip)")
    axes[0].plot(t, series["x_d"] * 1000, "k--", lw=0.8, label="x_d")
    axes[0].set_ylabel("position (mm)")
    axes[1].plot(t, series["F_e"], label="F_e")
    axes[1].plot(t, series["F_d"], "k--", lw=0.8, label="F_d")
    axes[1].set_ylabel("contact force (N)")
    axes[2].plot(t, series["F_c"])
    axes[2].set_ylabel("control force (N)")
    axes[2].set_xlabel("time (s)")
    for ax in axes:
        edges = np.flatnonzero(np.diff(np.concatenate([[0], c.astype(int), [0]])))
        for a, b in zip(edges[0::2], edges[1::2], strict=True):
            ax.axvspan(t[a], t[min(b, t.size - 1)], color="tab:orange", alpha=0.15, lw=0)
        ax.grid(alpha=0.3)
    axes[0].legend(loc="lower right")
    axes[1].legend(loc="upper right")
    fig.suptitle(title + " (contact shaded)")
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=100)
    plt.close(fig)
    return write_atomic(path, buf.getvalue())


def reproduce_heck(out: Path, dt: float = 2e-6) -> dict:
    numbers = heck_numbers()
    cases = {
        "fig3": (HeckPlant(b_f=5.0), "Fig. 3: rigid manipulator, b_f = 5 Ns/m"),
        "fig4": (HeckPlant(b_f=9000.0), "Fig. 4: rigid manipulator, b_f = 9000 Ns/m"),
        "fig6": (
            HeckPlant(b_f=B_F, m_t=M_T, k_t=K_T, b_t=1.01 * numbers["bt_min"]),
            f"Fig. 6: compliant wrist, b_t = {1.01 * numbers['bt_min']:.1f} Ns/m (1% above the bound)",
        ),
    }
    for name, (plant, title) in cases.items():
        series = simulate(plant, dt=dt)
        numbers[f"{name}_contact_onsets"] = int(series["onsets"])
        numbers[f"{name}_peak_contact_force_n"] = float(series["F_e"].max())
        numbers[f"{name}_peak_control_force_n"] = float(np.abs(series["F_c"]).max())
        _figure(series, title, out / f"heck_{name}.png")
    write_json(out / "heck.json", numbers)
    return numbers
