"""Per-trial draws: a campaign's `[draws]` table gives a field a value drawn anew for every trial.

    [draws]
    surface_error_m = { uniform = [-0.002, 0.002] }
    "faults.sensor.bias_n" = { normal = [0.0, 0.3], clip = [-1.0, 1.0] }
    surface_tilt_axis_deg = { uniform = [0.0, 360.0] }
    "faults.link.delay_ticks" = { choice = [0, 1] }

Each trial draws from its own seed (the plan's: base_seed + i), on a stream of its own for each field
(numpy's default_rng([seed, DRAW_STREAM, crc32(path)])), so a field's draws do not move with another
field's settings, and a rerun draws the same. The realised values are written into the trial's
config.json and its record (`drawn`), and summary.json shows each run's spread of them. Draws combine
with `[sweep]` and `[[sweeps]]` (a field cannot be both swept and drawn), and the points of a sweep
share their draws (their trials share their seeds).
"""

from __future__ import annotations

import zlib
from typing import Annotated

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, Strict, model_validator

DRAW_STREAM = 0xD7A3
Num = Annotated[float, Strict()]


class Draw(BaseModel):
    """One field's distribution: exactly one of uniform = [lo, hi], normal = [mean, sd] (optionally
    clip = [lo, hi]) or choice = [values...]."""

    model_config = ConfigDict(frozen=True, extra="forbid", allow_inf_nan=False)
    uniform: tuple[Num, Num] | None = None
    normal: tuple[Num, Num] | None = None
    choice: list[int | float | str | bool] | None = Field(None, min_length=1)
    clip: tuple[Num, Num] | None = None

    @model_validator(mode="after")
    def _one(self) -> Draw:
        given = [k for k in ("uniform", "normal", "choice") if getattr(self, k) is not None]
        if len(given) != 1:
            raise ValueError(f"give exactly one of uniform, normal or choice, got {given or 'none'}")
        if self.uniform is not None and not self.uniform[0] < self.uniform[1]:
            raise ValueError(f"uniform = [lo, hi] needs lo < hi, got {list(self.uniform)}")
        if self.normal is not None and self.normal[1] < 0:
            raise ValueError(f"normal = [mean, sd] needs sd >= 0, got {list(self.normal)}")
        if self.clip is not None:
            if self.normal is None:
                raise ValueError("clip goes with normal (uniform and choice are bounded already)")
            if not self.clip[0] <= self.clip[1]:
                raise ValueError(f"clip = [lo, hi] needs lo <= hi, got {list(self.clip)}")
        return self

    def sample(self, rng: np.random.Generator):
        if self.uniform is not None:
            return float(rng.uniform(*self.uniform))
        if self.normal is not None:
            value = float(rng.normal(*self.normal))
            return value if self.clip is None else float(np.clip(value, *self.clip))
        return self.choice[int(rng.integers(len(self.choice)))]


def path_stream(path: str) -> int:
    """The stream of a field path: stable across processes and Python versions (not `hash`)."""
    return zlib.crc32(path.encode())


def draw(draws: dict[str, Draw], seed: int) -> tuple[tuple[str, object], ...]:
    """The trial's drawn values, (path, value) in the table's order."""
    return tuple(
        (path, spec.sample(np.random.default_rng([seed, DRAW_STREAM, path_stream(path)])))
        for path, spec in draws.items()
    )
