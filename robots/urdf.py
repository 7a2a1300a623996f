"""An arm from a URDF file, for both engines: the one text Pinocchio (`buildModelFromXML`) and MuJoCo
(`mujoco.MjSpec.from_string`, its URDF importer) read, and the MJCF the scenes compose (robots/README.md).

`UrdfArm.urdf_text()` transforms the file once: links to leave out (a gripper's fingers) and their
joints are dropped, visual meshes are dropped (MuJoCo does not read DAE), collision meshes get absolute
paths, and a `<mujoco>` element keeps every link a MuJoCo body as Pinocchio keeps every link a frame.
`UrdfArm.mjcf_xml()` adds what a URDF does not hold: per joint the position servo `<joint>_pos` and
the velocity actuator `<joint>_vel` (ctrlrange: the URDF's velocity limit), the armature, gravity
compensation through the actuators, the flange site and the `home` keyframe.

Lazy imports: MuJoCo and Pinocchio where a model is made, so that reading an arm's spec (the trial
config does) loads neither.
"""

from __future__ import annotations

import functools
import importlib.metadata
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from iiwa_wipe.rotations import rpy_quat_wxyz


def example_robot_data(relative: str) -> Path:
    """A file of the example-robot-data package, e.g. 'panda_description/urdf/panda.urdf'."""
    for f in importlib.metadata.files("example-robot-data") or ():
        if str(f).endswith(relative):
            return Path(f.locate()).resolve()
    raise FileNotFoundError(f"example-robot-data has no {relative}; is the package installed?")


def _actuator(spec, joint: str, kind: str, gain: float, bias: list[float], **extra) -> None:
    """A `<joint>_<kind>` actuator on the joint: gain and affine bias (MuJoCo's general actuator)."""
    import mujoco

    spec.add_actuator(
        name=f"{joint}_{kind}",
        target=joint,
        trntype=mujoco.mjtTrn.mjTRN_JOINT,
        gaintype=mujoco.mjtGain.mjGAIN_FIXED,
        biastype=mujoco.mjtBias.mjBIAS_AFFINE,
        gainprm=[gain] + [0.0] * 9,
        biasprm=bias + [0.0] * (10 - len(bias)),
        **extra,
    )


@dataclass(frozen=True, kw_only=True)
class UrdfArm:
    name: str  # the model name (every element of a composed scene is named `name/...`)
    urdf: Path
    package_prefix: str  # how the URDF names its package ('package://example-robot-data/robots/')
    package_root: Path  # where that prefix points
    joints: tuple[str, ...]
    flange_parent: str  # the link the flange is fixed to
    flange_pos: tuple[float, float, float]
    flange_rpy: tuple[float, float, float]  # the flange's z is the tool axis
    kp: tuple[float, ...]
    kv: tuple[float, ...]
    armature: float
    home: tuple[float, ...]
    drop_links: tuple[str, ...] = ()

    @functools.cache  # noqa: B019 - a frozen, hashable description: one text per arm
    def urdf_text(self) -> str:
        root = ET.parse(self.urdf).getroot()
        for el in list(root):
            child = el.find("child")
            if (el.tag == "link" and el.get("name") in self.drop_links) or (
                el.tag == "joint" and child is not None and child.get("link") in self.drop_links
            ):
                root.remove(el)
        for link in root.iter("link"):
            for visual in link.findall("visual"):
                link.remove(visual)
            for mesh in link.iter("mesh"):
                mesh.set("filename", mesh.get("filename").replace(self.package_prefix, f"{self.package_root}/"))
        ET.SubElement(ET.SubElement(root, "mujoco"), "compiler", fusestatic="false", discardvisual="true")
        return ET.tostring(root, encoding="unicode")

    def velocity_limits(self) -> tuple[float, ...]:
        by_name = {j.get("name"): j for j in ET.fromstring(self.urdf_text()).findall("joint")}  # not <transmission>s
        return tuple(float(by_name[n].find("limit").get("velocity")) for n in self.joints)

    @functools.cache  # noqa: B019
    def mjcf_xml(self) -> str:
        import mujoco

        spec = mujoco.MjSpec.from_string(self.urdf_text())
        spec.modelname = self.name
        model = spec.compile()
        for body in spec.bodies[1:]:
            body.gravcomp = 1.0
        spec.body(self.flange_parent).add_site(
            name="flange", pos=list(self.flange_pos), quat=list(rpy_quat_wxyz(self.flange_rpy)), size=[0.01, 0, 0]
        )
        for i, name in enumerate(self.joints):
            joint = spec.joint(name)
            joint.armature = self.armature
            joint.actgravcomp = True
            lo, hi = model.jnt_range[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)]
            # the servo of robots/iiwa14/iiwa14.xml: the reference (the activation) integrates ctrl
            _actuator(
                spec, name, "pos", self.kp[i], [0.0, -self.kp[i], 0.0], dyntype=mujoco.mjtDyn.mjDYN_INTEGRATOR,
                actearly=True, actlimited=True, actrange=[lo, hi], ctrllimited=False,
            )  # fmt: skip
        for i, (name, vmax) in enumerate(zip(self.joints, self.velocity_limits(), strict=True)):
            _actuator(spec, name, "vel", self.kv[i], [0.0, 0.0, -self.kv[i]], ctrllimited=True, ctrlrange=[-vmax, vmax])
        spec.add_key(name="home", qpos=list(self.home))
        # MjSpec.to_xml writes poses to 8 digits; the chain gets them at full precision, so that MuJoCo
        # and Pinocchio agree on the flange to 1e-9, not 1e-6.
        root = ET.fromstring(spec.to_xml())
        for element in root.iter("body"):
            body = spec.body(element.get("name"))
            element.set("pos", " ".join(repr(float(x)) for x in body.pos))
            element.set("quat", " ".join(repr(float(x)) for x in body.quat))
        for element in root.iter("site"):
            if element.get("name") == "flange":
                element.set("pos", " ".join(repr(float(x)) for x in self.flange_pos))
                element.set("quat", " ".join(repr(float(x)) for x in rpy_quat_wxyz(self.flange_rpy)))
        # and the limits (to_xml writes 6 digits): the joint ranges, the servo's actrange, the velocity limits
        ranges = {}
        for element in root.iter("joint"):
            lo, hi = spec.joint(element.get("name")).range
            ranges[element.get("name")] = f"{float(lo)!r} {float(hi)!r}"
            element.set("range", ranges[element.get("name")])
        vmax = dict(zip(self.joints, self.velocity_limits(), strict=True))
        for element in root.iter("general"):
            joint = element.get("joint")
            if element.get("name") == f"{joint}_pos":
                element.set("actrange", ranges[joint])
            elif element.get("name") == f"{joint}_vel":
                element.set("ctrlrange", f"{-vmax[joint]!r} {vmax[joint]!r}")
        return ET.tostring(root, encoding="unicode")

    def pinocchio(self):
        import pinocchio as pin

        model = pin.buildModelFromXML(self.urdf_text())
        parent = model.getFrameId(self.flange_parent)
        frame = model.frames[parent]
        q = rpy_quat_wxyz(self.flange_rpy)
        offset = pin.SE3(pin.Quaternion(q[0], q[1], q[2], q[3]).toRotationMatrix(), np.array(self.flange_pos))
        model.addFrame(pin.Frame("flange", frame.parentJoint, parent, frame.placement * offset, pin.FrameType.OP_FRAME))
        return model
