"""Loop overhead: the full 200 Hz loop against bare MuJoCo physics of the same motion, in one run.

Full loop: `sim.trial.loop.run_trial` (DS + modulation + Pinocchio IK at 200 Hz, physics at 4 kHz with every
step's sensors recorded), timed from the initial state to the end of the trial, scene build excluded.
Bare physics: the same scene and initial state stepped by MuJoCo alone through the full loop's own
recorded joint commands (so contacts and solver work are the same), one `mujoco.rollout` call in C
that also records every step's sensors.
The ratio is full-loop wall time per simulated second over bare-physics wall time per simulated second.
It is measured for each of the loop's integrators (`modulation.integrator`: "exact", the default, and
"semi_implicit") on each engine (`engine`: "python", the reference, and "numba", the compiled kernels),
each against the bare replay of its own trial. A round times them back to back (each one's full loop,
then its bare replay), so that a drift of a shared machine's speed, which moves absolute times by tens
of percent between seconds, hits a ratio's two terms alike. Of `--repeats` rounds, each figure is the
median of the rounds' own (the ratio with its range, the difference with its quartiles); the best full
loop over the best bare replay is printed beside it. On a shared 2-core machine whose speed moves by
tens of percent within a run, the best over best moved by up to 0.3 between runs, the median of the
rounds' differences by a few hundredths (docs/performance.md).

Run: python bench/loop.py [--repeats N] [--seed S] [--engines python numba]
"""

from __future__ import annotations

import argparse
import time

import mujoco
import numpy as np
from mujoco import rollout

from iiwa_wipe.controllers.engines import ENGINES
from iiwa_wipe.sim.config import TrialConfig
from iiwa_wipe.sim.trial.build import setup_trial
from iiwa_wipe.sim.trial.loop import run_trial


class Pair:
    """One integrator's trial and the bare replay of its recorded commands, each timed on demand."""

    def __init__(self, integrator: str, engine: str, seed: int) -> None:
        self.cfg = TrialConfig(
            scene="plate", tool="metal", controller="modulated", seed=seed, modulation={"integrator": integrator},
            engine=engine,
        )  # fmt: skip
        setup = setup_trial(self.cfg)
        self.scene, q0 = setup.scene, setup.q0
        result = run_trial(self.cfg, self.scene)
        self.sim_s, self.ticks = float(result.physics.time_s[-1]), result.control.time_s.size
        # The full loop's joint velocity commands at every physics step; the servo references integrate
        # them from q0 exactly as in the loop (which also resets them to q_cmd at every tick).
        scene = self.scene
        vel = np.repeat(result.control.qd_cmd, self.cfg.substeps, axis=0)
        m = scene.model
        self.controls = np.zeros((1, vel.shape[0], m.nu))
        self.controls[0][:, scene.pos_actuators] = vel
        self.controls[0][:, scene.vel_actuators] = vel
        self.d = mujoco.MjData(m)
        self.d.qpos[scene.joint_qpos_adr] = q0
        self.d.act[scene.pos_act_adr] = q0
        mujoco.mj_forward(m, self.d)
        spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
        self.state0 = np.empty(mujoco.mj_stateSize(m, spec))
        mujoco.mj_getState(m, self.d, self.state0, spec)
        self.n = self.controls.shape[1]
        self.states = np.empty((1, self.n, self.state0.size))
        self.sens = np.empty((1, self.n, m.nsensordata))
        self.tip = result.physics.tip_pos_m

    def full(self) -> float:
        """Wall seconds per simulated second of the full loop."""
        t0 = time.perf_counter()
        run_trial(self.cfg, self.scene)
        return (time.perf_counter() - t0) / self.sim_s

    def bare(self, roller: rollout.Rollout) -> float:
        """Wall seconds per simulated second of the bare replay (one `mujoco.rollout` call in C)."""
        t0 = time.perf_counter()
        roller.rollout(
            [self.scene.model],
            [self.d],
            self.state0[None],
            self.controls,
            control_spec=int(mujoco.mjtState.mjSTATE_CTRL),
            skip_checks=True,
            nstep=self.n,
            state=self.states,
            sensordata=self.sens,
        )
        return (time.perf_counter() - t0) / self.sim_s

    def same(self) -> bool:
        """Whether the bare replay reproduced the loop's tip path (so that it did the same contact work)."""
        tip = self.sens[0, :, self.scene.sensor_slices["tip_pos"]]
        return bool(np.allclose(tip, self.tip, atol=1e-6))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--repeats", type=int, default=15)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--engines", nargs="+", default=["python", "numba"], choices=ENGINES)
    args = parser.parse_args()
    keys = [(integrator, engine) for engine in args.engines for integrator in ("exact", "semi_implicit")]
    pairs = {key: Pair(*key, args.seed) for key in keys}  # the first run of each compiles (numba)
    times: dict[tuple, dict[str, list[float]]] = {k: {"full": [], "bare": [], "ratio": []} for k in pairs}
    diffs: dict[str, list[float]] = {engine: [] for engine in args.engines}
    with rollout.Rollout(nthread=0) as roller:
        for _ in range(args.repeats):  # one round: each pair's full loop and bare replay, back to back
            ratio = {}
            for key, pair in pairs.items():
                full, bare = pair.full(), pair.bare(roller)
                ratio[key] = full / bare
                for name, value in (("full", full), ("bare", bare), ("ratio", ratio[key])):
                    times[key][name].append(value)
            for engine in args.engines:
                diffs[engine].append(ratio["exact", engine] - ratio["semi_implicit", engine])
    median = {}
    for key, pair in pairs.items():
        t = times[key]
        median[key] = float(np.median(t["ratio"]))
        print(f"{key[0]}, {key[1]}: simulated {pair.sim_s:.3f} s a trial ({pair.n} physics steps, {pair.ticks} ticks)")
        print(f"  bare physics: {min(t['bare']) * 1e3:.1f} ms wall per simulated s (best of {args.repeats})")
        print(f"  full loop:    {min(t['full']) * 1e3:.1f} ms wall per simulated s (best of {args.repeats})")
        print(f"  bare replay reproduces the loop's tip path: {pair.same()}")
        lo, hi = min(t["ratio"]), max(t["ratio"])
        print(f"  loop_overhead_ratio: {median[key]:.2f} (median of the rounds; range {lo:.2f}-{hi:.2f})")
        print(f"  best full over best bare: {min(t['full']) / min(t['bare']):.2f}")
    for engine in args.engines:
        t = times["exact", engine]["ratio"]
        print(f"loop_overhead_ratio[{engine}]: {median['exact', engine]:.2f} (exact; range {min(t):.2f}-{max(t):.2f})")
    for engine in args.engines:
        q1, q2, q3 = np.percentile(diffs[engine], [25, 50, 75])
        print(
            f"exact_minus_semi_implicit[{engine}]: {q2:+.2f} (median of the rounds' differences; "
            f"quartiles {q1:+.2f} {q3:+.2f})"
        )
    if {"python", "numba"} <= set(args.engines):
        t = times["exact", "python"]["full"], times["exact", "numba"]["full"]
        speedup = float(np.median([p / n for p, n in zip(*t, strict=True)]))
        print(f"numba_loop_speedup: {speedup:.2f} (the python loop's time over numba's, exact; median of the rounds)")


if __name__ == "__main__":
    main()
