"""Every scene loads and steps cleanly; the contact can bounce, the plastic tool less."""

import mujoco
import numpy as np
import pytest

from scenes.builder import build_scene
from scenes.materials import contact_pair
from scenes.surfaces import SurfaceSpec
from scenes.tools import METAL_TOOL, PLASTIC_TOOL, get_tool
from sim.config import DEFAULT_AIM
from sim.drop_test import drop_test, resting_contact_onsets
from sim.loop import HOME_Q

SCENES = [(t, s) for t in (METAL_TOOL, PLASTIC_TOOL) for s in DEFAULT_AIM]


@pytest.mark.parametrize("tool, kind", SCENES, ids=[f"{t.name}-{s}" for t, s in SCENES])
def test_scene_loads_and_steps_with_noise_without_warnings(tool, kind):
    scene = build_scene(tool, SurfaceSpec(kind, DEFAULT_AIM[kind]))
    m, d = scene.model, mujoco.MjData(scene.model)
    d.qpos[scene.joint_qpos_adr] = HOME_Q
    rng = np.random.default_rng(0)
    for _ in range(400):
        d.act[scene.pos_act_adr] = HOME_Q + rng.normal(scale=0.01, size=7)  # servo references
        d.ctrl[:] = 0.0
        mujoco.mj_step(m, d)
    assert np.all(np.isfinite(d.qpos))
    assert sum(w.number for w in d.warning) == 0
    assert np.max(np.abs(d.qpos[scene.joint_qpos_adr] - HOME_Q)) < 0.05  # the servo holds the arm
    assert len(scene.pin_model.names) == 8


@pytest.mark.parametrize("kind", list(DEFAULT_AIM))
def test_drop_test_metal_bounces_and_plastic_bounces_less(kind):
    surface = SurfaceSpec(kind, DEFAULT_AIM[kind])
    metal = drop_test(METAL_TOOL, surface, speed_mps=0.3)
    plastic = drop_test(PLASTIC_TOOL, surface, speed_mps=0.3)
    assert metal.speed_in_mps == pytest.approx(0.3, rel=0.01)
    assert 0.3 <= metal.restitution <= 0.5
    assert 0.02 < plastic.restitution < metal.restitution


@pytest.mark.parametrize("tool", [METAL_TOOL, PLASTIC_TOOL], ids=lambda t: t.name)
def test_tool_resting_on_the_plate_stays_in_contact(tool):
    """Regression: with a uniform contact impedance (solimp d0 = 0.95) the metal tool resting under its
    own weight opened and closed its contact every 2 ms forever; the low impedance over the first
    0.1 mm of penetration lets it come to rest."""
    assert resting_contact_onsets(tool, SurfaceSpec("plane", DEFAULT_AIM["plane"])) == 0


def test_unknown_names_list_what_exists():
    with pytest.raises(KeyError, match="metal"):
        get_tool("wood")
    with pytest.raises(KeyError, match="plastic-on-metal"):
        contact_pair("wood", "metal")
    with pytest.raises(ValueError, match="fender"):
        SurfaceSpec("torus", (0, 0, 0)).distance_function()
