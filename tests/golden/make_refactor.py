"""Write tests/golden/refactor.json: what the CLI writes, which tests/test_golden.py holds every later
commit to. Made before the restructuring of issue 22 (at ef976f6); made again at issue 27, whose results
move on purpose (the measured and visible counts in every record, modulation.state = "measured" as the
authors' CoDs realises it) and which adds its options' paths (the reset, the speed bound, the two KUKA
servo models); and at issue 28, whose records say `mcap` (the trial wrote its trial.mcap) and whose
`wipe replay` of the stored, pre-seal MCAP file warns that its config cannot be verified. Since issue 31 every
entry names `engine = "python"`, the reference tick, which the compiled engine only agrees with; and
at issue 31 `/contact` and `/tool/tip` became protobuf (the same fields and values), so the
`run-seed3-mcap` digest was made again (its counts per topic did not move; the digest before was
not this machine's file either).

Through the command line only (the Python paths are what moves): a 4-trial campaign's summary.json and
metrics, `wipe run --seed 3`'s metrics.json and the messages of its trial.mcap, `wipe replay` of a stored
MCAP file, and one short `wipe run` per code path (every controller, the faults, the cell's options).

Bit for bit holds on one CPU: MuJoCo's and numpy's vector paths differ in the last bits between CPUs
(tests/golden/make_semi_implicit.py). So each entry holds the SHA-256 of its bytes, one per CPU seen
(`--add GOLDEN.json` adds this CPU's), and the values themselves, which another CPU is held to at 1e-9
relative. Run with the code to freeze: `python tests/golden/make_refactor.py OUT.json [--add GOLDEN.json]`.
"""

from __future__ import annotations

import hashlib
import json
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
# The golden holds the Python tick, the reference (engine = "python", named whatever the default): the
# compiled engine of issue 31 agrees with it to 1e-9, not to the byte (tests/test_engines.py).
SHORT = {"start": {"lateral_m": [0.01, 0.01], "height_min_m": 0.08, "height_max_m": 0.09},
         "wipe": {"duration_s": 0.3}, "contact": {"settle_s": 0.1}, "engine": "python"}  # fmt: skip
PATHS = {
    "modulated-plate": {},
    "modulated-fender": {"scene": "fender", "tool": "plastic", "controller_surface": "tangent_plane"},
    "nominal": {"controller": "nominal"},
    "hysteresis": {"controller": "hysteresis"},
    "hysteresis-designed": {"controller": "hysteresis", "baselines": {"hysteresis": {"approach": "modulated"}}},
    "switched": {"controller": "switched"},
    "switched-appendix": {"controller": "switched", "baselines": {"switched": {"profile": "appendix_a",
                                                                               "b_f_ns_per_m": 330000.0}}},
    "switched-wrist": {"controller": "switched", "tool": "metal_wrist"},
    "reach": {"controller": "reach"},
    "sensor-faults": {"faults": {"sensor": {"noise_n": 0.5, "bias_n": 0.2, "sampled": True, "filter_hz": 100.0}}},
    "link-faults": {"faults": {"link": {"delay_ticks": 1, "jitter_ticks": 1, "drop_rate": 0.02}}, "seed": 4},
    "eta-known": {"surface_error_m": 0.003, "faults": {"eta_bar_known": True}},
    "measured": {"modulation": {"state": "measured"}, "faults": {"encoder_noise_rad": 1e-5}},
    "reset-to-measured": {"modulation": {"state": "reset_to_measured"}, "faults": {"encoder_noise_rad": 1e-5}},
    "speed-bound": {"nominal": {"max_speed_mps": 0.3}},
    "fri-impedance": {"servo": {"model": "fri_impedance", "stiffness_nm_per_rad": 500.0}},
    "position-stiff": {"servo": {"model": "position_stiff", "bandwidth_hz": 10.0}, "joints": {"model": "elastic"}},
    "semi-implicit": {"modulation": {"integrator": "semi_implicit"}},
    "sensor-detection": {"contact_detection": "sensor"},
    "registration": {"surface_tilt_deg": 1.0, "surface_tilt_axis_deg": 30.0, "surface_shift_t1_m": 0.002},
    "sheet": {"sheet": {"model": "panel"}},
    "elastic": {"joints": {"model": "elastic"}},
    "kinematic-rho": {"modulation": {"rho_rule": "kinematic"}},
    "search": {"surface_error_m": -0.003, "modulation": {"beyond_surface": "search", "eta_bar_m": 0.004}},
}  # fmt: skip
CAMPAIGN = """
name = "golden"
trials = 2
base_seed = 0
[defaults]
engine = "python"
wipe = { duration_s = 0.3 }
contact = { settle_s = 0.1 }
[defaults.start]
lateral_m = [0.01, 0.01]
height_min_m = 0.08
height_max_m = 0.09
[setups.plate]
scene = "plate"
[setups.fender]
scene = "fender"
tool = "plastic"
controller_surface = "tangent_plane"
"""
VOLATILE = ("setup", "trial", "status", "sha256")  # timings and the run's own identity, not its result


def wipe(*args: str) -> str:
    from typer.testing import CliRunner

    from iiwa_wipe.experiments.cli import app

    r = CliRunner().invoke(app, list(args))
    if r.exit_code != 0:
        raise SystemExit(f"wipe {' '.join(args)}: exit {r.exit_code}\n{r.output}")
    return r.output


def sha(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def result_part(record: dict) -> dict:
    """A metrics.json without what names the run (set-up, trial, status, its own hash)."""
    return {k: v for k, v in record.items() if k not in VOLATILE}


def mcap_messages(path: Path) -> tuple[str, dict[str, int]]:
    """The hash of every message's topic, log time and bytes, in order, and the count per topic."""
    from mcap.reader import make_reader

    h, counts = hashlib.sha256(), {}
    with path.open("rb") as fh:
        for _, channel, message in make_reader(fh).iter_messages(log_time_order=True):
            h.update(channel.topic.encode() + message.log_time.to_bytes(8, "little") + message.data)
            counts[channel.topic] = counts.get(channel.topic, 0) + 1
    return h.hexdigest(), counts


def entries(tmp: Path) -> dict[str, dict]:
    out: dict[str, dict] = {}
    campaign = tmp / "golden.toml"
    campaign.write_text(CAMPAIGN)
    wipe("campaign", str(campaign), "--out", str(tmp / "campaign"), "--workers", "1", "--no-mcap")
    summary = json.loads((tmp / "campaign" / "summary.json").read_text())
    out["campaign-summary"] = {"value": summary}
    for path in sorted((tmp / "campaign" / "trials").glob("*/*/metrics.json")):
        name = f"campaign-{path.parent.parent.name}-{path.parent.name}"
        out[name] = {"value": result_part(json.loads(path.read_text()))}
    wipe("run", "--seed", "3", "--engine", "python", "--out", str(tmp / "seed3"))
    out["run-seed3-metrics"] = {"value": result_part(json.loads((tmp / "seed3" / "metrics.json").read_text()))}
    digest, counts = mcap_messages(tmp / "seed3" / "trial.mcap")
    out["run-seed3-mcap"] = {"value": counts, "sha256": digest}
    replay = wipe("replay", str(ROOT / "tests" / "data" / "trial_3851584.mcap")).replace(str(ROOT), "ROOT")
    out["replay-3851584"] = {"value": replay.splitlines()}
    for name, cfg in PATHS.items():
        cfg_file = tmp / f"{name}.json"
        cfg_file.write_text(json.dumps({**SHORT, **cfg}))
        wipe("run", "--config", str(cfg_file), "--out", str(tmp / name), "--no-mcap")
        out[f"path-{name}"] = {"value": result_part(json.loads((tmp / name / "metrics.json").read_text()))}
    for entry in out.values():
        entry.setdefault("sha256", sha(json.dumps(entry["value"], sort_keys=True).encode()))
    return out


if __name__ == "__main__":
    old = json.loads(Path(sys.argv[3]).read_text()) if sys.argv[2:3] == ["--add"] else {}
    with tempfile.TemporaryDirectory() as tmp:
        new = entries(Path(tmp))
    golden = {}
    for name, entry in new.items():
        before = old.get(name, {})
        golden[name] = {"value": before.get("value", entry["value"]),
                        "sha256": sorted({*before.get("sha256", []), entry["sha256"]})}  # fmt: skip
    Path(sys.argv[1]).write_text(json.dumps(golden, indent=1, sort_keys=True) + "\n")
