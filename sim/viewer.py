"""`wipe run --viewer`: a trial in MuJoCo's passive viewer, in real time (or `speed` times it)."""

from __future__ import annotations

import os
import sys
import time


class ViewerUnavailable(RuntimeError):
    """No display (or no viewer backend) to open MuJoCo's viewer on."""


def _check_display() -> None:
    if sys.platform.startswith("linux") and not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        raise ViewerUnavailable(
            "no display (DISPLAY and WAYLAND_DISPLAY are unset): the MuJoCo viewer needs one. Record the trial "
            "instead (--rerun save=FILE.rrd, or --out DIR for trial.mcap), or export the scene "
            "(wipe scene export) and open it where a display is"
        )


def view_trial(cfg, speed: float = 1.0):
    """Run the trial with the viewer open; returns its TrialResult (the same as run_trial's)."""
    if not speed > 0:
        raise ValueError(f"--speed must be > 0, got {speed}")
    _check_display()
    # MuJoCo's viewer (a display) and the loop, only when a trial is viewed
    import mujoco.viewer

    from iiwa_wipe.sim.trial.build import scene_for
    from iiwa_wipe.sim.trial.loop import trial_ticks

    scene = scene_for(cfg)
    ticks = trial_ticks(cfg, scene, driven=True)
    view = next(ticks)
    try:
        viewer = mujoco.viewer.launch_passive(scene.model, view.data)
    except Exception as exc:  # noqa: BLE001 - GLFW or the platform's backend: say so, with the reason
        raise ViewerUnavailable(f"cannot open the MuJoCo viewer: {type(exc).__name__}: {exc}") from None
    period = cfg.control_dt_s / speed
    with viewer:
        start = time.perf_counter()
        try:
            while True:
                viewer.sync()
                view = ticks.send(None)
                lag = (view.k + 1) * period - (time.perf_counter() - start)
                if lag > 0:
                    time.sleep(lag)
        except StopIteration as stop:  # the last tick's state was shown at the top of the loop
            return stop.value
