"""Old import paths kept for one release after a module moved (issue 22), and lazy re-exports.

The old module's file calls `moved(__name__, "new.path")`, which warns with a DeprecationWarning naming
the new path when the old one is first imported, and makes the old name the new module itself (the same
object: attributes, monkeypatching and `isinstance` agree). `lazy_exports` gives a package the names of
its submodules, each imported on first use."""

from __future__ import annotations

import importlib
import sys
import warnings


def moved(old: str, new: str) -> None:
    warnings.warn(f"{old} has moved to {new}; the old path goes in the next release", DeprecationWarning, stacklevel=3)
    sys.modules[old] = importlib.import_module(new)


def lazy_exports(package: str, where: dict[str, str]):
    """A package's module `__getattr__` that finds each name of `where` in its submodule (name ->
    submodule), imported on first use: the package re-exports its parts without loading them all."""

    def __getattr__(name: str):
        if name in where:
            return getattr(importlib.import_module(f"{package}.{where[name]}"), name)
        raise AttributeError(f"module {package!r} has no attribute {name!r}")

    return __getattr__
