"""The task-space controller of a trial: nominal DS, modulated near the surface, then a press.

Phases: APPROACH (x_ddot = M f, or plain f for the unmodulated baseline) until the loop reports the
first contact, then PRESS: the normal acceleration regulates the reference to `press_depth_m` below
the surface with a critically damped law of rate `press_omega_hz`,
    N = -kappa - 2 w v_n - w^2 (Gamma + press_depth),
while the tangential components of the nominal DS pass unchanged (the same first-row-only Lambda as
the modulation, with this N and weight 1). After contact the normal motion therefore never depends on
the nominal DS's normal row, whose cross-coupling gains (4000 in the paper's A) would otherwise push
the tool in or out with every tangential error.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

from controllers.modulation import ModulationParams, ModulationState, Modulator, modulated_acceleration, region_of
from controllers.nominal_ds import LinearDS
from controllers.surfaces import Surface

APPROACH, PRESS = 0, 1
ControllerKind = Literal["modulated", "nominal"]


@dataclass(frozen=True)
class PressParams:
    press_depth_m: float = 0.003
    press_omega_hz: float = 15.0

    def __post_init__(self) -> None:
        if not (0 <= self.press_depth_m < 0.05):
            raise ValueError(f"press_depth_m must be in [0, 0.05) m, got {self.press_depth_m}")
        if not self.press_omega_hz > 0:
            raise ValueError(f"press_omega_hz must be > 0, got {self.press_omega_hz}")


@dataclass
class ControlOutput:
    state: ModulationState  # accel, Gamma, v_n, region, weight, omega, N, q1 at the DS state
    f: np.ndarray  # the nominal DS's acceleration
    phase: int


class TransitionController:
    def __init__(
        self,
        kind: ControllerKind,
        ds: LinearDS,
        surface: Surface,
        modulation: ModulationParams,
        press: PressParams | None = None,
    ) -> None:
        if kind not in ("modulated", "nominal"):
            raise ValueError(f"controller must be 'modulated' or 'nominal', got {kind!r}")
        self.kind = kind
        self.ds = ds
        self.surface = surface
        self.modulation = modulation
        self.press = press or PressParams()
        self.modulator = Modulator(modulation, surface)
        self.phase = APPROACH

    def step(self, x: np.ndarray, v: np.ndarray, contact: bool) -> ControlOutput:
        if contact and self.phase == APPROACH:
            self.phase = PRESS
        f = self.ds(x, v)
        if self.kind == "nominal":
            return ControlOutput(self._plain(x, v, f), f, self.phase)
        if self.phase == APPROACH:
            return ControlOutput(self.modulator(x, v, f), f, APPROACH)
        return ControlOutput(self._press(x, v, f), f, PRESS)

    def _plain(self, x: np.ndarray, v: np.ndarray, f: np.ndarray) -> ModulationState:
        gamma, q1, _ = self.surface.normal_frame(x)
        return ModulationState(
            f, gamma, float(q1 @ v), region_of(gamma, self.modulation.rho_m), 0.0, 0.0, float(q1 @ f), q1
        )

    def _press(self, x: np.ndarray, v: np.ndarray, f: np.ndarray) -> ModulationState:
        gamma, q1, dq1 = self.surface.normal_frame(x)
        vn = float(q1 @ v)
        w = self.press.press_omega_hz
        kappa = 0.0 if dq1 is None else float(v @ dq1 @ v)
        n_accel = -kappa - 2.0 * w * vn - w * w * (gamma + self.press.press_depth_m)
        return ModulationState(
            modulated_acceleration(q1, f, n_accel, 1.0),
            gamma,
            vn,
            region_of(gamma, self.modulation.rho_m),
            1.0,
            w,
            n_accel,
            q1,
        )
