"""Wiping patterns: where the DS target moves on the surface after contact (tangent-plane offsets)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Annotated, Literal

import numpy as np
from annotated_types import Ge, Gt, Le

PatternKind = Literal["none", "strokes", "circle"]


@dataclass(frozen=True, kw_only=True)
class WipePattern:
    """Offset of the wiping target in the surface's tangent plane, in metres, t seconds into the wipe.

    strokes: back and forth along a line at `direction_deg` from t1, x = A sin(v t / A) (peak speed v);
    circle: a circle of radius A through the start point, centre A along the direction, at speed v.
    duration_s: how long the wipe lasts (the trial ends then). The ranges in the annotations are what a
    config file may set (sim/config/ reads them).
    """

    pattern: PatternKind = "strokes"
    amplitude_m: Annotated[float, Gt(0), Le(0.3)] = 0.04
    speed_mps: Annotated[float, Gt(0), Le(0.5)] = 0.05
    direction_deg: float = 0.0
    duration_s: Annotated[float, Ge(0), Le(120)] = 2.0

    def __post_init__(self) -> None:
        if self.pattern not in ("none", "strokes", "circle"):
            raise ValueError(f"wipe pattern must be 'none', 'strokes' or 'circle', got {self.pattern!r}")
        if self.pattern != "none" and not (self.amplitude_m > 0 and self.speed_mps > 0):
            raise ValueError(f"wipe amplitude_m and speed_mps must be > 0, got {self.amplitude_m}, {self.speed_mps}")
        if not self.duration_s >= 0:
            raise ValueError(f"wipe duration_s must be >= 0, got {self.duration_s}")

    def offset(self, t_s: float) -> np.ndarray:
        """(2,) offset along (t1, t2)."""
        return np.array(self.offset_floats(t_s))

    def offset_floats(self, t_s: float) -> tuple[float, float]:
        """`offset` as two floats (the compiled engine's path, controllers/transition.py)."""
        if self.pattern == "none" or t_s <= 0:
            return 0.0, 0.0
        a, phase = self.amplitude_m, self.speed_mps * t_s / self.amplitude_m
        direction = math.radians(self.direction_deg)
        c, s = math.cos(direction), math.sin(direction)
        if self.pattern == "strokes":
            along, across = a * math.sin(phase), 0.0
        else:
            along, across = a * (1.0 - math.cos(phase)), a * math.sin(phase)
        return c * along - s * across, s * along + c * across
