"""MJCF scenes composed with dm_control.mjcf: the robot file, a tool on its flange, a surface."""
