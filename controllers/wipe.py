"""Wiping patterns: where the DS target moves on the surface after contact (tangent-plane offsets)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np

PatternKind = Literal["none", "strokes", "circle"]


@dataclass(frozen=True)
class WipePattern:
    """Offset of the wiping target in the surface's tangent plane, in metres, t seconds into the wipe.

    strokes: back and forth along a line at `direction_rad` from t1, x = A sin(v t / A) (peak speed v);
    circle: a circle of radius A through the start point, centre A along the direction, at speed v.
    """

    kind: PatternKind = "strokes"
    amplitude_m: float = 0.04
    speed_mps: float = 0.05
    direction_rad: float = 0.0

    def __post_init__(self) -> None:
        if self.kind not in ("none", "strokes", "circle"):
            raise ValueError(f"wipe pattern must be 'none', 'strokes' or 'circle', got {self.kind!r}")
        if self.kind != "none" and not (self.amplitude_m > 0 and self.speed_mps > 0):
            raise ValueError(f"wipe amplitude_m and speed_mps must be > 0, got {self.amplitude_m}, {self.speed_mps}")

    def offset(self, t_s: float) -> np.ndarray:
        """(2,) offset along (t1, t2)."""
        if self.kind == "none" or t_s <= 0:
            return np.zeros(2)
        a, phase = self.amplitude_m, self.speed_mps * t_s / self.amplitude_m
        c, s = math.cos(self.direction_rad), math.sin(self.direction_rad)
        if self.kind == "strokes":
            along, across = a * math.sin(phase), 0.0
        else:
            along, across = a * (1.0 - math.cos(phase)), a * math.sin(phase)
        return np.array([c * along - s * across, s * along + c * across])
