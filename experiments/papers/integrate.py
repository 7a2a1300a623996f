"""One classical Runge-Kutta step for the 1-DOF studies (Heck, Carloni, Martino)."""

from __future__ import annotations

from collections.abc import Callable, Sequence


def rk4_step(f: Callable, ys: Sequence, dt: float, held: Sequence = ()) -> tuple:
    """RK4 for y' = f(*y, *held) with the state given as a sequence of arrays (or floats) and `held`
    the inputs held over the step; f returns the derivatives in the state's order."""
    half = 0.5 * dt
    k1 = f(*ys, *held)
    k2 = f(*[y + half * k for y, k in zip(ys, k1, strict=True)], *held)
    k3 = f(*[y + half * k for y, k in zip(ys, k2, strict=True)], *held)
    k4 = f(*[y + dt * k for y, k in zip(ys, k3, strict=True)], *held)
    sixth = dt / 6
    return tuple(y + sixth * (a + 2 * b + 2 * c + d) for y, a, b, c, d in zip(ys, k1, k2, k3, k4, strict=True))
