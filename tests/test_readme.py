"""The README's first screen says what the tool finds and the five-minute path with its times, every
link in the README and docs/ points at a file that exists, and docs/python.md's Python blocks run."""

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PYTHON_PAGE = ROOT / "docs" / "python.md"


def _python_blocks() -> list[str]:
    return re.findall(r"```python\n(.*?)```", PYTHON_PAGE.read_text(), flags=re.S)


def test_the_python_section_runs(monkeypatch, capsys):
    monkeypatch.chdir(ROOT)
    blocks = _python_blocks()
    assert len(blocks) >= 3
    namespace: dict = {}
    for block in blocks:
        exec(compile(block, "docs/python.md", "exec"), namespace)  # noqa: S102 - the docs' own code
    printed = capsys.readouterr().out.splitlines()
    # each block prints what the README says it prints: "It prints `...`" after the block
    section = PYTHON_PAGE.read_text()
    claimed = [" ".join(c.split()) for c in re.findall(r"It prints `([^`]*)`", section)]
    assert len(printed) == 2 and printed == claimed, (printed, claimed)
    assert "gymnasium" in namespace and namespace["obs"]["contact"][0] == 0.0  # 50 ticks held at the start
    state_cls = namespace["ControllerState"]
    import numpy as np

    hover = namespace["Hover"]()
    v = np.array([0.0, 0.0, -0.1])
    state = state_cls(
        t_s=0.0,
        dt_s=0.005,
        x_m=np.zeros(3),
        v_mps=v,
        contact=False,
        force_n=0.0,
        gamma_m=0.1,
        normal=np.array([0, 0, 1.0]),
        vn_mps=-0.1,
        ds_accel=np.zeros(3),
        target_m=np.zeros(3),
        phase=0,
        force_target_n=15.0,
    )
    assert np.allclose(hover(state), -20.0 * v)


def test_the_first_screen_says_what_it_finds_and_the_five_minute_path_with_times():
    text = (ROOT / "README.md").read_text()
    first = text[: text.index("## Documentation")]
    assert "What it finds about the paper" in first and "NOT stable" in first
    five = first[first.index("## First five minutes") :]
    for command in ("make run", "make test", "source .venv/bin/activate", "wipe run", "wipe report", "rerun ",
                    "Foxglove"):  # fmt: skip
        assert command in five, command
    rows = [line for line in five.splitlines() if line.startswith("| ") and line[2].isdigit()]
    timed = [row for row in rows if re.search(r"\d+(\.\d+)? (s|min)\b", row.split("|")[-2])]
    assert len(rows) == 7 and len(timed) >= 5, rows
    assert "VENV_TIME" not in text


def test_every_link_in_the_readme_and_the_docs_points_at_a_file():
    pages = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
    broken = []
    for page in pages:
        for target in re.findall(r"\]\(([^)#]+)[^)]*\)", page.read_text()):
            if "://" not in target and not (page.parent / target).exists():
                broken.append(f"{page.relative_to(ROOT)} -> {target}")
    assert not broken, broken
