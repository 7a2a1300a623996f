"""MJCF scenes composed with dm_control.mjcf: the robot file, a tool on its flange, a surface.

Import `mjcf` from here: dm_control picks an OpenGL backend when first imported, and composing scenes
needs none (without a display it would warn about a missing X11 DISPLAY).
"""

import os

os.environ.setdefault("MUJOCO_GL", "disable")

from dm_control import mjcf  # noqa: E402

__all__ = ["mjcf"]
