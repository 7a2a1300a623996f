"""What a trial writes, estimated before it runs: the free-space check of `wipe run --out` and of a
campaign (sim/io.py check_output_dir) reads it."""

from __future__ import annotations

from iiwa_wipe.sim.record.sinks import SINKS

# trial.mcap's size, measured (LZ4, the 7-joint iiwa; 6-joint UR5 the same to 1 %, one /control/tick
# message a tick): 2.17 MB for a 3.4 s trial and 13.7 MB for 20.9 s at the 0.25 ms physics step (0.63-0.65
# MB a simulated second; at LZ4's level -8, issue 31, 1.90 and 2.22 MB for 2.9 and 3.5 s, 0.63-0.65
# MB/s). Where the contact chatters, /contact runs at the physics rate throughout (about 103 bytes a
# step): 10.3 MB for 10.6 s (0.97 MB/s) at 0.25 ms, 12.0 MB for 20.9 s at 0.5 ms (0.58 MB/s). Per control
# tick, per physics step (the physics samples and that worst-case contact stream) and per file, so that
# the estimate bounds every one of those from above (1.12 MB/s at 0.25 ms, 0.63 at 0.5 ms).
MCAP_BYTES_PER_TICK = 700.0
MCAP_BYTES_PER_PHYSICS_STEP = 245.0
MCAP_BYTES_PER_FILE = 50e3
# a trial.rrd is about 0.7 of its trial.mcap (sim/record/sinks.py SINKS' share_of_mcap)
RECORD_BYTES_PER_TRIAL = 0.1e6  # config.json, info.json, metrics.json and the file system's blocks


def trial_output_bytes(sim_s: float, control_rate_hz: float, physics_dt_s: float, sinks=()) -> float:
    """An upper estimate of what a trial of `sim_s` simulated seconds writes, with the named `sinks`
    (sim/record/sinks.py SINKS: each a share of the MCAP file's size)."""
    mcap_bytes = MCAP_BYTES_PER_FILE + sim_s * (
        control_rate_hz * MCAP_BYTES_PER_TICK + MCAP_BYTES_PER_PHYSICS_STEP / physics_dt_s
    )
    return RECORD_BYTES_PER_TRIAL + mcap_bytes * sum(SINKS[name].share_of_mcap for name in sinks)
