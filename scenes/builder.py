"""Composes a scene with dm_control.mjcf: a robot's model (robots/, a RobotSpec), a tool on its
flange, and a surface.

The robot's model is never edited: the builder attaches the tool at the flange site, sets the servo
gains on the model's actuators, adds the surface, explicit contact pairs (tool geoms x surface, with
the material pair's parameters) and the sensors the loop records at physics rate.
Pinocchio loads the same robot description and gets a `tool_tip` frame at the tool's tip offset.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import mujoco
import numpy as np
import pinocchio as pin

from iiwa_wipe.robots import DEFAULT, RobotSpec, get_robot
from iiwa_wipe.scenes import mjcf
from iiwa_wipe.scenes.compliance import ROTOR, ElasticJoints, Panel, add_sheet, make_joints_elastic
from iiwa_wipe.scenes.materials import ContactPair, contact_pair
from iiwa_wipe.scenes.surfaces import SurfaceSpec, add_surface
from iiwa_wipe.scenes.tools import ToolSpec, build_tool


@dataclass(frozen=True)
class ServoSpec:
    """Joint servo: tau = kp (q_cmd - q) + kv (qd_cmd - qd) + gravity compensation, one gain per joint
    of the robot (`for_robot`: the robot's own gains, scaled)."""

    kp_nm_per_rad: tuple[float, ...]
    kv_nms_per_rad: tuple[float, ...]

    def __post_init__(self) -> None:
        if len(self.kp_nm_per_rad) != len(self.kv_nms_per_rad):
            raise ValueError(f"ServoSpec needs as many kp as kv, got {self.kp_nm_per_rad}, {self.kv_nms_per_rad}")
        for name in ("kp_nm_per_rad", "kv_nms_per_rad"):
            value = getattr(self, name)
            if not all(v > 0 and np.isfinite(v) for v in value):
                raise ValueError(f"ServoSpec.{name} must be positive gains, got {value}")

    @classmethod
    def for_robot(cls, robot: RobotSpec, scale: float = 1.0) -> ServoSpec:
        return cls(tuple(k * scale for k in robot.kp_nm_per_rad), tuple(k * scale for k in robot.kv_nms_per_rad))


def tool_prefix(robot: RobotSpec) -> str:
    """The namespace of the tool's elements (mounted on the robot's flange) in a composed scene."""
    return robot.prefix + "tool/"


# Sensor layout written into every scene, in this order: name -> width.
SENSORS = (("tip_pos", 3), ("tip_linvel", 3), ("tool_contact", 4), ("wrist_force", 3), ("wrist_torque", 3))


@dataclass(frozen=True, kw_only=True)
class Scene:
    model: mujoco.MjModel
    xml: str
    robot: RobotSpec
    tool: ToolSpec
    surface_spec: SurfaceSpec
    contact: ContactPair
    pin_model: pin.Model
    tip_frame: str
    joint_qpos_adr: np.ndarray
    qd_max_radps: np.ndarray
    pos_actuators: np.ndarray = field(default_factory=lambda: np.zeros(0, int))
    vel_actuators: np.ndarray = field(default_factory=lambda: np.zeros(0, int))
    pos_act_adr: np.ndarray = field(default_factory=lambda: np.zeros(0, int))
    sensor_slices: dict[str, slice] = field(default_factory=dict)
    assets: dict[str, bytes] = field(default_factory=dict)  # the meshes the xml names (dm_control's names)
    # the elastic joints' rotors (empty: rigid joints), to start at the arm's pose; the sheet and joints
    rotor_qpos_adr: np.ndarray = field(default_factory=lambda: np.zeros(0, int))
    sheet: Panel | None = None
    elastic: ElasticJoints | None = None


def _name2id(model: mujoco.MjModel, kind: mujoco.mjtObj, name: str) -> int:
    idx = mujoco.mj_name2id(model, kind, name)
    if idx < 0:
        count = {
            mujoco.mjtObj.mjOBJ_GEOM: model.ngeom,
            mujoco.mjtObj.mjOBJ_JOINT: model.njnt,
            mujoco.mjtObj.mjOBJ_SITE: model.nsite,
            mujoco.mjtObj.mjOBJ_ACTUATOR: model.nu,
            mujoco.mjtObj.mjOBJ_SENSOR: model.nsensor,
        }[kind]
        names = [mujoco.mj_id2name(model, kind, i) for i in range(count)]
        raise KeyError(f"no {kind.name[6:].lower()} named {name!r}; names: {names}")
    return idx


def build_pinocchio(tool: ToolSpec, robot: RobotSpec | None = None) -> tuple[pin.Model, str]:
    """The Pinocchio model of the same robot description, plus the tool tip frame."""
    robot = robot or get_robot(DEFAULT)
    model = robot.pinocchio()
    names = [model.names[i] for i in range(1, model.njoints)]
    if names != list(robot.joints) or not model.existFrame(robot.flange):
        raise RuntimeError(
            f"Pinocchio read {names} and frames {[f.name for f in model.frames]} from {robot.description}; "
            f"expected the joints {list(robot.joints)} and the {robot.flange!r} frame"
        )
    flange_id = model.getFrameId(robot.flange)
    flange = model.frames[flange_id]
    offset = pin.SE3(np.eye(3), np.array([0.0, 0.0, tool.tip_offset_m]))
    model.addFrame(
        pin.Frame("tool_tip", flange.parentJoint, flange_id, flange.placement * offset, pin.FrameType.OP_FRAME)
    )
    return model, "tool_tip"


def add_tool_contacts(
    arena: mjcf.RootElement,
    tool_model: mjcf.RootElement,
    tool: ToolSpec,
    surface_geom: mjcf.Element,
    surface: SurfaceSpec,
    dt_s: float,
    pair: ContactPair | None = None,
) -> ContactPair:
    """Explicit contact pairs (every tool geom x the surface) with the material pair's parameters (or
    `pair`, a study's override), MuJoCo's solver parameters derived at physics step dt_s."""
    pair = pair or contact_pair(tool.material, surface.material)
    solref, solimp = pair.mujoco_params(dt_s)
    for g in ("tip", "shaft", "mount"):
        arena.contact.add(
            "pair",
            geom1=tool_model.find("geom", g),
            geom2=surface_geom,
            condim=3,
            friction=list(pair.friction) + [0, 0],
            solref=list(solref),
            solimp=list(solimp),
        )
    return pair


def _complete_home_key(arm: mjcf.RootElement, robot: RobotSpec, sheet: bool, elastic: bool) -> None:
    """The robot's `home` keyframe as the composed scene needs it, so that plain MuJoCo holds the arm
    there (`mj_resetDataKeyframe` then stepping, as `simulate` and `wipe scene export`'s readers do): qpos
    for every joint (the sheet's at rest, the rotors at the links' pose; the joints are in this order in
    the scene), act = the pose (the `<joint>_pos` servos integrate their reference, which is their
    activation) and ctrl = 0 (the reference's rate, and the velocity servos' target)."""
    key = arm.find("key", "home")
    if key is None:
        return
    home = [float(v) for v in key.qpos][: robot.nq]
    key.qpos = home + ([0.0] if sheet else []) + (home if elastic else [])
    key.act = home
    key.ctrl = [0.0] * (2 * robot.nq)


def build_scene(
    tool: ToolSpec,
    surface: SurfaceSpec,
    servo: ServoSpec | None = None,
    physics_dt_s: float = 0.00025,
    history_samples: int = 20,
    contact: ContactPair | None = None,
    robot: RobotSpec | None = None,
    sheet: Panel | None = None,
    elastic: ElasticJoints | None = None,
) -> Scene:
    """`robot`: the arm (default: robots.DEFAULT). `sheet`, `elastic`: the compliances in series with the
    contact (scenes/compliance.py), None: rigid.
    `history_samples`: how many past physics steps every recorded sensor keeps in MuJoCo's sensor
    history (mjData.history); the loop sets it to the physics steps per control tick, so one
    mj_step(nstep=...) call per tick still yields every step's sensor values. `contact`: the tool-surface
    pair's parameters (default: the materials' own, scenes/materials.py).

    Long because it is MJCF composition in the order MuJoCo needs it (the arena, the arm and its servos, the
    tool, the surface and its compliances, the sensors, the compile), then the compiled model's addresses,
    which depend on every step before; each step is a few lines calling the module's helpers."""
    robot = robot or get_robot(DEFAULT)
    servo = servo or ServoSpec.for_robot(robot)
    if len(servo.kp_nm_per_rad) != robot.nq:
        raise ValueError(f"{robot.name} has {robot.nq} joints, the servo {len(servo.kp_nm_per_rad)} gains")
    if not (0 < physics_dt_s <= 0.001):
        raise ValueError(f"physics_dt_s must be in (0, 0.001] (1 kHz or finer), got {physics_dt_s}")
    arena = mjcf.RootElement(model="wipe_scene")
    # the off-screen buffer a render may fill (sim/env.py width x height): visual only
    offscreen = getattr(arena.visual, "global")
    offscreen.offwidth, offscreen.offheight = 1920, 1080
    arena.option.timestep = physics_dt_s
    arena.option.integrator = "implicitfast"
    arena.visual.headlight.ambient = [0.4, 0.4, 0.4]
    arena.worldbody.add("light", pos=[0.5, -0.5, 2.0], dir=[-0.2, 0.2, -1.0])
    arena.worldbody.add(
        "geom", name="floor", type="plane", size=[2, 2, 0.05], rgba=[0.85, 0.85, 0.82, 1], contype=0, conaffinity=1
    )

    arm = mjcf.from_xml_string(robot.mjcf_xml())
    if arm.model != robot.name:
        raise RuntimeError(f"robot {robot.name!r}: its MJCF model is named {arm.model!r}")
    for i, joint in enumerate(robot.joints):
        kp, kv = servo.kp_nm_per_rad[i], servo.kv_nms_per_rad[i]
        position = arm.find("actuator", f"{joint}_pos")
        position.gainprm, position.biasprm = [kp], [0.0, -kp, 0.0]
        velocity = arm.find("actuator", f"{joint}_vel")
        if velocity.tag == "velocity":
            velocity.kv = kv
        else:  # a <general> velocity servo (as MjSpec writes one)
            velocity.gainprm, velocity.biasprm = [kv], [0.0, 0.0, -kv]
    tool_model = build_tool(tool)
    # The tool's load data are configured on the controller, as on the real robot: its weight is
    # compensated through the joint actuators like the links' own.
    tool_model.find("body", "tool").gravcomp = 1
    arm.find("site", robot.flange).attach(tool_model)
    arena.worldbody.attach(arm)

    surface_geom = add_surface(arena, surface)
    # `wipe`: a camera that frames the tool and the surface (it turns to follow the tool), for renders
    eye = np.asarray(surface.position_m, dtype=float) + surface.rotation @ np.array([0.45, -0.45, 0.35])
    arena.worldbody.add("camera", name="wipe", mode="targetbody", target=tool_model.find("body", "tool"), pos=eye)
    if sheet is not None:
        # the surface body's local frame: the plate's z is its normal; the fender's cylinder has the
        # normal at its crown along its local -y (scenes/surfaces.py)
        normal_local = {"plate": (0.0, 0.0, 1.0), "fender": (0.0, -1.0, 0.0)}[surface.kind]
        add_sheet(surface_geom, np.array(normal_local), sheet)
        arena.sensor.add("jointpos", name="sheet_pos", joint="sheet")
    if elastic is not None:
        if len(elastic.stiffness_nm_per_rad) != robot.nq:
            n = len(elastic.stiffness_nm_per_rad)
            raise ValueError(f"{robot.name} has {robot.nq} joints, the elastic joints {n}")
        make_joints_elastic(arena, arm, robot.joints, elastic)
    pair = add_tool_contacts(arena, tool_model, tool, surface_geom, surface, physics_dt_s, contact)
    tip_site = tool_model.find("site", "tip")
    tool_body = tool_model.find("body", "tool")
    arena.sensor.add("framepos", name="tip_pos", objtype="site", objname=tip_site)
    arena.sensor.add("framelinvel", name="tip_linvel", objtype="site", objname=tip_site)
    # found (number of tool-surface contacts) and the net normal force (N) of those contacts.
    arena.sensor.add(
        "contact",
        name="tool_contact",
        subtree1=tool_body,
        geom2=surface_geom,
        num=1,
        data="found force",
        reduce="netforce",
    )

    _complete_home_key(arm, robot, sheet is not None, elastic is not None)

    if history_samples < 1:
        raise ValueError(f"history_samples must be >= 1, got {history_samples}")
    for sensor in arena.sensor.all_children() + tool_model.sensor.all_children():
        sensor.nsample = history_samples

    xml = arena.to_xml_string()
    assets = arena.get_assets()
    model = mujoco.MjModel.from_xml_string(xml, assets)

    slices = {}
    for name, width in SENSORS + ((("sheet_pos", 1),) if sheet is not None else ()):
        full = name if name in ("tip_pos", "tip_linvel", "tool_contact", "sheet_pos") else tool_prefix(robot) + name
        sid = _name2id(model, mujoco.mjtObj.mjOBJ_SENSOR, full)
        a = int(model.sensor_adr[sid])
        if int(model.sensor_dim[sid]) != width:
            raise RuntimeError(f"sensor {full!r} has width {model.sensor_dim[sid]}, expected {width}")
        slices[name] = slice(a, a + width)
    pre = robot.prefix
    joint_ids = [_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, pre + j) for j in robot.joints]
    pos_act = [_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, pre + j + "_pos") for j in robot.joints]
    vel_act = [_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, pre + j + "_vel") for j in robot.joints]
    pin_model, tip_frame = build_pinocchio(tool, robot)
    rotors = [] if elastic is None else [_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, ROTOR + j) for j in robot.joints]
    return Scene(
        model=model,
        xml=xml,
        robot=robot,
        tool=tool,
        surface_spec=surface,
        contact=pair,
        pin_model=pin_model,
        tip_frame=tip_frame,
        joint_qpos_adr=np.array([model.jnt_qposadr[j] for j in joint_ids]),
        qd_max_radps=np.array([model.actuator_ctrlrange[a][1] for a in vel_act]),
        pos_actuators=np.array(pos_act),
        vel_actuators=np.array(vel_act),
        pos_act_adr=np.array([model.actuator_actadr[a] for a in pos_act]),
        sensor_slices=slices,
        assets=assets,
        rotor_qpos_adr=np.array([model.jnt_qposadr[j] for j in rotors], dtype=int),
        sheet=sheet,
        elastic=elastic,
    )
