"""The task-space controller of a trial: nominal DS, modulated near the surface, then press and wipe.

Phases:
- APPROACH: x_ddot = M f (modulated) or f (the unmodulated baseline) until the loop reports the first
  contact;
- PRESS (for `settle_s`), then WIPE: the normal acceleration regulates the reference to a depth d below
  the surface with a critically damped law of rate w,
      N = -kappa - 2 w v_n - w^2 (Gamma + d),
  and d integrates the normal-force error (an admittance on the wrist force sensor),
      d_dot = k_f (F_target - F_measured), -depth_max <= d <= depth_max,
  so the tool keeps a moderate force where the controller's surface model and the real one differ
  (the fender under its tangent-plane approximation; a surface that is not where the controller
  believes, where d < 0 holds the reference above the believed surface). The tangential components of
  the nominal DS pass unchanged (the same first-row-only Lambda as the modulation, with this N and
  weight 1); in WIPE the DS target slides along the wiping pattern.
After contact the normal motion never depends on the nominal DS's normal row, whose cross-coupling
gains (4000 in the paper's A) would otherwise push the tool in or out with every tangential error.
Both the modulated and the unmodulated controller use the same contact phases: they differ only in
how they approach. The baselines (hysteresis, switched, reach) keep the phases and the wiping target
but set the normal acceleration in every phase from their own normal-axis law
(controllers/baselines/axis.py), the DS only the tangential components; a law designed to approach
with the modulated DS (`axis.modulated_approach`) leaves the APPROACH phase to the modulation and
takes over at the first contact.

Every controller is a `TransitionController`: the phase logic above is one method for all of them
(`advance_phase`), and what each does in a phase is its peer's: `DSPeer` (modulated, nominal),
`AxisPeer` (a baseline's normal-axis law), `PluginPeer` (a user's controller). Each built-in is also
called as a plug-in is (`controller(state)` with a `ControllerState`, controllers/plugin.py), so
that one can stand, or be wrapped, wherever a plug-in does.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Annotated, Literal

import numpy as np
from annotated_types import Ge, Gt, Le, Lt

from iiwa_wipe.controllers.baselines.axis import (
    HysteresisAxis,
    HysteresisParams,
    ReachAxis,
    ReachParams,
    SwitchedAxis,
    SwitchedParams,
)
from iiwa_wipe.controllers.engines import Engine, check_engine
from iiwa_wipe.controllers.flow import MODULATED_LAW, NOMINAL_LAW, PRESS_LAW, PlaneFrame, TickLaw
from iiwa_wipe.controllers.modulation import (
    ModulationParams,
    ModulationState,
    Modulator,
    modulated_acceleration,
    region_of,
)
from iiwa_wipe.controllers.nominal_ds import LinearDS
from iiwa_wipe.controllers.plugin import ControllerState
from iiwa_wipe.controllers.surfaces import Plane, Surface
from iiwa_wipe.controllers.wipe import WipePattern
from iiwa_wipe.registry import Registry

APPROACH, PRESS, WIPE = 0, 1, 2


@dataclass(frozen=True)
class ControllerEntry:
    """A built-in controller: a DS one (no `axis`: the modulated or the nominal DS in every phase), or
    a baseline, its normal-axis law (controllers/baselines/axis.py) and that law's parameter class. A
    baseline's parameters are its config table, `baselines.<name>` (sim/config/models.py
    BaselinesConfig); one registered without a table runs at its parameter class's defaults."""

    axis: type | None = None
    params: type | None = None

    @property
    def baseline(self) -> bool:
        return self.axis is not None


# The one registry of built-in controllers (config, CLI and docs read it): the DS controllers, then the
# baselines. A controller outside the package is a plug-in (controllers/plugin.py), named by its path.
CONTROLLERS: Registry[ControllerEntry] = Registry("controller")
CONTROLLERS.register("modulated", ControllerEntry())
CONTROLLERS.register("nominal", ControllerEntry())
CONTROLLERS.register("hysteresis", ControllerEntry(HysteresisAxis, HysteresisParams))
CONTROLLERS.register("switched", ControllerEntry(SwitchedAxis, SwitchedParams))
CONTROLLERS.register("reach", ControllerEntry(ReachAxis, ReachParams))
ControllerKind = Literal[tuple(CONTROLLERS)]  # derived: the names registered when this module is imported


def is_baseline(kind: str) -> bool:
    return kind in CONTROLLERS and CONTROLLERS[kind].baseline


@dataclass(frozen=True, kw_only=True)
class ContactParams:
    """After contact. press_depth_m: initial depth of the reference below the surface (m);
    press_omega_per_s: rate of the normal regulation (1/s); force_target_n: normal force to hold (N), None
    for a fixed depth; force_gain_m_per_ns: k_f; depth_max_m: bound on d; settle_s: press before wiping;
    wipe: the wiping pattern and its duration. The ranges in the annotations are what a config file may
    set (sim/config/ reads them)."""

    press_depth_m: Annotated[float, Ge(0), Lt(0.05)] = 0.003
    press_omega_per_s: Annotated[float, Gt(0), Le(200)] = 15.0
    force_target_n: Annotated[float | None, Gt(0), Le(200)] = 15.0
    force_gain_m_per_ns: Annotated[float, Ge(0), Le(0.1)] = 2e-3
    depth_max_m: Annotated[float, Gt(0), Lt(0.05)] = 0.02
    settle_s: Annotated[float, Ge(0), Le(60)] = 0.3
    wipe: WipePattern = field(default_factory=WipePattern)

    def __post_init__(self) -> None:
        if not (0 <= self.press_depth_m <= self.depth_max_m < 0.05):
            raise ValueError(
                f"need 0 <= press_depth_m ({self.press_depth_m}) <= depth_max_m ({self.depth_max_m}) < 0.05 m"
            )
        if not self.press_omega_per_s > 0:
            raise ValueError(f"press_omega_per_s must be > 0, got {self.press_omega_per_s}")
        if self.force_target_n is not None and not (0 < self.force_target_n <= 200):
            raise ValueError(f"force_target_n must be in (0, 200] N, got {self.force_target_n}")
        if not self.force_gain_m_per_ns >= 0:
            raise ValueError(f"force_gain_m_per_ns must be >= 0, got {self.force_gain_m_per_ns}")
        if not self.settle_s >= 0:
            raise ValueError(f"settle_s must be >= 0, got {self.settle_s}")


@dataclass(kw_only=True)
class ControlOutput:
    state: ModulationState  # accel, Gamma, v_n, region, weight, omega, N, q1 at the DS state
    f: np.ndarray  # the nominal DS's acceleration
    phase: int
    depth_m: float  # the press depth d (0 before contact)
    mode: int = 0  # a baseline's control mode: 1 in force control (0 for the DS controllers)


class TransitionController:
    def __init__(
        self,
        kind: ControllerKind,
        ds: LinearDS,
        surface: Surface,
        modulation: ModulationParams,
        *,
        contact: ContactParams | None = None,
        frame: np.ndarray | None = None,
        axis=None,
        plugin=None,
        engine: Engine = "python",
    ) -> None:
        """`frame`: columns [t1, t2, n] of the surface frame at the aim point (wiping directions).
        `axis`: a baseline's normal-axis controller (controllers/baselines/axis.py), required for the
        baseline kinds: it sets the normal motion in every phase, the DS the tangential motion.
        `plugin`: a user's controller (controllers/plugin.py) for a `module:Class` kind: it sets the
        whole task acceleration in every phase. `engine`: "numba" runs a planar model's flow and press
        compiled (controllers/kernels.py), "python" as written (controllers/flow.py, `_press`)."""
        if kind not in CONTROLLERS and plugin is None:
            raise ValueError(f"controller must be one of {', '.join(CONTROLLERS)} or a plug-in; got {kind!r}")
        self.plugin = plugin
        if is_baseline(kind) != (axis is not None):
            raise ValueError(f"controller {kind!r} {'needs' if is_baseline(kind) else 'takes no'} normal-axis law")
        self.axis = axis
        self.kind = kind
        self.ds = ds
        self.target_m = ds.target_m.copy()  # where the DS pulls now: ds.target_m plus the wiping offset
        self.offset_m = np.zeros_like(self.target_m)  # the wiping pattern's offset of the target now
        self.surface = surface
        self.modulation = modulation
        self.contact = contact or ContactParams()
        self.frame = np.eye(ds.target_m.size) if frame is None else np.asarray(frame, dtype=float)
        self._tangents = tuple(map(tuple, self.frame[:, :2].tolist()))  # rows of [t1 t2] (`advance_phase`)
        self.modulator = Modulator(modulation, surface)
        self.phase = APPROACH
        self.t_contact: float | None = None
        self.depth_m = 0.0
        self._frame: PlaneFrame | None = None
        self.engine = check_engine(engine)
        self._planar = isinstance(surface, Plane) and ds.target_m.size == 3  # the float and compiled paths' case
        self._press_kernel = None  # engine "numba" on a 3-D plane model: the press compiled (controllers/kernels.py)
        if engine == "numba" and self._planar:
            from iiwa_wipe.controllers.kernels import plane_press  # numba: loaded by the compiled engine only

            self._press_kernel = plane_press
        # what this controller does in each phase: one peer a family, the phases shared (`step`)
        self.peer = (
            PluginPeer() if plugin is not None else AxisPeer() if axis is not None else DSPeer(kind == "modulated")
        )

    def step(
        self, x: np.ndarray, v: np.ndarray, contact: bool, t_s: float = 0.0, force_n: float = 0.0, dt_s: float = 0.0
    ) -> ControlOutput:
        """One control tick at DS state (x, v), time t_s; `contact` and `force_n` (normal force from
        the wrist sensor) are the loop's measurements; dt_s is the tick for the force integrator. The
        phase logic is the same for every controller (`advance_phase`); what each does in a phase is
        its peer's (`DSPeer`, `AxisPeer`, `PluginPeer`)."""
        self.advance_phase(contact, t_s)
        return self.peer.step(self, x, v, contact, t_s, force_n, dt_s)

    def __call__(self, state: ControllerState) -> np.ndarray:
        """The plug-in protocol (controllers/plugin.py `Controller`): the tip acceleration for a tick's
        state, so that a built-in controller serves wherever a plug-in does (a plug-in may wrap one)."""
        out = self.step(state.x_m, state.v_mps, state.contact, state.t_s, state.force_n, state.dt_s)
        return out.state.accel

    @property
    def mode(self) -> int:
        """The control mode for the logs: a baseline's (1 in force control), a plug-in's own, else 0."""
        if self.axis is not None:
            return int(self.axis.mode)
        return int(getattr(self.plugin, "mode", 0))

    def advance_phase(self, contact: bool, t_s: float, floats: bool = False) -> None:
        """The phases every controller shares: the first contact starts the press, `settle_s` later the
        wipe (if any), whose pattern then moves the DS target along the surface. `floats`: the wiping
        offset in the world on floats, as the compiled engine's whole tick takes it (controllers/
        compiled.py; numpy's product with the frame's 3 x 2 view costs 1.8 us and may round otherwise)."""
        c = self.contact
        if contact and self.phase == APPROACH:
            self.phase, self.t_contact, self.depth_m = PRESS, t_s, c.press_depth_m
        if self.phase != APPROACH:
            since = t_s - self.t_contact
            if self.phase == PRESS and since >= c.settle_s and c.wipe.pattern != "none":
                self.phase = WIPE
            if self.phase == WIPE:
                # f with the target moved by the offset is the DS at x - offset: no new DS per tick.
                t = since - c.settle_s
                if floats:
                    (u, w), ((a0, b0), (a1, b1), (a2, b2)) = c.wipe.offset_floats(t), self._tangents
                    self.offset_m = np.array([a0 * u + b0 * w, a1 * u + b1 * w, a2 * u + b2 * w])
                else:
                    self.offset_m = self.frame[:, :2] @ c.wipe.offset(t)
                self.target_m = self.ds.target_m + self.offset_m

    def integrate_depth(self, force_n: float, dt_s: float) -> None:
        """The press depth's tick in a contact phase: d integrates the normal-force error where a force
        target is set."""
        cp = self.contact
        if cp.force_target_n is not None:
            d = self.depth_m + dt_s * cp.force_gain_m_per_ns * (cp.force_target_n - force_n)
            self.depth_m = min(max(d, -cp.depth_max_m), cp.depth_max_m)

    def plane_frame(self) -> PlaneFrame | None:
        """The float and compiled paths' frame of a planar surface model (controllers/flow.py), made once
        a trial; None for a curved one."""
        if self._frame is None and self._planar:
            self._frame = PlaneFrame(self.surface, self.ds, compiled=self.engine == "numba")
        return self._frame

    def tick_law(self) -> TickLaw | None:
        """The continuous law of the tick that `step` just began (controllers/flow.py), its discrete
        updates (phase, press depth, wiping offset) made: the modulated or nominal approach, or the
        press of the contact phases; None where the acceleration is one evaluation a tick (a baseline's
        normal-axis law after its approach, a plug-in), for a zero-order hold."""
        return self.peer.tick_law(self)

    def _law(self, kind: str) -> TickLaw:
        """The tick's law of `kind`: the press's rate and depth where it is the press, and the moved target
        only while wiping (before, the DS pulls to its own target, and no moved DS is made)."""
        press = kind == PRESS_LAW
        return TickLaw(
            kind=kind,
            ds=self.ds,
            surface=self.surface,
            modulator=self.modulator,
            press_rate_per_s=self.contact.press_omega_per_s if press else 0.0,
            press_depth_m=self.depth_m if press else 0.0,
            frame=self.plane_frame(),
            target_m=self.target_m if self.phase == WIPE else None,
        )

    def _baseline(self, x: np.ndarray, v: np.ndarray, f: np.ndarray, force_n: float) -> ControlOutput:
        """The baseline's normal law with the DS's tangential motion: q1 . x_ddot = -p_ddot - kappa, so
        that Gamma_ddot = -p_ddot on a curved surface too."""
        if self.axis.modulated_approach and self.phase == APPROACH:  # the law takes over at contact
            return ControlOutput(state=self.modulator(x, v, f), f=f, phase=self.phase, depth_m=0.0, mode=self.mode)
        gamma, q1, dq1 = self.surface.normal_frame(x)
        vn = float(q1 @ v)
        p_ddot = self.axis.accel(-gamma, -vn, force_n)
        if p_ddot is None:  # the DS's own normal motion (the switched law in free motion)
            s = self._unmodulated(f, gamma, vn, q1)
        else:
            kappa = 0.0 if dq1 is None else float(v @ dq1 @ v)
            s = self._imposed(f, -p_ddot - kappa, gamma, vn, q1, omega=0.0)
        return ControlOutput(state=s, f=f, phase=self.phase, depth_m=0.0, mode=self.mode)

    def _plugin(self, x: np.ndarray, v: np.ndarray, contact: bool, t_s: float, force_n: float, dt_s: float):
        f = self.ds(x - self.offset_m, v)
        gamma, q1, _ = self.surface.normal_frame(x)
        vn = float(q1 @ v)
        state = ControllerState(
            t_s=t_s,
            dt_s=dt_s,
            x_m=x.copy(),
            v_mps=v.copy(),
            contact=bool(contact),
            force_n=force_n,
            gamma_m=gamma,
            normal=q1.copy(),
            vn_mps=vn,
            ds_accel=f.copy(),
            target_m=self.target_m.copy(),
            phase=self.phase,
            force_target_n=self.contact.force_target_n,
        )
        accel = np.asarray(self.plugin(state), dtype=float).reshape(-1)
        if accel.shape != (x.size,) or not np.all(np.isfinite(accel)):
            raise ValueError(f"controller {self.kind!r} returned {accel!r}, not a finite acceleration of size {x.size}")
        s = self._unmodulated(accel, gamma, vn, q1)
        return ControlOutput(state=s, f=f, phase=self.phase, depth_m=0.0, mode=self.mode)

    def _unmodulated(self, accel: np.ndarray, gamma: float, vn: float, q1: np.ndarray) -> ModulationState:
        """The state of an acceleration that no modulation shaped (weight 0): the nominal DS's, or a
        plug-in's."""
        return ModulationState(
            accel=accel, gamma=gamma, vn=vn, region=region_of(gamma, self.modulation.rho_m), weight=0.0, omega=0.0,
            n_accel=float(q1 @ accel), q1=q1,
        )  # fmt: skip

    def _imposed(
        self, f: np.ndarray, n_accel: float, gamma: float, vn: float, q1: np.ndarray, omega: float, accel=None
    ) -> ModulationState:
        """The state of f with its normal component replaced by n_accel (weight 1): the press, or a
        baseline's normal law; omega, the normal regulation's rate where it has one (else 0). `accel`:
        that acceleration where a compiled kernel has made it (None: made here)."""
        return ModulationState(
            accel=modulated_acceleration(q1, f, n_accel, 1.0) if accel is None else accel, gamma=gamma, vn=vn,
            region=region_of(gamma, self.modulation.rho_m), weight=1.0, omega=omega, n_accel=n_accel, q1=q1,
        )  # fmt: skip

    def _plain(self, x: np.ndarray, v: np.ndarray, f: np.ndarray) -> ModulationState:
        gamma, q1, _ = self.surface.normal_frame(x)
        return self._unmodulated(f, gamma, float(q1 @ v), q1)

    def _press(self, x: np.ndarray, v: np.ndarray, f: np.ndarray) -> ModulationState:
        gamma, q1, dq1 = self.surface.normal_frame(x)
        vn = float(q1 @ v)
        w = self.contact.press_omega_per_s
        kappa = 0.0 if dq1 is None else float(v @ dq1 @ v)
        n_accel = -kappa - 2.0 * w * vn - w * w * (gamma + self.depth_m)
        return self._imposed(f, n_accel, gamma, vn, q1, omega=w)


class DSPeer:
    """The DS controllers ("modulated", the paper's; "nominal", its unmodulated baseline): the DS,
    modulated or not, in the approach; in the contact phases the press of the normal regulation, with
    the press depth integrating the force error where a force target is set."""

    def __init__(self, modulated: bool):
        self.modulated = modulated

    def step(self, c: TransitionController, x, v, contact, t_s, force_n, dt_s) -> ControlOutput:
        if c.phase == APPROACH:
            f = c.ds(x, v)
            s = c.modulator(x, v, f) if self.modulated else c._plain(x, v, f)
            return ControlOutput(state=s, f=f, phase=APPROACH, depth_m=0.0)
        c.integrate_depth(force_n, dt_s)
        if c._press_kernel is not None:
            w, plane = c.contact.press_omega_per_s, c.surface
            f, accel, gamma, vn, n_accel = c._press_kernel(
                x, v, c.offset_m, c.ds.target_m, c.ds.damping, c.ds.stiffness, plane.point_m, plane.normal, w, c.depth_m
            )
            s = c._imposed(f, n_accel, gamma, vn, plane.normal, omega=w, accel=accel)
            return ControlOutput(state=s, f=f, phase=c.phase, depth_m=c.depth_m)
        f = c.ds(x - c.offset_m, v)
        return ControlOutput(state=c._press(x, v, f), f=f, phase=c.phase, depth_m=c.depth_m)

    def tick_law(self, c: TransitionController) -> TickLaw:
        if c.phase == APPROACH:
            return c._law(MODULATED_LAW if self.modulated else NOMINAL_LAW)
        return c._law(PRESS_LAW)


class AxisPeer:
    """A baseline (controllers/baselines/axis.py): its normal-axis law in every phase, the DS the
    tangential motion; a law designed to approach with the modulated DS takes over at the contact."""

    def step(self, c: TransitionController, x, v, contact, t_s, force_n, dt_s) -> ControlOutput:
        f = c.ds(x - c.offset_m, v)
        return c._baseline(x, v, f, force_n)

    def tick_law(self, c: TransitionController) -> TickLaw | None:
        if c.phase == APPROACH and c.axis.modulated_approach:
            return c._law(MODULATED_LAW)
        return None  # the law is one evaluation a tick: a zero-order hold


class PluginPeer:
    """A user's controller (controllers/plugin.py): the whole task acceleration in every phase."""

    def step(self, c: TransitionController, x, v, contact, t_s, force_n, dt_s) -> ControlOutput:
        return c._plugin(x, v, contact, t_s, force_n, dt_s)

    def tick_law(self, c: TransitionController) -> None:
        return None
