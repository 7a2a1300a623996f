"""What computes the 200 Hz tick's arithmetic (a trial config's `engine`): "numba", the default, compiled
(controllers/kernels.py: a DS controller's whole tick on a plane model in one call, controllers/compiled.py;
elsewhere the DLS IK's step, a planar model's flow and the press); "python", the reference as written. The
two agree to 1e-9 (tests/test_engines.py, docs/performance.md)."""

from __future__ import annotations

from typing import Literal, get_args

Engine = Literal["python", "numba"]
ENGINES: tuple[str, ...] = get_args(Engine)


def check_engine(engine: str) -> str:
    """`engine`, where it is one of ENGINES (else a ValueError naming them)."""
    if engine not in ENGINES:
        raise ValueError(f"engine must be one of {', '.join(ENGINES)}, got {engine!r}")
    return engine
