"""Robot descriptions as data: one folder per arm (`robots/<name>/`), with its description file, a
README giving the source of every figure, and a `spec.py` defining `SPEC`, a RobotSpec.

The simulator reads the arm's names, joint count, home pose, servo gains and limits from the spec and
never branches on a robot's name. Adding an arm is one folder and one ROBOTS.register call
(robots/README.md has the steps).
"""

from __future__ import annotations

import functools
import importlib
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from iiwa_wipe.registry import Registry

# The one registry of arms (config, CLI and docs read it): name -> the module whose SPEC describes it,
# imported when the arm is first asked for. A new arm is its folder and one ROBOTS.register call.
ROBOTS: Registry[str] = Registry("robot")
ROBOTS.register("iiwa14", "iiwa_wipe.robots.iiwa14.spec")
ROBOTS.register("panda", "iiwa_wipe.robots.panda.spec")
ROBOTS.register("ur5", "iiwa_wipe.robots.ur5.spec")
DEFAULT = "iiwa14"


@dataclass(frozen=True)
class ElasticJoints:
    """Series elastic joints: per joint, the stiffness (Nm/rad) and damping (Nms/rad) between rotor and
    link, and the rotor's inertia reflected to the link side, J_m N^2 (kg m^2)."""

    stiffness_nm_per_rad: tuple[float, ...]
    damping_nms_per_rad: tuple[float, ...]
    rotor_inertia_kgm2: tuple[float, ...]
    source: str = ""

    def __post_init__(self) -> None:
        n = len(self.stiffness_nm_per_rad)
        if not (len(self.damping_nms_per_rad) == len(self.rotor_inertia_kgm2) == n):
            raise ValueError("ElasticJoints needs as many damping and rotor figures as stiffnesses")
        for name in ("stiffness_nm_per_rad", "damping_nms_per_rad", "rotor_inertia_kgm2"):
            if not all(v >= 0 and math.isfinite(v) for v in getattr(self, name)):
                raise ValueError(f"ElasticJoints.{name} must be >= 0, got {getattr(self, name)}")
        if not all(v > 0 for v in self.stiffness_nm_per_rad + self.rotor_inertia_kgm2):
            raise ValueError("ElasticJoints: stiffness and rotor inertia must be > 0")

    def scaled(self, stiffness: float = 1.0, damping: float = 1.0) -> ElasticJoints:
        return ElasticJoints(
            tuple(k * stiffness for k in self.stiffness_nm_per_rad),
            tuple(d * damping for d in self.damping_nms_per_rad),
            self.rotor_inertia_kgm2,
            self.source,
        )


@dataclass(frozen=True, kw_only=True)
class ServoParams:
    """A servo model's figures, as `[servo]` gives them: the joint stiffness of an impedance interface
    (Nm/rad, one for every joint), the damping ratio, and the bandwidth of a position loop (Hz)."""

    stiffness_nm_per_rad: float
    damping_ratio: float
    bandwidth_hz: float


@dataclass(frozen=True)
class ServoModel:
    """One of an arm's servo models: `gains(robot, params)` -> (kp, kv) per joint (Nm/rad, Nms/rad), and
    where the model and its figures come from."""

    gains: Callable[[RobotSpec, ServoParams], tuple[tuple[float, ...], tuple[float, ...]]]
    source: str


@functools.cache
def joint_inertia_kgm2(name: str) -> tuple[float, ...]:
    """The diagonal of the arm's joint-space inertia at its `home` pose (kg m^2, the rotors' armature
    included; the arm alone): what a servo model's damping and bandwidth are set on."""
    import pinocchio as pin  # where an inertia is asked for: the registry loads no Pinocchio

    spec = get_robot(name)
    model = spec.pinocchio()
    inertia = pin.crba(model, model.createData(), spec.home_q)
    return tuple(float(m) for m in np.diag(inertia))


@dataclass(frozen=True, kw_only=True)
class RobotSpec:
    """An arm as the simulator needs it.

    - description: the one model file MuJoCo and Pinocchio both load (MJCF or URDF), so the two
      kinematic models cannot drift;
    - joints: the arm's actuated joints in order; flange: the MuJoCo site and Pinocchio frame the tool
      is mounted on (the same pose in both);
    - kp/kv: the joint servo's default gains (Nm/rad, Nms/rad), with their source;
    - mjcf_xml(): the arm as MJCF text (bodies, the flange site, the `home` keyframe and, per joint,
      the actuators `<joint>_pos` (a position servo whose reference integrates the commanded velocity)
      and `<joint>_vel` (ctrlrange: the joint velocity limit)); its model name is `name`, so every name
      in a composed scene starts with `name/`;
    - pinocchio(): the kinematic model from the same description, with the flange frame;
    - aim_m: per scene kind, an aim point inside the arm's reach (none: the scenes' default).
    """

    name: str
    description: Path
    joints: tuple[str, ...]
    flange: str
    kp_nm_per_rad: tuple[float, ...]
    kv_nms_per_rad: tuple[float, ...]
    gains_source: str
    mjcf_xml: Callable[[], str]
    pinocchio: Callable[[], object]
    aim_m: dict[str, tuple[float, float, float]] = field(default_factory=dict)
    # series elastic joints' figures (scenes/compliance.py ElasticJoints; None: the arm has none given)
    elastic_joints: ElasticJoints | None = None
    # servo models beside "ours" (kp/kv above), by name (`servo.model` in a trial's config)
    servo_models: dict[str, ServoModel] = field(default_factory=dict)

    def __post_init__(self) -> None:
        n = len(self.joints)
        if len(self.kp_nm_per_rad) != n or len(self.kv_nms_per_rad) != n:
            raise ValueError(
                f"robot {self.name!r}: {n} joints, {len(self.kp_nm_per_rad)} kp and {len(self.kv_nms_per_rad)} kv"
            )

    @property
    def prefix(self) -> str:
        """The namespace dm_control gives the arm's elements in a composed scene."""
        return f"{self.name}/"

    @property
    def nq(self) -> int:
        return len(self.joints)

    @property
    def servo_names(self) -> tuple[str, ...]:
        return ("ours", *self.servo_models)

    def servo_gains(self, model: str, params: ServoParams) -> tuple[tuple[float, ...], tuple[float, ...]]:
        """(kp, kv) per joint of servo `model` ("ours": kp_nm_per_rad and kv_nms_per_rad)."""
        if model == "ours":
            return self.kp_nm_per_rad, self.kv_nms_per_rad
        if model not in self.servo_models:
            raise ValueError(f"robot {self.name!r} has no servo model {model!r}; models: {', '.join(self.servo_names)}")
        kp, kv = self.servo_models[model].gains(self, params)
        if len(kp) != self.nq or len(kv) != self.nq:
            raise ValueError(f"robot {self.name!r}: servo model {model!r} gives {len(kp)} kp and {len(kv)} kv")
        return tuple(float(k) for k in kp), tuple(float(k) for k in kv)

    @property
    def home_q(self) -> np.ndarray:
        """The `home` keyframe of the model file: where every trial's IK starts."""
        return _home_q(self.name).copy()


@functools.cache
def get_robot(name: str) -> RobotSpec:
    spec = importlib.import_module(ROBOTS[name]).SPEC
    if spec.name != name:
        raise RuntimeError(f"{ROBOTS[name]}.SPEC is named {spec.name!r}, registered as {name!r}")
    return spec


@functools.cache
def _home_q(name: str) -> np.ndarray:
    # MuJoCo where a model is loaded: the registry, which the config reads, loads no simulator
    import mujoco

    spec = get_robot(name)
    model = mujoco.MjModel.from_xml_string(spec.mjcf_xml())
    key = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_KEY, "home")
    if key < 0:
        raise RuntimeError(f"robot {name!r}: its model has no 'home' keyframe")
    adr = [model.jnt_qposadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, j)] for j in spec.joints]
    return np.array(model.key_qpos[key][adr], dtype=float)
