"""STYLE.md's habits that a machine can check, over every source module (the layers, `iiwa_wipe/`,
`bench/`, `examples/`): a dataclass with more than four fields is `kw_only`, so that no positional
call can swap two of them silently. (The function-level imports' habit: tests/test_layers.py.)"""

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
FOLDERS = ("robots", "controllers", "scenes", "sim", "experiments", "iiwa_wipe", "bench", "examples")
MAX_POSITIONAL_FIELDS = 4


def _dataclass_call(node: ast.expr) -> ast.Call | ast.Name | None:
    target = node.func if isinstance(node, ast.Call) else node
    name = target.id if isinstance(target, ast.Name) else target.attr if isinstance(target, ast.Attribute) else ""
    return node if name == "dataclass" else None


def positional_dataclasses(path: Path, root: Path = ROOT) -> list[str]:
    """`path:line Class (n fields)` for each dataclass there with more than four fields, not kw_only."""
    found = []
    for cls in ast.walk(ast.parse(path.read_text(), str(path))):
        if not isinstance(cls, ast.ClassDef):
            continue
        for deco in filter(None, map(_dataclass_call, cls.decorator_list)):
            keywords = deco.keywords if isinstance(deco, ast.Call) else []
            if any(k.arg == "kw_only" and getattr(k.value, "value", False) is True for k in keywords):
                continue
            fields = [
                s for s in cls.body if isinstance(s, ast.AnnAssign) and "ClassVar" not in ast.unparse(s.annotation)
            ]
            if len(fields) > MAX_POSITIONAL_FIELDS:
                found.append(f"{path.relative_to(root)}:{cls.lineno} {cls.name} ({len(fields)} fields)")
    return found


def test_every_dataclass_past_four_fields_is_kw_only():
    paths = sorted(p for folder in FOLDERS for p in (ROOT / folder).rglob("*.py") if "__pycache__" not in p.parts)
    assert len(paths) > 100  # the walk found the tree
    found = [line for path in paths for line in positional_dataclasses(path)]
    assert not found, "positional dataclasses (STYLE: kw_only past four fields):\n" + "\n".join(found)


def test_the_checker_sees_a_positional_dataclass(tmp_path):
    path = tmp_path / "probe.py"
    path.write_text(
        "from dataclasses import dataclass\nimport dataclasses\nfrom typing import ClassVar\n"
        "@dataclass(frozen=True)\nclass A:\n    a: int\n    b: int\n    c: int\n    d: int\n    e: int\n"
        "@dataclasses.dataclass\nclass B:\n    a: int\n    b: int\n    c: int\n    d: int\n    e: int\n"
        "@dataclass(kw_only=True)\nclass C:\n    a: int\n    b: int\n    c: int\n    d: int\n    e: int\n"
        "@dataclass\nclass D:\n    a: int\n    b: int\n    c: int\n    d: int\n    N: ClassVar[int] = 1\n"
    )
    found = positional_dataclasses(path, root=tmp_path)
    assert [line.split()[1] for line in found] == ["A", "B"]


MAX_MODULE_LINES, MAX_FUNCTION_LINES = 400, 60


def oversized(path: Path, root: Path = ROOT) -> list[str]:
    """A module over 400 lines, and each function over 60 whose docstring gives no reason ("Long
    because ..."), as `path[:line name] (n lines)`."""
    source = path.read_text()
    found = []
    if len(source.splitlines()) > MAX_MODULE_LINES:
        found.append(f"{path.relative_to(root)} ({len(source.splitlines())} lines)")
    for fn in ast.walk(ast.parse(source, str(path))):
        if isinstance(fn, ast.FunctionDef | ast.AsyncFunctionDef):
            length = fn.end_lineno - fn.lineno + 1
            if length > MAX_FUNCTION_LINES and "Long because" not in (ast.get_docstring(fn) or ""):
                found.append(f"{path.relative_to(root)}:{fn.lineno} {fn.name} ({length} lines)")
    return found


def test_no_module_over_400_lines_and_no_long_function_without_its_reason():
    paths = sorted(p for folder in FOLDERS for p in (ROOT / folder).rglob("*.py") if "__pycache__" not in p.parts)
    found = [line for path in paths for line in oversized(path)]
    assert not found, "over the sizes (STYLE.md), with no reason given:\n" + "\n".join(found)


def test_the_size_checker_sees_a_long_function_and_its_reason(tmp_path):
    body = "\n".join(f"    x{i} = {i}" for i in range(70))
    reason = "    '''Long because a test says so.'''"
    (tmp_path / "long.py").write_text(f"def f():\n{body}\n\n\ndef g():\n{reason}\n{body}\n")
    assert oversized(tmp_path / "long.py", tmp_path) == ["long.py:1 f (71 lines)"]
