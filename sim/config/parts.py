"""The trial config's parts: the modulation, the start region, the wipe, the contact, the baselines, the
faults, the sheet and the joints, each a closed model whose defaults come from the parameter dataclass
it builds."""

from __future__ import annotations

import math
from typing import Literal

from pydantic import Field, model_validator

from iiwa_wipe.controllers.baselines.axis import (
    HysteresisParams,
    ReachParams,
    SwitchedParams,
)
from iiwa_wipe.controllers.modulation import ModulationParams
from iiwa_wipe.controllers.transition import ContactParams
from iiwa_wipe.controllers.wipe import WipePattern
from iiwa_wipe.sim.config.fields import Int, Num, Strict, renamed

_MOD = ModulationParams()


class ModulationConfig(Strict):
    """The paper's modulation parameters (see controllers/modulation.py for their conditions; the
    defaults are ModulationParams')."""

    rho_m: Num = Field(_MOD.rho_m, gt=0, le=0.5)
    sigma_m: Num = Field(_MOD.sigma_m, gt=0, le=0.5)
    law: Literal["elastic", "inelastic"] = _MOD.law
    delta_mps: Num = Field(_MOD.delta_mps, lt=0, ge=-1.0)
    nu_mps: Num | None = Field(_MOD.nu_mps, gt=0)
    omega_per_s: Num | None = renamed("omega_per_s", "omega_hz", _MOD.omega_per_s, gt=0)
    omega_rule: Literal["fixed", "proposition1"] = _MOD.omega_rule
    eta_bar_m: Num = Field(_MOD.eta_bar_m, ge=0)
    # "kinematic": rho from the arm instead of rho_m (controllers/limits.py): deep enough that
    # Proposition 1's omega stays at or below omega_arm / bandwidth_ratio for the fastest normal entry
    # the joint-velocity limits allow, omega_arm the servoed arm's natural frequency along the normal.
    rho_rule: Literal["fixed", "kinematic"] = "fixed"
    bandwidth_ratio: Num = Field(2.0, ge=1.0, le=20.0)
    # below the modelled surface before contact (controllers/modulation.py ModulationParams): "hold",
    # the paper's laws, or "search": on at delta down to -eta_bar
    beyond_surface: Literal["hold", "search"] = _MOD.beyond_surface
    # How the loop advances the DS state over a tick (controllers/flow.py): "exact", by the law's own
    # flow (the continuous-time design); "semi_implicit", one semi-implicit Euler step on the commanded
    # path (v += a dt, x += v dt), the loop before the exact flow, kept so that its effect can be shown.
    integrator: Literal["exact", "semi_implicit"] = "exact"
    # The DS's state: "commanded", the commanded tip (the DS as a reference model the servo follows);
    # "measured", the tip from the encoders and its velocity by finite differences through a first-order
    # low-pass at velocity_filter_hz (as the authors' CoDs takes the robot's measured state, Set_State).
    state: Literal["commanded", "measured"] = "commanded"
    velocity_filter_hz: Num | None = Field(50.0, gt=0, le=10000)

    @model_validator(mode="after")
    def _paper_conditions(self) -> ModulationConfig:
        self.params()  # raises ValueError naming the parameter and the bound it breaks
        return self

    def params(self) -> ModulationParams:
        return ModulationParams(
            rho_m=self.rho_m,
            sigma_m=self.sigma_m,
            law=self.law,
            delta_mps=self.delta_mps,
            nu_mps=self.nu_mps,
            omega_per_s=self.omega_per_s,
            omega_rule=self.omega_rule,
            eta_bar_m=self.eta_bar_m,
            beyond_surface=self.beyond_surface,
        )


class StartRegion(Strict):
    """Where a trial's random start is drawn (surface frame at the aim point: t1, t2 lateral, n height).

    The tip starts at rest, the tool along the inward normal, at aim + lateral offsets uniform in
    [-lateral_m, lateral_m] and height uniform in [height_min_m, height_max_m] along the normal.
    """

    lateral_m: tuple[Num, Num] = (0.05, 0.05)
    height_min_m: Num = Field(0.10, gt=0)
    height_max_m: Num = Field(0.20, gt=0)

    @model_validator(mode="after")
    def _ordered(self) -> StartRegion:
        if self.height_max_m < self.height_min_m:
            raise ValueError(f"height_max_m={self.height_max_m} < height_min_m={self.height_min_m}")
        if min(self.lateral_m) < 0:
            raise ValueError(f"lateral_m must be >= 0, got {self.lateral_m}")
        return self


_CONTACT, _WIPE = ContactParams(), WipePattern()


class WipeConfig(Strict):
    """After the press, the DS target slides along this pattern in the tangent plane (surface frame at
    the aim point; direction_deg from t1). The defaults and checks are WipePattern's (and the
    duration ContactParams.wipe_s)."""

    pattern: Literal["none", "strokes", "circle"] = _WIPE.kind
    amplitude_m: Num = Field(_WIPE.amplitude_m, gt=0, le=0.3)
    speed_mps: Num = Field(_WIPE.speed_mps, gt=0, le=0.5)
    direction_deg: Num = math.degrees(_WIPE.direction_rad)
    duration_s: Num = Field(_CONTACT.wipe_s, ge=0, le=120)

    @model_validator(mode="after")
    def _checked(self) -> WipeConfig:
        self.pattern_params()
        return self

    def pattern_params(self) -> WipePattern:
        return WipePattern(self.pattern, self.amplitude_m, self.speed_mps, math.radians(self.direction_deg))


class ContactConfig(Strict):
    """After the first contact: press, then wipe, holding force_target_n with the wrist force sensor
    (None: hold press_depth_m instead). See controllers/transition.py; the defaults and checks are
    ContactParams'.

    restitution, timeconst_s: override the tool-surface material pair's coefficient of restitution
    and contact time constant (scenes/materials.py; None: the pair's own), for sensitivity studies;
    friction: its sliding friction coefficient (the torsional and rolling ones are kept)."""

    restitution: Num | None = Field(None, gt=0, lt=1)
    timeconst_s: Num | None = Field(None, gt=0, le=0.01)
    friction: Num | None = Field(None, gt=0, le=2)  # the pair's sliding friction (None: the pair's own)
    press_depth_m: Num = Field(_CONTACT.press_depth_m, ge=0, lt=0.05)
    press_omega_per_s: Num = renamed("press_omega_per_s", "press_omega_hz", _CONTACT.press_omega_per_s, gt=0, le=200)
    force_target_n: Num | None = Field(_CONTACT.force_target_n, gt=0, le=200)
    force_gain_m_per_ns: Num = Field(_CONTACT.force_gain_m_per_ns, ge=0, le=0.1)
    depth_max_m: Num = Field(_CONTACT.depth_max_m, gt=0, lt=0.05)
    settle_s: Num = Field(_CONTACT.settle_s, ge=0, le=60)

    @model_validator(mode="after")
    def _checked(self) -> ContactConfig:
        self.params()  # ContactParams' checks (press_depth_m <= depth_max_m, ...) name the field
        return self

    def params(self, wipe: WipePattern | None = None, wipe_s: float = _CONTACT.wipe_s) -> ContactParams:
        return ContactParams(
            press_depth_m=self.press_depth_m,
            press_omega_per_s=self.press_omega_per_s,
            force_target_n=self.force_target_n,
            force_gain_m_per_ns=self.force_gain_m_per_ns,
            depth_max_m=self.depth_max_m,
            settle_s=self.settle_s,
            wipe=wipe or _WIPE,
            wipe_s=wipe_s,
        )


class BaselineConfig(Strict):
    """A baseline's table under [baselines]: its law's parameters. `check_tick` refuses a control tick
    the law cannot be run at (none by default)."""

    def check_tick(self, dt_s: float) -> None:
        """Raise ValueError where the law cannot run at a control tick of dt_s seconds."""


class HysteresisConfig(BaselineConfig):
    """Carloni et al. on the normal axis (controllers/baselines/axis.py): admittance mass, the design
    estimate of the axis's stiffness and damping, k_f, and the position PD. The defaults of the three
    baseline configs are their parameter classes' (one source); the bounds are the config's."""

    mass_kg: Num = Field(HysteresisParams.mass_kg, gt=0, le=100)
    k_env_n_per_m: Num = Field(HysteresisParams.k_env_n_per_m, gt=0, le=1e7)
    b_env_ns_per_m: Num = Field(HysteresisParams.b_env_ns_per_m, gt=0, le=1e5)
    force_gain: Num = Field(HysteresisParams.force_gain, gt=0, le=100)
    kp_n_per_m: Num = Field(HysteresisParams.kp_n_per_m, gt=0, le=1e6)
    kd_ns_per_m: Num = Field(HysteresisParams.kd_ns_per_m, gt=0, le=1e5)
    approach: Literal["pd", "modulated"] = HysteresisParams.approach


class SwitchedConfig(BaselineConfig):
    """Heck et al. on the normal axis: admittance mass, k_f, b_f and the contact threshold of the
    wrist sensor; profile "appendix_a" (the modulated DS up to contact, then Appendix A's reference,
    tracked by (3a) with kp, kd after a loss) uses the estimates k_e_hat, b_e_hat and the rate gamma1."""

    mass_kg: Num = Field(SwitchedParams.mass_kg, gt=0, le=100)
    force_gain: Num = Field(SwitchedParams.force_gain, ge=0, le=100)
    b_f_ns_per_m: Num = Field(SwitchedParams.b_f_ns_per_m, ge=0, le=1e7)
    contact_threshold_n: Num = Field(SwitchedParams.contact_threshold_n, gt=0, le=50)
    profile: Literal["ds", "appendix_a"] = SwitchedParams.profile
    kp_n_per_m: Num = Field(SwitchedParams.kp_n_per_m, gt=0, le=1e6)
    kd_ns_per_m: Num = Field(SwitchedParams.kd_ns_per_m, gt=0, le=1e5)
    k_e_hat_n_per_m: Num = Field(SwitchedParams.k_e_hat_n_per_m, gt=0, le=1e9)
    b_e_hat_ns_per_m: Num = Field(SwitchedParams.b_e_hat_ns_per_m, gt=0, le=1e6)
    gamma1_per_s: Num = renamed("gamma1_per_s", "gamma1_hz", SwitchedParams.gamma1_per_s, gt=0, le=1000)

    def check_tick(self, dt_s: float) -> None:
        if self.profile == "appendix_a" and self.gamma1_per_s * dt_s > 0.5:
            raise ValueError(
                f"baselines.switched gamma1_per_s = {self.gamma1_per_s:.4g} 1/s is too fast for Appendix A's force "
                f"filter (A.1a) at the {1.0 / dt_s:.4g} Hz tick (gamma1 x dt must be <= 0.5)"
            )


class ReachConfig(BaselineConfig):
    """Martino and Broucke on the normal axis: Problem 3.1's data for the iiwa (see ReachParams)."""

    mass_kg: Num = Field(ReachParams.mass_kg, gt=0, le=100)
    k_bar_min: Num = Field(ReachParams.k_bar_min, gt=0)
    k_bar_max: Num = Field(ReachParams.k_bar_max, gt=0)
    surface_uncertainty_m: Num = Field(ReachParams.surface_uncertainty_m, ge=0, le=0.02)
    k1: Num = Field(ReachParams.k1, gt=0)
    k2: Num = Field(ReachParams.k2, gt=0)
    f_sw_n: Num = Field(ReachParams.f_sw_n, gt=0)
    mu_sw_mps: Num = Field(ReachParams.mu_sw_mps, gt=0, le=1.0)
    mu1_mps: Num = Field(ReachParams.mu1_mps, gt=0, le=2.0)
    rho0_m: Num = Field(ReachParams.rho0_m, lt=0, ge=-1.0)
    decel_zone_m: Num = Field(ReachParams.decel_zone_m, gt=0, le=0.5)
    rho2_margin_m: Num = Field(ReachParams.rho2_margin_m, gt=0, le=0.1)
    rate_per_s: Num = renamed("rate_per_s", "rate_hz", ReachParams.rate_per_s, gt=0, le=200)

    @model_validator(mode="after")
    def _range(self) -> ReachConfig:
        if self.k_bar_max < self.k_bar_min:
            raise ValueError(f"k_bar_max={self.k_bar_max} < k_bar_min={self.k_bar_min}")
        return self


class SensorFaultsConfig(Strict):
    """The wrist F/T sensor as the robot reads it (sim/faults.py WristSensor): white noise (1 sigma),
    a bias, a drift from the trial's start, the sensor's own first-order filter, and `sampled`: the
    controller reads the newest `sensor_rate_hz` sample instead of the mean over its tick (implied by
    any other fault). The controller and the `sensor` bounce count read the same samples."""

    noise_n: Num = Field(0.0, ge=0, le=20)
    bias_n: Num = Field(0.0, ge=-50, le=50)
    drift_n_per_s: Num = Field(0.0, ge=-50, le=50)
    filter_hz: Num | None = Field(None, gt=0, le=5000)
    sampled: bool = False


class LinkFaultsConfig(Strict):
    """The position interface between the controller and the servo (sim/faults.py CommandLink)."""

    delay_ticks: Int = Field(0, ge=0, le=20)
    jitter_ticks: Int = Field(0, ge=0, le=10)
    drop_rate: Num = Field(0.0, ge=0, lt=1)
    drop_burst_at_contact: Int = Field(0, ge=0, le=200)


class FaultsConfig(Strict):
    """Faults of a real cell, all off by default; the random ones are drawn from the trial's seed.
    eta_bar_known: Proposition 1's bound eta_bar is the surface error's size, |surface_error_m| (the
    cell measured its error bound; it replaces modulation.eta_bar_m). tool_mass_scale: the robot's load
    data give the tool this times its mass (the force tare and the sensor count use it).
    servo_gain_scale: the joint servo's kp and kv are this times the model's. The surface error itself
    is `surface_error_m`, the contact's friction and stiffness `contact.friction` and
    `contact.timeconst_s`."""

    eta_bar_known: bool = False
    sensor: SensorFaultsConfig = SensorFaultsConfig()
    link: LinkFaultsConfig = LinkFaultsConfig()
    tool_mass_scale: Num = Field(1.0, gt=0, le=5)
    servo_gain_scale: Num = Field(1.0, gt=0, le=10)
    # white noise on the measured joint positions (1 sigma, rad a joint, at the control rate): what the
    # DS sees with modulation.state = "measured" (sim/faults.py Encoders)
    encoder_noise_rad: Num = Field(0.0, ge=0, le=0.01)


class SheetConfig(Strict):
    """The surface as a compliant panel under the contact (scenes/compliance.py Panel) or rigid. The
    figures left unset are the surface kind's (scenes/compliance.py PANELS)."""

    model: Literal["rigid", "panel"] = "rigid"
    thickness_m: Num | None = Field(None, gt=0, le=0.1)
    span_m: Num | None = Field(None, gt=0, le=5)
    loss_factor: Num | None = Field(None, gt=0, le=1)
    curvature_factor: Num | None = Field(None, gt=0, le=1000)


class JointsConfig(Strict):
    """The arm's joints: rigid, or series elastic (scenes/compliance.py) with the robot's figures
    (robots/<arm>/spec.py `elastic_joints`), scaled."""

    model: Literal["rigid", "elastic"] = "rigid"
    stiffness_scale: Num = Field(1.0, gt=0, le=100)
    damping_scale: Num = Field(1.0, ge=0, le=100)


class BaselinesConfig(Strict):
    hysteresis: HysteresisConfig = HysteresisConfig()
    switched: SwitchedConfig = SwitchedConfig()
    reach: ReachConfig = ReachConfig()
