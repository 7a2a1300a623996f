"""`wipe run --viewer`: a trial in MuJoCo's passive viewer, in real time (or `speed` times it)."""

from __future__ import annotations

import functools
import os
import subprocess
import sys
import time


class ViewerUnavailable(RuntimeError):
    """No display (or no viewer backend) to open MuJoCo's viewer on."""


# GLFW's initialisation, tried in a child process: where it fails, MuJoCo's viewer ends the process that
# tries it ("could not initialize GLFW"), so the parent only asks.
GLFW_PROBE = "import sys, glfw; sys.exit(0 if glfw.init() else 1)"


def viewer_problem() -> str | None:
    """Why MuJoCo's viewer cannot open here, or None where it can: no display, or GLFW cannot
    initialise on the one set (probed once a process for each display, in a child)."""
    display, wayland = os.environ.get("DISPLAY", ""), os.environ.get("WAYLAND_DISPLAY", "")
    if sys.platform.startswith("linux") and not (display or wayland):
        return "no display (DISPLAY and WAYLAND_DISPLAY are unset)"
    return glfw_problem(display, wayland)


@functools.cache
def glfw_problem(display: str, wayland: str) -> str | None:
    """GLFW's initialisation on this display, tried in a child process (None: it initialises)."""
    try:
        probe = subprocess.run([sys.executable, "-c", GLFW_PROBE], capture_output=True, text=True, timeout=60)
    except (OSError, subprocess.TimeoutExpired) as exc:
        return f"GLFW could not be tried ({type(exc).__name__}: {exc})"
    if probe.returncode != 0:
        said = (probe.stderr.strip().splitlines() or ["no message"])[-1]
        return f"GLFW cannot initialise on DISPLAY={display!r} WAYLAND_DISPLAY={wayland!r} ({said})"
    return None


def check_display() -> None:
    problem = viewer_problem()
    if problem is not None:
        raise ViewerUnavailable(
            f"{problem}: the MuJoCo viewer needs a display. Record the trial instead (--rerun save=FILE.rrd, or "
            "--out DIR for trial.mcap), or export the scene (wipe scene export) and open it where a display is"
        )


def view_trial(cfg, speed: float = 1.0):
    """Run the trial with the viewer open; returns its TrialResult (the same as run_trial's)."""
    if not speed > 0:
        raise ValueError(f"--speed must be > 0, got {speed}")
    check_display()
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
