"""The trial config's parts: the modulation, the start region, the wipe, the contact, the baselines, the
faults, the sheet and the joints, each a closed model. Where a part builds a parameter dataclass, its
fields are that dataclass's (fields.params_model: the names, types, defaults and ranges declared once,
there), and the model adds only what the config alone holds; a new parameter of ModulationParams, say,
is a field of [modulation] with nothing written here."""

from __future__ import annotations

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
from iiwa_wipe.sim.config.fields import Num, Strict, params_model
from iiwa_wipe.sim.stages.link import LinkFaults
from iiwa_wipe.sim.stages.sensor import SensorFaults


class ModulationConfig(params_model(ModulationParams, omit=("omega_min_per_s",), renamed={"omega_per_s": "omega_hz"})):
    """The paper's modulation parameters (ModulationParams' fields: see controllers/modulation.py for
    their conditions), then how the loop runs the modulated DS."""

    # "kinematic": rho from the arm instead of rho_m (controllers/axis_bandwidth.py): deep enough that
    # Proposition 1's omega stays at or below omega_arm / bandwidth_ratio for the fastest normal entry
    # the joint-velocity limits allow, omega_arm the servoed arm's natural frequency along the normal.
    rho_rule: Literal["fixed", "kinematic"] = "fixed"
    bandwidth_ratio: Num = Field(2.0, ge=1.0, le=20.0)
    # How the loop advances the DS state over a tick (controllers/flow.py): "exact", by the law's own
    # flow (the continuous-time design); "semi_implicit", one semi-implicit Euler step on the commanded
    # path (v += a dt, x += v dt), the loop before the exact flow, kept so that its effect can be shown.
    integrator: Literal["exact", "semi_implicit"] = "exact"
    # The DS's state, and what the robot's measurement does (docs/modulation.md):
    # "commanded", the DS integrates its own state, the reference the servo follows;
    # "measured", the same, and the robot's measured velocity (the encoders at the control rate, the
    #   encoder tip differenced over the tick through a first-order low-pass at velocity_filter_hz, with
    #   faults.encoder_noise_rad) picks the branch of (6)-(8), as the authors' CoDs does with
    #   `Set_State(State, DState, DState_real, ...)`: the law on the DS's State and DState, the branch by
    #   DState_real, the robot's;
    # "reset_to_measured", the DS state reset each tick to the encoder tip and its filtered velocity, and
    #   the command one tick of the DS's flow from there: kept so that its effect can be shown (it cannot
    #   brake a position-servoed arm, docs/modulation.md derives why).
    state: Literal["commanded", "measured", "reset_to_measured"] = "commanded"
    velocity_filter_hz: Num | None = Field(50.0, gt=0, le=10000)


class NominalConfig(Strict):
    """The nominal DS (the paper's gains, controllers/nominal_ds.py) and how its motion is bounded.
    max_speed_mps: a bound on the norm of the Cartesian velocity the DS commands (m/s), direction kept,
    applied every control tick after the modulation, as the lab's robot code bounds its DS for safety
    (epfl-lasa/ds_based_contact_tasks, SurfacePolishing.cpp computeModulatedDS: `if(_vd.norm() >
    _velocityLimit) _vd *= _velocityLimit/_vd.norm();`, velocityLimit 0.5 m/s by default, 0.3-1 allowed;
    docs/cell.md); the DS's own state is bounded with it (controllers/flow.py bound_speed). None: no
    bound, the paper's DS as printed."""

    max_speed_mps: Num | None = Field(None, gt=0, le=10)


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


class WipeConfig(params_model(WipePattern)):
    """After the press, the DS target slides along this pattern in the tangent plane (surface frame at
    the aim point; direction_deg from t1) for duration_s: WipePattern's fields."""


class ContactConfig(params_model(ContactParams, omit=("wipe",), renamed={"press_omega_per_s": "press_omega_hz"})):
    """After the first contact: press, then wipe, holding force_target_n with the wrist force sensor
    (None: hold press_depth_m instead): ContactParams' fields (controllers/transition.py). The wipe is
    [wipe]'s: `params(wipe=...)`.

    restitution, timeconst_s: override the tool-surface material pair's coefficient of restitution
    and contact time constant (scenes/materials.py; None: the pair's own), for sensitivity studies;
    friction: its sliding friction coefficient (the torsional and rolling ones are kept)."""

    restitution: Num | None = Field(None, gt=0, lt=1)
    timeconst_s: Num | None = Field(None, gt=0, le=0.01)
    friction: Num | None = Field(None, gt=0, le=2)  # the pair's sliding friction (None: the pair's own)


class BaselineConfig(Strict):
    """A baseline's table under [baselines]: its law's parameters. `check_tick` refuses a control tick
    the law cannot be run at (none by default)."""

    def check_tick(self, dt_s: float) -> None:
        """Raise ValueError where the law cannot run at a control tick of dt_s seconds."""


class HysteresisConfig(BaselineConfig, params_model(HysteresisParams)):
    """Carloni et al. on the normal axis (controllers/baselines/axis.py HysteresisParams): admittance
    mass, the design estimate of the axis's stiffness and damping, k_f, and the position PD."""


class SwitchedConfig(
    BaselineConfig, params_model(SwitchedParams, omit=("dt_s",), renamed={"gamma1_per_s": "gamma1_hz"})
):
    """Heck et al. on the normal axis (SwitchedParams): admittance mass, k_f, b_f and the contact
    threshold of the wrist sensor; profile "appendix_a" (the modulated DS up to contact, then Appendix
    A's reference, tracked by (3a) with kp, kd after a loss) uses the estimates k_e_hat, b_e_hat and the
    rate gamma1. The control tick dt_s is the trial's."""

    def check_tick(self, dt_s: float) -> None:
        if self.profile == "appendix_a" and self.gamma1_per_s * dt_s > 0.5:
            raise ValueError(
                f"baselines.switched gamma1_per_s = {self.gamma1_per_s:.4g} 1/s is too fast for Appendix A's force "
                f"filter (A.1a) at the {1.0 / dt_s:.4g} Hz tick (gamma1 x dt must be <= 0.5)"
            )


class ReachConfig(BaselineConfig, params_model(ReachParams, renamed={"rate_per_s": "rate_hz"})):
    """Martino and Broucke on the normal axis: Problem 3.1's data for the iiwa (see ReachParams)."""

    @model_validator(mode="after")
    def _range(self) -> ReachConfig:
        if self.k_bar_max < self.k_bar_min:
            raise ValueError(f"k_bar_max={self.k_bar_max} < k_bar_min={self.k_bar_min}")
        return self


class SensorFaultsConfig(params_model(SensorFaults)):
    """The wrist F/T sensor as the robot reads it (sim/stages/sensor.py SensorFaults, WristSensor): white noise
    (1 sigma), a bias, a drift from the trial's start, the sensor's own first-order filter, and
    `sampled`: the controller reads the newest `sensor_rate_hz` sample instead of the mean over its tick
    (implied by any other fault). The controller and the `sensor` bounce count read the same samples."""


class LinkFaultsConfig(params_model(LinkFaults)):
    """The position interface between the controller and the servo (sim/stages/link.py LinkFaults,
    CommandLink)."""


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
    # robot's measured state carries with modulation.state = "measured" or "reset_to_measured"
    # (sim/stages/encoders.py Encoders), and what the measured bounce count's noise floor adds (sim/metrics.py)
    encoder_noise_rad: Num = Field(0.0, ge=0, le=0.01)


class ServoConfig(Strict):
    """The joint servo (robots/<arm>/spec.py servo_models; the iiwa's README gives each model's sources):
    "ours", the spec's gains; "fri_impedance", the joint impedance the paper's lab commands over FRI, at
    `stiffness_nm_per_rad` (the lab's overlay offers 20, 50, 150, 300, 500) with `damping_ratio`; and
    "position_stiff", a stiff position loop at `bandwidth_hz` (bracketed 10-50 Hz) with `damping_ratio`.
    faults.servo_gain_scale scales whichever model's gains."""

    model: str = "ours"
    stiffness_nm_per_rad: Num = Field(500.0, gt=0, le=5000)
    damping_ratio: Num = Field(0.7, gt=0, le=2)
    bandwidth_hz: Num = Field(10.0, gt=0, le=200)


class SheetConfig(Strict):
    """The surface as a compliant panel under the contact (scenes/compliance.py Panel) or rigid. The
    figures left unset are the surface kind's (scenes/surfaces.py SURFACES, its `panel`)."""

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
