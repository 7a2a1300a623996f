"""The README's "Use it from Python" section: every Python block in it runs."""

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _python_blocks() -> list[str]:
    text = (ROOT / "README.md").read_text()
    section = text[text.index("## Use it from Python") :]
    section = section[: section.index("\n## ", 3)]
    return re.findall(r"```python\n(.*?)```", section, flags=re.S)


def test_the_python_section_runs(monkeypatch, capsys):
    monkeypatch.chdir(ROOT)
    blocks = _python_blocks()
    assert len(blocks) >= 3
    namespace: dict = {}
    for block in blocks:
        exec(compile(block, "README.md", "exec"), namespace)  # noqa: S102 - the README's own code
    printed = capsys.readouterr().out.splitlines()
    # each block prints what the README says it prints: "It prints `...`" after the block
    section = (ROOT / "README.md").read_text().split("## Use it from Python")[1].split("\n## ")[0]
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
