"""Logging overhead: a trial with MCAP logging on against off, and with Rerun saving on against off.

One process, the same trial (plate, metal tool, seed 0, scene built once) on each engine
(`--engines`, default python then numba). A round times, back to back, the trial alone ("off":
`run_trial`), the trial and its trial.mcap ("MCAP on") and the trial and its trial.rrd ("Rerun on"),
both to a temporary directory, so that a drift of a shared machine's speed hits a ratio's terms alike.
Each ratio is the median of the rounds' own, printed with its range; the best of each is printed
beside it.

Run: python bench/log_overhead.py [--repeats N] [--engines python numba]
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

from iiwa_wipe.controllers.engines import ENGINES
from iiwa_wipe.sim.config import TrialConfig
from iiwa_wipe.sim.record.mcap_write import write_trial_mcap
from iiwa_wipe.sim.record.rerun import RerunTarget, record_trial
from iiwa_wipe.sim.trial.build import setup_trial
from iiwa_wipe.sim.trial.loop import run_trial


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--repeats", type=int, default=7, help="rounds")
    parser.add_argument("--engines", nargs="+", default=["python", "numba"], choices=ENGINES)
    args = parser.parse_args()
    for engine in args.engines:
        cfg = TrialConfig(seed=0, engine=engine)
        scene = setup_trial(cfg).scene
        run_trial(cfg, scene)  # numba compiles (or loads its cache) here, not in a timed round
        times = {"off": [], "mcap": [], "rerun": []}
        with tempfile.TemporaryDirectory() as tmp:
            for _ in range(args.repeats):
                t0 = time.perf_counter()
                run_trial(cfg, scene)
                times["off"].append(time.perf_counter() - t0)
                t0 = time.perf_counter()
                write_trial_mcap(Path(tmp) / "trial.mcap", run_trial(cfg, scene))
                times["mcap"].append(time.perf_counter() - t0)
                t0 = time.perf_counter()
                record_trial(RerunTarget("save", str(Path(tmp) / "trial.rrd")), run_trial(cfg, scene))
                times["rerun"].append(time.perf_counter() - t0)
        for key, label in (("off", "logging off"), ("mcap", "MCAP on"), ("rerun", "Rerun save on")):
            print(f"{engine}: {label:14s} {min(times[key]) * 1e3:7.1f} ms per trial (best of {args.repeats})")
        for key in ("mcap", "rerun"):
            ratios = [on / off for on, off in zip(times[key], times["off"], strict=True)]
            print(
                f"{key}_overhead_ratio[{engine}]: {statistics.median(ratios):.2f} (median of the rounds; range "
                f"{min(ratios):.2f}-{max(ratios):.2f}; best over best {min(times[key]) / min(times['off']):.2f})"
            )


if __name__ == "__main__":
    main()
