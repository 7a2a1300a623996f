"""Drop test: the coefficient of restitution of each tool on each surface, at any impact speed.

The tool alone (a free body, tip down, along the inward normal) starts with its tip at the surface's
aim point, a fraction of a physics step's travel above it, moving toward it at `speed_mps`: nothing
falls first, so any speed can be asked for and none is raised. A collision lasts a few physics steps,
so its e depends a little on where in a step it begins: each drop is run from the calibration's
onset phases (scenes/materials.PHASES) and reports the mean, with the range. With `gravity=False` the collision is the
contact model's alone (what scenes/materials.py calibrates); with gravity the tool's weight acts
through the collision too, which shows at low speeds. e = -v_out / v_in, with v_in the tip's normal
velocity at the last step before the first contact and v_out the one at the first step after
separation; a tool that does not separate within `duration_s` has e = 0 and no contact duration.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import mujoco
import numpy as np

from iiwa_wipe.rotations import matrix_quat_wxyz
from iiwa_wipe.scenes import mjcf
from iiwa_wipe.scenes.builder import add_tool_contacts
from iiwa_wipe.scenes.materials import PHASES, ContactPair, contact_pair, hertz_impact
from iiwa_wipe.scenes.surfaces import SurfaceSpec, add_surface
from iiwa_wipe.scenes.tools import ToolSpec, build_tool


@dataclass(frozen=True, kw_only=True)
class DropResult:
    tool: str
    surface: str
    gravity: bool
    speed_in_mps: float
    speed_out_mps: float
    restitution: float  # mean over the onset phases
    restitution_min: float
    restitution_max: float
    peak_force_n: float
    contact_ms: float | None  # None: still in contact at the end of the run (at the middle phase)
    target_restitution: float | None  # the pair's target (None: a compliant-wrist tool, its own spring)
    hertz_contact_ms: float  # an elastic Hertz impact of the same tip and mass, for comparison
    hertz_peak_force_n: float

    def row(self) -> dict:
        return asdict(self)


def _drop_model(
    tool: ToolSpec, surface: SurfaceSpec, gap_m: float, dt_s: float, gravity: bool, pair: ContactPair | None
) -> tuple[mujoco.MjModel, np.ndarray]:
    """The tool alone on a free joint, tip first, its tip gap_m above the surface's aim point."""
    arena = mjcf.RootElement(model="drop_test")
    arena.option.timestep = dt_s
    arena.option.integrator = "implicitfast"
    if not gravity:
        arena.option.gravity = [0.0, 0.0, 0.0]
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
    holder = arena.worldbody.add("body", name="holder", pos=origin, quat=matrix_quat_wxyz(rot))
    holder.add("freejoint", name="free")
    tool_model = build_tool(tool)
    if tool.wrist is not None:  # on the arm the whole tool is gravity-compensated; here none of it is
        tool_model.find("body", "wrist").gravcomp = 0
    holder.add("site", name="mount").attach(tool_model)
    add_tool_contacts(arena, tool_model, tool, surface_geom, surface, dt_s, pair)
    arena.sensor.add("framelinvel", name="tip_vel", objtype="site", objname=tool_model.find("site", "tip"))
    arena.sensor.add(
        "contact", name="contact", subtree1=tool_model.find("body", "tool"), geom2=surface_geom, num=1, data="found"
    )
    return mujoco.MjModel.from_xml_string(arena.to_xml_string(), arena.get_assets()), normal


def resting_contact_onsets(
    tool: ToolSpec,
    surface: SurfaceSpec,
    settle_s: float = 0.5,
    watch_s: float = 1.0,
    dt_s: float = 0.00025,
    pair: ContactPair | None = None,
) -> int:
    """Contact onsets of the tool resting on the surface under its weight, after `settle_s`.

    A contact model that comes to rest gives 0 (or 1, the run that was open when watching began);
    MuJoCo's contact with a uniform impedance of 0.7 or more keeps opening and closing forever."""
    model, _ = _drop_model(tool, surface, 0.0005, dt_s, True, pair)
    data = mujoco.MjData(model)
    mujoco.mj_step(model, data, nstep=int(round(settle_s / dt_s)))
    found = np.empty(int(round(watch_s / dt_s)))
    for i in range(found.size):
        mujoco.mj_step(model, data)
        found[i] = data.sensordata[3]
    c = found > 0
    return int(np.sum(c[1:] & ~c[:-1]))


def _collide(model: mujoco.MjModel, normal: np.ndarray, speed_mps: float, duration_s: float):
    """(v_in, v_out, peak normal force, contact duration or None) of the first collision."""
    data = mujoco.MjData(model)
    data.qvel[:3] = -normal * speed_mps
    mujoco.mj_forward(model, data)
    surf_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "surface")
    dt = model.opt.timestep
    v_in = t_on = None
    peak = 0.0
    prev_vn = float(data.sensordata[:3] @ normal)
    force = np.zeros(6)
    for _ in range(int(round(duration_s / dt))):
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
        elif t_on is not None:
            return v_in, vn, peak, data.time - t_on
        prev_vn = vn
    if v_in is None:
        raise RuntimeError(f"the tool never reached the surface in {duration_s} s")
    return v_in, 0.0, peak, None  # never separated: no rebound


def drop_test(
    tool: ToolSpec,
    surface: SurfaceSpec,
    speed_mps: float = 0.3,
    gravity: bool = True,
    dt_s: float = 0.00025,
    duration_s: float = 0.2,
    pair: ContactPair | None = None,
) -> DropResult:
    if not speed_mps > 0:
        raise ValueError(f"speed_mps must be > 0, got {speed_mps}")
    runs = []
    for phase in PHASES:
        model, normal = _drop_model(tool, surface, phase * speed_mps * dt_s, dt_s, gravity, pair)
        runs.append(_collide(model, normal, speed_mps, duration_s))
    e = np.array([v_out / -v_in for v_in, v_out, _, _ in runs])
    v_in, v_out, peak, duration = runs[len(runs) // 2]
    material_pair = pair or contact_pair(tool.material, surface.material)
    # On a compliant wrist only the tip meets the surface first: its mass is the Hertz impactor's.
    impactor_kg = tool.tip_mass_kg if tool.wrist is not None else tool.mass_kg
    hertz_s, hertz_n = hertz_impact(tool.material, surface.material, tool.tip_radius_m, impactor_kg, speed_mps)
    return DropResult(
        tool=tool.name,
        surface=surface.kind,
        gravity=gravity,
        speed_in_mps=-v_in,
        speed_out_mps=v_out,
        restitution=float(e.mean()),
        restitution_min=float(e.min()),
        restitution_max=float(e.max()),
        peak_force_n=max(r[2] for r in runs),
        contact_ms=None if duration is None else duration * 1000.0,
        target_restitution=None if tool.wrist is not None else material_pair.restitution,
        hertz_contact_ms=hertz_s * 1000.0,
        hertz_peak_force_n=hertz_n,
    )
