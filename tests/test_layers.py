"""The layering (docs/architecture.md): robots <- controllers <- scenes <- sim <- experiments, no module
importing a later layer, function-level imports included; `controllers/` free of any simulator and the
trial config loading no MuJoCo. Read from the source's AST, so an import inside a function counts."""

import ast
import importlib.util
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


# The modules' paths before issue 22 moved them: nothing was released, so no shim keeps them.
OLD_PATHS = (
    "iiwa_wipe.sim.integrate", "iiwa_wipe.sim.carloni_sim", "iiwa_wipe.sim.heck_sim", "iiwa_wipe.sim.martino_sim",
    "iiwa_wipe.sim.planar", "iiwa_wipe.sim.mcap_log", "iiwa_wipe.sim.rerun_log", "iiwa_wipe.sim.loop",
    "iiwa_wipe.sim.sinks", "iiwa_wipe.sim.replay", "iiwa_wipe.experiments.carloni", "iiwa_wipe.experiments.heck",
    "iiwa_wipe.experiments.martino", "iiwa_wipe.experiments.fig4", "iiwa_wipe.experiments.plan",
    "iiwa_wipe.experiments.executors", "iiwa_wipe.experiments.worker", "iiwa_wipe.experiments.summary",
    "iiwa_wipe.experiments.lock", "iiwa_wipe.experiments.draws",
)  # fmt: skip


def test_no_old_module_path_is_left():
    left = [name for name in OLD_PATHS if importlib.util.find_spec(name) is not None]
    assert not left, f"old module paths still importable: {left}"


def _module_graph(folder: str) -> dict[str, set[str]]:
    """Every module of `folder` (iiwa_wipe.<folder>...) and the modules of it that it imports, at any
    level (function-level and TYPE_CHECKING imports included): `from a.b import c` is the module a.b.c
    where there is one, else a.b."""
    modules = {}
    for path in sources(folder):
        parts = list(path.relative_to(ROOT).with_suffix("").parts)
        modules[".".join(["iiwa_wipe", *(parts[:-1] if parts[-1] == "__init__" else parts)])] = path
    graph = {}
    for name, path in modules.items():
        package = name if path.name == "__init__.py" else name.rsplit(".", 1)[0]
        found = set()
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                found |= {a.name for a in node.names if a.name in modules}
            elif isinstance(node, ast.ImportFrom):
                base = node.module or ""
                if node.level:
                    up = package.split(".")[: len(package.split(".")) - node.level + 1]
                    base = ".".join(up + ([node.module] if node.module else []))
                for alias in node.names:
                    full = f"{base}.{alias.name}"
                    found |= {full} if full in modules else {base} if base in modules else set()
        graph[name] = found - {name}
    return graph


def _cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One import cycle of the graph, as the modules along it, or None."""
    state: dict[str, int] = {}  # 1: on the current path, 2: done
    path: list[str] = []

    def visit(node: str) -> list[str] | None:
        state[node] = 1
        path.append(node)
        for nxt in sorted(graph[node]):
            if state.get(nxt) == 1:
                return path[path.index(nxt) :] + [nxt]
            if nxt not in state and (found := visit(nxt)):
                return found
        state[node] = 2
        path.pop()
        return None

    for start in sorted(graph):
        if start not in state and (found := visit(start)):
            return found
    return None


def test_no_import_circle_inside_sim_function_level_imports_included():
    assert _cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]  # the finder finds one
    graph = _module_graph("sim")
    assert "iiwa_wipe.sim.trial.build" in graph["iiwa_wipe.sim.trial.replay"]  # it sees the imports
    assert _cycle(graph) is None, " -> ".join(_cycle(graph))


# Inside sim/, what the trial is made of and what writes it sit below it: the stages, the config, the
# records and their writers never import the trial, the env, the replay or the viewer.
BELOW_TRIAL = (
    "iiwa_wipe.sim.stages", "iiwa_wipe.sim.record", "iiwa_wipe.sim.config", "iiwa_wipe.sim.result",
    "iiwa_wipe.sim.physics_record", "iiwa_wipe.sim.metrics", "iiwa_wipe.sim.bounces", "iiwa_wipe.sim.io",
)  # fmt: skip
ABOVE_THEM = ("iiwa_wipe.sim.trial", "iiwa_wipe.sim.env", "iiwa_wipe.sim.viewer")


def test_inside_sim_the_stages_and_the_writers_sit_below_the_trial():
    graph = _module_graph("sim")
    assert "iiwa_wipe.sim.record.sinks" in graph["iiwa_wipe.sim.trial.loop"]  # the graph holds the edges down

    def within(module: str, packages: tuple[str, ...]) -> bool:
        return any(module == p or module.startswith(f"{p}.") for p in packages)

    upward = [
        f"{module} imports {other}"
        for module, others in sorted(graph.items())
        if within(module, BELOW_TRIAL)
        for other in sorted(others)
        if within(other, ABOVE_THEM)
    ]
    assert not upward, "\n".join(upward)
