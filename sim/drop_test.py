"""Drop test: the coefficient of restitution of each tool on each surface.

The tool alone (a free body, tip down) starts just above the surface's aim point moving toward it at
`speed_mps`, under gravity, with the scene's own contact pair parameters. e = -v_out / v_in, with v_in
the tip's normal velocity at the last step before the first contact (the start is set so that this is
`speed_mps` after the fall through the gap) and v_out the normal velocity at the first step after
separation.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from scenes import mjcf
from scenes.builder import add_tool_contacts
from scenes.surfaces import SurfaceSpec, add_surface, matrix_to_quat_wxyz
from scenes.tools import ToolSpec, build_tool


@dataclass(frozen=True)
class DropResult:
    tool: str
    surface: str
    speed_in_mps: float
    speed_out_mps: float
    restitution: float
    peak_force_n: float
    contact_duration_s: float


def _drop_model(tool: ToolSpec, surface: SurfaceSpec, gap_m: float, dt_s: float) -> tuple[mujoco.MjModel, np.ndarray]:
    """The tool alone on a free joint, tip first, gap_m above the surface's aim point."""
    arena = mjcf.RootElement(model="drop_test")
    arena.option.timestep = dt_s
    arena.option.integrator = "implicitfast"
    surface_geom = add_surface(arena, surface)
    gamma = surface.distance_function()
    aim = np.asarray(surface.position_m, dtype=float)
    normal = gamma.gradient(aim)
    # Tool z (tip direction) along -normal; the tip point starts gap_m above the aim point.
    z = -normal
    x = np.cross([0.0, 1.0, 0.0], z) if abs(z[1]) < 0.9 else np.cross([1.0, 0.0, 0.0], z)
    x /= np.linalg.norm(x)
    rot = np.column_stack([x, np.cross(z, x), z])
    origin = aim + normal * gap_m - z * tool.tip_offset_m
    holder = arena.worldbody.add("body", name="holder", pos=origin, quat=matrix_to_quat_wxyz(rot))
    holder.add("freejoint", name="free")
    tool_model = build_tool(tool)
    holder.add("site", name="mount").attach(tool_model)
    add_tool_contacts(arena, tool_model, tool, surface_geom, surface)
    arena.sensor.add("framelinvel", name="tip_vel", objtype="site", objname=tool_model.find("site", "tip"))
    arena.sensor.add(
        "contact", name="contact", subtree1=tool_model.find("body", "tool"), geom2=surface_geom, num=1, data="found"
    )
    return mujoco.MjModel.from_xml_string(arena.to_xml_string(), arena.get_assets()), normal


def resting_contact_onsets(
    tool: ToolSpec, surface: SurfaceSpec, settle_s: float = 0.5, watch_s: float = 1.0, dt_s: float = 0.00025
) -> int:
    """Contact onsets of the tool resting on the surface under its weight, after `settle_s`.

    A contact model that comes to rest gives 0 (or 1, the run that was open when watching began);
    MuJoCo's lightly damped contact with a uniform impedance keeps opening and closing forever.
    """
    model, _ = _drop_model(tool, surface, 0.0005, dt_s)
    data = mujoco.MjData(model)
    mujoco.mj_step(model, data, nstep=int(round(settle_s / dt_s)))
    found = np.empty(int(round(watch_s / dt_s)))
    for i in range(found.size):
        mujoco.mj_step(model, data)
        found[i] = data.sensordata[3]
    c = found > 0
    return int(np.sum(c[1:] & ~c[:-1]))


def drop_test(
    tool: ToolSpec,
    surface: SurfaceSpec,
    speed_mps: float = 0.3,
    gap_m: float = 0.002,
    dt_s: float = 0.00025,
    duration_s: float = 0.2,
) -> DropResult:
    if not speed_mps > 0:
        raise ValueError(f"speed_mps must be > 0, got {speed_mps}")
    model, normal = _drop_model(tool, surface, gap_m, dt_s)
    data = mujoco.MjData(model)
    # Start so that the tip meets the surface at speed_mps after falling gap_m under gravity.
    g_n = float(-model.opt.gravity @ normal)
    data.qvel[:3] = -normal * np.sqrt(max(speed_mps**2 - 2.0 * g_n * gap_m, 0.0))
    mujoco.mj_forward(model, data)
    surf_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "surface")
    v_in = v_out = None
    t_on = t_off = None
    peak = 0.0
    prev_vn = float(data.sensordata[:3] @ normal)
    force = np.zeros(6)
    for _ in range(int(round(duration_s / dt_s))):
        mujoco.mj_step(model, data)
        in_contact, fn = False, 0.0
        for i in range(data.ncon):
            c = data.contact[i]
            if surf_id in (c.geom1, c.geom2) and c.dist < 0:
                in_contact = True
                mujoco.mj_contactForce(model, data, i, force)
                fn += force[0]
        vn = float(data.sensordata[:3] @ normal)
        if in_contact:
            peak = max(peak, fn)
            if t_on is None:
                t_on, v_in = data.time, prev_vn
        elif t_on is not None and t_off is None:
            t_off, v_out = data.time, vn
            break
        prev_vn = vn
    if v_in is None:
        raise RuntimeError(f"the {tool.name} tool never reached the {surface.kind} surface in {duration_s} s")
    if v_out is None:  # never separated: perfectly plastic impact
        v_out, t_off = 0.0, data.time
    return DropResult(tool.name, surface.kind, -v_in, v_out, v_out / -v_in, peak, t_off - t_on)
