"""Building a trial, once: where a config's values become a trial's parts. `build_trial` makes each
part once: the scene (built once per process and cached), the true and modelled surfaces, the seeded
start state, the controller (its modulation and contact parameters, a baseline's normal-axis law or a
plug-in) and the IK, the stages (sim/stages/), the bounce rules and the arm's limits along the normal
at the start. The loop and the env read the `Trial` it returns, the writers the `TrialResult`, which
carries its scene and surfaces; nothing downstream rebuilds a part from the config.

The part functions below (`contact_pair`, `servo`, `panel`, ...) each read a validated `TrialConfig`
and return a fresh object. A replay, which runs no trial, calls `trial_metrics` (its rho and bounce
rules from the config and the seed's start pose, no controller: it never imports a plug-in).

Lazy imports: the scene builder (MuJoCo) is imported when a scene is built, so that what reads a
part's figures without building a trial (`wipe report`'s contact pair) loads no simulator.
"""

from __future__ import annotations

from collections import OrderedDict
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING

import numpy as np

from iiwa_wipe.controllers.axis_bandwidth import AxisLimits, axis_limits, kinematic_rho_m
from iiwa_wipe.controllers.ik import DampedLeastSquaresIK
from iiwa_wipe.controllers.modulation import ModulationParams
from iiwa_wipe.controllers.nominal_ds import paper_iiwa_ds
from iiwa_wipe.controllers.plugin import make_controller
from iiwa_wipe.controllers.transition import CONTROLLERS, ContactParams, TransitionController, is_baseline
from iiwa_wipe.robots import ServoParams, get_robot
from iiwa_wipe.scenes.materials import ContactPair
from iiwa_wipe.scenes.materials import contact_pair as material_pair
from iiwa_wipe.scenes.tools import get_tool
from iiwa_wipe.sim.bounces import BounceRules, bounce_rules
from iiwa_wipe.sim.config import TrialConfig
from iiwa_wipe.sim.physics_record import PhysicsRecord
from iiwa_wipe.sim.stages import StageContext, Stages, trial_stages
from iiwa_wipe.sim.trial.geometry import (
    _registered,
    _surface_frame,
    registration,
    trial_metrics_of,
    trial_signals,
    trial_surfaces,
)

if TYPE_CHECKING:
    from iiwa_wipe.scenes.builder import Scene

# A baseline's normal law holds a force after contact. Where the config holds a press depth instead
# (contact.force_target_n = None, which only the DS controllers can follow), the baseline holds the
# contact phase's default force target, ContactParams'.
BASELINE_FORCE_FALLBACK_N = ContactParams().force_target_n


def panel(cfg: TrialConfig):
    """The sheet's panel (scenes/compliance.py), None where the surface is rigid."""
    if cfg.sheet.model == "rigid":
        return None
    from iiwa_wipe.scenes.compliance import panel_for  # the scene builder's module: loads MuJoCo

    given = cfg.sheet.model_dump(exclude={"model"})
    return panel_for(cfg.scene, cfg.surface_spec().radius_m, **given)


def elastic_joints(cfg: TrialConfig):
    """The arm's elastic joints, scaled (None: rigid); a ValueError where the arm has no figures."""
    if cfg.joints.model == "rigid":
        return None
    figures = get_robot(cfg.robot).elastic_joints
    if figures is None:
        raise ValueError(f"robot {cfg.robot!r} gives no elastic-joint figures (robots/{cfg.robot}/spec.py)")
    return figures.scaled(cfg.joints.stiffness_scale, cfg.joints.damping_scale)


def servo(cfg: TrialConfig):
    """The joint servo: the gains of `servo.model` (robots/<arm>/spec.py), times faults.servo_gain_scale
    (None: the robot's own gains, unscaled)."""
    scale = cfg.faults.servo_gain_scale
    if scale == 1.0 and cfg.servo.model == "ours":
        return None
    from iiwa_wipe.scenes.builder import ServoSpec  # the scene builder: loads MuJoCo

    figures = cfg.servo.model_dump(exclude={"model"})
    kp, kv = get_robot(cfg.robot).servo_gains(cfg.servo.model, ServoParams(**figures))
    return ServoSpec(tuple(k * scale for k in kp), tuple(k * scale for k in kv))


def modulation_params(cfg: TrialConfig) -> ModulationParams:
    """The modulation's parameters, with eta_bar = |surface_error_m| (in place of modulation.eta_bar_m)
    where faults.eta_bar_known."""
    params = cfg.modulation.params()
    if cfg.faults.eta_bar_known:
        params = replace(params, eta_bar_m=abs(cfg.surface_error_m))
    return params


def contact_pair(cfg: TrialConfig) -> ContactPair:
    """The tool-surface material pair, with the config's overrides. Whether MuJoCo can realise it at this
    physics step is checked when the scene is built (scenes/materials.py), so a sweep point it cannot
    realise fails its trials with the reason instead of refusing the whole campaign."""
    return material_pair(
        get_tool(cfg.tool).material,
        cfg.surface_spec().material,
        cfg.contact.restitution,
        cfg.contact.timeconst_s,
        cfg.contact.friction,
    )


def contact_params(cfg: TrialConfig) -> ContactParams:
    """The contact phases' parameters: the press, the force target and the wipe."""
    return cfg.contact.params(wipe=cfg.wipe.params())


def normal_axis(cfg: TrialConfig):
    """The baseline's normal-axis controller (None for the DS controllers and plug-ins)."""
    if not is_baseline(cfg.controller):
        return None
    entry = CONTROLLERS[cfg.controller]
    # a law that integrates over the control tick takes the trial's (its config omits dt_s)
    tick = {"dt_s": cfg.control_dt_s} if "dt_s" in entry.params.__dataclass_fields__ else {}
    force = cfg.contact.force_target_n
    table = getattr(cfg.baselines, cfg.controller, None)  # None: a baseline registered without a config table
    params = entry.params(**tick) if table is None else table.params(**tick)
    return entry.axis(params, BASELINE_FORCE_FALLBACK_N if force is None else force)


def plugin(cfg: TrialConfig):
    """A fresh instance of the plug-in controller (None for a built-in one): this imports and runs the
    plug-in's code (a ValueError names the module or class that is missing)."""
    return None if cfg.controller in CONTROLLERS else make_controller(cfg.controller, cfg.controller_params)


_SCENES: OrderedDict = OrderedDict()
SCENE_CACHE = 8  # scenes a process keeps (a sweep over contact figures builds one per point)


def scene_for(cfg: TrialConfig) -> Scene:
    """The trial's scene, built once per process for each (robot, tool, surface, physics step, contact pair,
    servo) and reused, the SCENE_CACHE most recently used kept (a Scene is read-only: every trial makes
    its own MjData and Pinocchio data)."""
    spec = cfg.surface_spec()
    pair, gains = contact_pair(cfg), servo(cfg)
    sheet, elastic = panel(cfg), elastic_joints(cfg)
    key = (cfg.robot, cfg.tool, spec, cfg.physics_dt_s, cfg.substeps, pair, gains, sheet, elastic)
    if key in _SCENES:
        _SCENES.move_to_end(key)
        return _SCENES[key]
    from iiwa_wipe.scenes.builder import build_scene  # loads MuJoCo: only where a scene is built

    scene = build_scene(
        get_tool(cfg.tool),
        spec,
        gains,
        physics_dt_s=cfg.physics_dt_s,
        history_samples=cfg.substeps,
        contact=pair,
        robot=get_robot(cfg.robot),
        sheet=sheet,
        elastic=elastic,
    )
    _SCENES[key] = scene
    while len(_SCENES) > SCENE_CACHE:
        _SCENES.popitem(last=False)
    return scene


@dataclass(frozen=True, kw_only=True)
class Trial:
    """Everything a trial needs before its physics runs, drawn from its config and seed. One trial's:
    its controller and stages keep state as it runs."""

    scene: Scene
    true_surface: object  # the physical surface's distance function
    controller_surface: object  # the controller's model of it
    controller: TransitionController
    ik: DampedLeastSquaresIK
    q0: np.ndarray  # the start joint configuration (IK from the robot's home pose)
    x0: np.ndarray  # the start tip position
    limits: AxisLimits  # what the servoed arm can follow along the normal at q0
    stages: Stages | None = None  # between the physics and the controller (None: a setup's, no loop)
    max_ticks: int = 0  # the approach's timeout and the contact phases, in ticks
    rules: BounceRules | None = None  # the bounce counts' thresholds (sim/bounces.py)


def max_ticks(cfg: TrialConfig) -> int:
    """The most control ticks a trial can run: the approach's timeout and the contact phases after it."""
    return int(np.ceil((cfg.approach_timeout_s + cfg.after_contact_s) / cfg.control_dt_s)) + 1


@dataclass(frozen=True, kw_only=True)
class _Start:
    frame: np.ndarray  # columns t1, t2, n at the aim point
    aim: np.ndarray  # the aim point (on the controller's model of the surface)
    target: np.ndarray
    ik: DampedLeastSquaresIK
    q0: np.ndarray
    x0: np.ndarray
    scene: Scene


def _start_state(cfg: TrialConfig, scene: Scene, true_surface=None) -> _Start:
    """The start state drawn from the trial's seed, and the DS target; `true_surface`, the trial's
    where the caller has made it (None: made here)."""
    spec = cfg.surface_spec()
    true_surface = spec.distance_function() if true_surface is None else true_surface
    aim = np.asarray(spec.position_m, dtype=float)
    frame = _surface_frame(true_surface, aim, spec.rotation)
    if _registered(cfg):  # the cell places the start, the DS's frame and its target by its model
        rot, shift = registration(cfg, true_surface, aim, frame)
        aim, frame = aim - rot.T @ shift, rot.T @ frame
    rng = np.random.default_rng(cfg.seed)
    lat = rng.uniform(-1.0, 1.0, size=2) * np.asarray(cfg.start.lateral_m)
    height = rng.uniform(cfg.start.height_min_m, cfg.start.height_max_m)
    x0 = aim + frame @ np.array([lat[0], lat[1], height])
    target = aim + frame @ np.array([cfg.target_lateral_m[0], cfg.target_lateral_m[1], -cfg.contact.press_depth_m])
    home = scene.robot.home_q
    ik = DampedLeastSquaresIK(scene.pin_model, scene.tip_frame, scene.qd_max_radps, home, engine=cfg.engine)
    q0, err = ik.solve_pose(home, x0, -frame[:, 2])
    if err > 1e-4:
        raise ValueError(f"start tip position {x0.round(4).tolist()} is not reachable (IK error {err:.3g} m)")
    return _Start(frame=frame, aim=aim, target=target, ik=ik, q0=q0, x0=x0, scene=scene)


def _trial_params(cfg: TrialConfig, limits: AxisLimits) -> ModulationParams:
    """The modulation's parameters, with the kinematic rule's rho (from the arm's limits at the start
    pose) where it is asked for."""
    params = modulation_params(cfg)
    if cfg.modulation.rho_rule == "kinematic":
        rho = kinematic_rho_m(limits, params.delta_mps, params.eta_bar_m, cfg.modulation.bandwidth_ratio)
        params = replace(params, rho_m=rho)  # checks the paper's conditions again, for this rho
    return params


def build_trial(cfg: TrialConfig, scene: Scene | None = None) -> Trial:
    """The trial, built once from its config and seed (no physics run yet): `setup_trial` and its
    stages. A plug-in controller is imported and built here, and nowhere before."""
    setup, start = _setup(cfg, scene)
    ticks = max_ticks(cfg)
    scene = setup.scene
    context = StageContext(
        n_sub=cfg.substeps, max_ticks=ticks, dt_s=cfg.control_dt_s, n_joints=scene.robot.nq,
        tool_mass_kg=scene.tool.mass_kg, gravity_mps2=tuple(scene.model.opt.gravity),
    )  # fmt: skip
    rules = bounce_rules(cfg, contact_normal_row(start))
    return replace(setup, stages=trial_stages(cfg, context), max_ticks=ticks, rules=rules)


def contact_normal_row(start: _Start) -> np.ndarray:
    """J_n, the normal row of the tip's linear Jacobian at the contact pose (the tip on the aim point,
    the tool along the inward normal, solved from the start pose): what the measured count's noise floor
    maps the joint resolution through (sim/bounces.py bounce_rules)."""
    normal = start.frame[:, 2]
    q, err = start.ik.solve_pose(start.q0, start.aim, -normal)
    if err > 1e-4:
        raise ValueError(f"the contact pose at {start.aim.round(4).tolist()} is not reachable (IK error {err:.3g} m)")
    return normal @ start.ik.kinematics(q).jacobian[:3]


def trial_bounce_rules(cfg: TrialConfig) -> BounceRules:
    """The trial's bounce rules from its config alone (what a replay recomputes its metrics with): the
    start state is drawn again from the seed, for the contact pose's Jacobian. It builds no controller,
    so a replay never imports a plug-in."""
    return bounce_rules(cfg, contact_normal_row(_start_state(cfg, scene_for(cfg))))


def setup_trial(cfg: TrialConfig, scene: Scene | None = None) -> Trial:
    """A trial's parts without its stages: for what reads a trial's start, controller or surfaces and
    runs no loop (a plug-in controller is imported and built here too)."""
    return _setup(cfg, scene)[0]


def _setup(cfg: TrialConfig, scene: Scene | None = None) -> tuple[Trial, _Start]:
    scene = scene or scene_for(cfg)
    true_surface, controller_surface = trial_surfaces(cfg)
    start = _start_state(cfg, scene, true_surface)
    ds = paper_iiwa_ds(start.target, start.frame)
    limits = _limits_at_start(start)
    controller = TransitionController(
        cfg.controller,
        ds,
        controller_surface,
        _trial_params(cfg, limits),
        contact=contact_params(cfg),
        frame=start.frame,
        axis=normal_axis(cfg),
        plugin=plugin(cfg),
        engine=cfg.engine,
    )
    trial = Trial(
        scene=scene, true_surface=true_surface, controller_surface=controller_surface, controller=controller,
        ik=start.ik, q0=start.q0, x0=start.x0, limits=limits,
    )  # fmt: skip
    return trial, start


def start_axis_limits(scene: Scene, ik: DampedLeastSquaresIK, q: np.ndarray, normal: np.ndarray) -> AxisLimits:
    """What the servoed arm can follow along the surface normal at q (controllers/axis_bandwidth.py), with the
    servo stiffness of the simulated actuators and the tool as the payload."""
    kp = scene.model.actuator_gainprm[scene.pos_actuators, 0]
    jac = ik.kinematics(q).jacobian[:3]
    return axis_limits(scene.pin_model, q, jac, normal, kp, scene.qd_max_radps, scene.tool.mass_kg)


def _limits_at_start(start: _Start) -> AxisLimits:
    """The arm's limits along the surface normal at the start pose: what the kinematic rho reads."""
    return start_axis_limits(start.scene, start.ik, start.q0, start.frame[:, 2])


def trial_rho_m(cfg: TrialConfig) -> float:
    """The transition region's depth in force: rho_m, or the kinematic rule's (from the start pose). It
    builds no controller, so a replay never imports a plug-in."""
    if cfg.modulation.rho_rule == "fixed":
        return cfg.modulation.rho_m
    return _trial_params(cfg, _limits_at_start(_start_state(cfg, scene_for(cfg)))).rho_m


def trial_metrics(
    cfg: TrialConfig, physics: PhysicsRecord, rho_m: float | None = None, surfaces=None, rules=None
) -> dict:
    """The trial's metrics from its config and physics record alone: what `wipe run` writes live and
    what `wipe replay` recomputes from an MCAP file. `rho_m` None: derived from the config
    (`trial_rho_m`); `rules` None: the config's, with the contact pose's Jacobian
    (`trial_bounce_rules`); the rest as `trial_signals`."""
    rho_m = trial_rho_m(cfg) if rho_m is None else rho_m
    rules = trial_bounce_rules(cfg) if rules is None else rules
    return trial_metrics_of(cfg, trial_signals(cfg, physics, rho_m, surfaces, rules))
