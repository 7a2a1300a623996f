"""Nominal second-order dynamical systems f(x, xdot) = -D xdot - A (x - x_target)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

# The paper's iiwa gains (Sec. V.B), expressed in the surface frame [t1, t2, n].
PAPER_IIWA_D = 40.0
PAPER_IIWA_A = np.array([[400.0, 0.0, 0.0], [0.0, 400.0, 0.0], [4000.0, 4000.0, 400.0]])


@dataclass(frozen=True)
class LinearDS:
    """f(x, v) = -D v - A (x - target), with D and A given in world coordinates."""

    damping: np.ndarray
    stiffness: np.ndarray
    target_m: np.ndarray

    def __post_init__(self) -> None:
        d = np.asarray(self.target_m, dtype=float).size
        for name in ("damping", "stiffness"):
            value = np.asarray(getattr(self, name), dtype=float)
            if value.shape != (d, d) or not np.all(np.isfinite(value)):
                raise ValueError(f"LinearDS.{name} must be a finite {d}x{d} matrix, got shape {value.shape}")
            object.__setattr__(self, name, value)
        object.__setattr__(self, "target_m", np.asarray(self.target_m, dtype=float))

    def __call__(self, x: np.ndarray, v: np.ndarray) -> np.ndarray:
        return -self.damping @ v - self.stiffness @ (x - self.target_m)

    def with_target(self, target_m: np.ndarray) -> LinearDS:
        """The same gains pulling to another target. The gains were validated when this DS was made, so
        only the target is checked (the exact flow moves the target every wiping tick)."""
        target = np.asarray(target_m, dtype=float)
        if target.shape != self.target_m.shape:
            raise ValueError(f"LinearDS target must have shape {self.target_m.shape}, got {target.shape}")
        out = object.__new__(LinearDS)
        for name, value in (("damping", self.damping), ("stiffness", self.stiffness), ("target_m", target)):
            object.__setattr__(out, name, value)
        return out


def surface_frame_ds(
    d_gain: float, a_surface: np.ndarray, target_m: np.ndarray, r_world_surface: np.ndarray
) -> LinearDS:
    """A DS whose gains are written in the surface frame; `r_world_surface` has columns [t1, t2, n]."""
    r = np.asarray(r_world_surface, dtype=float)
    if not np.allclose(r.T @ r, np.eye(r.shape[0]), atol=1e-9):
        raise ValueError("r_world_surface must be a rotation matrix (orthonormal columns [t1, t2, n])")
    if not d_gain > 0:
        raise ValueError(f"damping gain D must be > 0, got {d_gain}")
    a_world = r @ np.asarray(a_surface, dtype=float) @ r.T
    return LinearDS(d_gain * np.eye(r.shape[0]), a_world, target_m)


def paper_iiwa_ds(target_m: np.ndarray, r_world_surface: np.ndarray) -> LinearDS:
    """The paper's iiwa nominal DS: D = 40 I, A = [[400,0,0],[0,400,0],[4000,4000,400]] (surface frame)."""
    return surface_frame_ds(PAPER_IIWA_D, PAPER_IIWA_A, target_m, r_world_surface)


def critically_damped_ds(k_hz: float, target_m: np.ndarray) -> LinearDS:
    """The 2-D study's f = -2K xdot - K^2 (x - x*), K a scalar rate (1/s)."""
    if not k_hz > 0:
        raise ValueError(f"K must be > 0 (1/s), got {k_hz}")
    d = np.asarray(target_m).size
    return LinearDS(2.0 * k_hz * np.eye(d), k_hz**2 * np.eye(d), target_m)
