"""Logging overhead: a trial with MCAP logging on against off, and with Rerun saving on against off.

One process, the same trial (plate, metal tool, seed 0, scene built once), interleaved repeats; each
figure is the best of `--repeats`. "Off" is `run_trial` alone; "MCAP on" adds writing trial.mcap,
"Rerun on" adds saving trial.rrd (both to a temporary directory).

Run: python bench/log_overhead.py [--repeats N]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

from iiwa_wipe.sim.config import TrialConfig
from iiwa_wipe.sim.record.mcap_write import write_trial_mcap
from iiwa_wipe.sim.record.rerun import RerunTarget, record_trial
from iiwa_wipe.sim.trial.build import setup_trial
from iiwa_wipe.sim.trial.loop import run_trial


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    cfg = TrialConfig(seed=0)
    scene = setup_trial(cfg).scene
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
    best = {k: min(v) for k, v in times.items()}
    for k, label in (("off", "logging off"), ("mcap", "MCAP on"), ("rerun", "Rerun save on")):
        print(f"{label:14s} {best[k] * 1000:7.1f} ms per trial (best of {args.repeats})")
    print(f"mcap_overhead_ratio: {best['mcap'] / best['off']:.2f}")
    print(f"rerun_overhead_ratio: {best['rerun'] / best['off']:.2f}")


if __name__ == "__main__":
    main()
