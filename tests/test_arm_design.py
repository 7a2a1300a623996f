"""The baselines designed for this arm: the design figures, Appendix A's reference, the approach with the
modulated DS up to each law's hand-over, and the campaign rows that use them."""

import math

import numpy as np
import pytest

from iiwa_wipe.controllers.baselines.axis import HysteresisAxis, HysteresisParams, SwitchedAxis, SwitchedParams
from iiwa_wipe.controllers.baselines.heck import HeckGains, gauss_stable
from iiwa_wipe.controllers.modulation import ModulationParams
from iiwa_wipe.controllers.nominal_ds import paper_iiwa_ds
from iiwa_wipe.controllers.surfaces import Plane
from iiwa_wipe.controllers.transition import TransitionController
from iiwa_wipe.experiments.campaign import load_campaign
from iiwa_wipe.experiments.studies.arm_design import arm_design, carloni_on_axis, round_up
from iiwa_wipe.sim.config import TrialConfig
from iiwa_wipe.sim.trial import build

DT = 0.005


@pytest.fixture(scope="module")
def design():
    return arm_design(carloni_basins=False)


@pytest.mark.parametrize("path", ["experiments/campaigns/compare.toml", "experiments/campaigns/robustness.toml"])
def test_campaign_rows_carry_the_computed_design(design, path):
    fig, heck = design["design_figures"], design["heck"]
    cfg = load_campaign(path)
    designed = [n for n in cfg.setups if "_arm-" in n]
    assert {n.split("-")[0] for n in designed} == {"hysteresis_arm", "switched_arm", "switched_wrist_arm"}
    for name in designed:
        run = next(r.name for r in cfg.runs().values() if r.setup == name)
        b = cfg.trial_config(run, 0).baselines
        if name.startswith("hysteresis_arm"):
            assert b.hysteresis.k_env_n_per_m == fig["k_axis_n_per_m"]
            assert b.hysteresis.b_env_ns_per_m == fig["b_axis_ns_per_m"]
            assert b.hysteresis.approach == "modulated"
        elif name.startswith("switched_wrist_arm"):
            assert b.switched.profile == "appendix_a" and b.switched.b_f_ns_per_m == heck["b_f_wrist_design"]
        elif name.startswith("switched_arm"):
            assert b.switched.profile == "appendix_a" and b.switched.b_f_ns_per_m == heck["b_f_design"]
        if name.startswith("switched"):  # Heck's own threshold: the hand-over is at the first contact
            assert b.switched.contact_threshold_n == SwitchedParams.contact_threshold_n
    # (3a)'s gains and Appendix A's estimates default to the same design
    p = SwitchedParams()
    assert (p.kp_n_per_m, p.kd_ns_per_m) == pytest.approx((heck["kp_n_per_m"], heck["kd_ns_per_m"]))
    assert (p.k_e_hat_n_per_m, p.b_e_hat_ns_per_m) == (fig["k_axis_n_per_m"], fig["b_axis_ns_per_m"])


def test_design_figures_are_the_measured_axis(design):
    fig = design["design_figures"]
    for f in design["axis"]:
        assert f["servo_stiffness_n_per_m"] == pytest.approx(fig["k_axis_n_per_m"], rel=0.05)
        assert f["servo_damping_ns_per_m"] == pytest.approx(fig["b_axis_ns_per_m"], rel=0.05)
        assert f["omega_arm_per_s"] == pytest.approx(math.sqrt(f["servo_stiffness_n_per_m"] / f["normal_mass_kg"]))
        # the contact is a spring-damper of rate 1/timeconst on the colliding mass (0.5 ms: 4e6 1/s^2)
        assert f["contact_stiffness_n_per_m"] / f["normal_mass_kg"] == pytest.approx(4e6)
        assert f["series_stiffness_n_per_m"] == pytest.approx(f["servo_stiffness_n_per_m"], rel=1e-3)


def test_theorem_1_bounds_b_f_on_the_steel_contact_only(design):
    h = design["heck"]
    assert h["servo_model"]["b_f_min"] == 0.0 and h["servo_model"]["visible_eigenvector_at_0"]
    m = 6.0
    for c in h["steel_contact"]:
        b_min = c["b_f_min"]

        def stable(b_f, c=c):
            return gauss_stable(
                HeckGains.from_physical(
                    m, 0.0, c["k_e_n_per_m"], c["b_e_ns_per_m"], h["kp_n_per_m"], h["kd_ns_per_m"], 1.0, b_f
                )
            )

        assert not stable(0.999 * b_min) and stable(1.001 * b_min)
        assert not stable(5.0)  # Heck's own b_f: Lambda far above 1 on the steel contact
    assert h["b_f_design"] == round_up(max(c["b_f_min"] for c in h["steel_contact"]))
    assert h["b_f_design"] >= max(c["b_f_min"] for c in h["steel_contact"])
    assert round_up(3.213e5) == 3.3e5 and round_up(16.44) == 17 and round_up(0.0) == 0.0


def test_carloni_arm_design_admits_the_modulated_contact_speed():
    arm = carloni_on_axis(HysteresisParams(k_env_n_per_m=6300.0, b_env_ns_per_m=310.0, approach="modulated"))
    assert arm["q_positive"] and 0 < arm["gamma1_n"] < arm["gamma2_n"] < 15.0
    delta = abs(TrialConfig().modulation.delta_mps)
    assert delta < arm["x2star_mps"]  # the approach the design row uses stays below x_2^*


def test_hysteresis_arm_design_starts_h_cl_in_position_control():
    axis = HysteresisAxis(HysteresisParams(k_env_n_per_m=6300.0, b_env_ns_per_m=310.0, approach="modulated"), 15.0)
    assert axis.modulated_approach
    a = axis.accel(0.0, 0.01, 0.5 * axis.gamma1_n)  # at the hand-over: the PD toward x_1^d (q = 0)
    assert a > 0 and axis.mode == 0
    axis.accel(0.0, 0.0, 1.01 * axis.gamma2_n)
    assert axis.mode == 1 and axis.switches == 1
    with pytest.raises(ValueError, match="approach"):
        HysteresisAxis(HysteresisParams(approach="fly"), 15.0)


def _switched(**kw) -> SwitchedAxis:
    return SwitchedAxis(SwitchedParams(profile="appendix_a", dt_s=DT, **kw), 15.0)


def test_appendix_a_glues_the_force_reference_at_contact():
    axis = _switched(b_f_ns_per_m=5.0)
    p = SwitchedParams()
    assert axis.reference is None
    assert axis.accel(0.0, 0.01, 2.0) is not None  # the hand-over: (A.1) starts from the profile's state
    fd0 = p.k_e_hat_n_per_m * 0.0 + p.b_e_hat_ns_per_m * 0.01  # k^_e x_d + b^_e xdot_d = 3.1 N
    fd_dot0 = p.k_e_hat_n_per_m * 0.01  # + b^_e xddot_d, xddot_d taken as 0
    g = p.gamma1_per_s
    fd_dot1 = fd_dot0 + DT * (-2 * g * fd_dot0 - g * g * (fd0 - 15.0))
    assert axis.reference[0] == pytest.approx(fd0 + DT * fd_dot1)
    assert axis.reference[2] > 0.0  # x_d moves on into the surface with the profile's speed
    assert p.k_e_hat_n_per_m * axis.reference[2] + p.b_e_hat_ns_per_m * axis.reference[3] == pytest.approx(
        axis.reference[0]
    )  # (4) holds along the reference
    # held in contact, F_d settles at the target and x_d at F_d / k^_e (the mapping (4))
    for _ in range(2000):
        axis.accel(axis.reference[2], axis.reference[3], 15.0)
    assert axis.reference[0] == pytest.approx(15.0, abs=1e-6)
    assert axis.reference[2] == pytest.approx(15.0 / p.k_e_hat_n_per_m, rel=1e-6)
    assert axis.mode == 1 and axis.switches == 1


def test_appendix_a_damping_is_implicit_and_3a_tracks_x_d_after_a_loss():
    b_f, m = 3.3e5, 6.0
    axis = _switched(b_f_ns_per_m=b_f)
    v = 0.01
    a = axis.accel(0.0, v, 5.0)
    fd = axis.reference[0]
    u0 = fd + (fd - 5.0)  # k_f = 1
    v_next = (v + DT * (u0 - 5.0) / m) / (1 + DT * b_f / m)  # the damped update, exact in b_f
    assert v + DT * a == pytest.approx(v_next)
    assert abs(v_next) < v  # an explicit step would reverse it to about -2.7 m/s (b_f dt / m = 275)
    # the contact is lost: (3a) pulls the tool back toward x_d, which lies in the surface
    a_free = axis.accel(-0.001, 0.0, 0.0)
    assert axis.mode == 0 and a_free > 0 and axis.switches == 1


def test_designed_laws_leave_the_approach_to_the_modulation():
    surface = Plane(np.zeros(3), np.array([0.0, 0.0, 1.0]))
    frame = np.eye(3)
    ds = paper_iiwa_ds(np.array([0.0, 0.0, -0.003]), frame)
    x, v = np.array([0.0, 0.0, 0.03]), np.array([0.0, 0.0, -0.3])  # inside the transition region
    ref = TransitionController("modulated", ds, surface, ModulationParams(), frame=frame).step(x, v, False)
    for kind, axis in (
        ("switched", _switched(b_f_ns_per_m=5.0)),
        ("hysteresis", HysteresisAxis(HysteresisParams(approach="modulated"), 15.0)),
    ):
        ctl = TransitionController(kind, ds, surface, ModulationParams(), frame=frame, axis=axis)
        out = ctl.step(x, v, False, force_n=5.0)  # a force reading before contact does not hand over
        assert np.allclose(out.state.accel, ref.state.accel) and out.state.weight == ref.state.weight
        assert axis.switches == 0
        at = ctl.step(np.array([0.0, 0.0, 0.0]), np.array([0.0, 0.0, -0.002]), True, 0.0, force_n=0.5, dt_s=DT)
        assert at.phase == 1 and at.state.weight == 1.0  # the loop's first contact: the law's own N
        assert kind == "hysteresis" or axis.reference is not None
    plain = TransitionController(
        "switched", ds, surface, ModulationParams(), frame=frame, axis=SwitchedAxis(SwitchedParams(), 15.0)
    )
    assert not np.allclose(plain.step(x, v, False).state.accel, ref.state.accel)  # as printed: the DS unmodulated


def test_appendix_a_config_is_checked():
    with pytest.raises(ValueError, match="profile"):
        TrialConfig(controller="switched", baselines={"switched": {"profile": "planned"}})
    with pytest.raises(ValueError, match="gamma1_per_s"):
        TrialConfig(controller="switched", baselines={"switched": {"profile": "appendix_a", "gamma1_per_s": 500.0}})
    cfg = TrialConfig(controller="switched", baselines={"switched": {"profile": "appendix_a"}})
    assert build.normal_axis(cfg).params.dt_s == cfg.control_dt_s
