"""Every scene loads and steps cleanly; the contact can bounce, the plastic tool less."""

import mujoco
import numpy as np
import pytest

from iiwa_wipe.robots import DEFAULT, get_robot
from iiwa_wipe.scenes.builder import build_scene
from iiwa_wipe.scenes.materials import RestitutionUnreachable, calibrate_dampratio, contact_pair, hertz_impact
from iiwa_wipe.scenes.surfaces import SURFACES, SurfaceSpec
from iiwa_wipe.scenes.tools import METAL_TOOL, PLASTIC_TOOL, get_tool
from iiwa_wipe.sim.droptest.tool import drop_test, resting_contact_onsets

HOME_Q = get_robot(DEFAULT).home_q

SCENES = [(t, s) for t in (METAL_TOOL, PLASTIC_TOOL) for s in SURFACES]


@pytest.mark.parametrize("tool, kind", SCENES, ids=[f"{t.name}-{s}" for t, s in SCENES])
def test_scene_loads_and_steps_with_noise_without_warnings(tool, kind):
    scene = build_scene(tool, SurfaceSpec(kind=kind, position_m=SURFACES[kind].aim_m))
    m, d = scene.model, mujoco.MjData(scene.model)
    d.qpos[scene.joint_qpos_adr] = HOME_Q
    rng = np.random.default_rng(0)
    for _ in range(400):
        d.act[scene.pos_act_adr] = HOME_Q + rng.normal(scale=0.01, size=HOME_Q.size)  # servo references
        d.ctrl[:] = 0.0
        mujoco.mj_step(m, d)
    assert np.all(np.isfinite(d.qpos))
    assert sum(w.number for w in d.warning) == 0
    assert np.max(np.abs(d.qpos[scene.joint_qpos_adr] - HOME_Q)) < 0.05  # the servo holds the arm
    assert len(scene.pin_model.names) == 8


SPEEDS = (0.005, 0.01, 0.03, 0.1, 0.3, 1.0)


@pytest.mark.parametrize("tool, kind", SCENES, ids=[f"{t.name}-{s}" for t, s in SCENES])
def test_zero_gravity_restitution_holds_its_target_at_every_speed(tool, kind):
    """The issue's target: each rigid pair within +-0.1 of its e from 5 mm/s to 1 m/s, in every onset phase."""
    surface = SurfaceSpec(kind=kind, position_m=SURFACES[kind].aim_m)
    target = contact_pair(tool.material, surface.material).restitution
    for speed in SPEEDS:
        r = drop_test(tool, surface, speed_mps=speed, gravity=False)
        assert r.speed_in_mps == pytest.approx(speed, rel=1e-6)  # no fall first, no clamp
        assert r.target_restitution == target
        assert abs(r.restitution - target) < 0.01  # calibrated on the mean over the onset phases
        assert target - 0.1 < r.restitution_min <= r.restitution_max < target + 0.1
        assert r.contact_ms is not None and 1.0 <= r.contact_ms <= 2.5


def test_restitution_does_not_depend_on_speed_and_metal_rebounds_more_than_plastic():
    surface = SurfaceSpec(kind="plane", position_m=SURFACES["plate"].aim_m)
    metal = [drop_test(METAL_TOOL, surface, v, gravity=False).restitution for v in (0.005, 1.0)]
    plastic = [drop_test(PLASTIC_TOOL, surface, v, gravity=False).restitution for v in (0.005, 1.0)]
    assert metal[0] == pytest.approx(metal[1], abs=1e-3) and plastic[0] == pytest.approx(plastic[1], abs=1e-3)
    assert plastic[0] < metal[0]
    heavy = drop_test(METAL_TOOL, surface, 0.3, gravity=False, pair=contact_pair("metal", "metal", restitution=0.2))
    assert heavy.restitution == pytest.approx(0.2, abs=0.01)  # an override is calibrated the same way


def test_under_gravity_slow_drops_report_what_the_weight_does():
    surface = SurfaceSpec(kind="plane", position_m=SURFACES["plate"].aim_m)
    fast = drop_test(METAL_TOOL, surface, 1.0, gravity=True)
    slow = drop_test(METAL_TOOL, surface, 0.005, gravity=True)
    assert fast.restitution == pytest.approx(0.6, abs=0.02)  # the weight is negligible at 1 m/s
    assert slow.gravity and slow.restitution != pytest.approx(0.6, abs=0.05)  # and not at 5 mm/s
    # Hertz: t_c ~ v^(-1/5); the linear model's duration does not change with speed
    assert slow.hertz_contact_ms / fast.hertz_contact_ms == pytest.approx(200**0.2, rel=1e-9)


def test_calibration_and_its_limits():
    zeta = calibrate_dampratio(0.6, 0.0005, 0.00025, 0.3, 0.4)
    assert 0 < zeta < 0.3
    assert calibrate_dampratio(0.4, 0.0005, 0.00025, 0.3, 0.4) > zeta  # more damping, less rebound
    with pytest.raises(RestitutionUnreachable, match="lowest"):
        calibrate_dampratio(0.2, 0.00025, 0.00025, 0.3, 0.4)  # tau = dt: e >= 0.31 at best
    with pytest.raises(ValueError, match="physics step"):
        contact_pair("metal", "metal", timeconst_s=0.0001).mujoco_params(0.00025)
    with pytest.raises(ValueError, match="restitution"):
        contact_pair("metal", "metal", restitution=1.2)


def test_hertz_estimate_of_a_steel_ball():
    # Johnson's closed form, checked by hand: E* = 115.8 GPa for steel on steel
    duration, force = hertz_impact("metal", "metal", 0.012, 0.66, 0.3)
    assert duration == pytest.approx(2.8e-4, rel=0.05) and 300 < force < 3000


@pytest.mark.parametrize("tool", [METAL_TOOL, PLASTIC_TOOL], ids=lambda t: t.name)
@pytest.mark.parametrize("kind", list(SURFACES))
def test_tool_resting_on_the_surface_stays_in_contact(tool, kind):
    """Regression: with a uniform impedance of 0.5 or more the tool resting under its own weight opened
    and closed its contact about 450 times a second (a limit cycle of the time step); d = 0.3 rests."""
    assert resting_contact_onsets(tool, SurfaceSpec(kind=kind, position_m=SURFACES[kind].aim_m)) == 0


def test_unknown_names_list_what_exists():
    with pytest.raises(ValueError, match="unknown tool 'wood'; tools: metal"):
        get_tool("wood")
    with pytest.raises(KeyError, match="plastic-on-metal"):
        contact_pair("wood", "metal")
    with pytest.raises(ValueError, match="fender"):
        SurfaceSpec(kind="torus", position_m=(0, 0, 0)).distance_function()
