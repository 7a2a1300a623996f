"""`wipe reproduce ...`: the papers' own results (experiments/papers/) and the studies built on Table I
(sensitivity, the cell).

Lazy imports: see experiments/cli/app.py; a command imports what it runs when it runs."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated

import typer

from iiwa_wipe.experiments.cli.app import (
    app,
)
from iiwa_wipe.experiments.cli.campaign import CampaignOptions, _run_campaign
from iiwa_wipe.experiments.cli.tables import carloni_lines, fig4_lines, martino_lines
from iiwa_wipe.experiments.configs import MAX_TRIALS

reproduce_app = typer.Typer(help="Reproduce the papers' own results.", no_args_is_help=True)
app.add_typer(reproduce_app, name="reproduce")


def _report(out: Path, stem: str, data, text: str) -> None:
    """A study's results: OUT/STEM.json and OUT/STEM.md written (atomically), the table printed."""
    from iiwa_wipe.sim.io import write_atomic, write_json  # the writers where a study writes

    out.mkdir(parents=True, exist_ok=True)
    write_json(out / f"{stem}.json", data)
    write_atomic(out / f"{stem}.md", text.encode())
    typer.echo(text)
    typer.echo(f"wrote {out / (stem + '.json')} and {stem}.md")


@reproduce_app.command("fig4")
def reproduce_fig4_cmd(
    out: Annotated[Path, typer.Option(help="Output directory for fig4.json and fig4.png.")],
    trials: Annotated[int, typer.Option(min=1, help="Trials per set.")] = 200,
    seed: Annotated[int, typer.Option(min=0, help="Seed of the start states.")] = 0,
    workers: Annotated[int | None, typer.Option(min=1, help="Worker processes. \\[default: all cores]")] = None,
    sweep: Annotated[
        int,
        typer.Option(
            min=0, help="Also sweep rho, sigma, omega with this many trials each (sweep.json, sweep.md); 0: no sweep."
        ),
    ] = 0,
) -> None:
    """Salehian & Billard's 2-D study (Fig. 4): circle, ellipse and oval, 200 trials each, plus the
    elastic modulation on the ellipse."""
    from iiwa_wipe.experiments.campaign import default_workers
    from iiwa_wipe.experiments.papers.salehian.fig4 import (
        PAPER_LOWEST_MPS,
        reproduce_fig4,
        sensitivity,
        sensitivity_markdown,
    )
    from iiwa_wipe.sim.io import write_atomic, write_json

    n_workers = workers or default_workers()
    summary = reproduce_fig4(out, trials, seed, n_workers)
    if sweep:
        rows = sensitivity(sweep, seed, n_workers)
        write_json(out / "sweep.json", rows)
        write_atomic(out / "sweep.md", sensitivity_markdown(rows).encode())
        typer.echo(sensitivity_markdown(rows))
    for line in fig4_lines(summary, PAPER_LOWEST_MPS):
        typer.echo(line)
    typer.echo(f"wrote {out / 'fig4.json'} and {out / 'fig4.png'}")


@reproduce_app.command("heck")
def reproduce_heck_cmd(
    out: Annotated[Path, typer.Option(help="Output directory for heck.json and the figures.")],
) -> None:
    """Heck et al.: Theorem 1's Lambda (closed form and integrated), the wrist bound b_t, Figs. 3, 4, 6."""
    from iiwa_wipe.experiments.papers.heck.reproduce import reproduce_heck

    numbers = reproduce_heck(out)
    typer.echo(json.dumps(numbers, indent=2))
    typer.echo(f"wrote {out / 'heck.json'} and heck_fig3.png, heck_fig4.png, heck_fig6.png")


@reproduce_app.command("carloni")
def reproduce_carloni_cmd(
    out: Annotated[Path, typer.Option(help="Output directory for carloni.json and the figures.")],
    seed: Annotated[int, typer.Option(min=0, help="Seed of the measurement noise (Fig. 9).")] = 0,
) -> None:
    """Carloni et al.: the design procedure against the worked example, Table I, Figs. 7 and 9."""
    from iiwa_wipe.experiments.papers.carloni.reproduce import reproduce_carloni

    result = reproduce_carloni(out, seed)
    for line in carloni_lines(result):
        typer.echo(line)
    typer.echo(
        f"wrote {out / 'carloni.json'}, carloni_example.json, carloni_noise.json, carloni_fig7.png, carloni_fig9.png"
    )


@reproduce_app.command("arm-design")
def reproduce_arm_design_cmd(
    out: Annotated[Path, typer.Option(help="Output directory for arm_design.json and arm_design.md.")],
) -> None:
    """The baselines designed for this arm: the iiwa's normal axis measured at the start pose, Carloni's
    Section V with its x_2^* and basin, Heck's b_f from Theorem 1 (docs/baselines.md)."""
    from iiwa_wipe.experiments.studies.arm_design import markdown, write_arm_design

    typer.echo(markdown(write_arm_design(out)))
    typer.echo(f"wrote {out / 'arm_design.json'} and {out / 'arm_design.md'}")


@reproduce_app.command("martino")
def reproduce_martino_cmd(
    out: Annotated[Path, typer.Option(help="Output directory for martino.json and martino_fig8.png.")],
    two_mass: Annotated[bool, typer.Option(help="Also run the full two-mass plant (about 80 s).")] = True,
) -> None:
    """Martino and Broucke: Section V's example, Theorem 4.1 over the k_e and rho^_e ranges, Fig. 8."""
    from iiwa_wipe.experiments.papers.martino.reproduce import reproduce_martino

    r = reproduce_martino(out, two_mass=two_mass)
    for line in martino_lines(r):
        typer.echo(line)
    typer.echo(f"wrote {out / 'martino.json'} and {out / 'martino_fig8.png'}")


@reproduce_app.command("sensitivity")
def reproduce_sensitivity_cmd(
    out: Annotated[Path, typer.Option(help="Output directory: the campaign, sensitivity.json and sensitivity.png.")],
    trials: Annotated[
        int | None, typer.Option(min=1, max=MAX_TRIALS, help="Trials per set-up and point. \\[default: 60, the file's]")
    ] = None,
    workers: Annotated[int | None, typer.Option(min=1, help="Worker processes. \\[default: all cores]")] = None,
    resume: Annotated[bool, typer.Option(help="Keep the finished trials in OUT and run only the rest.")] = False,
) -> None:
    """How Table I depends on the contact: restitution 0.2-0.8 x time constant x0.5/x1/x2, both set-ups,
    the modulated DS, the nominal DS and reach (experiments/campaigns/sensitivity.toml)."""
    from iiwa_wipe.experiments.campaign import load_campaign
    from iiwa_wipe.experiments.studies.sensitivity import (
        CAMPAIGN,
        sensitivity_figure,
        sensitivity_markdown,
        sensitivity_rows,
    )
    from iiwa_wipe.sim.io import write_atomic, write_json

    cfg = load_campaign(CAMPAIGN)
    summary = _run_campaign(cfg, out, CampaignOptions(workers=workers, trials=trials, resume=resume, sinks=()))
    rows = sensitivity_rows(cfg, summary)
    write_json(out / "sensitivity.json", rows)
    sensitivity_figure(rows, out / "sensitivity.png")
    text = sensitivity_markdown(rows)
    write_atomic(out / "sensitivity.md", text.encode())
    typer.echo(text)
    typer.echo(f"wrote {out / 'sensitivity.json'}, sensitivity.md and sensitivity.png")


@reproduce_app.command("cell")
def reproduce_cell_cmd(
    out: Annotated[Path, typer.Option(help="Output directory: a campaign folder each, cell.json, cell.md, cell.png.")],
    trials: Annotated[
        int | None, typer.Option(min=1, max=MAX_TRIALS, help="Trials per set-up and row. \\[default: 60, the files']")
    ] = None,
    workers: Annotated[int | None, typer.Option(min=1, help="Worker processes. \\[default: all cores]")] = None,
    resume: Annotated[bool, typer.Option(help="Keep the finished trials in OUT and run only the rest.")] = False,
) -> None:
    """Table I beside the paper's, one modelling choice at a time up to the real cell (docs/cell.md): the
    integrator, the DS's state, the dissipation, the servo, eta_bar covering the tracking error, the
    cell's faults, the whole cell (experiments/studies/cell.py)."""
    from iiwa_wipe.experiments.campaign import load_campaign
    from iiwa_wipe.experiments.studies.cell import (
        CELL,
        CELL_FAULTS,
        COMPARE,
        cell_figure,
        cell_markdown,
        cell_rows,
        etabar_campaign,
        tip_leads,
        tracking_eta_bar,
    )
    from iiwa_wipe.sim.io import write_atomic, write_json

    folders = {"compare": out / "compare", "cell_faults": out / "cell_faults", "cell": out / "cell"}
    compare = load_campaign(COMPARE)
    _run_campaign(compare, folders["compare"], CampaignOptions(workers=workers, trials=trials, resume=resume, sinks=()))
    n = trials or compare.trials
    leads = tip_leads(folders["compare"], compare, [r for r in compare.runs() if r.startswith("exact-")], n)
    eta_bar = tracking_eta_bar(leads)
    folders["etabar"] = out / "etabar"
    _run_campaign(
        etabar_campaign(eta_bar),
        folders["etabar"],
        CampaignOptions(workers=workers, trials=trials, resume=resume, sinks=()),
    )
    for key, path in (("cell_faults", CELL_FAULTS), ("cell", CELL)):
        _run_campaign(
            load_campaign(path),
            folders[key],
            CampaignOptions(workers=workers, trials=trials, resume=resume, sinks=()),
        )
    rows = cell_rows(folders)
    write_json(out / "cell.json", {"eta_bar_m": eta_bar, "rows": rows})
    text = cell_markdown(rows, eta_bar)
    write_atomic(out / "cell.md", text.encode())
    cell_figure(rows, out / "cell.png")
    typer.echo(text)
    typer.echo(
        f"eta_bar covering the tracking error: {eta_bar * 1000:g} mm (the largest lead, {max(leads) * 1000:.2f} mm)"
    )
    typer.echo(f"wrote {out / 'cell.json'}, cell.md and cell.png")


@reproduce_app.command("entries")
def reproduce_entries_cmd(
    out: Annotated[Path, typer.Option(help="Output directory: entries.json, entries.md and the sweep's campaign.")],
    workers: Annotated[int | None, typer.Option(min=1, help="Worker processes. \\[default: all cores]")] = None,
    calibrate: Annotated[bool, typer.Option(help="Run the calibration again and compare its figures.")] = True,
    sweep: Annotated[bool, typer.Option(help="Sweep the calibration's free parameters in full trials.")] = True,
    resume: Annotated[
        bool, typer.Option(help="Keep the sweep's finished trials in OUT and run only the rest.")
    ] = False,
) -> None:
    """What gives the paper's pre-transition speeds (0.25 +- 0.13 and 0.28 +- 0.03 m/s): the other
    mechanisms from Table I's band, the paper files' calibrated bands checked and calibrated again, and
    their free parameters swept (experiments/studies/entries.py, docs/cell.md). Exits 1 if a file's band no
    longer gives the paper's figures."""
    from iiwa_wipe.experiments.campaign import load_campaign
    from iiwa_wipe.experiments.studies.entries import (
        PAPER_CELL,
        PAPER_IDEAL,
        TABLE1,
        candidates,
        check_file,
        entries_markdown,
        paper_target,
        sweep_campaign,
        sweep_rows,
        trial_pool,
    )
    from iiwa_wipe.experiments.studies.entries import calibrate as calibrate_setup

    report: dict = {"files": {}}
    with trial_pool(workers) as pool:
        report["candidates"] = candidates(load_campaign(TABLE1), pool)
        for path in (PAPER_IDEAL, PAPER_CELL):
            cfg = load_campaign(path)
            rows = check_file(cfg, pool)
            if calibrate:
                for row in rows:
                    cal = calibrate_setup(cfg, row["setup"], paper_target(cfg, row["setup"]), pool)
                    row["recalibrated"] = {"start": cal.start(), "mean": cal.mean_mps, "std": cal.std_mps}
            report["files"][path.name] = rows
    if sweep:
        cfg = sweep_campaign(load_campaign(PAPER_IDEAL))
        _run_campaign(cfg, out / "sweep", CampaignOptions(workers=workers, trials=None, resume=resume, sinks=()))
        report["sweep"] = sweep_rows(cfg, out / "sweep")
    _report(out, "entries", report, entries_markdown(report))
    wrong = [f"{name} {r['setup']}" for name, rows in report["files"].items() for r in rows if not r["matches"]]
    if wrong:
        typer.echo(f"these bands no longer give the paper's pre-transition speeds: {', '.join(wrong)}", err=True)
        raise typer.Exit(1)


@reproduce_app.command("servos")
def reproduce_servos_cmd(
    out: Annotated[Path, typer.Option(help="Output directory: a campaign folder each, servos.json, servos.md.")],
    workers: Annotated[int | None, typer.Option(min=1, help="Worker processes. \\[default: all cores]")] = None,
    resume: Annotated[bool, typer.Option(help="Keep the finished trials in OUT and run only the rest.")] = False,
) -> None:
    """Table I at the paper's entries under each servo model (ours, KUKA's FRI joint impedance at 500 and
    150 Nm/rad, its position mode at 10 and 50 Hz), in the ideal and the real cell, each band calibrated
    under its own servo (experiments/studies/servos.py, docs/cell.md)."""
    from iiwa_wipe.experiments.campaign import load_campaign
    from iiwa_wipe.experiments.studies.entries import PAPER_CELL, PAPER_IDEAL, trial_pool
    from iiwa_wipe.experiments.studies.servos import SERVOS, servo_campaign, servo_rows, servos_markdown

    out.mkdir(parents=True, exist_ok=True)
    runs = {}
    with trial_pool(workers) as pool:
        for cell, path in (("ideal", PAPER_IDEAL), ("real", PAPER_CELL)):
            for name in SERVOS:
                runs[(cell, name)] = (servo_campaign(load_campaign(path), name, pool, out / "calibrations.json"), None)
    for (cell, name), (cfg, _) in runs.items():
        folder = out / f"{cell}-{name}"
        _run_campaign(cfg, folder, CampaignOptions(workers=workers, trials=None, resume=resume, sinks=()))
        runs[(cell, name)] = (cfg, folder)
    rows = servo_rows(runs)
    _report(out, "servos", rows, servos_markdown(rows))


@reproduce_app.command("observation")
def reproduce_observation_cmd(
    source: Annotated[Path, typer.Option("--from", help="A finished campaign's folder, with its trial.mcap files.")],
    out: Annotated[Path, typer.Option(help="Output directory for observation.json and observation.md.")],
) -> None:
    """The campaign's stable counts recounted from its MCAP files with the measured count's joint
    resolution, the visible count's pixel and frame rate, and the gap threshold moved one at a time
    (experiments/studies/observation.py, docs/cell.md)."""
    from iiwa_wipe.experiments.studies.observation import observation_markdown, recount

    rows = recount(source)
    _report(out, "observation", rows, observation_markdown(rows))
