"""MJCF scenes composed with dm_control.mjcf: the robot file, a tool on its flange, a surface.

Import `mjcf` from here: dm_control picks an OpenGL backend when first imported, and composing scenes
needs none (without a display it would warn about a missing X11 DISPLAY). It is imported on first use,
so that reading the registries here (surfaces, tools, materials) loads no simulator.
"""

import os

__all__ = ["mjcf"]


def __getattr__(name: str):
    if name == "mjcf":
        os.environ.setdefault("MUJOCO_GL", "disable")
        # dm_control on first use of scenes.mjcf: the registries here load no simulator
        from dm_control import mjcf

        return mjcf
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
