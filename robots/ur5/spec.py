"""The Universal Robots UR5, from example-robot-data's `ur_description/urdf/ur5_robot.urdf`, read by
both engines through robots/urdf.py: a 6-joint arm, which shows that the joint count is data. README.md
gives the source of every figure."""

from __future__ import annotations

import numpy as np

from iiwa_wipe.robots import RobotSpec
from iiwa_wipe.robots.urdf import UrdfArm, example_robot_data

URDF = example_robot_data("ur_description/urdf/ur5_robot.urdf")
JOINTS = ("shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint", "wrist_1_joint", "wrist_2_joint", "wrist_3_joint")
EFFORT_NM = (150.0, 150.0, 150.0, 28.0, 28.0, 28.0)  # the URDF's effort limits
# Universal Robots publishes no joint servo gains. Ours: stiffness in proportion to each joint's torque
# limit, kp = c tau_max, kv = kp / 20 (the iiwa's ratio on its big axes), with c chosen so that the
# servoed arm's natural frequency along the surface normal, at the middle of Table I's start region and
# averaged over its two set-ups, equals the iiwa's, 31.8 rad/s: 34.9 rad/s at c = 20 gave
# c = 20 (31.84 / 34.91)^2 = 16.6 (README.md; tests/test_robots.py checks it).
GAIN_PER_NM = 16.6
KP = tuple(GAIN_PER_NM * t for t in EFFORT_NM)
KV = tuple(k / 20.0 for k in KP)

ARM = UrdfArm(
    name="ur5",
    urdf=URDF,
    package_prefix="package://example-robot-data/robots/",
    package_root=URDF.parents[2],
    joints=JOINTS,
    # ur_description's tool0: 82.3 mm along wrist_3_link's y, turned so that its z points out of the flange
    flange_parent="wrist_3_link",
    flange_pos=(0.0, 0.0823, 0.0),
    flange_rpy=(-np.pi / 2, 0.0, 0.0),
    kp=KP,
    kv=KV,
    armature=0.1,  # MuJoCo Menagerie universal_robots_ur5e/ur5e.xml, the joint default
    home=(0.0, -np.pi / 2, np.pi / 2, -np.pi / 2, -np.pi / 2, 0.0),  # the flange down in front of the base
)

SPEC = RobotSpec(
    name="ur5",
    description=URDF,
    joints=JOINTS,
    flange="flange",
    kp_nm_per_rad=KP,
    kv_nms_per_rad=KV,
    gains_source=(
        "ours (Universal Robots publishes none): kp = c x torque limit, kv = kp / 20, c = 16.6 Nm/rad per Nm tuned "
        "to the iiwa servo's normal bandwidth at Table I's start poses (31.8 rad/s)"
    ),
    mjcf_xml=ARM.mjcf_xml,
    pinocchio=ARM.pinocchio,
)
