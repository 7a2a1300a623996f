"""A trial's folder, written one way by `wipe run --out` and by a campaign's worker.

The files, in this order: config.json, trial.log (only if the trial printed), each sink's file
(sim/record/sinks.py SINKS: trial.mcap, trial.rrd), info.json, and metrics.json last, sealed
(experiments/records.py), so a folder whose metrics.json verifies is complete. metrics.json has one
shape: the metrics, `setup` (a campaign's run: the set-up and its sweep point), `trial`, `seed`,
`status` and, where they apply, `point`, `plugin_sha256`, `drawn` and `mcap` (true: it wrote
trial.mcap), then its own `sha256`. An OSError from any file carries
`what`, the file it failed on. Nothing in a trial's folder is followed as a link (check_trial_folder,
and sim/io.py's writers). This module is metrics.json's one writer: `write_metrics` for a trial that
ran, `write_failure` for one that failed without writing its own (the worker's I/O failure, the
watcher's timeout or infrastructure record, a lost Ray task).
"""

from __future__ import annotations

import contextlib
from pathlib import Path

from iiwa_wipe.experiments.records import write_record
from iiwa_wipe.sim.io import check_real_dir, check_regular, write_atomic, write_json
from iiwa_wipe.sim.record.sinks import SINKS, check_sinks


def trial_files() -> tuple[str, ...]:
    """The files a trial's folder holds, each written through `NAME.partial`: the registered sinks' too."""
    return ("config.json", "trial.log", *(kind.file for kind in SINKS.values()), "info.json", "metrics.json")


def check_trial_folder(directory: Path, above: bool = True) -> bool:
    """A trial's folder and (with `above`) the two above it (OUT/trials/RUN/INDEX) are folders, not
    links, and every file the trial writes there, where present, is a regular file; UnsafePath names
    what is not. Returns whether the trial's folder exists."""
    directory = Path(directory)
    for folder in (directory.parent.parent, directory.parent) if above else ():
        if not check_real_dir(folder):
            return False
    if not check_real_dir(directory):
        return False
    for name in trial_files():
        check_regular(directory / name)
        check_regular(directory / f"{name}.partial")
    return True


def _named(what: str, write):
    try:
        return write()
    except OSError as exc:
        exc.what = what
        raise


def write_config(out: Path, config: dict) -> None:
    """config.json, first: what the trial is, written before it runs."""
    _named("config.json", lambda: write_json(Path(out) / "config.json", config))


def write_log(out: Path, text: str) -> None:
    """trial.log: what the trial printed (a plug-in's output), if anything."""
    if text:
        _named("trial.log", lambda: write_atomic(Path(out) / "trial.log", text.encode()))


def write_results(
    out: Path, result, *, setup: str, trial: int, sinks=("mcap",), extra: dict | None = None
) -> tuple[dict, float]:
    """The named sinks' files (sim/record/sinks.py SINKS) and info.json of a finished trial; returns
    (its record, the loop's seconds). `extra` goes into the record (`plugin_sha256`, `drawn`). A sink
    that is not `required` (a Rerun recording) does not fail the trial where it cannot be written:
    info.json says why, as `<sink>_error`."""
    out, info = Path(out), dict(result.info)
    for name in check_sinks(sinks):
        kind = SINKS[name]
        sink = kind.make(out, f"{setup}-{trial}", {"setup": setup, "trial": trial})
        if kind.required:
            _named(kind.file, lambda sink=sink: sink.write(result))
            continue
        try:
            sink.write(result)
        except Exception as exc:  # noqa: BLE001 - an optional recording's failure, named; the trial stands
            info[f"{name}_error"] = f"{type(exc).__name__}: {exc}"
    _named("info.json", lambda: write_json(out / "info.json", info))
    record = {**result.metrics, "setup": setup, "trial": trial, "status": "ok", **(extra or {})}
    if "mcap" in sinks:
        record["mcap"] = True  # it wrote trial.mcap: a resume that finds it gone runs the trial again
    return record, result.loop_s


def write_metrics(out: Path, record: dict) -> dict:
    """metrics.json, last, sealed; returns the sealed record."""
    return _named("metrics.json", lambda: write_record(Path(out), record))


def remove_torn(out: Path) -> None:
    """Remove the partial files a writer that was ended (killed, or failed mid-write) left in a trial's
    folder."""
    with contextlib.suppress(OSError):
        for stale in Path(out).glob("*.partial"):
            stale.unlink(missing_ok=True)


def write_failure(out: Path, record: dict) -> dict:
    """The metrics.json of a trial that failed without writing its own (its files could not be
    written, its worker was ended, its task was lost): the torn files removed, then the record written
    where it fits; returned either way (a full disk keeps it in memory only). Every such path calls
    this, as every finished trial's goes through write_metrics."""
    remove_torn(out)
    with contextlib.suppress(OSError):
        return write_record(Path(out), record)
    return record
