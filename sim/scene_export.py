"""`wipe scene export`: a composed scene as one MJCF file with its mesh assets beside it."""

from __future__ import annotations

import os
from pathlib import Path

from iiwa_wipe.sim.io import write_atomic


def export_scene(scene, out: str | os.PathLike) -> list[Path]:
    """Write a composed scene (scenes/builder.py Scene) as one MJCF file at `out`, its mesh assets beside
    it under the names the file uses (dm_control's), so that `mujoco.MjModel.from_xml_path(out)` loads
    it with no other file. The arm's keyframe is named `home`, as MuJoCo Menagerie's are (dm_control
    prefixes it with the arm's name in the composed scene). Returns the paths written, the MJCF first,
    each written atomically."""
    out = Path(out)
    prefixed = f'<key name="{scene.robot.prefix}home"'
    if scene.xml.count(prefixed) != 1:
        raise RuntimeError(f"the composed scene has {scene.xml.count(prefixed)} keyframes {prefixed}, not one")
    xml = scene.xml.replace(prefixed, '<key name="home"')
    return [write_atomic(out, xml.encode())] + [
        write_atomic(out.parent / name, data) for name, data in sorted(scene.assets.items())
    ]
