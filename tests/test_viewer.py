"""`wipe run --viewer`: the trial it shows is run_trial's, and without a display it says so."""

import mujoco.viewer
import pytest
from typer.testing import CliRunner

from iiwa_wipe.experiments.cli import app
from iiwa_wipe.sim import viewer
from iiwa_wipe.sim.config import TrialConfig
from iiwa_wipe.sim.trial.loop import run_trial
from iiwa_wipe.sim.viewer import view_trial

runner = CliRunner()


class FakeViewer:
    def __init__(self):
        self.syncs = 0

    def sync(self):
        self.syncs += 1

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False


def test_the_viewer_runs_the_same_trial_in_real_time(monkeypatch):
    fake = FakeViewer()
    monkeypatch.setenv("DISPLAY", ":0")
    monkeypatch.setattr(viewer, "glfw_problem", lambda display, wayland: None)  # a display GLFW initialises on
    monkeypatch.setattr(mujoco.viewer, "launch_passive", lambda model, data: fake)
    cfg = TrialConfig(seed=3, wipe={"duration_s": 0.2})
    result = view_trial(cfg, speed=100.0)
    assert result.metrics == run_trial(cfg).metrics
    assert fake.syncs == result.control.time_s.size + 1  # every tick, and the start


def test_without_a_display_the_viewer_gives_a_clear_error(monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    r = runner.invoke(app, ["run", "--viewer"])
    assert r.exit_code == 2 and "no display" in r.output and "Traceback" not in r.output


def test_a_viewer_that_cannot_open_names_the_reason(monkeypatch):
    def broken(model, data):
        raise RuntimeError("could not initialize GLFW")

    monkeypatch.setenv("DISPLAY", ":99")
    monkeypatch.setattr(viewer, "glfw_problem", lambda display, wayland: None)  # GLFW initialises, the viewer fails
    monkeypatch.setattr(mujoco.viewer, "launch_passive", broken)
    r = runner.invoke(app, ["run", "--viewer"])
    assert r.exit_code == 2 and "cannot open the MuJoCo viewer: RuntimeError: could not initialize GLFW" in r.output


@pytest.mark.timeout(120)
def test_a_display_glfw_cannot_use_is_found_in_a_child_and_this_process_goes_on(monkeypatch):
    monkeypatch.setenv("DISPLAY", ":97")  # no X server there: GLFW's init fails (in the child that tries it)
    r = runner.invoke(app, ["run", "--viewer"])
    assert r.exit_code == 2 and "GLFW cannot initialise on DISPLAY=':97'" in r.output and "Traceback" not in r.output
