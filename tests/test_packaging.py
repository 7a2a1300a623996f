"""What the package installs: one import package, iiwa_wipe, holding every subpackage of the repository's
folders, and nothing else at the top level."""

import tomllib
from importlib import metadata
from pathlib import Path

from packaging.requirements import Requirement
from packaging.utils import canonicalize_name
from packaging.version import Version

ROOT = Path(__file__).resolve().parents[1]
FOLDERS = ("robots", "scenes", "controllers", "sim", "experiments")


def test_every_subpackage_is_in_the_wheel_under_iiwa_wipe():
    cfg = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    assert cfg["package-dir"] == {f"iiwa_wipe.{f}": f for f in FOLDERS}
    found = {"iiwa_wipe"}
    for folder in FOLDERS:
        for init in (ROOT / folder).rglob("__init__.py"):
            found.add("iiwa_wipe." + ".".join(init.parent.relative_to(ROOT).parts))
    assert set(cfg["packages"]) == found  # a new subpackage cannot be left out


def test_the_distribution_installs_one_top_level_package():
    dist = metadata.distribution("iiwa-wipe")
    top = (dist.read_text("top_level.txt") or "").split()
    if top:  # a wheel install records it; an editable one may not
        assert top == ["iiwa_wipe"]
    import iiwa_wipe.sim.config

    assert Path(iiwa_wipe.sim.config.__file__).resolve() == ROOT / "sim" / "config" / "__init__.py"


def _requirements() -> list[Requirement]:
    data = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    return [Requirement(r) for r in data["dependencies"]]


def _pinned(path: Path) -> dict[str, Version]:
    out = {}
    for line in path.read_text().splitlines():
        line = line.split("#", 1)[0].strip()
        if line:
            name, version = line.split("==")
            out[canonicalize_name(name)] = Version(version)
    return out


def test_every_dependency_is_a_range_whose_floor_is_the_floors_file_and_the_lock_is_inside_it():
    floors, lock = _pinned(ROOT / "requirements-floors.txt"), _pinned(ROOT / "requirements.lock")
    requirements = _requirements()
    assert {canonicalize_name(r.name) for r in requirements} == set(floors)  # a floor for each, no other
    for r in requirements:
        name = canonicalize_name(r.name)
        lower = [s for s in r.specifier if s.operator == ">="]
        assert len(lower) == 1 and any(s.operator == "<" for s in r.specifier), f"{r}: a floor and a ceiling"
        assert Version(lower[0].version) == floors[name], f"{r}: its floor is not requirements-floors.txt's"
        assert lock[name] in r.specifier, f"the lock's {name} {lock[name]} is outside {r}"
