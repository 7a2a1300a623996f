"""Logging overhead: a trial with MCAP logging on against off, and with Rerun saving on against off.

One process, the same trial (plate, metal tool, seed 0, scene built once) on each engine
(`--engines`, default python then numba). A round runs the trial ("off": `run_trial`), then writes its
trial.mcap, then saves its trial.rrd (both to a temporary directory), each timed: "MCAP on" is the
trial and its trial.mcap, "Rerun on" the trial and its trial.rrd, so that both ratios of a round share
the one trial's time and a drift of a shared machine's speed between trials does not enter them. Each
ratio is the median of the rounds' own, printed with its range; the best of each is printed beside it.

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
                result = run_trial(cfg, scene)
                t1 = time.perf_counter()
                write_trial_mcap(Path(tmp) / "trial.mcap", result)
                t2 = time.perf_counter()
                record_trial(RerunTarget("save", str(Path(tmp) / "trial.rrd")), result)
                t3 = time.perf_counter()
                times["off"].append(t1 - t0)
                times["mcap"].append(t2 - t0)
                times["rerun"].append(t1 - t0 + t3 - t2)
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
