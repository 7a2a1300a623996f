"""Validated trial configuration (pydantic: unknown keys and out-of-range values are errors that name
the field). Units are in the field names. Everything a trial does follows from this config and its seed.
"""

from __future__ import annotations

import math
from typing import Literal

from pydantic import Field, field_validator, model_validator

from iiwa_wipe.controllers.engines import Engine
from iiwa_wipe.controllers.plugin import is_plugin_name
from iiwa_wipe.controllers.transition import CONTROLLERS
from iiwa_wipe.robots import DEFAULT as ROBOT_DEFAULT
from iiwa_wipe.robots import ROBOTS, get_robot
from iiwa_wipe.scenes.surfaces import SURFACES, SurfaceSpec, canonical_surface
from iiwa_wipe.scenes.tools import TOOLS
from iiwa_wipe.sim.config.fields import Int, Num, Strict, Vec3
from iiwa_wipe.sim.config.models import (
    BaselinesConfig,
    ContactConfig,
    FaultsConfig,
    JointsConfig,
    ModulationConfig,
    NominalConfig,
    ServoConfig,
    SheetConfig,
    StartRegion,
    WipeConfig,
)


class TrialConfig(Strict):
    robot: str = ROBOT_DEFAULT  # an arm of robots.ROBOTS
    # the names come from their registries: scenes.surfaces.SURFACES, scenes.tools.TOOLS, CONTROLLERS
    scene: str = "plate"  # or an alias of one (scenes.surfaces.ALIASES: "plane")
    tool: str = "metal"
    # a built-in (CONTROLLERS) or a plug-in, 'module:Class' or 'path/file.py:Class' (controllers/plugin.py),
    # with its constructor's keyword arguments (in a file also: controller = { path = "...", params = {} })
    controller: str = "modulated"
    controller_params: dict[str, Num | Int | str | bool | list | None] = {}
    seed: Int = Field(0, ge=0)
    surface_position_m: Vec3 | None = None  # aim point; default per scene
    surface_rpy_deg: Vec3 = (0.0, 0.0, 0.0)
    controller_surface: Literal["exact", "tangent_plane"] = "exact"
    surface_error_m: Num = 0.0  # the true surface lies this far outside the controller's (eta)
    # The registration error beside eta (sim/trial/geometry.py registration): the true surface is the model tilted
    # by surface_tilt_deg about a tangent axis at surface_tilt_axis_deg from t1 through the aim point,
    # and shifted by surface_shift_t1_m and surface_shift_t2_m along t1 and t2. The controller knows
    # only its model: the start, the DS's frame and its target are placed by the model.
    surface_tilt_deg: Num = Field(0.0, ge=-30, le=30)
    surface_tilt_axis_deg: Num = Field(0.0, ge=-360, le=360)
    surface_shift_t1_m: Num = Field(0.0, ge=-0.1, le=0.1)
    surface_shift_t2_m: Num = Field(0.0, ge=-0.1, le=0.1)
    # What switches the controller to its contact phases: "simulator", MuJoCo's contact (the first
    # physics step in contact); "sensor", the wrist sensor's tared normal force (as the robot reads it:
    # faults.sensor) above contact_threshold_n at a tick, as a robot detects contact. 2 N is above the
    # tared estimate's free-motion residual in Table I's approaches (at most 1.02 N, docs/baselines.md).
    contact_detection: Literal["simulator", "sensor"] = "simulator"
    contact_threshold_n: Num = Field(2.0, gt=0, le=100)
    physics_dt_s: Num = Field(0.00025, gt=0, le=0.001)
    control_rate_hz: Num = Field(200.0, gt=0, le=1000)
    nominal: NominalConfig = NominalConfig()
    modulation: ModulationConfig = ModulationConfig()
    contact: ContactConfig = ContactConfig()
    wipe: WipeConfig = WipeConfig()
    baselines: BaselinesConfig = BaselinesConfig()
    target_lateral_m: tuple[Num, Num] = (0.0, 0.0)
    start: StartRegion = StartRegion()
    approach_timeout_s: Num = Field(5.0, gt=0, le=120)  # no contact by then: the trial ends
    debounce_s: Num = Field(0.002, ge=0, le=0.1)  # see sim/metrics.py: impacts
    separation_gap_m: Num = Field(1e-5, ge=0, le=0.01)
    # The sensor count (sim/metrics.py): the wrist F/T sensor's sample rate and noise floor (1 sigma,
    # N). 1/16 N is of the order of the force resolution listed for wrist sensors of the ATI Mini45
    # class; an assumed figure, not checked against a datasheet here: set it from your sensor's.
    sensor_rate_hz: Num = Field(1000.0, gt=0, le=10000)
    sensor_noise_n: Num = Field(0.0625, gt=0, le=10)
    # The measured count (sim/metrics.py): the robot interface's joint position resolution (rad), whose
    # quantization sets the noise floor of its 200 Hz velocity estimate. 2 pi / 2^20 rad (a 20-bit-a-turn
    # joint encoder) is an assumed figure, not KUKA's (docs/contact.md derives the floor; docs/cell.md sweeps it).
    encoder_resolution_rad: Num = Field(2.0 * math.pi / 2**20, gt=0, le=0.01)
    # The visible count: one pixel of the paper's video (m at the tool) and its frame rate (Hz); a 1080p
    # frame 0.3 m across at 30 frames a second, assumed (docs/contact.md).
    visible_gap_m: Num = Field(0.3 / 1920, gt=0, le=0.01)
    visible_frame_rate_hz: Num = Field(30.0, gt=0, le=10000)
    faults: FaultsConfig = FaultsConfig()
    # the compliances in series with the contact (docs/contact.md): the sheet and the arm's joints
    sheet: SheetConfig = SheetConfig()
    joints: JointsConfig = JointsConfig()
    servo: ServoConfig = ServoConfig()  # the joint servo's model (robots/<arm>/spec.py servo_models)
    # What computes the 200 Hz tick's arithmetic (controllers/engines.py, docs/performance.md): "numba", the
    # default, compiled (controllers/kernels.py: a DS controller's whole tick on a plane model, the IK's
    # step, the flow and the press elsewhere), held at 1e-9 in every record and metric to "python", the
    # reference as written (tests/test_engines.py), which tests/golden's hashes name.
    engine: Engine = "numba"

    @field_validator("controller")
    @classmethod
    def _known_controller(cls, v: str) -> str:
        if v in CONTROLLERS:
            return v
        if not is_plugin_name(v):
            raise ValueError(
                f"controller must be one of {', '.join(CONTROLLERS)} or a plug-in 'module:Class'; got {v!r}"
            )
        return v  # the name's form only: validating data never imports (controllers/plugin.py)

    @model_validator(mode="before")
    @classmethod
    def _controller_table(cls, data):
        """`controller = { path = "file.py:Class", params = { ... } }`: the plug-in and its parameters."""
        if isinstance(data, dict) and isinstance(data.get("controller"), dict):
            table = dict(data["controller"])
            unknown = set(table) - {"path", "params"}
            if unknown or "path" not in table:
                raise ValueError(f"controller as a table takes path (and params), got {sorted(table)}")
            data = {**data, "controller": table["path"], "controller_params": table.get("params", {})}
        return data

    @field_validator("scene", mode="before")
    @classmethod
    def _scene_alias(cls, v):
        return canonical_surface(v) if isinstance(v, str) else v

    @field_validator("scene")
    @classmethod
    def _known_surface(cls, v: str) -> str:
        SURFACES[v]  # a ValueError names the registered surfaces
        return v

    @field_validator("tool")
    @classmethod
    def _known_tool(cls, v: str) -> str:
        TOOLS[v]  # a ValueError names the registered tools
        return v

    @field_validator("robot")
    @classmethod
    def _known_robot(cls, v: str) -> str:
        if v not in ROBOTS:
            raise ValueError(f"unknown robot {v!r}; robots: {', '.join(ROBOTS)}")
        return v

    @model_validator(mode="after")
    def _known_servo(self) -> TrialConfig:
        names = get_robot(self.robot).servo_names
        if self.servo.model not in names:
            raise ValueError(f"servo.model {self.servo.model!r}: robot {self.robot!r} has {', '.join(names)}")
        return self

    @model_validator(mode="after")
    def _timesteps_divisible(self) -> TrialConfig:
        ratio = 1.0 / (self.control_rate_hz * self.physics_dt_s)
        if abs(ratio - round(ratio)) > 1e-6 or round(ratio) < 1:
            raise ValueError(
                f"control period 1/{self.control_rate_hz} s must be a whole multiple of "
                f"physics_dt_s={self.physics_dt_s} s (got {ratio:.6g} steps)"
            )
        per_sample = 1.0 / (self.sensor_rate_hz * self.physics_dt_s)
        if abs(per_sample - round(per_sample)) > 1e-6 or round(per_sample) < 1:
            raise ValueError(
                f"sensor period 1/{self.sensor_rate_hz} s must be a whole multiple of physics_dt_s="
                f"{self.physics_dt_s} s (got {per_sample:.6g} steps)"
            )
        if self.faults.sensor.params().active and self.substeps % round(per_sample):
            raise ValueError(
                f"a faulted sensor is read sample by sample: the control period ({self.substeps} physics steps) "
                f"must be a whole number of sensor periods ({round(per_sample)} steps)"
            )
        if self.controller in BaselinesConfig.model_fields:  # a baseline: its own table checks the tick
            getattr(self.baselines, self.controller).check_tick(self.control_dt_s)
        if abs(self.surface_error_m) >= self.modulation.rho_m:
            raise ValueError(f"|surface_error_m|={abs(self.surface_error_m)} must be < rho_m={self.modulation.rho_m}")
        return self

    @property
    def substeps(self) -> int:
        return int(round(1.0 / (self.control_rate_hz * self.physics_dt_s)))

    @property
    def control_dt_s(self) -> float:
        return self.substeps * self.physics_dt_s

    def surface_spec(self) -> SurfaceSpec:
        pos = self.surface_position_m or get_robot(self.robot).aim_m.get(self.scene) or SURFACES[self.scene].aim_m
        return SurfaceSpec(kind=self.scene, position_m=tuple(pos), rpy_deg=tuple(self.surface_rpy_deg))

    @property
    def after_contact_s(self) -> float:
        """How long a trial runs after its first contact: the press, then the wipe."""
        return self.contact.settle_s + (self.wipe.duration_s if self.wipe.pattern != "none" else 0.0)
