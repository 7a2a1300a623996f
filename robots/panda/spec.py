"""The Franka Emika Panda, from example-robot-data's `panda_description/urdf/panda.urdf`, read by both
engines through robots/urdf.py. The fingers are left out: the hand is the flange. README.md gives the
source of every figure."""

from __future__ import annotations

import numpy as np

from iiwa_wipe.robots import RobotSpec
from iiwa_wipe.robots.urdf import UrdfArm, example_robot_data

URDF = example_robot_data("panda_description/urdf/panda.urdf")

ARM = UrdfArm(
    name="panda",
    urdf=URDF,
    package_prefix="package://example-robot-data/robots/",
    package_root=URDF.parents[2],
    joints=tuple(f"panda_joint{i}" for i in range(1, 8)),
    # the hand's finger mount plane, 58.4 mm along the hand's z (the URDF's finger joints' origin)
    flange_parent="panda_hand",
    flange_pos=(0.0, 0.0, 0.0584),
    flange_rpy=(0.0, 0.0, 0.0),
    # Franka's joint impedance example (libfranka examples/joint_impedance_control.cpp)
    kp=(600.0, 600.0, 600.0, 600.0, 250.0, 150.0, 50.0),
    kv=(50.0, 50.0, 50.0, 50.0, 30.0, 25.0, 15.0),
    armature=0.1,  # MuJoCo Menagerie franka_emika_panda/panda.xml, the joint default
    home=(0.0, -np.pi / 4, 0.0, -3 * np.pi / 4, 0.0, np.pi / 2, np.pi / 4),  # Franka's "ready" pose
    drop_links=("panda_leftfinger", "panda_rightfinger"),
)

SPEC = RobotSpec(
    name="panda",
    description=URDF,
    joints=ARM.joints,
    flange="flange",
    kp_nm_per_rad=ARM.kp,
    kv_nms_per_rad=ARM.kv,
    gains_source="Franka's joint impedance example, libfranka examples/joint_impedance_control.cpp",
    mjcf_xml=ARM.mjcf_xml,
    pinocchio=ARM.pinocchio,
)
