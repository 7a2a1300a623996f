"""Atomic file writes: a crash leaves `NAME.partial`, never a truncated file under the final name."""

from __future__ import annotations

import json
import math
import os
from pathlib import Path
from typing import Any


def _clean(obj: Any) -> Any:
    """JSON-safe values: numpy scalars to Python, non-finite floats to None."""
    if isinstance(obj, dict):
        return {str(k): _clean(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_clean(v) for v in obj]
    if hasattr(obj, "item") and not isinstance(obj, str):
        obj = obj.item()
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj


def write_atomic(path: str | os.PathLike, data: bytes) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    partial = path.with_name(path.name + ".partial")
    with open(partial, "wb") as fh:
        fh.write(data)
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(partial, path)
    return path


def write_json(path: str | os.PathLike, obj: Any) -> Path:
    return write_atomic(path, (json.dumps(_clean(obj), indent=2, sort_keys=False) + "\n").encode())
