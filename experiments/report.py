"""`wipe report DIR`: PNG plots of a campaign from its per-trial files."""

from __future__ import annotations

import io
import json
import sys
from pathlib import Path

import numpy as np
from tqdm import tqdm

from iiwa_wipe.experiments.campaign import Run, trial_dir
from iiwa_wipe.experiments.campaign.spec import planned_config
from iiwa_wipe.experiments.configs import ConfigError
from iiwa_wipe.experiments.records import read_record
from iiwa_wipe.experiments.trial_folder import check_trial_folder
from iiwa_wipe.sim.config import TrialConfig
from iiwa_wipe.sim.io import check_real_dir, check_regular, read_regular, slug, write_atomic
from iiwa_wipe.sim.metrics import contact_signals
from iiwa_wipe.sim.record.mcap_read import McapDamaged, read_trial_mcap
from iiwa_wipe.sim.trial.build import contact_pair


def _save(fig, path: Path) -> None:
    """A figure as a PNG, written atomically."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    write_atomic(path, buf.getvalue())


def _trials(directory: Path) -> dict[str, list[Path]]:
    """The finished trials' folders of each run, by the run's name: from campaign.json's plan where it
    is there (a run's folder is its name as a slug), else from the folders."""
    root = directory / "trials"
    if not check_real_dir(root):
        raise ConfigError(f"{directory} holds no campaign (no trials/ folder)")
    check_regular(directory / "campaign.json")  # a link there is refused, not taken for a missing plan
    try:
        plan = json.loads(read_regular(directory / "campaign.json"))
        runs, n = list(plan["runs"]), int(plan["trials"])
    except (FileNotFoundError, ValueError, KeyError, TypeError):
        runs = None

    def finished(folder: Path) -> bool:  # no link followed: UnsafePath names one
        return check_trial_folder(folder) and check_regular(folder / "metrics.json")

    if runs is not None:
        setups = {r: [trial_dir(directory, r, i) for i in range(n)] for r in runs if isinstance(r, str)}
        setups = {r: [t for t in trials if finished(t)] for r, trials in setups.items()}
    else:
        setups = {
            p.name: sorted(q for q in p.iterdir() if finished(q)) for p in sorted(root.iterdir()) if check_real_dir(p)
        }
    if not any(setups.values()):
        raise ConfigError(f"{root} holds no finished trials")
    return {name: trials for name, trials in setups.items() if trials}


def _traces(trials: list[Path], warnings: list[str] | None = None, tick=None):
    """(signals, index of the first contact or None) of every trial that has a readable trial.mcap:
    time, Gamma of the tip, its normal velocity and the normal contact force at every physics step,
    against the true surface (sim.metrics.contact_signals). A damaged file is drawn up to its damage,
    and named in `warnings`."""
    for trial in trials:
        if tick is not None:
            tick()
        path = trial / "trial.mcap"
        if not check_regular(path):
            continue
        try:
            log = read_trial_mcap(path, topics={"/physics/samples"})
        except McapDamaged as exc:
            log = exc.trial  # what was read before the damage is still worth plotting
            if warnings is not None:
                warnings.append(f"{exc} (drawn up to the damage)")
        if log.physics is None or log.config is None:
            continue
        surface = log.config.surface_spec().distance_function()
        contact, gap, vn, force = contact_signals(surface, log.physics)
        first = np.flatnonzero(contact)
        signals = {"time_s": log.physics.time_s, "gamma_m": gap, "vn_mps": vn, "force_n": force}
        yield signals, (int(first[0]) if first.size else None)


def write_report(
    directory: str | Path, warnings: list[str] | None = None, out: Path | None = None, progress: bool = False
) -> list[Path]:
    """The campaign's figures (and sweeps.md for a sweep campaign), into `out` (default: the campaign's
    directory); `warnings` collects what was drawn from damaged files; `progress`: a bar on stderr over
    the trials read.

    Long because normal_velocity.png and wipe_force.png are drawn in one pass over the trials' MCAP files (each
    read once, with the progress bar), then speeds.png; the figures' blocks share the set-ups and their
    axes."""
    # matplotlib (heavy) only when a figure is drawn
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    directory = Path(directory)
    dest = directory if out is None else Path(out)
    setups = _trials(directory)
    families = sweep_families(directory)
    if families:  # a sweep campaign: a figure per family, not a panel per run
        figures = sweep_figures(directory, families, dest)
        text = "# The sweeps: stable trials (gap rule), strict in brackets\n\n" + sweeps_markdown(families)
        write_atomic(dest / "sweeps.md", text.encode())
        return [*figures, dest / "sweeps.md"]
    names = list(setups)
    if not names:
        raise ConfigError(f"{directory} holds no campaign trials (no trials/<set-up>/<index>/ folders)")
    if not any(check_regular(t / "trial.mcap") for trials in setups.values() for t in trials):
        raise ConfigError(
            f"{directory}: no trial has a trial.mcap, so there are no traces to plot (the campaign ran with "
            "--no-mcap, or its file says sinks = []); rerun it with --mcap, or --resume it into a new "
            "directory with --mcap"
        )
    out = []

    bar = tqdm(total=sum(map(len, setups.values())), desc="report", unit="trial", file=sys.stderr, disable=not progress)

    # normal_velocity.png and wipe_force.png are drawn in one pass: each trial's MCAP is read once
    fig, axes = plt.subplots(2, len(names), figsize=(6 * len(names), 8), squeeze=False)
    fig_f, axes_f = plt.subplots(1, len(names), figsize=(6 * len(names), 4), squeeze=False)
    for col, name in enumerate(names):
        cfg = json.loads(read_regular(setups[name][0] / "config.json"))
        delta, rho = cfg["modulation"]["delta_mps"], cfg["modulation"]["rho_m"]
        ax_t, ax_g, ax_f = axes[0, col], axes[1, col], axes_f[0, col]
        for tr, i0 in _traces(setups[name], warnings, bar.update):
            t0 = tr["time_s"][i0 if i0 is not None else -1]
            keep = slice(None, None, 4)
            ax_t.plot(tr["time_s"][keep] - t0, tr["vn_mps"][keep], lw=0.6, alpha=0.5)
            near = tr["gamma_m"] < 2 * rho
            ax_g.plot(tr["gamma_m"][near][::4], tr["vn_mps"][near][::4], lw=0.6, alpha=0.5)
            if i0 is not None:
                first = not ax_f.lines  # one legend entry for the trials' lines
                ax_f.plot(
                    tr["time_s"][i0::8] - tr["time_s"][i0],
                    tr["force_n"][i0::8],
                    lw=0.5,
                    alpha=0.5,
                    label="trials (measured)" if first else None,
                )
        target = cfg["contact"]["force_target_n"]
        if target is not None:
            ax_f.axhline(target, color="k", ls="--", lw=1, label=f"target {target} N")
        ax_f.axvline(cfg["contact"]["settle_s"], color="g", ls=":", lw=1, label="wiping starts")
        ax_f.legend(loc="upper right")
        ax_f.set_xlabel("time from first contact (s)")
        ax_f.set_ylabel("normal contact force (N)")
        ax_f.set_title(f"{name}: press, then wipe")
        ax_f.grid(alpha=0.3)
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
    bar.close()
    out.append(dest / "normal_velocity.png")
    _save(fig, out[-1])
    plt.close(fig)

    fig, axes = plt.subplots(1, 2, figsize=(12, 4.5))
    for name in names:
        ms = [m for m in (read_record(t) for t in setups[name]) if m is not None]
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
    from matplotlib.ticker import MaxNLocator

    for ax in axes:
        ax.set_ylabel("trials")
        ax.yaxis.set_major_locator(MaxNLocator(integer=True))  # whole trials
        ax.legend()
        ax.grid(alpha=0.3)
    fig.tight_layout()
    out.append(dest / "speeds.png")
    _save(fig, out[-1])
    plt.close(fig)

    fig_f.tight_layout()
    out.append(dest / "wipe_force.png")
    _save(fig_f, out[-1])
    plt.close(fig_f)
    return out


def sweep_families(directory: Path) -> list[dict]:
    """A sweep campaign's families, from its campaign.json and summary.json: for each sweep table, the
    swept path (the first with more than one value), the fixed ones, and per set-up the values with each
    point's summary entry (points not in the summary are left out). A table with several multi-valued
    paths is drawn along the first, at the first value of each other."""
    campaign, summary = directory / "campaign.json", directory / "summary.json"
    if not (check_regular(campaign) and check_regular(summary)):
        return []
    cfg = planned_config(json.loads(read_regular(campaign))["config"], campaign)
    entries = json.loads(read_regular(summary))
    families = []
    for table in cfg.sweep_tables():
        swept = next((p for p, v in table.items() if len(v) > 1), next(iter(table)))
        fixed = {p: v[0] for p, v in table.items() if p != swept and len(v) == 1}
        lines, nominals = {}, {}
        for setup in cfg.setups:
            nominals[setup] = nominal_at(cfg.trial_config(setup, 0), swept)
            rows = []
            for value in table[swept]:
                point = tuple((p, value if p == swept else table[p][0]) for p in table)
                name = Run(setup, point).name
                if name in entries:
                    rows.append((value, entries[name]))
            if rows:
                lines[setup] = rows
        families.append({"path": swept, "fixed": fixed, "lines": lines, "nominal": nominals})
    return families


SURVIVE = 0.95  # the stable share a controller must keep at a fault size to count as surviving it


def nominal_at(cfg, path: str):
    """A set-up's own value at a field path, with no sweep applied: where the field is unset and the
    contact model fills it (contact.timeconst_s, contact.friction), the material pair's value; None
    where it stays unset (a filter that is off)."""
    value = cfg.model_dump()
    for key in path.split("."):
        value = value[key]
    if value is None and path.startswith("contact."):
        value = getattr(contact_pair(cfg), path.split(".", 1)[1], None)
        value = value[0] if isinstance(value, tuple) else value  # friction: the sliding coefficient
    return value


def survived_range(path: str, rows: list[tuple], nominal=None) -> tuple | None:
    """The values, outward from the nominal one, at which the stable share stays at or above SURVIVE
    without a break: (lowest, highest). Numeric sweeps only; the nominal is the set-up's own value
    (`nominal_at`; the default config's where None is given), or the swept value nearest to it where it
    is not one of them (POM's friction 0.3 in a sweep of 0.1, 0.2, 0.4, 0.8), or, where it is unset (a
    filter that is off), the sweep's first, mildest, value. None: the controller does not even survive
    the nominal point."""
    values = [v for v, _ in rows]
    if not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values):
        return None
    ok = {v: e["n"] > 0 and e["stable"] / e["n"] >= SURVIVE for v, e in rows}
    if nominal is None:
        nominal = nominal_at(TrialConfig(), path)
    if isinstance(nominal, (int, float)) and not isinstance(nominal, bool):
        start = min(values, key=lambda v: (abs(v - nominal), v))
    else:
        start = values[0]
    if not ok.get(start):
        return None
    order = sorted(values)
    i = order.index(start)
    lo = hi = i
    while lo > 0 and ok[order[lo - 1]]:
        lo -= 1
    while hi < len(order) - 1 and ok[order[hi + 1]]:
        hi += 1
    return order[lo], order[hi]


def sweeps_markdown(families: list[dict]) -> str:
    """A table per sweep family (`sweep_families`): each set-up's stable share at every value (gap rule
    / strict), and the range it survives (SURVIVE of its trials stable)."""
    lines = []
    for family in families:
        values = sorted({v for rows in family["lines"].values() for v, _ in rows}, key=lambda v: (str(type(v)), v))
        fixed = ", ".join(f"{p} = {v}" for p, v in family["fixed"].items())
        lines += [f"### {family['path']}" + (f" ({fixed})" if fixed else ""), ""]
        lines.append("| set-up | " + " | ".join(str(v) for v in values) + f" | stable ≥ {SURVIVE:.0%} over |")
        lines.append("|---" * (len(values) + 2) + "|")
        for setup, rows in family["lines"].items():
            cells = {v: f"{e['stable']}/{e['n']} ({e.get('stable_strict', 0)})" for v, e in rows}
            span = survived_range(family["path"], rows, family.get("nominal", {}).get(setup))
            numeric = all(isinstance(v, (int, float)) and not isinstance(v, bool) for v, _ in rows)
            if not numeric:
                where = "n/a (not a size)"
            elif span is None:
                where = "none"
            else:
                where = f"{span[0]}" if span[0] == span[1] else f"{span[0]} to {span[1]}"
            lines.append(f"| {setup} | " + " | ".join(cells.get(v, "") for v in values) + f" | {where} |")
        lines.append("")
    return "\n".join(lines)


def _mean_mm(stats: dict | None) -> float:
    """A speed statistic's mean in mm/s (NaN where no trial touched)."""
    return float("nan") if not stats or stats.get("mean") is None else 1e3 * stats["mean"]


def sweep_figures(directory: Path, families: list[dict], dest: Path | None = None) -> list[Path]:
    """One figure per sweep family: the stable share (gap rule, solid; strict, dotted), the pre-contact
    speed and the mean wipe force (a controller can be stable by not pressing) against the swept value,
    a line per set-up; the value axis is logarithmic where the values span two decades or more."""
    # matplotlib (heavy) only when a figure is drawn
    import matplotlib.pyplot as plt

    out = []
    for i, family in enumerate(families, start=1):
        fig, (ax_s, ax_v, ax_f) = plt.subplots(1, 3, figsize=(16, 4.5))
        log_x = False
        for setup, rows in family["lines"].items():
            x = [v for v, _ in rows]
            numeric = all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in x)
            xs = x if numeric else list(range(len(x)))
            log_x = numeric and min(x) > 0 and max(x) >= 100 * min(x)
            share = [e["stable"] / e["n"] if e["n"] else float("nan") for _, e in rows]
            strict = [e.get("stable_strict", 0) / e["n"] if e["n"] else float("nan") for _, e in rows]
            speed = [_mean_mm(e.get("pre_contact_speed")) for _, e in rows]
            force = [(e.get("mean_wipe_force") or {}).get("mean", float("nan")) for _, e in rows]
            (line,) = ax_s.plot(xs, share, "o-", label=setup)
            ax_s.plot(xs, strict, ":", color=line.get_color())
            ax_v.plot(xs, speed, "o-", color=line.get_color(), label=setup)
            ax_f.plot(xs, [float("nan") if f is None else f for f in force], "o-", color=line.get_color())
            if not numeric:
                for ax in (ax_s, ax_v, ax_f):
                    ax.set_xticks(xs, [str(v) for v in x])
        fixed = ", ".join(f"{p} = {v}" for p, v in family["fixed"].items())
        ax_s.set_title(f"stable share (gap rule; dotted: strict){'; ' + fixed if fixed else ''}", fontsize=9)
        ax_s.set_ylim(-0.03, 1.03)
        ax_s.axhline(0.95, color="k", lw=0.6, ls="--")
        ax_v.set_yscale("log")
        ax_v.set_title("mean pre-contact speed (mm/s)", fontsize=9)
        ax_f.set_title("mean wipe force (N)", fontsize=9)
        for ax in (ax_s, ax_v, ax_f):
            ax.set_xlabel(family["path"])
            ax.grid(alpha=0.3)
            if log_x:
                ax.set_xscale("log")
        ax_s.legend(fontsize=7)
        fig.tight_layout()
        out.append((dest or directory) / f"sweep_{i:02d}_{slug(family['path'].replace('.', '_'))}.png")
        _save(fig, out[-1])
        plt.close(fig)
    return out
