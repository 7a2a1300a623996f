"""A stub trial for the campaign machinery's tests: what a trial returns (its metrics, info, config),
decided by the config in microseconds instead of simulated. It keeps what the machinery must see of a
real trial: a contact figure MuJoCo cannot realise fails it with RestitutionUnreachable (the real check
the scene runs, `ContactPair.mujoco_params`, cached), and the outcome follows the config and seed
deterministically. It writes
no MCAP: campaigns that use it run with `--no-mcap`."""

from __future__ import annotations

import random
from types import SimpleNamespace

from iiwa_wipe.sim.trial.build import contact_pair


def stub_trial(cfg):
    contact_pair(cfg).mujoco_params(cfg.physics_dt_s)  # an unrealisable contact fails, as in a real trial
    rng = random.Random(f"{cfg.model_dump_json()}")  # the config (seed included) decides, nothing else
    e = cfg.contact.restitution if cfg.contact.restitution is not None else 0.5
    sep = 1e-5 * (0.5 + rng.random()) * (1 + 4 * e)
    stable = sep < 1e-5
    impacts = 1 if stable else 2 + rng.randrange(3)
    metrics = {
        "pre_transition_normal_velocity": -0.6 - 0.2 * rng.random(), "pre_contact_normal_velocity": -0.01,
        "impacts": impacts, "stable": stable, "impacts_strict": impacts + 3, "stable_strict": False,
        "impacts_sensor": impacts + 1, "stable_sensor": False, "peak_contact_force": 100.0 * (1 + e),
        "time_to_contact": 0.4, "contact_fraction_after_impact": 0.99, "mean_wipe_force": 15.0,
        "wipe_force_std": 0.1, "contact_onsets": impacts + 3, "max_separation_m": sep, "impacts_gap": impacts,
        "stable_gap": stable, "impacts_measured": impacts, "stable_measured": stable, "impacts_visible": 1,
        "stable_visible": True, "controller": cfg.controller, "scene": cfg.scene, "tool": cfg.tool, "seed": cfg.seed,
    }  # fmt: skip
    return SimpleNamespace(config=cfg, metrics=metrics, info={"stub": True}, loop_s=0.0)
