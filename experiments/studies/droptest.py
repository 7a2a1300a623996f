"""`wipe droptest`: every tool on every surface at a list of impact speeds, as JSON rows and a plot of
e against speed (sim/droptest/tool.py does one drop); with `--arm`, the servoed arm carries the tool, once
per compliance model (sim/droptest/arm.py)."""

from __future__ import annotations

import io
from pathlib import Path

from iiwa_wipe.scenes.surfaces import SURFACES, SurfaceSpec
from iiwa_wipe.scenes.tools import TOOLS
from iiwa_wipe.sim.droptest.tool import drop_test
from iiwa_wipe.sim.io import write_atomic

# The row keys first; then the range over onset phases, the pair's target and Hertz's figures.
ROW_KEYS = ("tool", "surface", "gravity", "speed_in_mps", "speed_out_mps", "restitution", "peak_force_n", "contact_ms")


def drop_rows(speeds: list[float], gravity: bool, progress=None) -> list[dict]:
    rows = []
    for tool in TOOLS.values():
        for kind, entry in SURFACES.items():
            for speed in speeds:
                spec = SurfaceSpec(kind=kind, position_m=entry.aim_m)
                r = drop_test(tool, spec, speed_mps=speed, gravity=gravity).row()
                rows.append({k: r[k] for k in ROW_KEYS} | {k: v for k, v in r.items() if k not in ROW_KEYS})
                if progress is not None:
                    progress()
    return rows


def drop_plot(rows: list[dict], path: Path) -> Path:
    """e against impact speed (log axis), one line per tool and surface, the onset-phase range shaded,
    each rigid pair's target dashed with its +-0.1 band."""
    # matplotlib (heavy) only when a figure is drawn
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8, 5))
    pairs = sorted({(r["tool"], r["surface"], r["gravity"]) for r in rows})
    for i, (tool, surface, gravity) in enumerate(pairs):
        pts = sorted(
            (r for r in rows if (r["tool"], r["surface"], r["gravity"]) == (tool, surface, gravity)),
            key=lambda r: r["speed_in_mps"],
        )
        v = [r["speed_in_mps"] for r in pts]
        color = f"C{i % 10}"
        label = f"{tool} on {surface}" + (" (gravity)" if gravity else "")
        ax.plot(v, [r["restitution"] for r in pts], "o-", color=color, label=label)
        ax.fill_between(
            v, [r["restitution_min"] for r in pts], [r["restitution_max"] for r in pts], color=color, alpha=0.15, lw=0
        )
        target = pts[0]["target_restitution"]
        if target is not None:
            ax.axhline(target, color=color, ls="--", lw=0.8)
            ax.axhspan(target - 0.1, target + 0.1, color=color, alpha=0.04)
    ax.set_xscale("log")
    ax.set_xlabel("impact speed (m/s)")
    ax.set_ylabel("coefficient of restitution e")
    ax.set_title("Drop test: e against impact speed (shaded: range over onset phases; dashed: target ± 0.1)")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=7, ncol=2)
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    plt.close(fig)
    return write_atomic(path, buf.getvalue())


def arm_rows(speeds: list[float], progress=None) -> list[dict]:
    """The arm's drops: every tool on every surface, every compliance model, every speed."""
    # the drop tests load MuJoCo: only for the arm's rows
    from iiwa_wipe.sim.droptest.arm import MODELS, arm_drop, drop_config

    rows = []
    for tool in TOOLS:
        for kind in SURFACES:
            for model in MODELS:
                for speed in speeds:
                    rows.append(arm_drop(drop_config(tool, kind, model, speed), speed, model).row())
                    if progress is not None:
                        progress()
    return rows


def arm_plot(rows: list[dict], path: Path) -> Path:
    """The tool's effective restitution on the arm against the impact speed: a panel per tool and
    surface, a line per compliance model."""
    # matplotlib (heavy) only when a figure is drawn
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    pairs = sorted({(r["tool"], r["surface"]) for r in rows})
    cols = 4
    fig, axes = plt.subplots((len(pairs) + cols - 1) // cols, cols, figsize=(4 * cols, 3.2 * ((len(pairs) + 3) // 4)),
                             squeeze=False, sharey=True)  # fmt: skip
    for ax, (tool, surface) in zip(axes.flat, pairs, strict=False):
        for i, model in enumerate(dict.fromkeys(r["model"] for r in rows)):
            pts = sorted((r for r in rows if (r["tool"], r["surface"], r["model"]) == (tool, surface, model)),
                         key=lambda r: r["speed_cmd_mps"])  # fmt: skip
            ax.plot([r["speed_in_mps"] for r in pts], [r["restitution"] for r in pts], "o-", color=f"C{i}", label=model)
        ax.set_xscale("log")
        ax.set_title(f"{tool} on {surface}", fontsize=9)
        ax.set_xlabel("impact speed (m/s)")
        ax.grid(alpha=0.3, which="both")
    for ax in axes.flat[len(pairs) :]:
        ax.axis("off")
    axes[0, 0].set_ylabel("effective restitution on the arm")
    axes[0, 0].legend(fontsize=7)
    fig.suptitle("The servoed arm's drop: the tool's rebound against the impact speed, per compliance model")
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    plt.close(fig)
    return write_atomic(path, buf.getvalue())
