"""sim/trial/build.py: a trial is built once (`build_trial`), and the loop, the metrics, the MCAP and
Rerun writers and the env read that Trial, never building a part of it again."""

import numpy as np
import pytest

from iiwa_wipe.scenes.surfaces import SurfaceSpec
from iiwa_wipe.sim.config import TrialConfig
from iiwa_wipe.sim.stages import DirectLink, IdealSensor, ToolLoad
from iiwa_wipe.sim.trial.build import Trial, build_trial, max_ticks, scene_for, setup_trial
from iiwa_wipe.sim.trial.loop import run_trial

SHORT = {"start": {"lateral_m": [0.01, 0.01], "height_min_m": 0.08, "height_max_m": 0.09},
         "wipe": {"duration_s": 0.2}, "contact": {"settle_s": 0.1}, "approach_timeout_s": 0.5}  # fmt: skip


@pytest.fixture
def surfaces_made(monkeypatch):
    """How many times a surface's distance function is made (every surface part starts as one)."""
    made = []
    real = SurfaceSpec.distance_function

    def counted(self):
        made.append(self.kind)
        return real(self)

    monkeypatch.setattr(SurfaceSpec, "distance_function", counted)
    return made


def test_build_trial_makes_every_part_and_its_stages():
    cfg = TrialConfig.model_validate(SHORT)
    trial = build_trial(cfg)
    assert isinstance(trial, Trial) and trial.max_ticks == max_ticks(cfg) > 0
    assert isinstance(trial.stages.sensor, IdealSensor) and isinstance(trial.stages.link, DirectLink)
    assert isinstance(trial.stages.load, ToolLoad)
    assert setup_trial(cfg).stages is None  # the parts alone, for what runs no loop
    with pytest.raises(ValueError, match="from build_trial"):
        run_trial(cfg, trial=setup_trial(cfg))
    np.testing.assert_array_equal(trial.q0, setup_trial(cfg).q0)  # the same start, drawn from the seed


def test_the_loop_and_every_writer_read_the_trial_and_rebuild_nothing(surfaces_made, tmp_path):
    from iiwa_wipe.sim.record.mcap_write import write_trial_mcap
    from iiwa_wipe.sim.record.rerun import RerunTarget, record_trial

    cfg = TrialConfig.model_validate(SHORT)
    scene = scene_for(cfg)
    trial = build_trial(cfg, scene)
    built = len(surfaces_made)
    assert built == 1  # the true surface, which the start, the model and the metrics share
    result = run_trial(cfg, trial=trial)  # the loop and the metrics
    write_trial_mcap(tmp_path / "trial.mcap", result)
    record_trial(RerunTarget.parse(f"save={tmp_path / 'trial.rrd'}"), result)
    assert len(surfaces_made) == built and result.surfaces == (trial.true_surface, trial.controller_surface)


def test_the_env_reads_the_trial_it_runs(surfaces_made):
    import gymnasium as gym

    env = gym.make("iiwa_wipe/Wipe-v0", config=SHORT)  # its scene, built here
    n = len(surfaces_made)
    build_trial(TrialConfig.model_validate(SHORT))
    per_trial = len(surfaces_made) - n
    n = len(surfaces_made)
    env.reset(seed=0)  # one trial built: no surface made for the observations beside it
    assert len(surfaces_made) - n == per_trial
    n = len(surfaces_made)
    for _ in range(5):
        env.step(np.zeros(3))
    assert len(surfaces_made) == n
    env.close()


@pytest.fixture
def constructions(monkeypatch):
    """How many times each of a trial's parts is made: every part function of build.py, the scene
    builder, the surfaces, the start state, the IK, the controller, the axis limits, the bounce rules and
    each stage factory, counted by name."""
    import collections
    import dataclasses

    from iiwa_wipe.controllers.ik import DampedLeastSquaresIK
    from iiwa_wipe.controllers.transition import TransitionController
    from iiwa_wipe.scenes import builder
    from iiwa_wipe.sim.stages import STAGES, discover
    from iiwa_wipe.sim.trial import build

    made = collections.Counter()

    def counted(name, fn):
        def wrapper(*args, **kwargs):
            made[name] += 1
            return fn(*args, **kwargs)

        return wrapper

    for name in ("panel", "elastic_joints", "servo", "modulation_params", "contact_pair", "contact_params",
                 "normal_axis", "plugin", "bounce_rules", "trial_surfaces", "_start_state", "start_axis_limits",
                 "contact_normal_row", "trial_stages"):  # fmt: skip
        monkeypatch.setattr(build, name, counted(name, getattr(build, name)))
    monkeypatch.setattr(builder, "build_scene", counted("build_scene", builder.build_scene))
    for cls in (DampedLeastSquaresIK, TransitionController):
        monkeypatch.setattr(cls, "__init__", counted(cls.__name__, cls.__init__))
    discover()
    for name, factory in STAGES.items():
        monkeypatch.setitem(STAGES._entries, name, dataclasses.replace(factory, make=counted(name, factory.make)))
    monkeypatch.setattr(build, "_SCENES", type(build._SCENES)())  # a fresh scene cache: the scene is built here
    return made


def test_build_trial_makes_each_part_once_and_nothing_after_it_makes_one_again(constructions, tmp_path):
    from iiwa_wipe.experiments.trial_folder import write_results
    from iiwa_wipe.sim.record.sinks import SINKS

    cfg = TrialConfig.model_validate({**SHORT, "faults": {"sensor": {"noise_n": 0.1}, "link": {"delay_ticks": 1}},
                                      "modulation": {"state": "measured"}})  # fmt: skip
    result = run_trial(cfg)  # build_trial, the loop, the metrics
    write_results(tmp_path, result, setup="s", trial=0, sinks=tuple(SINKS))  # every sink's file
    assert (tmp_path / "trial.mcap").is_file() and (tmp_path / "trial.rrd").is_file()
    expected = {
        "panel", "elastic_joints", "servo", "modulation_params", "contact_pair", "contact_params", "normal_axis",
        "plugin", "bounce_rules", "trial_surfaces", "_start_state", "start_axis_limits", "contact_normal_row",
        "trial_stages", "build_scene", "DampedLeastSquaresIK", "TransitionController",
        "faulted_sensor", "faulty_link", "measured_state",  # the stages this config turns on, each asked once
    }  # fmt: skip
    assert expected <= set(constructions), expected - set(constructions)
    assert {name: n for name, n in constructions.items() if n != 1} == {}
