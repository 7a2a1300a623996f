"""The compiled engine against the reference (issue 31, item 2): every controller kind on both Table I
set-ups, the cell's options and the other arms, run on `engine = "python"` and on `engine = "numba"`.

Agreement, not identity: the compiled kernels round differently (controllers/kernels.py). Every record
array must agree to 1e-9 of its own scale (its largest magnitude), differences below 1e-12 counting as
none: element by element, 1e-9 relative is no physical figure where a component passes through zero.
The forces that MuJoCo's iterative constraint solver returns (the contact force, the wrist's force and
torque) are held to the solver's own tolerance (`opt.tolerance`, 1e-8) of their scale instead: it stops
when its cost improves by less than that, so two states 1e-15 apart get forces up to a few 1e-9 of
their scale apart (docs/performance.md lists each case's worst). Every metric agrees to 1e-9 relative
(1e-12 absolute), every count and flag exactly; where a count differs, the test names the metric. A
trial that bounces so hard that a picometre of its DS target moves its records more (SENSITIVE) has
each array held to that picometre's difference instead."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from iiwa_wipe.controllers.engines import ENGINES
from iiwa_wipe.experiments.campaign import load_campaign
from iiwa_wipe.sim.config import TrialConfig
from iiwa_wipe.sim.trial.loop import run_trial

SHORT = {"start": {"lateral_m": [0.01, 0.01], "height_min_m": 0.08, "height_max_m": 0.09},
         "wipe": {"duration_s": 0.3}, "contact": {"settle_s": 0.1}}  # fmt: skip
SETUPS = {"plate": {}, "fender": {"scene": "fender", "tool": "plastic", "controller_surface": "tangent_plane"}}
KINDS = ("modulated", "nominal", "hysteresis", "switched", "reach")
OPTIONS = {
    "fender-exact-model": {"scene": "fender", "tool": "plastic"},
    "semi-implicit": {"modulation": {"integrator": "semi_implicit"}},
    "measured": {"modulation": {"state": "measured"}, "faults": {"encoder_noise_rad": 1e-5}},
    "reset-to-measured": {"modulation": {"state": "reset_to_measured"}, "faults": {"encoder_noise_rad": 1e-5}},
    "sheet": {"sheet": {"model": "panel"}},
    "elastic-joints": {"joints": {"model": "elastic"}},
    "sensor-faults": {"faults": {"sensor": {"noise_n": 0.5, "bias_n": 0.2, "sampled": True, "filter_hz": 100.0}}},
    "link-faults": {"faults": {"link": {"delay_ticks": 1, "jitter_ticks": 1, "drop_rate": 0.02}}, "seed": 4},
    "search": {"surface_error_m": -0.003, "modulation": {"beyond_surface": "search", "eta_bar_m": 0.004}},
    "elastic-law": {"modulation": {"law": "elastic"}},
    "fixed-omega": {"modulation": {"omega_rule": "fixed", "omega_per_s": 30.0, "nu_mps": 0.01}},
    "speed-bound": {"nominal": {"max_speed_mps": 0.3}},
    "sensor-detection": {"contact_detection": "sensor"},
    "switched-wrist": {"controller": "switched", "tool": "metal_wrist"},
    "hysteresis-designed": {"controller": "hysteresis", "baselines": {"hysteresis": {"approach": "modulated"}}},
    "panda": {"robot": "panda"},  # the IK kernel on the other arms: 7 joints of other limits, and 6
    "ur5": {"robot": "ur5"},
}
# Cases whose trial bounces hard enough that its records move more under a picometre than the engines
# differ: the Panda's (10 strict impacts, 1.2 kN) moves by 4e-4 of its forces' scale when the DS target
# moves by 1e-12 m, and the engines differ by 2e-8. There every array is held to that picometre instead.
SENSITIVE = {"panda"}
CASES = {f"{k}-{s}": {**SETUPS[s], "controller": k} for k in KINDS for s in SETUPS} | OPTIONS
SOLVER = ("physics.contact_force_n", "physics.wrist_force_n", "physics.wrist_torque_nm")  # the solver's output


def agree(a: np.ndarray, b: np.ndarray) -> float:
    """The largest difference of two record arrays as a share of the reference's scale (0: equal)."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    assert a.shape == b.shape
    scale = float(np.max(np.abs(a), initial=0.0))
    diff = float(np.max(np.abs(a - b), initial=0.0))
    return 0.0 if diff <= 1e-12 else diff / scale if scale > 0 else math.inf


def records(result) -> dict[str, np.ndarray]:
    out = {}
    for name in ("control", "physics"):
        for key, value in vars(getattr(result, name)).items():
            if value is not None:
                out[f"{name}.{key}"] = value
    return out


@pytest.mark.timeout(300)
@pytest.mark.parametrize("case", sorted(CASES))
def test_the_compiled_engine_agrees_with_the_python_tick(case):
    results = {e: run_trial(TrialConfig(**{**SHORT, **CASES[case], "engine": e})) for e in ENGINES}
    ref, new = results["python"], results["numba"]
    ref_rec, new_rec = records(ref), records(new)
    assert ref_rec.keys() == new_rec.keys()
    solver_tol = ref.scene.model.opt.tolerance
    worst = {key: agree(ref_rec[key], new_rec[key]) for key in ref_rec}
    tolerance = {key: solver_tol if key in SOLVER else 1e-9 for key in ref_rec}
    if case in SENSITIVE:
        moved = run_trial(TrialConfig(**{**SHORT, **CASES[case], "engine": "python", "target_lateral_m": (1e-12, 0.0)}))
        tolerance = {key: max(tolerance[key], agree(ref_rec[key], v)) for key, v in records(moved).items()}
    off = {key: f"{v:.3g}" for key, v in worst.items() if v > tolerance[key]}
    assert not off, f"{case}: record arrays beyond their tolerance of their scale: {off}"
    close(new.metrics, ref.metrics, f"{case}: metrics")
    close(new.info, ref.info, f"{case}: info")  # the entry state, omega, the approach's diagnostics


def close(got, want, where: str) -> None:
    """got equals want: floats to 1e-9 relative (1e-12 absolute), everything else (counts, flags) exactly."""
    if isinstance(want, dict):
        assert isinstance(got, dict) and got.keys() == want.keys(), where
        for key in want:
            close(got[key], want[key], f"{where}.{key}")
    elif isinstance(want, list | tuple):
        assert len(got) == len(want), where
        for i, (g, w) in enumerate(zip(got, want, strict=True)):
            close(g, w, f"{where}[{i}]")
    elif isinstance(want, float):
        assert isinstance(got, float) and (got == want or math.isclose(got, want, rel_tol=1e-9, abs_tol=1e-12)), (
            f"{where}: {got!r} against {want!r}"
        )
    else:
        assert got == want, f"{where}: {got!r} against {want!r} (a count or flag at its threshold)"


# The cases the whole compiled tick runs in (a DS controller on a plane model, the exact flow on the
# commanded state, no speed bound), each on one approach to the entry and on the press and wipe.
COMPILED = ("modulated-plate", "modulated-fender", "nominal-plate", "measured", "search", "elastic-law", "fixed-omega")


@pytest.mark.timeout(300)
@pytest.mark.parametrize("case", COMPILED)
def test_the_compiled_tick_is_the_separate_kernels_bit_for_bit(case, monkeypatch):
    """controllers/compiled.py (one call a tick: the law, its flow, the IK's step and the record row)
    against the same numba engine with it off (the controller's, the flow's and the IK's kernels called
    one by one from Python): every physics and control array the same bits, but two records. The DS
    acceleration f (and the nominal DS's N = q1^T f) in the approach, which the kernel sums in another
    order than numpy's product, agree to 1e-15 of their scale; the measured tip, MuJoCo's sensor at the
    tick's first step in place of Pinocchio's pose of the same joints, to 1e-13 (and the approach's lag
    in info.json, which reads it, to 1e-9). The tick that enters the transition region runs through
    `step` (the compiled tick returns None), and every other tick compiled."""
    from iiwa_wipe.controllers.compiled import CompiledTicks

    cfg = TrialConfig(**{**SHORT, **CASES[case], "engine": "numba"})
    calls = {"compiled": 0, "python": 0}
    tick = CompiledTicks.__call__

    def counted(self, *args):
        out = tick(self, *args)
        calls["compiled" if out is not None else "python"] += 1
        return out

    monkeypatch.setattr(CompiledTicks, "__call__", counted)
    fused = run_trial(cfg)
    monkeypatch.setattr(CompiledTicks, "of", classmethod(lambda cls, controller, ik: None))
    separate = run_trial(cfg)
    ticks = separate.control.time_s.size
    assert calls["compiled"] + calls["python"] == ticks and calls["python"] <= 2, calls
    if CASES[case].get("controller") != "nominal":
        assert calls["python"] >= 1, "no tick entered the region through the modulator"
    got, want = records(fused), records(separate)
    assert got.keys() == want.keys()
    tolerance = {"control.f": 1e-15, "control.n_accel": 1e-15, "control.x_meas": 1e-13}
    differ = [key for key in want if key not in tolerance and not np.array_equal(got[key], want[key])]
    assert not differ, f"{case}: not the same bits: {differ}"
    for key, tol in tolerance.items():
        scale = np.abs(want[key]).max()
        assert np.abs(got[key] - want[key]).max() < tol * scale, key
    assert not np.array_equal(got["control.x_meas"], want["control.x_meas"]), "the tip is not the sensor's"
    assert fused.metrics == separate.metrics
    close(fused.info, separate.info, f"{case}: info")


ROBUSTNESS = Path(__file__).resolve().parents[1] / "experiments" / "campaigns" / "robustness.toml"
BOUNCING_RUN = "switched-fender@faults.sensor.noise_n=1.0"  # Heck's law with 1 N of sensor noise: it bounces


@pytest.mark.timeout(300)
def test_where_the_engines_count_a_bouncing_trial_differently_so_does_the_reference_moved_a_picometre():
    """The robustness study's sample (one trial a run, docs/performance.md) agrees to 1e-9 on both engines
    in 740 of 944 trials; the other 204 are baselines that bounce (median 30 strict impacts), and 76 of
    them count differently. No threshold is near: the trial is chaotic. Its counts move as much when the
    reference's own DS target moves by 1e-12 m, so a bouncing trial's impact count is one draw, to be
    read over a run's trials; its verdict (not stable) holds on all three."""
    cfg = load_campaign(ROBUSTNESS).trial_config(BOUNCING_RUN, 0).model_dump()
    counts = ("impacts", "impacts_strict", "contact_onsets")
    ref = run_trial(TrialConfig(**{**cfg, "engine": "python"})).metrics
    new = run_trial(TrialConfig(**{**cfg, "engine": "numba"})).metrics
    moved = run_trial(TrialConfig(**{**cfg, "engine": "python", "target_lateral_m": (1e-12, 0.0)})).metrics
    assert [new[k] for k in counts] != [ref[k] for k in counts], "the engines now agree here: pick another run"
    assert [moved[k] for k in counts] != [ref[k] for k in counts], "the reference is not moved by a picometre"
    assert ref["impacts_strict"] >= 5 and not (ref["stable"] or new["stable"] or moved["stable"])


@pytest.mark.timeout(300)
def test_the_engine_option_wins_over_the_file_in_wipe_run_and_wipe_campaign(tmp_path):
    from typer.testing import CliRunner

    from iiwa_wipe.experiments.cli import app

    runner = CliRunner()
    trial_file = tmp_path / "short.json"
    trial_file.write_text(json.dumps({**SHORT, "engine": "python"}))
    r = runner.invoke(app, ["run", "--config", str(trial_file), "--engine", "numba", "--out", str(tmp_path / "run"),
                            "--no-mcap"])  # fmt: skip
    assert r.exit_code == 0, r.output
    assert json.loads((tmp_path / "run" / "config.json").read_text())["engine"] == "numba"
    campaign = tmp_path / "c.toml"
    campaign.write_text(
        'name = "c"\ntrials = 1\nsinks = []\n[defaults]\nengine = "python"\nwipe = { duration_s = 0.3 }\n'
        '[setups.plate]\nscene = "plate"\nengine = "python"\n'
    )
    out = tmp_path / "c"
    r = runner.invoke(app, ["campaign", str(campaign), "--out", str(out), "--engine", "numba", "--workers", "1"])
    assert r.exit_code == 0, r.output
    (config,) = (out / "trials").glob("*/*/config.json")
    assert json.loads(config.read_text())["engine"] == "numba"


@pytest.mark.timeout(300)
def test_warm_loads_every_version_of_the_kernels_that_trials_call():
    """kernels.warm() (a campaign's workers' set-up) makes every kernel's version the trials then call:
    in a process of its own, the trials after it (a DS controller's compiled tick on the plate and on the
    fender's tangent plane, a baseline on the separate kernels, the semi-implicit flow) add none."""
    script = (
        "from iiwa_wipe.controllers import kernels as K\n"
        "from iiwa_wipe.sim.config import TrialConfig\n"
        "from iiwa_wipe.sim.trial.loop import run_trial\n"
        "K.warm()\n"
        "count = lambda: {n: len(getattr(K, n).signatures) for n in dir(K) if hasattr(getattr(K, n), 'signatures')}\n"
        "before = count()\n"
        f"short = {SHORT!r}\n"
        f"for over in {[{}, SETUPS['fender'], {'controller': 'hysteresis'}, OPTIONS['semi-implicit']]!r}:\n"
        "    run_trial(TrialConfig(**{**short, **over}))\n"
        "print({n: c - before[n] for n, c in count().items() if c != before[n]})\n"
    )
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=280, check=True)
    assert out.stdout.strip() == "{}", out.stdout + out.stderr
