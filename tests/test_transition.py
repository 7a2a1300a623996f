"""controllers/transition.py: the phases every controller shares, the press law and its admittance, the
tangential motion left to the DS, and the checks on what a controller is given."""

import numpy as np
import pytest

from iiwa_wipe.controllers.modulation import ModulationParams
from iiwa_wipe.controllers.nominal_ds import paper_iiwa_ds
from iiwa_wipe.controllers.surfaces import Plane
from iiwa_wipe.controllers.transition import APPROACH, PRESS, WIPE, ContactParams, TransitionController
from iiwa_wipe.controllers.wipe import WipePattern

SURFACE = Plane(np.zeros(3), np.array([0.0, 0.0, 1.0]))
TARGET = np.array([0.0, 0.0, -0.003])


def controller(kind="modulated", **contact) -> TransitionController:
    ds = paper_iiwa_ds(TARGET, np.eye(3))
    return TransitionController(kind, ds, SURFACE, ModulationParams(), contact=ContactParams(**contact))


def test_the_phases_follow_the_first_contact_and_the_settling_time():
    c = controller(settle_s=0.3)
    x, v = np.array([0.0, 0.0, 0.1]), np.zeros(3)
    assert c.step(x, v, contact=False, t_s=0.0).phase == APPROACH
    out = c.step(x, v, contact=True, t_s=1.0, force_n=0.0, dt_s=0.005)
    assert out.phase == PRESS and c.t_contact == 1.0
    assert c.step(x, v, contact=False, t_s=1.29).phase == PRESS  # a lost contact does not go back
    assert c.step(x, v, contact=True, t_s=1.30).phase == WIPE
    assert np.allclose(c.target_m, TARGET)  # the wipe's offset starts at zero
    c.step(x, v, contact=True, t_s=1.30 + 0.5)
    assert np.linalg.norm(c.target_m[:2] - TARGET[:2]) > 0.01 and c.target_m[2] == TARGET[2]  # in the plane


def test_no_wipe_pattern_keeps_the_press():
    c = controller(wipe=WipePattern(pattern="none"))
    x, v = np.zeros(3), np.zeros(3)
    c.step(x, v, contact=True, t_s=0.0)
    assert c.step(x, v, contact=True, t_s=10.0).phase == PRESS


def test_the_press_regulates_the_reference_to_the_depth_critically_damped():
    c = controller(force_target_n=None, press_depth_m=0.003, press_omega_per_s=15.0)
    x, v = np.array([0.01, 0.0, 0.002]), np.array([0.02, 0.0, -0.05])
    c.step(x, v, contact=True, t_s=0.0)
    s = c.step(x, v, contact=True, t_s=0.01, dt_s=0.005).state
    w, gamma, vn = 15.0, 0.002, -0.05
    assert s.n_accel == pytest.approx(-2 * w * vn - w * w * (gamma + 0.003))
    assert s.accel[2] == pytest.approx(s.n_accel)  # on a plane, the normal acceleration is N itself
    f = c.ds(x, v)
    assert np.allclose(s.accel[:2], f[:2])  # the tangential motion is the DS's own


def test_the_admittance_integrates_the_force_error_within_its_bound():
    c = controller(force_target_n=15.0, force_gain_m_per_ns=2e-3, press_depth_m=0.003, depth_max_m=0.004)
    x, v = np.zeros(3), np.zeros(3)
    c.step(x, v, contact=True, t_s=0.0, force_n=15.0, dt_s=0.005)
    assert c.depth_m == pytest.approx(0.003)  # at the target: no change
    c.step(x, v, contact=True, t_s=0.005, force_n=5.0, dt_s=0.005)
    assert c.depth_m == pytest.approx(0.003 + 0.005 * 2e-3 * 10.0)  # too little force: deeper
    for k in range(200):
        c.step(x, v, contact=True, t_s=0.01 + 0.005 * k, force_n=0.0, dt_s=0.005)
    assert c.depth_m == pytest.approx(0.004)  # held at depth_max


def test_the_nominal_ds_approaches_on_f_and_the_modulated_ds_brakes_near_the_surface():
    x, v = np.array([0.0, 0.0, 0.02]), np.array([0.0, 0.0, -0.5])
    nominal, modulated = controller("nominal"), controller("modulated")
    f = nominal.ds(x, v)
    assert np.allclose(nominal.step(x, v, contact=False).state.accel, f)
    s = modulated.step(x, v, contact=False).state
    assert s.accel[2] > f[2] + 1.0  # inside rho, moving in at 0.5 m/s: the modulation decelerates


def test_a_controller_is_one_the_registry_knows_and_a_baseline_needs_its_axis():
    ds = paper_iiwa_ds(TARGET, np.eye(3))
    with pytest.raises(ValueError, match="controller must be one of"):
        TransitionController("pid", ds, SURFACE, ModulationParams())
    with pytest.raises(ValueError, match="needs"):
        TransitionController("hysteresis", ds, SURFACE, ModulationParams())


def test_every_built_in_controller_is_a_peer_of_a_plug_in():
    # the plug-in protocol: state in, tip acceleration out, the same as the loop's own step
    from iiwa_wipe.controllers.plugin import Controller, ControllerState
    from iiwa_wipe.controllers.transition import AxisPeer, DSPeer, PluginPeer
    from iiwa_wipe.sim.config import TrialConfig
    from iiwa_wipe.sim.trial.build import setup_trial

    x, v = np.array([0.6, 0.01, 0.23]), np.array([0.0, 0.0, -0.4])
    for kind, peer in (("modulated", DSPeer), ("nominal", DSPeer), ("hysteresis", AxisPeer), ("switched", AxisPeer)):
        a, b = (setup_trial(TrialConfig(controller=kind)).controller for _ in range(2))
        assert isinstance(a, Controller) and isinstance(a.peer, peer)
        for t, contact in ((0.0, False), (0.005, True), (0.010, True)):  # the approach, then the press
            f = a.ds(x, v)
            gamma, q1, _ = a.surface.normal_frame(x)
            state = ControllerState(
                t_s=t,
                dt_s=0.005,
                x_m=x,
                v_mps=v,
                contact=contact,
                force_n=5.0,
                gamma_m=gamma,
                normal=q1,
                vn_mps=float(q1 @ v),
                ds_accel=f,
                target_m=a.target_m,
                phase=a.phase,
                force_target_n=a.contact.force_target_n,
            )
            np.testing.assert_array_equal(a(state), b.step(x, v, contact, t, 5.0, 0.005).state.accel)
        assert a.phase == b.phase == PRESS and a.mode == b.mode
    assert isinstance(controller("modulated").peer, DSPeer) and controller("nominal").peer.modulated is False
    plug = TransitionController("pkg:Ctl", paper_iiwa_ds(TARGET, np.eye(3)), SURFACE, ModulationParams(),
                                plugin=lambda state: np.zeros(3))  # fmt: skip
    assert isinstance(plug.peer, PluginPeer) and plug.tick_law() is None
