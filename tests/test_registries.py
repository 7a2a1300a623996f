"""The registries (iiwa_wipe/registry.py): one idiom for every kind. A throw-away entry of each kind,
registered from a temporary module as a user's own module would register it, is found by a trial
without any other file touched; and every registered robot x surface x tool x controller builds and
steps one control tick."""

import importlib
import itertools
import sys

import numpy as np
import pytest

from iiwa_wipe.controllers.transition import CONTROLLERS
from iiwa_wipe.registry import Registry
from iiwa_wipe.robots import ROBOTS, get_robot
from iiwa_wipe.scenes.materials import MATERIALS, PAIRS
from iiwa_wipe.scenes.surfaces import SURFACES
from iiwa_wipe.scenes.tools import TOOLS
from iiwa_wipe.sim.config import TrialConfig
from iiwa_wipe.sim.metrics import METRICS
from iiwa_wipe.sim.record.sinks import SINKS
from iiwa_wipe.sim.stages import STAGES

SHORT = {"start": {"lateral_m": [0.01, 0.01], "height_min_m": 0.08, "height_max_m": 0.09},
         "wipe": {"duration_s": 0.1}, "contact": {"settle_s": 0.05}, "approach_timeout_s": 0.6}  # fmt: skip


def test_a_registry_refuses_a_second_entry_and_names_the_known_ones():
    things = Registry("thing")
    things.register("a", 1)
    assert things.register("a", 1) == 1  # the same entry again (a module imported twice)
    with pytest.raises(ValueError, match="thing 'a' is registered already"):
        things.register("a", 2)

    @things.register("b")
    def b():
        return 2

    assert b() == 2 and things["b"] is b and list(things) == ["a", "b"] and "b" in things
    with pytest.raises(ValueError, match="unknown thing 'c'; things: a, b"):
        things["c"]
    things.unregister("b")
    assert things.names() == ("a",)


# One module, as a user would write it: an arm (the UR5's description under another name), a surface
# (the plate's geometry at another aim point), a material and its contact pair, a tool of that material,
# a baseline controller (Martino's reach law under another name), a fault stage (a link that counts
# what it carries), a metric and a sink. Each is its definition and one `register` call.
THROWAWAY = """
from dataclasses import replace
from pathlib import Path

from iiwa_wipe.controllers.baselines.axis import ReachAxis, ReachParams
from iiwa_wipe.controllers.transition import CONTROLLERS, ControllerEntry
from iiwa_wipe.robots import ROBOTS, RobotSpec
from iiwa_wipe.robots.ur5 import spec as ur5
from iiwa_wipe.scenes.materials import MATERIALS, PAIRS, METAL_ON_METAL, Elastic
from iiwa_wipe.scenes.surfaces import SURFACES
from iiwa_wipe.scenes.tools import METAL_TOOL, TOOLS
from iiwa_wipe.sim.metrics import METRICS
from iiwa_wipe.sim.record.sinks import SINKS
from iiwa_wipe.sim.stages.link import DirectLink
from iiwa_wipe.sim.stages.registry import STAGES

ARM = replace(ur5.ARM, name="throwaway_arm")
SPEC = replace(ur5.SPEC, name="throwaway_arm", mjcf_xml=ARM.mjcf_xml, pinocchio=ARM.pinocchio)
ROBOTS.register("throwaway_arm", __name__)

SURFACES.register("throwaway_surface", replace(SURFACES["plate"], aim_m=(0.55, 0.05, 0.15)))

MATERIALS.register("throwaway_material", Elastic(70e9, 0.33))
PAIRS.register(("throwaway_material", "metal"), replace(METAL_ON_METAL, restitution=0.5))
TOOLS.register("throwaway_tool", replace(METAL_TOOL, name="throwaway_tool", material="throwaway_material"))


class ThrowawayAxis(ReachAxis):
    pass


CONTROLLERS.register("throwaway_controller", ControllerEntry(ThrowawayAxis, ReachParams))

CARRIED = []


class CountingLink(DirectLink):
    def send(self, tick, command, in_contact):
        CARRIED.append(tick)
        return command


@STAGES.register("throwaway_link", slot="link")
def counting_link(cfg, ctx):
    return CountingLink() if cfg.seed == 4243 else None


@METRICS.register("throwaway_samples", meaning="the physics steps recorded")
def samples(s):
    return int(s.n)


class LineSink:
    def __init__(self, path):
        self.path = path

    def write(self, result):
        Path(self.path).write_text(f"{result.control.time_s.size} ticks\\n")


SINKS.register("throwaway_sink", lambda folder, label, meta: LineSink(Path(folder) / "trial.txt"),
               file="trial.txt", required=True, share_of_mcap=0.01)
"""

KINDS = [
    (ROBOTS, "throwaway_arm"), (SURFACES, "throwaway_surface"), (MATERIALS, "throwaway_material"),
    (PAIRS, ("throwaway_material", "metal")), (TOOLS, "throwaway_tool"), (CONTROLLERS, "throwaway_controller"),
    (STAGES, "throwaway_link"), (METRICS, "throwaway_samples"), (SINKS, "throwaway_sink"),
]  # fmt: skip


@pytest.fixture
def throwaway(tmp_path, monkeypatch):
    """The throw-away module, imported from a temporary folder; its entries removed after the test."""
    (tmp_path / "throwaway_kinds.py").write_text(THROWAWAY)
    monkeypatch.syspath_prepend(str(tmp_path))
    module = importlib.import_module("throwaway_kinds")
    yield module
    for registry, name in KINDS:
        registry.unregister(name)
    sys.modules.pop("throwaway_kinds")


@pytest.mark.timeout(300)
def test_a_thing_of_each_kind_is_its_definition_and_one_registration(throwaway, tmp_path):
    from iiwa_wipe.experiments.trial_folder import trial_files, write_results
    from iiwa_wipe.sim.trial.build import build_trial
    from iiwa_wipe.sim.trial.loop import run_trial

    for registry, name in KINDS:
        assert name in registry
    cfg = TrialConfig.model_validate(
        {**SHORT, "robot": "throwaway_arm", "scene": "throwaway_surface", "tool": "throwaway_tool",
         "controller": "throwaway_controller", "seed": 4243}
    )  # fmt: skip
    trial = build_trial(cfg)
    assert trial.scene.robot.name == "throwaway_arm" and trial.scene.tool.material == "throwaway_material"
    assert type(trial.controller.axis).__name__ == "ThrowawayAxis"
    assert type(trial.stages.link).__name__ == "CountingLink"
    np.testing.assert_allclose(cfg.surface_spec().position_m, (0.55, 0.05, 0.15))
    result = run_trial(cfg, trial=trial)
    assert throwaway.CARRIED == list(range(result.control.time_s.size))  # the stage carried every command
    assert result.metrics["throwaway_samples"] == result.physics.time_s.size > 0
    (tmp_path / "out").mkdir()
    record, _ = write_results(tmp_path / "out", result, setup="s", trial=0, sinks=("throwaway_sink",))
    assert (tmp_path / "out" / "trial.txt").read_text() == f"{result.control.time_s.size} ticks\n"
    assert "trial.txt" in trial_files() and record["throwaway_samples"] == result.physics.time_s.size


def _one_tick(cfg: TrialConfig):
    from iiwa_wipe.sim.trial.loop import trial_ticks

    ticks = trial_ticks(cfg, driven=True)
    before = next(ticks)
    after = ticks.send(None)
    ticks.close()
    return before, after


COMBINATIONS = list(itertools.product(ROBOTS, SURFACES, TOOLS))


@pytest.mark.timeout(600)
@pytest.mark.parametrize(("robot", "surface", "tool"), COMBINATIONS)
def test_every_registered_robot_surface_tool_and_controller_steps_a_tick(robot, surface, tool):
    for controller in CONTROLLERS:
        cfg = TrialConfig.model_validate({**SHORT, "robot": robot, "scene": surface, "tool": tool,
                                          "controller": controller})  # fmt: skip
        before, after = _one_tick(cfg)
        assert before.k == -1 and after.k == 0, (robot, surface, tool, controller)
        assert np.all(np.isfinite(after.q)) and np.all(np.isfinite(after.x_cmd)), (robot, surface, tool, controller)
        assert after.q.size == before.q.size == get_robot(robot).nq
