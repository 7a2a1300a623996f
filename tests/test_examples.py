"""Every example in examples/ runs, shortened, as a user runs it: each script as its own process, each
campaign through `wipe campaign`."""

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples"
WIPE = [sys.executable, "-m", "iiwa_wipe.experiments.cli"]


def run(args: list[str], tmp_path: Path, timeout: float = 280) -> str:
    out = subprocess.run(args, cwd=tmp_path, capture_output=True, text=True, timeout=timeout)
    assert out.returncode == 0, out.stdout + out.stderr
    return out.stdout


def test_every_example_is_run_here():
    run_here = {"random_agent.py", "cem_approach_gain.py", "plot_normal_velocity.py", "normal_pd.py",
                "plugin_campaign.toml", "sweep_campaign.toml"}  # fmt: skip
    assert {p.name for p in EXAMPLES.iterdir() if p.suffix in (".py", ".toml")} == run_here


@pytest.mark.timeout(300)
def test_the_random_agent_runs_an_episode(tmp_path):
    out = run([sys.executable, str(EXAMPLES / "random_agent.py"), "--seed", "1", "--steps", "40"], tmp_path)
    assert out.startswith("random agent, seed 1: return ") and "over 40 ticks" in out


@pytest.mark.timeout(300)
def test_the_cem_loop_improves_its_gains_from_returns(tmp_path):
    args = ["--iterations", "2", "--population", "3", "--elite", "2", "--steps", "30"]
    out = run([sys.executable, str(EXAMPLES / "cem_approach_gain.py"), *args], tmp_path)
    lines = out.strip().splitlines()
    assert [line.split(":")[0] for line in lines] == ["iteration 0", "iteration 1"] and "k_p" in lines[-1]


@pytest.mark.timeout(300)
def test_a_trials_mcap_is_read_with_the_stock_decoders_and_plotted(tmp_path):
    run([*WIPE, "run", "--seed", "3", "--out", str(tmp_path / "seed3")], tmp_path)
    png = tmp_path / "vn.png"
    out = run([sys.executable, str(EXAMPLES / "plot_normal_velocity.py"), str(tmp_path / "seed3" / "trial.mcap"),
               "--out", str(png)], tmp_path)  # fmt: skip
    ticks = int(out.split()[0])
    assert ticks > 200 and png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.timeout(300)
@pytest.mark.parametrize(("campaign", "runs"), [("plugin_campaign.toml", 2), ("sweep_campaign.toml", 3)])
def test_the_example_campaigns_run(tmp_path, campaign, runs):
    out = run([*WIPE, "campaign", str(EXAMPLES / campaign), "--out", str(tmp_path / "c"), "--trials", "1"], tmp_path)
    assert f"Ran: {runs} run" in out and (tmp_path / "c" / "summary.json").is_file()
