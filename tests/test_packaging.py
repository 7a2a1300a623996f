"""What the package installs: one import package, iiwa_wipe, holding every subpackage of the repository's
folders, and nothing else at the top level."""

import tomllib
from importlib import metadata
from pathlib import Path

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
