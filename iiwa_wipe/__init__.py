"""iiwa-wipe: contact-transition controllers for a robot arm wiping metal surfaces, in MuJoCo + Pinocchio.

Everything is installed under this one import package, so that its parts cannot collide with other
installed packages: `iiwa_wipe.robots` (the arms), `iiwa_wipe.scenes` (scene composition),
`iiwa_wipe.controllers` (the DS, the modulation, the IK, the baselines: pure math),
`iiwa_wipe.sim` (the loop, metrics, logging, the Gymnasium environment) and `iiwa_wipe.experiments`
(campaigns, reproductions, the `wipe` CLI). In the repository they are the top-level folders of the
same names (pyproject.toml maps them).

Importing it registers the Gymnasium environments (their code is imported only by `gymnasium.make`):
`iiwa_wipe/Wipe-v0` (Table I's plate set-up, the metal tool) and `iiwa_wipe/WipeFender-v0` (its fender
set-up, the plastic tool), both ending at the trial's own end, at most MAX_EPISODE_STEPS ticks.
"""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("iiwa-wipe")
except PackageNotFoundError:  # pragma: no cover - a source tree that was never installed
    __version__ = "unknown"


ENV_IDS = {"iiwa_wipe/Wipe-v0": "plate", "iiwa_wipe/WipeFender-v0": "fender"}
# The trial's own end, in control ticks, for Table I's settings (the approach timeout, then the press and
# the wipe, at 200 Hz): ceil((5 + 0.3 + 2.0) / 0.005) + 1 (tests/test_env.py checks it against the loop).
MAX_EPISODE_STEPS = 1461


def register_envs() -> None:
    """Register the environments with Gymnasium (idempotent)."""
    try:
        from gymnasium.envs.registration import register, registry
    except ImportError:  # pragma: no cover - gymnasium is a dependency; without it there is nothing to do
        return
    for env_id, setup in ENV_IDS.items():
        if env_id not in registry:
            register(
                env_id,
                entry_point="iiwa_wipe.sim.env:WipeEnv",
                kwargs={"setup": setup},
                max_episode_steps=MAX_EPISODE_STEPS,
            )


register_envs()
