"""A trial's folder, written one way by `wipe run --out` and by a campaign's worker.

The files, in this order: config.json, trial.log (only if the trial printed), trial.mcap, trial.rrd,
info.json, and metrics.json last, sealed (experiments/records.py), so a folder whose metrics.json
verifies is complete. metrics.json has one shape: the metrics, `setup`, `trial`, `status` and, where
they apply, `plugin_sha256` and `drawn`, then its own `sha256`. An OSError from any file carries
`what`, the file it failed on.
"""

from __future__ import annotations

from pathlib import Path

from iiwa_wipe.experiments.records import write_record
from iiwa_wipe.sim.io import write_atomic, write_json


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
    out: Path, result, *, setup: str, trial: int, mcap: bool, rrd: bool, extra: dict | None = None
) -> tuple[dict, float]:
    """trial.mcap, trial.rrd and info.json of a finished trial; returns (its record, the loop's seconds).
    `extra` goes into the record (`plugin_sha256`, `drawn`). A recording that cannot be saved does not
    fail the trial: info.json says why."""
    # the sinks and the scene builder (MuJoCo) only when there are results to write
    from iiwa_wipe.sim.record.sinks import McapSink, RerunSink, write_all
    from iiwa_wipe.sim.trial.build import scene_for

    out, cfg = Path(out), result.config
    if mcap:
        sink = McapSink(out / "trial.mcap", {"setup": setup, "trial": trial})
        _named("trial.mcap", lambda: write_all([sink], result, scene_for(cfg)))
    info = dict(result.info)
    if rrd:
        from iiwa_wipe.sim.record.rerun import RerunTarget, RerunUnavailable

        try:
            target = RerunTarget("save", str(out / "trial.rrd"))
            write_all([RerunSink(target, f"{setup}-{trial}")], result, scene_for(cfg))
        except RerunUnavailable as exc:
            info["rrd_error"] = str(exc)
    _named("info.json", lambda: write_json(out / "info.json", info))
    record = {**result.metrics, "setup": setup, "trial": trial, "status": "ok", **(extra or {})}
    return record, result.loop_s


def write_metrics(out: Path, record: dict) -> dict:
    """metrics.json, last, sealed; returns the sealed record."""
    return _named("metrics.json", lambda: write_record(Path(out), record))
