"""`wipe report DIR`: PNG plots of a campaign from its per-trial files."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from experiments.configs import ConfigError


def _trials(directory: Path) -> dict[str, list[Path]]:
    root = directory / "trials"
    if not root.is_dir():
        raise ConfigError(f"{directory} holds no campaign (no trials/ folder)")
    setups = {
        p.name: sorted(q for q in p.iterdir() if (q / "metrics.json").is_file())
        for p in sorted(root.iterdir())
        if p.is_dir()
    }
    if not any(setups.values()):
        raise ConfigError(f"{root} holds no finished trials")
    return setups


def _traces(trials: list[Path]):
    """(signals, index of the first contact or None) of every trial that has a readable trial.mcap:
    time, Gamma of the tip, its normal velocity and the normal contact force at every physics step,
    against the true surface (sim.metrics.contact_signals)."""
    from sim.mcap_log import McapDamaged, read_trial_mcap
    from sim.metrics import contact_signals

    for trial in trials:
        path = trial / "trial.mcap"
        if not path.is_file():
            continue
        try:
            log = read_trial_mcap(path, topics={"/physics/samples"})
        except McapDamaged as exc:
            log = exc.trial  # what was read before the damage is still worth plotting
        if log.physics is None or log.config is None:
            continue
        surface = log.config.surface_spec().distance_function()
        contact, gap, vn, force = contact_signals(surface, log.physics)
        first = np.flatnonzero(contact)
        signals = {"time_s": log.physics.time_s, "gamma_m": gap, "vn_mps": vn, "force_n": force}
        yield signals, (int(first[0]) if first.size else None)


def write_report(directory: str | Path) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    directory = Path(directory)
    setups = _trials(directory)
    names = list(setups)
    out = []

    fig, axes = plt.subplots(2, len(names), figsize=(6 * len(names), 8), squeeze=False)
    for col, name in enumerate(names):
        cfg = json.loads((setups[name][0] / "config.json").read_text())
        delta, rho = cfg["modulation"]["delta_mps"], cfg["modulation"]["rho_m"]
        ax_t, ax_g = axes[0, col], axes[1, col]
        for tr, i0 in _traces(setups[name]):
            t0 = tr["time_s"][i0 if i0 is not None else -1]
            keep = slice(None, None, 4)
            ax_t.plot(tr["time_s"][keep] - t0, tr["vn_mps"][keep], lw=0.6, alpha=0.5)
            near = tr["gamma_m"] < 2 * rho
            ax_g.plot(tr["gamma_m"][near][::4], tr["vn_mps"][near][::4], lw=0.6, alpha=0.5)
        for ax in (ax_t, ax_g):
            ax.axhline(delta, color="k", ls="--", lw=1, label=f"δ = {delta} m/s")
            ax.set_ylabel("normal velocity (m/s)")
            ax.grid(alpha=0.3)
        ax_g.axvline(rho, color="r", ls=":", lw=1, label=f"ρ = {rho} m")
        ax_g.axvline(0.0, color="k", lw=0.8)
        ax_t.set_xlim(-1.0, 0.3)
        ax_t.set_ylim(min(-0.6, 1.2 * delta), 0.05)
        ax_t.set_xlabel("time from first contact (s)")
        ax_t.set_title(f"{name}: normal velocity near the impact")
        ax_g.set_xlim(-0.002, 2 * rho)
        ax_g.set_ylim(min(-0.6, 1.2 * delta), 0.05)
        ax_g.set_xlabel("Γ (m): distance to the surface")
        ax_g.legend(loc="lower right")
        ax_t.legend(loc="lower right")
    fig.tight_layout()
    out.append(directory / "normal_velocity.png")
    fig.savefig(out[-1], dpi=110)
    plt.close(fig)

    fig, axes = plt.subplots(1, 2, figsize=(12, 4.5))
    for name in names:
        ms = [json.loads((t / "metrics.json").read_text()) for t in setups[name]]
        ok = [m for m in ms if m.get("status") == "ok" and m.get("pre_contact_normal_velocity") is not None]
        axes[0].hist([abs(m["pre_contact_normal_velocity"]) * 1000 for m in ok], bins=20, alpha=0.6, label=name)
        axes[1].hist(
            [abs(m["pre_transition_normal_velocity"]) for m in ok if m["pre_transition_normal_velocity"] is not None],
            bins=20,
            alpha=0.6,
            label=name,
        )
    axes[0].set_xlabel("pre-contact speed (mm/s)")
    axes[1].set_xlabel("pre-transition speed (m/s)")
    for ax in axes:
        ax.set_ylabel("trials")
        ax.legend()
        ax.grid(alpha=0.3)
    fig.tight_layout()
    out.append(directory / "speeds.png")
    fig.savefig(out[-1], dpi=110)
    plt.close(fig)

    fig, axes = plt.subplots(1, len(names), figsize=(6 * len(names), 4), squeeze=False)
    for col, name in enumerate(names):
        cfg = json.loads((setups[name][0] / "config.json").read_text())
        ax = axes[0, col]
        for tr, i0 in _traces(setups[name]):
            if i0 is not None:
                ax.plot(tr["time_s"][i0::8] - tr["time_s"][i0], tr["force_n"][i0::8], lw=0.5, alpha=0.5)
        target = cfg["contact"]["force_target_n"]
        if target is not None:
            ax.axhline(target, color="k", ls="--", lw=1, label=f"target {target} N")
            ax.legend(loc="upper right")
        ax.axvline(cfg["contact"]["settle_s"], color="g", ls=":", lw=1)
        ax.set_xlabel("time from first contact (s)")
        ax.set_ylabel("normal contact force (N)")
        ax.set_title(f"{name}: press, then wipe")
        ax.grid(alpha=0.3)
    fig.tight_layout()
    out.append(directory / "wipe_force.png")
    fig.savefig(out[-1], dpi=110)
    plt.close(fig)
    return out
