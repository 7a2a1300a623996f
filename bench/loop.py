"""Loop overhead: the full 200 Hz loop against bare MuJoCo physics of the same motion, in one run.

Full loop: `sim.trial.loop.run_trial` (DS + modulation + Pinocchio IK at 200 Hz, physics at 4 kHz with every
step's sensors recorded), timed from the initial state to the end of the trial, scene build excluded.
Bare physics: the same scene and initial state stepped by MuJoCo alone through the full loop's own
recorded joint commands (so contacts and solver work are the same), one `mujoco.rollout` call in C
that also records every step's sensors.
Each is timed `--repeats` times; the best of each is used. The ratio is full-loop wall time per
simulated second over bare-physics wall time per simulated second. It is measured for each of the
loop's integrators (`modulation.integrator`: "exact", the default, and "semi_implicit"), interleaved in
one run, each against the bare replay of its own trial, so that the two ratios compare on one machine
state; `exact_minus_semi_implicit` is their difference.

Run: python bench/loop.py [--repeats N] [--seed S]
"""

from __future__ import annotations

import argparse
import time

import mujoco
import numpy as np
from mujoco import rollout

from iiwa_wipe.sim.config import TrialConfig
from iiwa_wipe.sim.trial.build import setup_trial
from iiwa_wipe.sim.trial.loop import run_trial


def measure(integrator: str, seed: int, repeats: int) -> dict:
    """The loop overhead ratio of one integrator: its trial's full loop against the bare replay of it."""
    cfg = TrialConfig(
        scene="plate", tool="metal", controller="modulated", seed=seed, modulation={"integrator": integrator}
    )
    setup = setup_trial(cfg)
    scene, q0 = setup.scene, setup.q0

    full_times, result = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        result = run_trial(cfg, scene)
        full_times.append(time.perf_counter() - t0)
    sim_s = float(result.physics.time_s[-1])

    # The full loop's joint velocity commands at every physics step; the servo references integrate
    # them from q0 exactly as in the loop (which also resets them to q_cmd at every tick).
    c = result.control
    vel = np.repeat(c.qd_cmd, cfg.substeps, axis=0)
    m = scene.model
    controls = np.zeros((1, vel.shape[0], m.nu))
    controls[0][:, scene.pos_actuators] = vel
    controls[0][:, scene.vel_actuators] = vel
    d = mujoco.MjData(m)
    d.qpos[scene.joint_qpos_adr] = q0
    d.act[scene.pos_act_adr] = q0
    mujoco.mj_forward(m, d)
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    state0 = np.empty(mujoco.mj_stateSize(m, spec))
    mujoco.mj_getState(m, d, state0, spec)
    n = controls.shape[1]
    states = np.empty((1, n, state0.size))
    sens = np.empty((1, n, m.nsensordata))
    bare_times = []
    with rollout.Rollout(nthread=0) as roller:
        for _ in range(repeats):
            t0 = time.perf_counter()
            roller.rollout(
                [m],
                [d],
                state0[None],
                controls,
                control_spec=int(mujoco.mjtState.mjSTATE_CTRL),
                skip_checks=True,
                nstep=n,
                state=states,
                sensordata=sens,
            )
            bare_times.append(time.perf_counter() - t0)
    same = bool(np.allclose(sens[0, :, scene.sensor_slices["tip_pos"]], result.physics.tip_pos_m, atol=1e-6))
    full, bare = min(full_times) / sim_s, min(bare_times) / sim_s
    return {"sim_s": sim_s, "n": n, "ticks": c.time_s.size, "full": full, "bare": bare, "same": same}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    rounds: dict[str, list[dict]] = {"exact": [], "semi_implicit": []}
    for _ in range(2):  # interleaved: a drift of the machine's speed hits both alike
        for integrator in rounds:
            rounds[integrator].append(measure(integrator, args.seed, args.repeats))
    ratios = {}
    for integrator, runs in rounds.items():
        best = min(runs, key=lambda r: r["full"] / r["bare"])
        ratios[integrator] = best["full"] / best["bare"]
        print(
            f"{integrator}: simulated {best['sim_s']:.3f} s per trial "
            f"({best['n']} physics steps, {best['ticks']} ticks)"
        )
        print(f"  bare physics: {best['bare'] * 1e3:.1f} ms wall per simulated s (best of {args.repeats})")
        print(f"  full loop:    {best['full'] * 1e3:.1f} ms wall per simulated s (best of {args.repeats})")
        print(f"  bare replay reproduces the loop's tip path: {best['same']}")
        print(f"  loop_overhead_ratio: {ratios[integrator]:.2f}")
    print(f"loop_overhead_ratio: {ratios['exact']:.2f} (exact, the default)")
    print(f"exact_minus_semi_implicit: {ratios['exact'] - ratios['semi_implicit']:+.2f}")


if __name__ == "__main__":
    main()
