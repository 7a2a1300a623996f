"""The plan's cost in the number of runs and trials, and the time a stop takes: what the plan-size cap
(experiments/campaign/spec.py, MAX_CAMPAIGN_TRIALS) is derived from.

For each size N (experiments/campaigns/table1.toml's two set-ups with a sweep of N / 2 values of the restitution,
so N runs of one trial each, --no-mcap; and its two runs of N / 2 trials each):
- planning, in a fresh process: the campaign file loaded and validated, then `plan()` (every run's
  config validated, every trial's folder checked); its wall and CPU time and the process's peak memory
  (ru_maxrss), with the same figures for Table I's 2 runs of one trial beside, so that the cost of a
  run is (value(N) - value(2)) / N, and likewise a trial's;
- the stop (with --stop): the campaign run from the command line, SIGTERM once 2 trials are finished,
  and the wall time and the campaign process's CPU time from the signal to its exit (the stopped
  summary written, the workers reaped, the interpreter gone).

Timings vary with the machine (2-3x between machines of one kind) and its load: run on a quiet
machine, and read the per-point figures, not the totals, across machines.

Run: python bench/plan.py [--runs 1000 10000 100000] [--stop]
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import resource
import signal
import subprocess
import sys
import tempfile
import textwrap
import time
from pathlib import Path

import psutil

ROOT = Path(__file__).resolve().parents[1]
TABLE1 = ROOT / "experiments" / "campaigns" / "table1.toml"  # two set-ups

PLAN_ONLY = textwrap.dedent(
    """
    import json, resource, sys, time
    from pathlib import Path
    t0, c0 = time.perf_counter(), time.process_time()
    from iiwa_wipe.experiments.campaign import load_campaign, plan
    cfg = load_campaign(Path(sys.argv[1]))
    the_plan = plan(cfg, Path(sys.argv[2]), int(sys.argv[3]), sinks=())
    print(json.dumps({"wall_s": time.perf_counter() - t0, "cpu_s": time.process_time() - c0,
                      "peak_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
                      "to_run": the_plan.to_run}))
    """
)


def campaign_file(folder: Path, runs: int) -> Path:
    """Table I's campaign with a sweep of the restitution that makes `runs` runs (2 set-ups, runs / 2
    values; none for 2 runs)."""
    text = TABLE1.read_text().replace("\ntrials = 60\n", "\ntrials = 1\n")
    assert "\ntrials = 1\n" in text, "experiments/campaigns/table1.toml's trials line moved"
    if runs > 2:
        values = ", ".join(f"{0.1 + 0.8 * i / runs:.7f}" for i in range(runs // 2))
        text += f'\n[sweep]\n"contact.restitution" = [{values}]\n'
    path = folder / f"plan-{runs}.toml"
    path.write_text(text)
    return path


def planning(runs: int, trials: int = 1) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        cfg = campaign_file(Path(tmp), runs)
        done = subprocess.run(
            [sys.executable, "-c", PLAN_ONLY, str(cfg), str(Path(tmp) / "out"), str(trials)],
            capture_output=True,
            text=True,
            check=True,
            cwd=ROOT,
        )
        return json.loads(done.stdout)


def cpu_so_far(pid: int) -> float:
    """The CPU time a process and its descendants have used, as wait4 will count it at its exit: its
    own, its reaped children's, and its live workers' (which it reaps as it stops)."""
    proc = psutil.Process(pid)
    used = 0.0
    for p in [proc, *proc.children(recursive=True)]:
        with contextlib.suppress(psutil.Error):
            t = p.cpu_times()
            used += t.user + t.system + t.children_user + t.children_system
    return used


def stop(runs: int) -> dict:
    """The campaign's wall and CPU time from SIGTERM to its exit, with `runs` runs planned."""
    with tempfile.TemporaryDirectory() as tmp:
        cfg, out = campaign_file(Path(tmp), runs), Path(tmp) / "out"
        args = [sys.executable, "-m", "iiwa_wipe.experiments.cli", "campaign", str(cfg), "--out", str(out)]
        proc = subprocess.Popen([*args, "--trials", "1", "--workers", "1", "--no-mcap"], cwd=ROOT,
                                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)  # fmt: skip
        started = time.perf_counter()
        while len(list((out / "trials").glob("*/*/metrics.json"))) < 2 if (out / "trials").is_dir() else True:
            if proc.poll() is not None or time.perf_counter() - started > 900:
                raise RuntimeError(f"the campaign of {runs} runs did not reach 2 trials")
            time.sleep(0.05)
        before = cpu_so_far(proc.pid)
        sent = time.perf_counter()
        os.kill(proc.pid, signal.SIGTERM)
        _, status, usage = os.wait4(proc.pid, 0)
        wall = time.perf_counter() - sent
        proc.returncode = os.waitstatus_to_exitcode(status)
        summary = json.loads((out / "summary.json").read_text())
        return {"wall_s": wall, "cpu_s": usage.ru_utime + usage.ru_stime - before, "exit": proc.returncode,
                "runs_in_summary": len(summary), "planning_s": sent - started}  # fmt: skip


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--runs", type=int, nargs="+", default=[1000, 10000, 100000])
    parser.add_argument("--stop", action="store_true", help="also time a SIGTERM at each size")
    args = parser.parse_args()
    base = planning(2)
    print(f"Table I, 2 runs: {base['wall_s']:.2f} s wall, {base['cpu_s']:.2f} s CPU, {base['peak_mb']:.0f} MB peak")
    for n in args.runs:
        p = planning(n)
        wall_us = (p["wall_s"] - base["wall_s"]) / n * 1e6
        kb = (p["peak_mb"] - base["peak_mb"]) / n * 1024
        print(f"{n:>8} runs: plan {p['wall_s']:.2f} s wall, {p['cpu_s']:.2f} s CPU, {p['peak_mb']:.0f} MB peak; "
              f"per run {wall_us:.0f} us, {kb:.2f} kB")  # fmt: skip
        t = planning(2, n // 2)
        wall_us, kb = (t["wall_s"] - base["wall_s"]) / n * 1e6, (t["peak_mb"] - base["peak_mb"]) / n * 1024
        print(f"{n:>8} trials of 2 runs: plan {t['wall_s']:.2f} s wall, {t['cpu_s']:.2f} s CPU, "
              f"{t['peak_mb']:.0f} MB peak; per trial {wall_us:.0f} us, {kb:.2f} kB")  # fmt: skip
        if args.stop:
            s = stop(n)
            print(f"{n:>8} runs: SIGTERM -> exit {s['exit']} in {s['wall_s']:.2f} s wall, {s['cpu_s']:.2f} s CPU")
            print(f"          (summary: {s['runs_in_summary']} runs; planned, 2 trials run in {s['planning_s']:.1f} s)")
    print(f"peak memory of this process: {resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024:.0f} MB")


if __name__ == "__main__":
    main()
