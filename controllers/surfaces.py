"""Surface distance functions Gamma(x) with gradient and Hessian.

Gamma > 0 outside, = 0 on the surface, < 0 inside; every surface here is an exact signed distance
(|grad Gamma| = 1 off the singular set), so d Gamma/dt equals the normal velocity q1^T xdot and the
paper's closed forms (12) and (16) hold for Gamma itself.

`gamma` and `gradient` broadcast over leading axes (shape (..., d)), so recorded trajectories can be
evaluated in one call; `hessian` takes one point.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


def _unit(v: np.ndarray, name: str) -> np.ndarray:
    v = np.asarray(v, dtype=float)
    n = np.linalg.norm(v)
    if not np.isfinite(n) or n < 1e-12:
        raise ValueError(f"{name} must be a non-zero finite vector, got {v.tolist()}")
    return v / n


@dataclass(frozen=True)
class Plane:
    """Half-space boundary {x : n^T (x - p) = 0}, outside along the unit normal n."""

    point_m: np.ndarray
    normal: np.ndarray

    def __post_init__(self) -> None:
        object.__setattr__(self, "point_m", np.asarray(self.point_m, dtype=float))
        object.__setattr__(self, "normal", _unit(self.normal, "Plane.normal"))

    @property
    def dim(self) -> int:
        return self.normal.size

    def gamma(self, x: np.ndarray) -> np.ndarray:
        return (np.asarray(x) - self.point_m) @ self.normal

    def gradient(self, x: np.ndarray) -> np.ndarray:
        x = np.asarray(x)
        return np.broadcast_to(self.normal, x.shape).copy()

    def hessian(self, x: np.ndarray) -> np.ndarray:
        return np.zeros((self.dim, self.dim))

    def normal_frame(self, x: np.ndarray) -> tuple[float, np.ndarray, np.ndarray | None]:
        """(Gamma, q1, dq1/dx) at one point; dq1 is None for a plane (it is zero)."""
        return float((x - self.point_m) @ self.normal), self.normal, None

    def offset(self, eta_m: float) -> Plane:
        """The same plane moved by eta_m along its normal (Gamma_new = Gamma - eta_m)."""
        return Plane(self.point_m + eta_m * self.normal, self.normal)


@dataclass(frozen=True)
class Sphere:
    """Sphere (a circle in 2-D) of radius r around c: Gamma = |x - c| - r."""

    center_m: np.ndarray
    radius_m: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "center_m", np.asarray(self.center_m, dtype=float))
        if not self.radius_m > 0:
            raise ValueError(f"Sphere.radius_m must be > 0, got {self.radius_m}")

    @property
    def dim(self) -> int:
        return self.center_m.size

    def gamma(self, x: np.ndarray) -> np.ndarray:
        return np.linalg.norm(np.asarray(x) - self.center_m, axis=-1) - self.radius_m

    def gradient(self, x: np.ndarray) -> np.ndarray:
        w = np.asarray(x) - self.center_m
        return w / np.linalg.norm(w, axis=-1, keepdims=True)

    def hessian(self, x: np.ndarray) -> np.ndarray:
        return self.normal_frame(np.asarray(x, dtype=float))[2]

    def normal_frame(self, x: np.ndarray) -> tuple[float, np.ndarray, np.ndarray | None]:
        """(Gamma, q1, dq1/dx); Gamma is a distance, so dq1/dx is its Hessian (I - u u^T)/r."""
        w = x - self.center_m
        r = float(np.sqrt(w @ w))
        u = w / r
        return r - self.radius_m, u, (np.eye(self.dim) - np.outer(u, u)) / r

    def offset(self, eta_m: float) -> Sphere:
        return Sphere(self.center_m, self.radius_m + eta_m)


@dataclass(frozen=True)
class Cylinder:
    """Infinite circular cylinder around the line through `point_m` along `axis`."""

    point_m: np.ndarray
    axis: np.ndarray
    radius_m: float
    _proj: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "point_m", np.asarray(self.point_m, dtype=float))
        object.__setattr__(self, "axis", _unit(self.axis, f"{type(self).__name__}.axis"))
        if not self.radius_m > 0:
            raise ValueError(f"{type(self).__name__}.radius_m must be > 0, got {self.radius_m}")
        object.__setattr__(self, "_proj", np.eye(self.axis.size) - np.outer(self.axis, self.axis))

    @property
    def dim(self) -> int:
        return self.axis.size

    def _radial(self, x: np.ndarray) -> np.ndarray:
        return (np.asarray(x) - self.point_m) @ self._proj

    def gamma(self, x: np.ndarray) -> np.ndarray:
        return np.linalg.norm(self._radial(x), axis=-1) - self.radius_m

    def gradient(self, x: np.ndarray) -> np.ndarray:
        w = self._radial(x)
        return w / np.linalg.norm(w, axis=-1, keepdims=True)

    def hessian(self, x: np.ndarray) -> np.ndarray:
        return self.normal_frame(np.asarray(x, dtype=float))[2]

    def normal_frame(self, x: np.ndarray) -> tuple[float, np.ndarray, np.ndarray | None]:
        """(Gamma, q1, dq1/dx); Gamma is a distance, so dq1/dx is its Hessian (P - u u^T)/r."""
        w = (x - self.point_m) @ self._proj
        r = float(np.sqrt(w @ w))
        u = w / r
        return r - self.radius_m, u, (self._proj - np.outer(u, u)) / r

    def offset(self, eta_m: float) -> Cylinder:
        return Cylinder(self.point_m, self.axis, self.radius_m + eta_m)


@dataclass(frozen=True)
class Fender(Cylinder):
    """A car-fender-like convex panel: the crown of a large horizontal cylinder.

    Gamma is the cylinder's exact distance; `half_length_m` (along the axis) and `half_angle_rad`
    (around it, measured from `up`) only bound the physical panel built in the scene.
    """

    half_length_m: float = 0.25
    half_angle_rad: float = 0.5
    up: np.ndarray = field(default_factory=lambda: np.array([0.0, 0.0, 1.0]))

    def crown_m(self) -> np.ndarray:
        """The top point of the panel (on the surface, straight 'up' from the axis)."""
        up = np.asarray(self.up, dtype=float)
        up = up - (up @ self.axis) * self.axis
        return self.point_m + self.radius_m * up / np.linalg.norm(up)

    def offset(self, eta_m: float) -> Fender:
        return Fender(
            self.point_m,
            self.axis,
            self.radius_m + eta_m,
            half_length_m=self.half_length_m,
            half_angle_rad=self.half_angle_rad,
            up=self.up,
        )


Surface = Plane | Sphere | Cylinder | Fender


def normal_and_jacobian(surface, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """q1 = grad Gamma / |grad Gamma| and its Jacobian dq1/dx = (I - q1 q1^T) H / |grad Gamma|, from
    the gradient and Hessian of any Gamma (the general formula; `normal_frame` is the fast path)."""
    g = surface.gradient(x)
    gn = np.linalg.norm(g)
    q1 = g / gn
    h = surface.hessian(x)
    return q1, (h - np.outer(q1, q1 @ h)) / gn


def tangent_plane_at(surface: Surface, x_on_surface_m: np.ndarray) -> Plane:
    """The plane touching `surface` at the given surface point: the paper's planar approximation."""
    g = surface.gradient(x_on_surface_m)
    return Plane(np.asarray(x_on_surface_m, dtype=float), g)


@dataclass(frozen=True)
class _Curve2D:
    """A convex 2-D curve around `center_m` with semi-axes (a, b), Gamma = s (g(u) - 1) for a convex,
    positively homogeneous gauge g of u = (x - c) / (a, b), s = sqrt(a b). Not a distance: the level sets
    are nested homothetic copies of the curve, and |grad Gamma| ~ 1 only for mild aspect ratios."""

    center_m: np.ndarray
    semi_axes_m: tuple[float, float]

    def __post_init__(self) -> None:
        object.__setattr__(self, "center_m", np.asarray(self.center_m, dtype=float))
        if self.center_m.size != 2 or min(self.semi_axes_m) <= 0:
            raise ValueError(f"{type(self).__name__} needs a 2-D center and positive semi-axes, got {self.semi_axes_m}")

    @property
    def dim(self) -> int:
        return 2

    @property
    def _scale(self) -> float:
        return float(np.sqrt(self.semi_axes_m[0] * self.semi_axes_m[1]))

    def normal_frame(self, x: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
        g = self.gradient(x)
        gn = float(np.sqrt(g @ g))
        q1 = g / gn
        h = self.hessian(x)
        return float(self.gamma(x)), q1, (h - np.outer(q1, q1 @ h)) / gn


@dataclass(frozen=True)
class Ellipse(_Curve2D):
    """2-D ellipse, g(u) = |u|: Gamma = s (|D (x - c)| - 1), D = diag(1/a, 1/b); on the curve |grad Gamma|
    lies in [sqrt(b/a), sqrt(a/b)]."""

    def _inv(self) -> np.ndarray:
        return 1.0 / np.asarray(self.semi_axes_m, dtype=float)

    def gamma(self, x: np.ndarray) -> np.ndarray:
        u = (np.asarray(x) - self.center_m) * self._inv()
        return self._scale * (np.linalg.norm(u, axis=-1) - 1.0)

    def gradient(self, x: np.ndarray) -> np.ndarray:
        inv = self._inv()
        u = (np.asarray(x) - self.center_m) * inv
        return self._scale * u * inv / np.linalg.norm(u, axis=-1, keepdims=True)

    def hessian(self, x: np.ndarray) -> np.ndarray:
        inv = self._inv()
        u = (np.asarray(x, dtype=float) - self.center_m) * inv
        r = np.linalg.norm(u)
        w = u / r
        return self._scale * (np.diag(inv) @ (np.eye(2) - np.outer(w, w)) @ np.diag(inv)) / r

    def boundary(self, n: int = 400) -> np.ndarray:
        t = np.linspace(0, 2 * np.pi, n)
        return self.center_m + np.column_stack([self.semi_axes_m[0] * np.cos(t), self.semi_axes_m[1] * np.sin(t)])


@dataclass(frozen=True)
class Oval(_Curve2D):
    """2-D egg: g(u) = (|u1|^p + |u2|^p)^(1/p) + e u1 with p = 4 and |e| < 1. A p-norm plus a linear
    function is convex and positively homogeneous, so the level sets are nested convex curves; with
    p = 4 the curve is smooth (g is C^2 away from the centre) and, for e != 0, blunter on one side than
    on the other: an egg, not an ellipse."""

    egg: float = 0.25
    power: float = 4.0

    def __post_init__(self) -> None:
        super().__post_init__()
        if not abs(self.egg) < 1 or not self.power >= 2:
            raise ValueError(f"Oval needs |egg| < 1 and power >= 2, got {self.egg}, {self.power}")

    def _parts(self, x: np.ndarray):
        inv = 1.0 / np.asarray(self.semi_axes_m, dtype=float)
        u = (np.asarray(x, dtype=float) - self.center_m) * inv
        p = self.power
        n = np.sum(np.abs(u) ** p, axis=-1) ** (1.0 / p)
        return inv, u, p, n

    def gamma(self, x: np.ndarray) -> np.ndarray:
        _, u, _, n = self._parts(x)
        return self._scale * (n + self.egg * u[..., 0] - 1.0)

    def gradient(self, x: np.ndarray) -> np.ndarray:
        inv, u, p, n = self._parts(x)
        dn = np.sign(u) * np.abs(u) ** (p - 1) * np.asarray(n)[..., None] ** (1 - p)
        dn[..., 0] += self.egg
        return self._scale * dn * inv

    def hessian(self, x: np.ndarray) -> np.ndarray:
        inv, u, p, n = self._parts(x)
        g = np.sign(u) * np.abs(u) ** (p - 1)
        h = (p - 1) * (np.diag(np.abs(u) ** (p - 2)) * n ** (1 - p) - np.outer(g, g) * n ** (1 - 2 * p))
        return self._scale * (np.diag(inv) @ h @ np.diag(inv))

    def boundary(self, n: int = 400) -> np.ndarray:
        """Points of the surface: along each direction, the radius where g = 1 (g is homogeneous)."""
        t = np.linspace(0, 2 * np.pi, n)
        d = np.column_stack([np.cos(t), np.sin(t)])
        g = np.sum(np.abs(d) ** self.power, axis=1) ** (1 / self.power) + self.egg * d[:, 0]
        return self.center_m + d / g[:, None] * np.asarray(self.semi_axes_m)
