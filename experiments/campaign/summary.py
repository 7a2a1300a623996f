"""Campaign summaries: summary.json (per set-up statistics) and summary.md (Table I's layout)."""

from __future__ import annotations

import io
import json
from pathlib import Path

import numpy as np

from iiwa_wipe.experiments.campaign.planning import trial_dir, write_plan
from iiwa_wipe.experiments.campaign.spec import CampaignConfig
from iiwa_wipe.sim.config import TrialConfig
from iiwa_wipe.sim.io import write_atomic, write_json
from iiwa_wipe.sim.metrics import METRICS

# The bounce counts (sim/metrics.py): strict, gap (= the headline), sensor, and the paper's own standards
# of observation, measured (the robot's 200 Hz velocity) and visible (its video).
BOUNCE_COUNTS = ("strict", "gap", "sensor", "measured", "visible")
COUNT_ORDER = ("gap", "strict", "sensor", "measured", "visible")  # as the tables print them


def _stats(values: list[float]) -> dict:
    if not values:
        return {"mean": None, "std": None, "min": None, "max": None}
    a = np.asarray(values, dtype=float)
    std = float(a.std(ddof=1)) if a.size > 1 else 0.0
    return {"mean": float(a.mean()), "std": std, "min": float(a.min()), "max": float(a.max())}


def registered_figures(ok: list[dict], contact: list[dict]) -> dict:
    """The figures of the metrics registered with a `summary` (sim/metrics.py METRICS; the built-ins'
    are the block above), over the run's trials that ran (`ok`) or touched (`contact`)."""
    out = {}
    for key, m in METRICS.items():
        if m.summary is None:
            continue
        values = [r.get(key) for r in (ok if m.among == "ok" else contact)]
        if m.summary == "count":
            out[key] = sum(bool(v) for v in values)
        else:
            out[key] = _stats([v for v in values if isinstance(v, int | float)])
    return out


def summarize(records: list[dict], deltas: dict[str, float]) -> dict:
    """Per set-up: n, stable, failed, below_delta, speed statistics (magnitudes, m/s, sample std) and
    the contact figures behind them."""
    out = {}
    by_setup: dict[str, list[dict]] = {}
    for r in records:
        by_setup.setdefault(r.get("setup"), []).append(r)
    for setup, delta in deltas.items():
        rows = by_setup.get(setup, [])
        ok = [r for r in rows if r.get("status") == "ok"]
        contact = [r for r in ok if r.get("pre_contact_normal_velocity") is not None]
        entered = [r for r in ok if r.get("pre_transition_normal_velocity") is not None]
        wipe = [r["mean_wipe_force"] for r in ok if r.get("mean_wipe_force") is not None]
        out[setup] = {
            "n": len(rows),
            "stable": sum(bool(r.get("stable")) for r in ok),
            **{f"stable_{k}": sum(bool(r.get(f"stable_{k}")) for r in ok) for k in BOUNCE_COUNTS},
            **{
                f"impacts_{k}": _stats([r[f"impacts_{k}"] for r in ok if r.get(f"impacts_{k}") is not None])
                for k in BOUNCE_COUNTS
            },
            "failed": len(rows) - len(ok),
            "no_contact": len(ok) - len(contact),
            "below_delta": sum(r["pre_contact_normal_velocity"] < delta for r in contact),
            "delta_mps": delta,
            "pre_contact_speed": _stats([abs(r["pre_contact_normal_velocity"]) for r in contact]),
            "pre_transition_speed": _stats([abs(r["pre_transition_normal_velocity"]) for r in entered]),
            "impacts": _stats([r["impacts"] for r in ok]),
            "peak_contact_force": _stats([r["peak_contact_force"] for r in contact]),
            "time_to_contact": _stats([r["time_to_contact"] for r in contact]),
            "contact_fraction_after_impact": _stats([r["contact_fraction_after_impact"] for r in contact]),
            "max_separation_m": _stats([r["max_separation_m"] for r in contact if "max_separation_m" in r]),
            "mean_wipe_force": _stats(wipe),
            **registered_figures(ok, contact),
            "failures": [{"trial": r.get("trial"), "reason": r.get("reason")} for r in rows if r not in ok],
        }
        drawn = [r["drawn"] for r in rows if r.get("drawn")]
        if drawn:  # a campaign with [draws]: each drawn field's spread over the run's trials
            out[setup]["draws"] = {
                path: _stats([d[path] for d in drawn if isinstance(d.get(path), int | float)]) for path in drawn[0]
            }
    return out


def label_runs(summary: dict, runs: dict) -> None:
    """Each run's entry names its set-up and its sweep point's values."""
    for name, run in runs.items():
        if name in summary:
            summary[name].update(setup=run.setup, point=dict(run.point))


def _pm(stats: dict, digits: int = 3) -> str:
    if stats["mean"] is None:
        return "n/a"
    return f"{stats['mean']:.{digits}f} ± {stats['std']:.{digits}f}"


def stable_counts(r: dict) -> str:
    """A summary entry's five stable counts, gap / strict / sensor / measured / visible."""
    return " / ".join(str(r[f"stable_{k}"]) for k in COUNT_ORDER)


def ran_line(cfg: CampaignConfig, summary: dict) -> str:
    """What ran, from the summary (a file's description says what it was written for)."""
    runs, trials = list(summary), sorted({summary[r]["n"] for r in summary})
    n = len({cfg.trial_config(r, 0, with_draws=False).controller for r in runs if r in cfg.runs()})
    each = f"{trials[0]} trial{'s' * (trials != [1])}" if len(trials) == 1 else f"{trials[0]}-{trials[-1]} trials"
    total = sum(summary[r]["n"] for r in runs)
    return (
        f"Ran: {len(runs)} run{'s' * (len(runs) != 1)} of {n} controller{'s' * (n != 1)}, {each} each, {total} in all."
    )


def summary_markdown(cfg: CampaignConfig, summary: dict) -> str:
    setups = list(summary)
    lines = [f"# {cfg.name}", ""]
    if cfg.description:
        lines += [cfg.description.strip(), ""]
    lines += [ran_line(cfg, summary), ""]
    if cfg.paper:
        header = "| normal velocity (m/s) |"
        rule = "|---|"
        base = {s: summary[s].get("setup", s) for s in setups}
        for s in setups:
            paper = cfg.paper.get(base[s])
            label = (paper.label if paper and paper.label else base[s]) + (s[s.index("@") :] if "@" in s else "")
            header += f" {label}: ours | paper |"
            rule += "---|---|"
        lines += ["Table I layout: mean ± std (sample) of the speed entering each region.", "", header, rule]
        for key, title in (
            ("pre_contact_speed", "Pre-contact velocity"),
            ("pre_transition_speed", "Pre-transition velocity"),
        ):
            row = f"| {title} |"
            for s in setups:
                paper = cfg.paper.get(base[s])
                ref = getattr(paper, key) if paper else None
                row += f" {_pm(summary[s][key])} | {'n/a' if ref is None else f'{ref[0]} ± {ref[1]}'} |"
            lines.append(row)
        lines.append("")
    lines += [
        "Stable trials counted five ways (sim/metrics.py, docs/contact.md): gap, the headline (a separation "
        "counts when it lasts 2 ms and lifts the tip 10 um); strict (every physics-rate contact onset); "
        "sensor (the wrist F/T force at 1 kHz below 3x its noise floor); and the paper's own standards: "
        "measured (the robot's 200 Hz normal velocity showing a rebound above its noise floor) and visible "
        "(a separation a video sees: one pixel for one frame). Faster than δ: touches with v_n < δ.",
        "",
        "| set-up | trials | stable: gap / strict / sensor / measured / visible | failed | no contact | "
        "faster than δ | mean impacts (gap / strict / sensor / measured / visible) | pre-contact speed (m/s) | "
        "max pre-contact speed | peak force (N) | time to contact (s) | wipe force (N) |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for s in setups:
        r = summary[s]
        mx = r["pre_contact_speed"]["max"]
        impacts = " / ".join(
            "n/a" if r[f"impacts_{k}"]["mean"] is None else f"{r[f'impacts_{k}']['mean']:.2f}" for k in COUNT_ORDER
        )
        fastest = "n/a" if mx is None else f"{mx:.4f}"
        lines.append(
            f"| {s} | {r['n']} | {stable_counts(r)} | {r['failed']} | "
            f"{r['no_contact']} | {r['below_delta']} | {impacts} | "
            f"{_pm(r['pre_contact_speed'], 4)} | {fastest} | {_pm(r['peak_contact_force'], 1)} | "
            f"{_pm(r['time_to_contact'], 2)} | {_pm(r['mean_wipe_force'], 1)} |"
        )
    failures = [(s, f) for s in setups for f in summary[s]["failures"]]
    if failures:
        lines += ["", "Failed trials:", ""] + [f"- {s} #{f['trial']}: {f['reason']}" for s, f in failures]
    return "\n".join(lines) + "\n"


RANK_KEYS = (
    ("stable", "stable trials (more first)"),
    ("impacts", "mean impacts"),
    ("pre_contact_speed", "mean pre-contact speed"),
    ("peak_contact_force", "mean peak force"),
    ("time_to_contact", "mean time to contact"),
)


def _rank_key(r: dict) -> tuple:
    def mean(key: str) -> float:
        m = r[key]["mean"]
        return float("inf") if m is None else m

    return (
        -r["stable"] / max(r["n"], 1),
        mean("impacts"),
        mean("pre_contact_speed"),
        mean("peak_contact_force"),
        mean("time_to_contact"),
    )


def controller_label(cfg: TrialConfig) -> str:
    """The controller as the ranking pools it: a baseline designed for the arm (docs/baselines.md: it
    approaches with the modulated DS) is its own entry."""
    b = cfg.baselines
    designed = (cfg.controller == "hysteresis" and b.hysteresis.approach == "modulated") or (
        cfg.controller == "switched" and b.switched.profile == "appendix_a"
    )
    wrist = " + compliant wrist" if cfg.tool.endswith("_wrist") else ""
    return cfg.controller + wrist + (", designed for the arm" if designed else "")


def ranking(cfg: CampaignConfig, records: list[dict], summary: dict) -> dict:
    """Set-ups ranked on stable share, then mean impacts, pre-contact speed, peak force and time to
    contact (lexicographic, the order of RANK_KEYS); and the same per controller with both scenes
    pooled."""
    runs = cfg.runs()
    labels = {s: controller_label(cfg.trial_config(s, 0)) + (s[s.index("@") :] if "@" in s else "") for s in runs}
    pooled_records = [dict(r, setup=labels[r["setup"]]) for r in records if r.get("setup") in labels]
    by_label = {}  # each controller's delta: its first set-up's, as summarize recorded it
    for s, label in labels.items():
        by_label.setdefault(label, summary[s]["delta_mps"])
    pooled = summarize(pooled_records, by_label)
    return {
        "setups": sorted(summary, key=lambda s: _rank_key(summary[s])),
        "controllers": sorted(pooled, key=lambda c: _rank_key(pooled[c])),
        "pooled": pooled,
    }


def ranking_markdown(rank: dict, summary: dict) -> list[str]:
    lines = [
        "## Ranking",
        "",
        "Lexicographic on: " + ", then ".join(t for _, t in RANK_KEYS) + ". Both set-ups pooled:",
        "",
        "| rank | controller | trials | stable: gap / strict / sensor / measured / visible | mean impacts | "
        "pre-contact speed (m/s) | peak force (N) | time to contact (s) | wipe force (N) |",
        "|---|---|---|---|---|---|---|---|---|",
    ]

    def row(i: int, name: str, r: dict) -> str:
        impacts = "n/a" if r["impacts"]["mean"] is None else f"{r['impacts']['mean']:.2f}"
        return (
            f"| {i} | {name} | {r['n']} | {stable_counts(r)} | {impacts} | {_pm(r['pre_contact_speed'], 4)} | "
            f"{_pm(r['peak_contact_force'], 1)} | {_pm(r['time_to_contact'], 2)} | {_pm(r['mean_wipe_force'], 1)} |"
        )

    for i, c in enumerate(rank["controllers"], 1):
        lines.append(row(i, c, rank["pooled"][c]))
    lines += ["", "Per set-up:", "", lines[4].replace("| controller |", "| set-up |"), lines[5]]
    for i, s in enumerate(rank["setups"], 1):
        lines.append(row(i, s, summary[s]))
    return lines + [""]


def compare_figure(rank: dict, summary: dict, records: list[dict], path: Path) -> Path:
    """Per set-up, in rank order: the stable share (bars), and every trial's impacts, pre-contact speed
    and peak force (points, log scale for the last two) with the mean (black tick)."""
    # matplotlib (heavy) only when a figure is drawn
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = rank["setups"]
    fig, axes = plt.subplots(1, 4, figsize=(18, 0.45 * len(names) + 1.5), sharey=True)
    y = np.arange(len(names))
    colors = ["tab:green" if n.startswith("modulated") else "tab:gray" for n in names]
    axes[0].barh(y, [summary[n]["stable"] / max(summary[n]["n"], 1) for n in names], color=colors)
    axes[0].set_title("stable share")
    jitter = np.random.default_rng(0)
    for ax, (key, title, log) in zip(
        axes[1:],
        (
            ("impacts", "impacts per trial", False),
            ("pre_contact_normal_velocity", "pre-contact speed (m/s)", True),
            ("peak_contact_force", "peak force (N)", True),
        ),
        strict=True,
    ):
        for i, n in enumerate(names):
            vals = [
                abs(r[key])
                for r in records
                if r.get("setup") == n and r.get("status") == "ok" and r.get(key) is not None
            ]
            if not vals:
                continue
            ax.scatter(vals, i + jitter.uniform(-0.25, 0.25, len(vals)), s=6, alpha=0.5, color=colors[i], lw=0)
            ax.plot([np.mean(vals)] * 2, [i - 0.35, i + 0.35], color="k", lw=1.5)
        if log:
            ax.set_xscale("log")
        ax.set_title(title)
    for ax in axes:
        ax.grid(alpha=0.3, axis="x")
    axes[0].set_yticks(y, names)
    axes[0].invert_yaxis()
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=100)
    plt.close(fig)
    return write_atomic(path, buf.getvalue())


def collect_records(
    cfg: CampaignConfig, out: Path, trials: int, runs: list[str] | None = None, problems: list[str] | None = None
) -> list[dict]:
    """The finished trials' records of every run (or of `runs`), in run and trial order: those that
    verify, name the run, index, seed and sweep point of the folder they sit in, and are results (an
    infrastructure failure is not one: the trial is still to run). Each record found but not counted
    for a problem is named in `problems`."""
    records = []
    for name in cfg.runs() if runs is None else runs:
        for i in range(trials):
            state = cfg.check_trial(trial_dir(out, name, i), name, i)
            if state.problem is not None and problems is not None:
                problems.append(state.problem)
            if state.final:
                records.append(state.record)
    return records


def write_stopped_summary(cfg: CampaignConfig, out: Path, trials: int, tally: dict[str, list[int]]) -> int:
    """The summary of a stopped campaign, from the counts the parent kept as trials finished (`tally`:
    run -> [finished, stable, failed]), in a time that does not grow with the trials' files (no record is
    read) and stays a few tens of milliseconds at 10^5 runs: each run's `n`, `stable`, `failed`,
    `missing` and `partial: true` (what each run is, campaign.json says); summary.md counts the runs
    with finished trials, one line each. The statistics come with the complete summary, which `--resume`
    writes (it reads every record). Returns the trials finished."""
    enc = json.encoder.encode_basestring_ascii  # the C encoder json.dumps uses for a key, called directly
    untouched = f': {{"n": 0, "stable": 0, "failed": 0, "missing": {trials}, "partial": true}}'
    parts, rows, done = [], [], 0
    for name in cfg.runs():
        counts = tally.get(name)
        if counts is None or not counts[0]:
            parts.append(enc(name) + untouched)
            continue
        finished, stable, failed = counts
        done += finished
        parts.append(f'{enc(name)}: {{"n": {finished}, "stable": {stable}, "failed": {failed}, '
                     f'"missing": {trials - finished}, "partial": true}}')  # fmt: skip
        rows.append(f"| {name} | {finished} | {stable} | {failed} | {trials - finished} |")
    write_atomic(out / "summary.json", ("{" + ", ".join(parts) + "}\n").encode())
    lines = [
        f"# {cfg.name}",
        "",
        f"**Partial**: the campaign was stopped with {done} of its {trials * len(parts)} trials finished; "
        "these are their counts only, the statistics come with the complete summary. Resume it (the same "
        "command with --resume).",
        "",
        f"{len(rows)} of the {len(parts)} runs have finished trials:",
        "",
        "| run | finished | stable | failed | missing |",
        "|---|---|---|---|---|",
        *rows,
    ]
    write_atomic(out / "summary.md", ("\n".join(lines) + "\n").encode())
    return done


def write_summary(
    cfg: CampaignConfig, out: Path, trials: int, partial: bool = False, problems: list[str] | None = None
) -> dict:
    """summary.json, summary.md (and the ranking). A run with fewer finished trials than planned (the
    campaign was stopped, or the machine failed some trials) makes the summary partial: each entry says
    `partial` and how many trials are `missing` (a complete campaign's summary has neither key, so a
    resumed one matches a clean one byte for byte). A record that is not counted (it does not verify,
    or names another trial than its folder's) is named in `problems`."""
    runs = cfg.runs()
    deltas = {s: cfg.trial_config(s, 0).modulation.delta_mps for s in runs}
    if cfg.ranking:  # the ranking and its figure compare every trial
        records = collect_records(cfg, out, trials, problems=problems)
        summary = summarize(records, deltas)
    else:  # run by run: the parent never holds more than one run's records
        summary = {}
        for run, delta in deltas.items():
            summary.update(summarize(collect_records(cfg, out, trials, [run], problems), {run: delta}))
    label_runs(summary, runs)
    partial = partial or any(entry["n"] < trials for entry in summary.values())
    if partial:
        for entry in summary.values():
            entry["partial"] = True
            entry["missing"] = trials - entry["n"]
    write_json(out / "summary.json", summary)
    text = summary_markdown(cfg, summary)
    if partial:
        missing = sum(entry["missing"] for entry in summary.values())
        text = (
            f"**Partial**: {missing} of the campaign's {trials * len(summary)} trials have no result yet (it was "
            "stopped, or the machine failed them); resume it.\n\n" + text
        )
    if cfg.ranking:
        rank = ranking(cfg, records, summary)
        write_json(out / "ranking.json", rank)
        compare_figure(rank, summary, records, out / "compare.png")
        text += "\n" + "\n".join(ranking_markdown(rank, summary)) + "\nFigure: compare.png\n"
    write_atomic(out / "summary.md", text.encode())
    write_plan(cfg, out, trials)
    return summary
