"""Campaigns: files, summary, failure isolation, resume after a kill, the Ray path."""

import json
import os
import signal
import subprocess
import sys
import time
import types
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from iiwa_wipe.experiments.campaign import CampaignInterrupted, load_campaign, plan, run_jobs, trial_dir
from iiwa_wipe.experiments.campaign.executors import IN_FLIGHT_PER_WORKER
from iiwa_wipe.experiments.campaign.summary import _rank_key, summarize, write_summary
from iiwa_wipe.experiments.cli import app
from iiwa_wipe.experiments.configs import ConfigError
from iiwa_wipe.sim.config import TrialConfig
from iiwa_wipe.sim.trial import build

ROOT = Path(__file__).resolve().parents[1]
runner = CliRunner()

SMALL = """
name = "small"
trials = 2
base_seed = 3
[defaults]
approach_timeout_s = 3.0
[defaults.start]
lateral_m = [0.01, 0.01]
height_min_m = 0.052
height_max_m = 0.062
[defaults.contact]
settle_s = 0.1
[defaults.wipe]
duration_s = 0.2
[setups.plate]
scene = "plane"
tool = "metal"
[setups.fender]
scene = "fender"
tool = "plastic"
controller_surface = "tangent_plane"
[paper.plate]
pre_contact_speed = [0.006, 0.0]
"""


def write(tmp_path, text=SMALL, name="c.toml"):
    path = tmp_path / name
    path.write_text(text)
    return path


def run(cfg_path, out, *extra):
    return runner.invoke(app, ["campaign", str(cfg_path), "--out", str(out), "--workers", "1", *extra])


def test_the_shipped_campaign_files_validate():
    t1 = load_campaign(ROOT / "experiments" / "campaigns" / "table1.toml")
    assert set(t1.setups) == {"plastic_tool_on_fender", "metal_tool_on_plate"} and t1.trials == 60
    fender = t1.trial_config("plastic_tool_on_fender", 0)
    assert (fender.scene, fender.tool, fender.controller_surface) == ("fender", "plastic", "tangent_plane")
    assert fender.modulation.delta_mps == -0.01 and fender.modulation.law == "inelastic"
    plate = t1.trial_config("metal_tool_on_plate", 0)
    assert (fender.seed, plate.seed) == (0, 1000)  # separate experiments, separate seeds
    # the start is outside the modulation's tail: eq. (3)'s blend weight below 5 % at t = 0
    for tcfg in (fender, plate):
        rho, sigma = tcfg.modulation.rho_m, tcfg.modulation.sigma_m
        assert np.exp((rho - tcfg.start.height_min_m) / sigma) < 0.05
    ab = load_campaign(ROOT / "experiments" / "campaigns" / "ablation.toml")
    assert {ab.trial_config(s, 7).seed for s in ab.setups} == {1007}  # the same start states: Table I's plate's
    assert ab.trial_config("proposition1", 7).start == t1.trial_config("metal_tool_on_plate", 7).start
    assert ab.trial_config("proposition1_eta5mm", 0).surface_error_m == 0.005
    far = load_campaign(ROOT / "experiments" / "campaigns" / "table1_far.toml")
    assert far.trial_config("metal_tool_on_plate", 0).start.height_max_m == 0.30
    sweep = load_campaign(ROOT / "experiments" / "campaigns" / "sensitivity.toml")
    assert len(sweep.runs()) == 6 * 4 * 3


def test_campaign_writes_trials_and_summary(tmp_path):
    out = tmp_path / "out"
    result = run(write(tmp_path), out)
    assert result.exit_code == 0, result.output
    for setup in ("plate", "fender"):
        for i in range(2):
            d = trial_dir(out, setup, i)
            m = json.loads((d / "metrics.json").read_text())
            assert m["status"] == "ok" and m["setup"] == setup and m["trial"] == i and m["seed"] == 3 + i
            assert {"pre_contact_normal_velocity", "impacts", "stable", "mean_wipe_force"} <= set(m)
            assert (d / "trial.mcap").is_file() and (d / "config.json").is_file()
            assert not (d / "trace.npz").exists()  # the MCAP is the one per-step store
    summary = json.loads((out / "summary.json").read_text())
    for setup in ("plate", "fender"):
        s = summary[setup]
        records = [json.loads((trial_dir(out, setup, i) / "metrics.json").read_text()) for i in range(2)]
        assert s["n"] == 2 and s["failed"] == 0 and s["stable"] == sum(r["stable"] for r in records)
        assert s["below_delta"] == sum(r["pre_contact_normal_velocity"] < -0.01 for r in records)
        for key in ("pre_contact_speed", "pre_transition_speed"):
            assert set(s[key]) == {"mean", "std", "min", "max"}
    md = (out / "summary.md").read_text()
    assert "Pre-contact velocity" in md and "0.006 ± 0.0" in md
    assert not list(out.rglob("*.partial"))


def test_a_failing_trial_is_recorded_and_the_others_finish(tmp_path):
    unreachable = '[setups.unreachable]\nscene = "plane"\n[setups.unreachable.start]\nheight_min_m = 3.0\n'
    text = SMALL + "\n" + unreachable + "height_max_m = 3.0\n"
    out = tmp_path / "out"
    result = run(write(tmp_path, text), out)
    assert result.exit_code == 0, result.output
    m = json.loads((trial_dir(out, "unreachable", 0) / "metrics.json").read_text())
    assert m["status"] == "failed" and "not reachable" in m["reason"]
    summary = json.loads((out / "summary.json").read_text())
    assert summary["unreachable"]["failed"] == 2 and summary["plate"]["failed"] == 0 and summary["plate"]["n"] == 2
    assert "not reachable" in (out / "summary.md").read_text()


def test_resume_keeps_finished_trials_and_runs_the_rest(tmp_path):
    cfg_path = write(tmp_path)
    out = tmp_path / "out"
    assert run(cfg_path, out).exit_code == 0
    kept = trial_dir(out, "plate", 0) / "metrics.json"
    kept_bytes, kept_mtime = kept.read_bytes(), kept.stat().st_mtime_ns
    redo = trial_dir(out, "fender", 1)
    reference = json.loads((redo / "metrics.json").read_text())
    (redo / "metrics.json").unlink()  # as if killed before the trial finished
    (redo / "trial.mcap.partial").write_bytes(b"torn")
    again = run(cfg_path, out)
    assert again.exit_code == 2 and "--resume" in again.output
    resumed = run(cfg_path, out, "--resume")
    assert resumed.exit_code == 0, resumed.output
    assert "1 to run" in resumed.output
    assert kept.read_bytes() == kept_bytes and kept.stat().st_mtime_ns == kept_mtime
    assert json.loads((redo / "metrics.json").read_text()) == reference  # same seed, same result
    assert not (redo / "trial.mcap.partial").exists()


def test_resume_refuses_a_changed_campaign(tmp_path):
    out = tmp_path / "out"
    assert run(write(tmp_path), out).exit_code == 0
    changed = write(tmp_path, SMALL.replace("duration_s = 0.2", "duration_s = 0.3"), "d.toml")
    result = run(changed, out, "--resume")
    assert result.exit_code == 2 and "whose campaign differs from this one ([defaults] differs in wipe)" in (
        result.output
    )


def test_killed_campaign_resumes(tmp_path):
    cfg_path = write(tmp_path, SMALL.replace("trials = 2", "trials = 6"))
    out = tmp_path / "out"
    env = {**os.environ, "MUJOCO_GL": "disable"}
    cmd = [
        sys.executable,
        "-m",
        "iiwa_wipe.experiments.cli",
        "campaign",
        str(cfg_path),
        "--out",
        str(out),
        "--workers",
        "1",
    ]
    proc = subprocess.Popen(
        cmd, cwd=ROOT, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True
    )
    deadline = time.time() + 120
    while time.time() < deadline and len(list(out.rglob("metrics.json"))) < 2:
        time.sleep(0.05)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    finished = {p: p.read_bytes() for p in out.rglob("metrics.json")}
    assert 2 <= len(finished) < 12
    assert not (out / "summary.json").exists()
    resumed = run(cfg_path, out, "--resume")
    assert resumed.exit_code == 0, resumed.output
    assert len(list(out.rglob("metrics.json"))) == 12
    for path, content in finished.items():
        assert path.read_bytes() == content
    assert json.loads((out / "summary.json").read_text())["plate"]["n"] == 6


def test_bad_campaign_files_name_the_problem(tmp_path):
    bad_key = SMALL.replace('tool = "metal"', 'tool = "metal"\nno_such_field = 1')
    with pytest.raises(ConfigError, match=r"set-up 'plate'(.|\n)*no_such_field: unknown key"):
        load_campaign(write(tmp_path, bad_key, "x.toml"))
    with pytest.raises(ConfigError, match="trial_count: unknown key"):
        load_campaign(write(tmp_path, "trial_count = 3\n" + SMALL, "y.toml"))
    with pytest.raises(ConfigError, match=r"\[paper.nope\]"):
        load_campaign(write(tmp_path, SMALL + "\n[paper.nope]\nlabel = 'x'\n", "z.toml"))
    r = runner.invoke(app, ["campaign", str(tmp_path / "missing.toml"), "--out", str(tmp_path / "o")])
    assert r.exit_code == 2 and "not found" in r.output


def test_summary_statistics_and_below_delta():
    recs = [
        {
            "setup": "a",
            "status": "ok",
            "stable": True,
            "impacts": 1,
            "pre_contact_normal_velocity": v,
            "pre_transition_normal_velocity": -0.3,
            "peak_contact_force": 10.0,
            "time_to_contact": 1.0,
            "contact_fraction_after_impact": 1.0,
            "mean_wipe_force": 15.0,
        }
        for v in (-0.004, -0.012, -0.006)
    ]
    recs.append({"setup": "a", "status": "failed", "reason": "boom", "trial": 9})
    s = summarize(recs, {"a": -0.01})["a"]
    assert (s["n"], s["stable"], s["failed"], s["below_delta"]) == (4, 3, 1, 1)
    speeds = np.array([0.004, 0.012, 0.006])
    assert s["pre_contact_speed"]["mean"] == pytest.approx(speeds.mean())
    assert s["pre_contact_speed"]["std"] == pytest.approx(speeds.std(ddof=1))
    assert s["pre_contact_speed"]["max"] == pytest.approx(0.012)
    assert s["failures"] == [{"trial": 9, "reason": "boom"}]


def test_process_pool_gives_the_in_process_results(tmp_path):
    cfg = load_campaign(write(tmp_path))
    a, b = tmp_path / "a", tmp_path / "b"
    run_jobs(list(plan(cfg, a, 1).jobs()), workers=1)
    run_jobs(list(plan(cfg, b, 1).jobs()), workers=2)
    for setup in cfg.setups:
        ma = json.loads((trial_dir(a, setup, 0) / "metrics.json").read_text())
        mb = json.loads((trial_dir(b, setup, 0) / "metrics.json").read_text())
        assert ma == mb


@pytest.mark.slow
def test_ray_executor_matches_the_process_pool(tmp_path):
    pytest.importorskip("ray")
    cfg = load_campaign(write(tmp_path))
    a, b = tmp_path / "pool", tmp_path / "ray"
    run_jobs(list(plan(cfg, a).jobs()), workers=2)
    run_jobs(list(plan(cfg, b).jobs()), workers=2, executor="ray")
    write_summary(cfg, a, cfg.trials)
    write_summary(cfg, b, cfg.trials)
    for setup in cfg.setups:
        for i in range(cfg.trials):
            ma = json.loads((trial_dir(a, setup, i) / "metrics.json").read_text())
            mb = json.loads((trial_dir(b, setup, i) / "metrics.json").read_text())
            assert ma == mb
    assert json.loads((a / "summary.json").read_text()) == json.loads((b / "summary.json").read_text())


class _RayThatWrapsASignal(types.ModuleType):
    """Ray 2.x as a signal finds it: the signal lands in `ray.wait` (or `ray.get`), whose Cython polls
    Python's handlers (check_signals); the handler's exception comes back out as a SystemError ("returned
    a result with an exception set") with it as the cause. Seen in CI on a SIGTERM test, exit 1 in
    place of 143. Nothing runs: the task refs are placeholders."""

    def __init__(self, where: str):
        super().__init__("ray")
        self.where, self.cancelled = where, []

    def is_initialized(self):
        return True  # a session the campaign did not start: its refs are cancelled, not shut down

    def cluster_resources(self):
        return {"CPU": 1}

    def remote(self, **_options):
        return lambda fn: types.SimpleNamespace(remote=lambda job: object())

    def cancel(self, ref):
        self.cancelled.append(ref)

    def _signal_inside(self):
        try:
            signal.raise_signal(signal.SIGTERM)  # the campaign's handler runs here, and raises
        except BaseException as exc:
            raise SystemError("<cyfunction CoreWorker.wait> returned a result with an exception set") from exc
        raise AssertionError("no handler ran")

    def wait(self, refs, num_returns):
        if self.where == "wait":
            self._signal_inside()
        return refs[:num_returns], refs[num_returns:]

    def get(self, ref):
        self._signal_inside()


@pytest.mark.parametrize("where", ["wait", "get"])
def test_a_signal_that_ray_wraps_still_stops_the_campaign(tmp_path, monkeypatch, where):
    fake = _RayThatWrapsASignal(where)
    monkeypatch.setitem(sys.modules, "ray", fake)
    jobs = list(plan(load_campaign(write(tmp_path)), tmp_path / "out").jobs())
    before = signal.getsignal(signal.SIGTERM)
    with pytest.raises(CampaignInterrupted) as stopped:
        run_jobs(jobs, workers=2, executor="ray")
    assert stopped.value.signum == signal.SIGTERM
    assert signal.getsignal(signal.SIGTERM) is before  # the campaign's handler is gone with it
    # the tasks out (as many as the cluster's one CPU takes) are cancelled; the one got is no longer out
    assert len(fake.cancelled) == IN_FLIGHT_PER_WORKER - (where == "get") and len(jobs) > IN_FLIGHT_PER_WORKER
    assert not (tmp_path / "out" / "trials").exists()  # no trial recorded as failed: none was run


@pytest.mark.slow
@pytest.mark.timeout(300)
def test_a_campaign_runs_on_a_two_node_ray_cluster(tmp_path):
    """The multi-machine recipe (README: `ray start --head`, then `ray start --address` on each other
    machine, then `wipe campaign --executor ray --address`) on two Ray nodes of one machine, started here."""
    pytest.importorskip("ray")
    from ray.cluster_utils import Cluster

    cluster = Cluster(initialize_head=True, head_node_args={"num_cpus": 1, "include_dashboard": False})
    try:
        cluster.add_node(num_cpus=1)
        cluster.wait_for_nodes()
        out = tmp_path / "ray2"
        cmd = [sys.executable, "-m", "iiwa_wipe.experiments.cli", "campaign", str(write(tmp_path)), "--out", str(out)]
        cmd += ["--executor", "ray", "--address", cluster.address, "--no-mcap"]
        done = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=240)
        assert done.returncode == 0, done.stderr[-3000:]
    finally:
        cluster.shutdown()
    perf = json.loads((out / "perf.json").read_text())
    assert perf["executor"] == "ray" and perf["trials"] == 4 and perf["nodes"] == 2  # both nodes ran trials
    assert "trials/s" in done.stderr
    cfg = load_campaign(write(tmp_path))
    local = tmp_path / "local"
    run_jobs(list(plan(cfg, local, sinks=()).jobs()), workers=1)
    for setup in cfg.setups:
        for i in range(cfg.trials):
            ma = json.loads((trial_dir(local, setup, i) / "metrics.json").read_text())
            assert json.loads((trial_dir(out, setup, i) / "metrics.json").read_text()) == ma


def test_report_writes_the_plots(tmp_path):
    out = tmp_path / "out"
    assert run(write(tmp_path), out).exit_code == 0
    r = runner.invoke(app, ["report", str(out)])
    assert r.exit_code == 0, r.output
    for name in ("normal_velocity.png", "speeds.png", "wipe_force.png"):
        assert (out / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # the curves come from each trial's MCAP: every trial's, with its first contact
    from iiwa_wipe.experiments.report import _traces
    from iiwa_wipe.sim.record.mcap_read import read_trial_mcap

    trials = sorted((out / "trials" / "plate").iterdir())
    traces = list(_traces(trials))
    assert len(traces) == len(trials) == 2 and all(i0 is not None for _, i0 in traces)
    physics = read_trial_mcap(trials[0] / "trial.mcap").physics
    np.testing.assert_array_equal(traces[0][0]["time_s"], physics.time_s)
    assert traces[0][0]["force_n"][traces[0][1]] > 0
    bad = runner.invoke(app, ["report", str(tmp_path / "nothing")])
    assert bad.exit_code == 2 and "no campaign" in bad.output


def test_replay_recomputes_the_campaign_summary_from_the_mcap_files(tmp_path):
    from iiwa_wipe.experiments.replay import replay_campaign

    text = SMALL + '\n[setups.unreachable]\nscene = "plane"\n[setups.unreachable.start]\nheight_min_m = 3.0\n'
    out = tmp_path / "out"
    assert run(write(tmp_path, text + "height_max_m = 3.0\n"), out).exit_code == 0
    assert (trial_dir(out, "plate", 0) / "trial.mcap").is_file()
    replayed = replay_campaign(out)
    assert replayed.problems == [] and replayed.missing == [] and len(replayed.failed) == 2  # unreachable starts
    assert replayed.summary == json.loads((out / "summary.json").read_text())
    r = runner.invoke(app, ["replay", str(out)])
    assert r.exit_code == 0 and "matches" in r.output
    (trial_dir(out, "plate", 1) / "trial.mcap").write_bytes(b"\x89MCAP0\r\n broken")
    r = runner.invoke(app, ["replay", str(out)])
    assert r.exit_code == 1 and "plate/0001/trial.mcap" in r.output


def test_a_ranking_campaign_ranks_and_draws(tmp_path):
    text = (
        SMALL.split("[setups.plate]")[0].replace('name = "small"', 'name = "ranked"\nranking = true')
        + '[setups.reach-plate]\ncontroller = "reach"\n[setups.nominal-plate]\ncontroller = "nominal"\n'
        + '[setups.wrist-plate]\ncontroller = "switched"\ntool = "metal_wrist"\n'
    )
    out = tmp_path / "o"
    r = run(write(tmp_path, text), out, "--no-mcap")
    assert r.exit_code == 0, r.output
    rank = json.loads((out / "ranking.json").read_text())
    summary = json.loads((out / "summary.json").read_text())
    assert set(rank["setups"]) == set(summary)
    keys = [_rank_key(summary[s]) for s in rank["setups"]]
    assert keys == sorted(keys)  # stable share first, then impacts, speed, force, time
    assert "switched + compliant wrist" in rank["controllers"]
    md = (out / "summary.md").read_text()
    ranking = md[md.index("## Ranking") :]
    first = rank["controllers"][0]
    assert ranking.index(f"| 1 | {first} |") < ranking.index("| 2 | ")
    assert (out / "compare.png").stat().st_size > 10_000


SWEEP = (
    SMALL.split("[setups.fender]")[0]
    + """[sweep]
"contact.restitution" = [0.3, 0.7]
"modulation.sigma_m" = [0.005]
"""
)


def test_a_sweep_expands_to_every_set_up_at_every_point(tmp_path):
    cfg = load_campaign(write(tmp_path, SWEEP))
    names = list(cfg.runs())
    assert names == [
        "plate@contact.restitution=0.3,modulation.sigma_m=0.005",
        "plate@contact.restitution=0.7,modulation.sigma_m=0.005",
    ]
    low = cfg.trial_config(names[0], 1)
    assert low.contact.restitution == 0.3 and low.modulation.sigma_m == 0.005 and low.seed == 4
    assert low.contact.settle_s == 0.1  # the defaults around the swept field stay
    assert cfg.trial_config(names[1], 1).start == low.start  # the points share the set-up's seeds
    out = tmp_path / "o"
    r = run(write(tmp_path, SWEEP), out, "--no-mcap")
    assert r.exit_code == 0, r.output
    summary = json.loads((out / "summary.json").read_text())
    assert list(summary) == names
    assert summary[names[0]]["point"] == {"contact.restitution": 0.3, "modulation.sigma_m": 0.005}
    assert summary[names[0]]["setup"] == "plate" and summary[names[0]]["n"] == 2
    assert (trial_dir(out, names[1], 1) / "metrics.json").is_file()
    # the restitution reached the scene: the more elastic point rebounds further
    seps = [json.loads((trial_dir(out, n, 0) / "metrics.json").read_text())["max_separation_m"] for n in names]
    assert seps[1] > seps[0]
    again = run(write(tmp_path, SWEEP), out, "--no-mcap", "--resume")
    assert again.exit_code == 0 and "4 of 4 trials already finished" in again.output


def test_sweep_errors_name_the_path_and_set_ups_can_have_their_own_seeds(tmp_path):
    with pytest.raises(ConfigError, match="contact.restitutio"):
        load_campaign(write(tmp_path, SWEEP.replace('"contact.restitution"', '"contact.restitutio"')))
    with pytest.raises(ConfigError, match="restitution"):
        load_campaign(write(tmp_path, SWEEP.replace("[0.3, 0.7]", "[0.3, 1.5]")))
    with pytest.raises(ConfigError, match="at least one value"):
        load_campaign(write(tmp_path, SWEEP.replace("[0.3, 0.7]", "[]")))
    seeded = SMALL.replace("[setups.fender]\n", "[setups.fender]\nbase_seed = 100\n")
    cfg = load_campaign(write(tmp_path, seeded))
    assert cfg.trial_config("plate", 1).seed == 4 and cfg.trial_config("fender", 1).seed == 101
    with pytest.raises(ConfigError, match="base_seed"):
        load_campaign(write(tmp_path, SMALL.replace("[setups.fender]\n", "[setups.fender]\nbase_seed = -1\n")))


def test_an_unrealisable_sweep_point_fails_its_trials_with_the_reason(tmp_path):
    text = SWEEP.replace('"modulation.sigma_m" = [0.005]', '"contact.timeconst_s" = [0.00025]').replace(
        "[0.3, 0.7]", "[0.2]"
    )
    out = tmp_path / "o"
    r = run(write(tmp_path, text), out, "--no-mcap")
    assert r.exit_code == 0, r.output
    record = json.loads(
        (trial_dir(out, "plate@contact.restitution=0.2,contact.timeconst_s=0.00025", 0) / "metrics.json").read_text()
    )
    assert (
        record["status"] == "failed" and "RestitutionUnreachable" in record["reason"] and "lowest" in record["reason"]
    )


def test_trials_are_capped_and_a_smaller_resume_refuses(tmp_path):
    t0 = time.monotonic()
    r = run(write(tmp_path), tmp_path / "big", "--trials", "5000000")
    assert r.exit_code == 2 and time.monotonic() - t0 < 10  # refused at once, not planned
    out = tmp_path / "o"
    assert run(write(tmp_path), out, "--no-mcap").exit_code == 0
    r = run(write(tmp_path), out, "--no-mcap", "--resume", "--trials", "1")
    assert r.exit_code == 2 and "it plans 2 trials a run, this 1 (--trials)" in r.output
    r = run(write(tmp_path), out, "--no-mcap", "--resume", "--trials", "3")  # nor more: another campaign
    assert r.exit_code == 2 and "it plans 2 trials a run, this 3 (--trials)" in r.output


def test_infrastructure_failures_run_again_on_resume(tmp_path):
    out = tmp_path / "o"
    assert run(write(tmp_path), out, "--no-mcap").exit_code == 0
    cfg = load_campaign(write(tmp_path))
    record = trial_dir(out, "plate", 1) / "metrics.json"
    good = record.read_text()
    record.write_text(json.dumps({"setup": "plate", "trial": 1, "seed": 1, "status": "failed",
                                  "reason": "worker died (signal 9)", "infrastructure": True}))  # fmt: skip
    resumed = plan(cfg, out, resume=True)
    assert [(j.setup, j.index) for j in resumed.jobs()] == [("plate", 1)] and resumed.kept == 3
    assert run(write(tmp_path), out, "--no-mcap", "--resume").exit_code == 0
    assert json.loads(record.read_text()) == json.loads(good)  # the same seed, the same result


def test_output_checks_name_the_problem(tmp_path):
    from iiwa_wipe.sim.io import OutputError, check_output_dir

    with pytest.raises(OutputError, match="MB free"):
        check_output_dir(tmp_path / "o", needed_bytes=1e18)
    (tmp_path / "f").write_text("x")
    with pytest.raises(OutputError, match="is a file"):
        check_output_dir(tmp_path / "f")
    assert check_output_dir(tmp_path / "new" / "dir").is_dir()


def test_a_damaged_config_record_names_the_file_and_the_damage(tmp_path):
    from iiwa_wipe.sim.record.mcap_read import McapDamaged, read_trial_mcap

    out = tmp_path / "t"
    assert runner.invoke(app, ["run", "--out", str(out)]).exit_code == 0
    data = (out / "trial.mcap").read_bytes()
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(data.replace(b"modulated", b"modulatex", 1))  # same length: the file stays readable
    with pytest.raises(McapDamaged, match="bad.mcap: its 'trial' metadata does not match its sha256 seal"):
        read_trial_mcap(bad)


def test_a_stopped_campaign_writes_a_marked_partial_summary(tmp_path):
    out = tmp_path / "o"
    assert run(write(tmp_path), out, "--no-mcap").exit_code == 0
    cfg = load_campaign(write(tmp_path))
    clean = (out / "summary.json").read_bytes()
    write_summary(cfg, out, cfg.trials, partial=True)
    summary = json.loads((out / "summary.json").read_text())
    assert all(entry["partial"] is True for entry in summary.values())
    assert (out / "summary.md").read_text().startswith("**Partial**")
    write_summary(cfg, out, cfg.trials)
    assert (out / "summary.json").read_bytes() == clean  # no trace of the mark once complete


def _exit_at_start(parent_pid: int) -> None:
    os._exit(3)


def test_workers_that_die_before_any_trial_stop_the_campaign_with_a_reason(tmp_path, monkeypatch):
    import iiwa_wipe.experiments.campaign.pool as pool

    if pool.start_method().get_start_method() != "fork":
        pytest.skip("needs forked workers, which inherit the patched initializer")
    monkeypatch.setattr(pool, "_die_with_parent", _exit_at_start)
    cfg = load_campaign(write(tmp_path))
    with pytest.raises(RuntimeError, match="before running any trial, 3 times in a row"):
        run_jobs(list(plan(cfg, tmp_path / "out").jobs()), workers=2)
    assert not list((tmp_path / "out").rglob("metrics.json"))


def test_the_campaign_reports_its_throughput_and_memory_apart_from_the_results(tmp_path):
    out = tmp_path / "out"
    assert run(write(tmp_path), out, "--workers", "2").exit_code == 0
    perf = json.loads((out / "perf.json").read_text())
    assert perf["trials"] == 4 and perf["trials_per_s"] > 0 and perf["workers"] == 2
    assert 0 < perf["outside_loop_ms_per_trial"] and 0 < perf["loop_ms_per_trial"] < 1e4
    # a job's wall time holds its loop and the rest; its CPU time is the worker's own, at most its wall
    job, cpu = perf["job_ms_per_trial"], perf["job_cpu_ms_per_trial"]
    assert job == pytest.approx(perf["loop_ms_per_trial"] + perf["outside_loop_ms_per_trial"])
    assert 0 < cpu <= job * 1.01 and 0 < perf["workers_busy_share"] <= 1.0
    assert perf["worker_processes"] == 2 and perf["peak_rss_mb_worker"] > 10 and perf["peak_rss_mb_parent"] > 10
    for path in out.rglob("*.json"):  # no timing leaks into a result file
        if path.name != "perf.json":
            assert "_perf" not in path.read_text() and "loop_s" not in path.read_text(), path


def test_a_process_keeps_a_bounded_number_of_scenes():
    from iiwa_wipe.sim.trial import build

    cfgs = [TrialConfig(contact={"restitution": 0.3 + 0.02 * i}) for i in range(build.SCENE_CACHE + 2)]
    scenes = [build.scene_for(c) for c in cfgs]
    assert len(build._SCENES) <= build.SCENE_CACHE
    assert build.scene_for(cfgs[-1]) is scenes[-1]  # the recent ones are reused
    assert build.scene_for(cfgs[0]) is not scenes[0]  # the oldest was dropped and is built again


SWEEPS = """
name = "fault axes"
trials = 2
sinks = []
[defaults.start]
lateral_m = [0.01, 0.01]
height_min_m = 0.08
height_max_m = 0.09
[defaults.wipe]
duration_s = 0.5
[setups.plate]
scene = "plane"
[[sweeps]]
"faults.link.delay_ticks" = [0, 2]
[[sweeps]]
surface_error_m = [0.0, 0.004]
"faults.eta_bar_known" = [true]
[[sweeps]]
"faults.link.delay_ticks" = [2]
"""


def test_sweeps_are_a_union_of_products_and_each_gets_a_report_figure(tmp_path):
    cfg = load_campaign(write(tmp_path, SWEEPS))
    assert list(cfg.runs()) == [  # the third table's point is the first's: it runs once
        "plate@faults.link.delay_ticks=0",
        "plate@faults.link.delay_ticks=2",
        "plate@surface_error_m=0.0,faults.eta_bar_known=true",
        "plate@surface_error_m=0.004,faults.eta_bar_known=true",
    ]
    tcfg = cfg.trial_config("plate@surface_error_m=0.004,faults.eta_bar_known=true", 1)
    assert build.modulation_params(tcfg).eta_bar_m == 0.004 and tcfg.seed == 1
    out = tmp_path / "out"
    result = run(write(tmp_path, SWEEPS), out)  # the file's `sinks = []` holds without --no-mcap
    assert result.exit_code == 0, result.output
    assert not list(out.rglob("trial.mcap"))
    summary = json.loads((out / "summary.json").read_text())
    assert summary["plate@faults.link.delay_ticks=2"]["point"] == {"faults.link.delay_ticks": 2}
    assert all(entry["n"] == 2 for entry in summary.values())
    r = runner.invoke(app, ["report", str(out)])
    assert r.exit_code == 0, r.output
    assert "stable ≥ 95% over" in (out / "sweeps.md").read_text()
    figures = sorted(p.name for p in out.glob("sweep_*.png"))
    assert figures == [
        "sweep_01_faults_link_delay_ticks.png",
        "sweep_02_surface_error_m.png",
        "sweep_03_faults_link_delay_ticks.png",
    ]
    from iiwa_wipe.experiments.report import sweep_families

    family = sweep_families(out)[1]
    assert family["path"] == "surface_error_m" and family["fixed"] == {"faults.eta_bar_known": True}
    assert [v for v, _ in family["lines"]["plate"]] == [0.0, 0.004]


def test_a_bad_sweeps_table_is_named(tmp_path):
    bad = SWEEPS.replace('"faults.link.delay_ticks" = [2]', '"faults.link.delay_ticks" = []')
    r = run(write(tmp_path, bad), tmp_path / "o")
    assert r.exit_code == 2 and "[[sweeps]] number 3" in r.output
    bad = SWEEPS.replace('"faults.link.delay_ticks" = [2]', '"faults.link.delay_ticks" = [-1]')
    r = run(write(tmp_path, bad), tmp_path / "o2")
    assert r.exit_code == 2 and "faults.link.delay_ticks" in r.output


def test_the_survived_range_walks_out_from_the_nominal_value():
    from iiwa_wipe.experiments.report import nominal_at, survived_range

    def rows(shares):
        return [(v, {"n": 20, "stable": round(20 * s)}) for v, s in shares]

    eta = rows([(-0.01, 0.5), (-0.005, 1.0), (0.0, 1.0), (0.005, 0.95), (0.01, 1.0)])
    assert survived_range("surface_error_m", eta) == (-0.005, 0.01)
    gaps = rows([(-0.01, 1.0), (-0.005, 0.9), (0.0, 1.0), (0.005, 0.5), (0.01, 1.0)])
    assert survived_range("surface_error_m", gaps) == (0.0, 0.0)  # a break ends the range: 0.01 is not in it
    scale = rows([(0.5, 0.0), (1.0, 1.0), (2.0, 1.0)])
    assert survived_range("faults.servo_gain_scale", scale) == (1.0, 2.0)
    filters = rows([(1000.0, 1.0), (300.0, 1.0), (100.0, 0.2)])  # unset by default: the first is the mildest
    assert survived_range("faults.sensor.filter_hz", filters) == (300.0, 1000.0)
    assert survived_range("surface_error_m", rows([(0.0, 0.5)])) is None
    # a field the contact model fills: the set-up's own value (0.5 ms), not the sweep's first
    timeconst = rows([(0.00025, 0.9), (0.0005, 1.0), (0.001, 1.0)])
    nominal = nominal_at(TrialConfig(scene="fender", tool="plastic"), "contact.timeconst_s")
    assert nominal == 0.0005 and survived_range("contact.timeconst_s", timeconst, nominal) == (0.0005, 0.001)
    friction = rows([(0.1, 0.5), (0.2, 1.0), (0.4, 1.0), (0.8, 0.5)])
    pom = nominal_at(TrialConfig(scene="fender", tool="plastic"), "contact.friction")
    assert pom == 0.3 and survived_range("contact.friction", friction, pom) == (0.2, 0.4)  # nearest: 0.2


def test_resume_accepts_a_trial_saved_before_a_field_existed_and_refuses_a_changed_one(tmp_path):
    cfg_path = write(tmp_path)
    out = tmp_path / "out"
    assert run(cfg_path, out).exit_code == 0
    saved = trial_dir(out, "plate", 0) / "config.json"
    older = json.loads(saved.read_text())
    del older["faults"]  # as written before the fault models: the field at its default
    saved.write_text(json.dumps(older))
    again = run(cfg_path, out, "--resume")
    assert again.exit_code == 0, again.output
    older["surface_error_m"] = 0.001
    saved.write_text(json.dumps(older))
    refused = run(cfg_path, out, "--resume")
    assert refused.exit_code == 2 and "different configuration" in refused.output
