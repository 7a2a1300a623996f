"""The layering (docs/architecture.md): robots <- controllers <- scenes <- sim <- experiments, no module
importing a later layer, function-level imports included; `controllers/` free of any simulator and the
trial config loading no MuJoCo. Read from the source's AST, so an import inside a function counts."""

import ast
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
LAYERS = ["robots", "controllers", "scenes", "sim", "experiments"]
SIMULATORS = ("mujoco", "dm_control")


def imports(path: Path, root: Path = ROOT) -> list[tuple[int, str]]:
    """(line, absolute module) for every import in the file, relative ones resolved."""
    package = ["iiwa_wipe", *path.relative_to(root).parent.parts]
    found = []
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            found += [(node.lineno, alias.name) for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package[: len(package) - node.level + 1]
                found.append((node.lineno, ".".join([*base, *([node.module] if node.module else [])])))
            else:
                found.append((node.lineno, node.module or ""))
    return found


def layer_of(module: str) -> int | None:
    parts = module.split(".")
    if parts[0] == "iiwa_wipe" and len(parts) > 1 and parts[1] in LAYERS:
        return LAYERS.index(parts[1])
    return None


def sources(layer: str) -> list[Path]:
    return sorted(p for p in (ROOT / layer).rglob("*.py") if "__pycache__" not in p.parts)


@pytest.mark.parametrize("layer", LAYERS)
def test_no_module_imports_a_later_layer(layer):
    upward = []
    for path in sources(layer):
        for line, module in imports(path):
            other = layer_of(module)
            if other is not None and other > LAYERS.index(layer):
                upward.append(f"{path.relative_to(ROOT)}:{line} imports {module}")
    assert not upward, "\n".join(upward)


def test_the_controllers_import_no_simulator():
    found = [
        f"{path.relative_to(ROOT)}:{line} imports {module}"
        for path in sources("controllers")
        for line, module in imports(path)
        if module.split(".")[0] in SIMULATORS
    ]
    assert not found, "\n".join(found)


@pytest.mark.timeout(120)
def test_the_trial_config_and_the_controllers_load_no_simulator():
    code = (
        "import sys, iiwa_wipe.sim.config, iiwa_wipe.controllers.transition, iiwa_wipe.experiments.campaign.summary;"
        f"print(sorted(m for m in {SIMULATORS!r} if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=110, check=True)
    assert out.stdout.strip() == "[]", out.stdout + out.stderr


HEAVY = ("mujoco", "dm_control", "pinocchio", "matplotlib", "rerun", "ray", "scipy")


@pytest.mark.timeout(120)
def test_the_cli_and_the_loop_load_what_they_run_when_they_run():
    # the lazy imports' reasons (experiments/cli/app.py, sim/record/sinks.py) hold: importing the CLI
    # loads nothing heavy, and the loop loads neither Rerun nor the MCAP writer before a sink asks
    code = (
        f"import sys, iiwa_wipe.experiments.cli; cli = sorted(m for m in {HEAVY!r} if m in sys.modules);"
        "import iiwa_wipe.sim.trial.loop;"
        "print(cli, sorted(m for m in ('rerun', 'mcap', 'iiwa_wipe.sim.record.mcap_write') if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=110, check=True)
    assert out.stdout.strip() == "[] []", out.stdout + out.stderr


def unexplained_imports(path: Path) -> list[str]:
    """Function-level imports whose function gives no reason: a comment on its first import's line or
    the line above it, or a "Lazy imports:" paragraph in the module's docstring (STYLE.md: import inside
    a function only for a heavy optional dependency, and say so)."""
    source = path.read_text()
    tree = ast.parse(source)
    if "Lazy imports:" in (ast.get_docstring(tree) or ""):
        return []
    lines, found = source.splitlines(), []
    for fn in ast.walk(tree):
        if not isinstance(fn, ast.FunctionDef | ast.AsyncFunctionDef):
            continue
        inner = {id(n) for g in ast.walk(fn) if g is not fn and isinstance(g, ast.FunctionDef) for n in ast.walk(g)}
        own = sorted(
            (n for n in ast.walk(fn) if isinstance(n, ast.Import | ast.ImportFrom) and id(n) not in inner),
            key=lambda n: n.lineno,
        )
        if own:
            first = own[0].lineno
            if "#" not in lines[first - 1] and not lines[first - 2].strip().startswith("#"):
                found.append(f"{path.relative_to(ROOT)}:{first} {fn.name}: {lines[first - 1].strip()}")
    return found


def test_every_function_level_import_says_why():
    found = [line for layer in LAYERS for path in sources(layer) for line in unexplained_imports(path)]
    assert not found, "\n".join(found)


def test_the_checker_sees_a_function_level_import(tmp_path):
    # the checker itself: an upward import hidden in a function is found, a relative one resolved
    path = tmp_path / "controllers" / "probe.py"
    path.parent.mkdir()
    path.write_text("def f():\n    from ..sim import loop\n    import mujoco\n")
    found = imports(path, root=tmp_path)
    assert (2, "iiwa_wipe.sim") in found and (3, "mujoco") in found
    assert layer_of(found[0][1]) > LAYERS.index("controllers")


SHIMS = {
    "iiwa_wipe.sim.integrate": "iiwa_wipe.experiments.papers.integrate",
    "iiwa_wipe.sim.carloni_sim": "iiwa_wipe.experiments.papers.carloni.plant",
    "iiwa_wipe.sim.heck_sim": "iiwa_wipe.experiments.papers.heck.plant",
    "iiwa_wipe.sim.martino_sim": "iiwa_wipe.experiments.papers.martino.plant",
    "iiwa_wipe.sim.planar": "iiwa_wipe.experiments.papers.salehian.planar",
    "iiwa_wipe.experiments.carloni": "iiwa_wipe.experiments.papers.carloni.reproduce",
    "iiwa_wipe.experiments.heck": "iiwa_wipe.experiments.papers.heck.reproduce",
    "iiwa_wipe.experiments.martino": "iiwa_wipe.experiments.papers.martino.reproduce",
    "iiwa_wipe.experiments.fig4": "iiwa_wipe.experiments.papers.salehian.fig4",
    "iiwa_wipe.sim.mcap_log": "iiwa_wipe.sim.record",
    "iiwa_wipe.sim.rerun_log": "iiwa_wipe.sim.record.rerun",
    "iiwa_wipe.sim.loop": "iiwa_wipe.sim.trial",
    "iiwa_wipe.sim.sinks": "iiwa_wipe.sim.record.sinks",
    "iiwa_wipe.sim.replay": "iiwa_wipe.sim.record.replay",
    "iiwa_wipe.experiments.plan": "iiwa_wipe.experiments.campaign.planning",
    "iiwa_wipe.experiments.executors": "iiwa_wipe.experiments.campaign.executors",
    "iiwa_wipe.experiments.worker": "iiwa_wipe.experiments.campaign.worker",
    "iiwa_wipe.experiments.summary": "iiwa_wipe.experiments.campaign.summary",
    "iiwa_wipe.experiments.lock": "iiwa_wipe.experiments.campaign.lock",
    "iiwa_wipe.experiments.draws": "iiwa_wipe.experiments.campaign.draws",
}


def test_every_moved_module_is_only_its_shim():
    # a shim may point up the layers (the papers' plants left sim/): it holds nothing but the redirect
    found = {}
    for layer in LAYERS:
        for path in sources(layer):
            tree = ast.parse(path.read_text())
            calls = [n for n in ast.walk(tree) if isinstance(n, ast.Call) and getattr(n.func, "id", "") == "moved"]
            if calls:
                name = ".".join(["iiwa_wipe", *path.relative_to(ROOT).with_suffix("").parts])
                found[name] = calls[0].args[1].value
                assert len(tree.body) == 3, f"{path}: a shim holds its docstring, the import and the call only"
    assert found == SHIMS


@pytest.mark.timeout(120)
def test_an_old_import_path_warns_and_is_the_new_module():
    # one fresh interpreter for every shim (each import of a shim warns only the first time)
    code = (
        "import importlib, json, sys, warnings\n"
        f"shims = {SHIMS!r}\n"
        "bad = []\n"
        "for old, new in shims.items():\n"
        "    with warnings.catch_warnings(record=True) as w:\n"
        "        warnings.simplefilter('always')\n"
        "        module = importlib.import_module(old)\n"
        "    if module is not importlib.import_module(new):\n"
        "        bad.append(old + ' is not ' + new)\n"
        "    if not any(issubclass(x.category, DeprecationWarning) and new in str(x.message) for x in w):\n"
        "        bad.append(old + ' did not warn')\n"
        "print(json.dumps(bad))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], check=True, timeout=110, capture_output=True, text=True)
    assert out.stdout.strip() == "[]", out.stdout + out.stderr
