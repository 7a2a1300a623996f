"""Controller plug-ins: a user's class drives the tool in a trial or a campaign.

The interface the DS controllers and the baselines share: state in, task-space acceleration out. Every
200 Hz tick the loop gives the controller a `ControllerState` (the DS state, which is the commanded tip,
the wrist force, the controller's surface model at the tip, the nominal DS's acceleration and its
target, the contact phase) and takes back the tip acceleration (3,), which the loop's DLS IK turns into
joint positions for the servo, as it does for every built-in controller.

A plug-in is named by `module:Class` (an importable module) or `path/to/file.py:Class` (a file,
relative to the working directory; in a campaign or config file, relative to that file's folder), in
`TrialConfig.controller`, `wipe run --controller` or a campaign's `controller = "..."`. The class is
built once per trial with `TrialConfig.controller_params` as keyword arguments (in a file,
`controller = { path = "file.py:Class", params = { gain = 2.0 } }`), and is called as
`controller(state)`. It may set `mode` (an int) for the logs, and it should keep no state between
trials other than what its constructor sets up. `examples/normal_pd.py` is a small example.

A plug-in is code: a trial or campaign that names one runs it, as a Makefile runs its recipes. Reading
data never does: validating a config checks only the name's form (`is_plugin_name`), and `wipe replay`
and `wipe report` recompute everything from the recorded signals without importing anything a file
names. The module is imported when a trial is set up (`make_controller`), or when `wipe run` and
`wipe campaign` check it before the first trial (`load_controller`).
"""

from __future__ import annotations

import hashlib
import importlib
import importlib.util
import inspect
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol, runtime_checkable

import numpy as np


@dataclass(frozen=True, kw_only=True)
class ControllerState:
    t_s: float  # time since the trial began
    dt_s: float  # the control tick
    x_m: np.ndarray  # (3,) the DS state: the commanded tip position (world)
    v_mps: np.ndarray  # (3,) and velocity
    contact: bool  # the loop has seen the tool touch the surface (from then on, True)
    force_n: float  # the wrist sensor's normal force (tared; >= 0 when the surface pushes)
    gamma_m: float  # the controller's surface model's distance at x (> 0 outside)
    normal: np.ndarray  # (3,) its outward normal at x
    vn_mps: float  # normal . v (< 0 toward the surface)
    ds_accel: np.ndarray  # (3,) the nominal DS's acceleration at (x, v), toward the current target
    target_m: np.ndarray  # (3,) the DS target (it slides along the wiping pattern after contact)
    phase: int  # 0 approach, 1 press, 2 wipe (controllers.transition)
    force_target_n: float | None  # the force the trial asks to hold


@runtime_checkable
class Controller(Protocol):
    def __call__(self, state: ControllerState) -> np.ndarray:
        """The tip acceleration (3,) for this tick (m/s^2, world)."""
        ...


def is_plugin_name(name: str) -> bool:
    module, sep, attr = name.partition(":")
    return bool(sep and module and attr.isidentifier())


def _plugin_file(module_name: str) -> bool:
    return module_name.endswith(".py") or "/" in module_name


def load_controller(name: str) -> type:
    """The class a plug-in name points to, importing its module (this runs the plug-in's code); a
    ValueError names what is missing or what importing it raised."""
    if not is_plugin_name(name):
        raise ValueError(f"a controller plug-in is named 'module:Class' or 'path/file.py:Class', got {name!r}")
    module_name, _, attr = name.partition(":")
    try:
        if _plugin_file(module_name):
            path = Path(module_name).resolve()
            if not path.is_file():
                raise ValueError(f"controller plug-in {name!r}: no file {path}")
            key = f"iiwa_wipe_plugin_{hashlib.sha256(str(path).encode()).hexdigest()[:16]}"
            if key not in sys.modules:
                spec = importlib.util.spec_from_file_location(key, path)
                module = importlib.util.module_from_spec(spec)
                sys.modules[key] = module
                try:
                    spec.loader.exec_module(module)
                except BaseException:
                    del sys.modules[key]  # a failed import is not cached: the next try sees the error again
                    raise
            module = sys.modules[key]
        else:
            try:
                module = importlib.import_module(module_name)
            except ImportError as exc:
                raise ValueError(f"controller plug-in {name!r}: cannot import {module_name!r} ({exc})") from None
    except ValueError:
        raise
    except (Exception, SystemExit) as exc:  # the plug-in's own code failed while it was imported
        raise ValueError(f"controller plug-in {name!r}: importing {module_name} raised {_one_line(exc)}") from None
    cls = getattr(module, attr, None)
    if cls is None or not callable(cls):
        raise ValueError(f"controller plug-in {name!r}: {module_name} has no class {attr!r}")
    return cls


def _one_line(exc: BaseException) -> str:
    """An exception as `Type: message` on one line; a SyntaxError with its file and line."""
    if isinstance(exc, SyntaxError):
        return f"SyntaxError: {exc.msg} ({exc.filename}, line {exc.lineno})"
    text = " ".join(str(exc).split())
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__


def plugin_digest(name: str) -> str | None:
    """The SHA-256 of the file a plug-in name points to (its `.py` file, or the installed module's
    source file, found without importing it where the module is top-level), for a campaign's identity:
    an edited plug-in is a different experiment. None for a module that cannot be found."""
    if not is_plugin_name(name):
        return None
    module_name = name.partition(":")[0]
    if _plugin_file(module_name):
        path = Path(module_name).resolve()
    else:
        try:
            spec = importlib.util.find_spec(module_name)
        except (ImportError, ValueError):
            return None
        if spec is None or not spec.origin or not Path(spec.origin).is_file():
            return None
        path = Path(spec.origin)
    try:
        return hashlib.sha256(path.read_bytes()).hexdigest()
    except OSError:
        return None


def check_controller(name: str, params: dict | None = None) -> type:
    """Import the plug-in (running its code) and check that its constructor takes `params`; returns the
    class. A missing or refused argument is a one-line ValueError naming the constructor."""
    cls = load_controller(name)
    params = dict(params or {})
    try:
        sig = inspect.signature(cls)
    except (TypeError, ValueError):
        return cls  # a signature inspect cannot read: the call itself will say
    try:
        sig.bind(**params)
    except TypeError as exc:
        given = ", ".join(params) or "no parameters"
        raise ValueError(
            f"controller plug-in {name!r}: its constructor {cls.__name__}{sig} cannot be called with {given} "
            f'({exc}); give them in the campaign or config file: controller = {{ path = "...", params = {{ ... }} }}'
        ) from None
    return cls


def make_controller(name: str, params: dict | None = None) -> Controller:
    """A fresh instance of the plug-in, built with `params` as keyword arguments (check_controller)."""
    controller = check_controller(name, params)(**dict(params or {}))
    if not isinstance(controller, Controller):
        raise ValueError(f"controller plug-in {name!r}: its instances are not callable as controller(state)")
    return controller
