"""A tampered folder, a damaged file, a signal at the summary, a plan of 10^5 points, a huge action
(issue 28, items 2 and 3): each case of the issue, as a test. The link cases run in-process (they stop
before any trial runs); the stop at 10^5 points and the signals at the end are real processes."""

import json
import os
import shutil
import signal
import time
from pathlib import Path

import numpy as np
import psutil
import pytest
from test_reliability import _args, _finished, _start, _tiny, _wait_until
from typer.testing import CliRunner

from iiwa_wipe.experiments.campaign import trial_dir
from iiwa_wipe.experiments.campaign.lock import LOCK_NAME
from iiwa_wipe.experiments.campaign.planning import CAMPAIGN_FILES
from iiwa_wipe.experiments.cli import app
from iiwa_wipe.experiments.trial_folder import trial_files

runner = CliRunner()
CANARY = b"canary: nothing may write here\n"


@pytest.fixture(scope="module")
def finished(tmp_path_factory):
    """A finished 2-trial campaign with its MCAP files, and its report's figures."""
    tmp = tmp_path_factory.mktemp("finished")
    cfg, out = _tiny(tmp, trials=2), tmp / "out"
    r = runner.invoke(app, ["campaign", str(cfg), "--out", str(out), "--workers", "1"])
    assert r.exit_code == 0, r.output
    r = runner.invoke(app, ["report", str(out)])
    assert r.exit_code == 0, r.output
    return cfg, out


def _copy(finished, tmp_path: Path) -> Path:
    out = tmp_path / "out"
    shutil.copytree(finished[1], out, symlinks=True)
    return out


def _canary(tmp_path: Path) -> tuple[Path, Path]:
    """A canary file and a canary folder (holding one file), outside every --out."""
    home = tmp_path / "canary"
    home.mkdir(exist_ok=True)
    (home / "file").write_bytes(CANARY)
    (home / "dir").mkdir(exist_ok=True)
    (home / "dir" / "file").write_bytes(CANARY)
    return home / "file", home / "dir"


def _canary_intact(tmp_path: Path) -> bool:
    home = tmp_path / "canary"
    return (
        (home / "file").read_bytes() == CANARY
        and sorted(p.name for p in (home / "dir").iterdir()) == ["file"]
        and (home / "dir" / "file").read_bytes() == CANARY
    )


def _plant(path: Path, target: Path) -> None:
    """Replace whatever is at `path` by a symbolic link to `target`."""
    if path.is_dir() and not path.is_symlink():
        shutil.rmtree(path)
    elif path.exists() or path.is_symlink():
        path.unlink()
    path.parent.mkdir(parents=True, exist_ok=True)
    path.symlink_to(target)


# Every path a campaign, its resume and its report write under --out (the report's figures among them).
RUN = "plate"
FIGURES = ("normal_velocity.png", "speeds.png", "wipe_force.png")
TOP = [*CAMPAIGN_FILES, *FIGURES]
FILE_PATHS = (
    [name for top in TOP for name in (top, f"{top}.partial")]
    + [LOCK_NAME]
    + [f"trials/{RUN}/0000/{name}" for file in trial_files() for name in (file, f"{file}.partial")]
)
DIR_PATHS = ["trials", f"trials/{RUN}", f"trials/{RUN}/0000"]


@pytest.mark.timeout(300)
@pytest.mark.parametrize("where", FILE_PATHS + DIR_PATHS)
def test_a_link_planted_where_a_command_writes_is_never_followed(finished, tmp_path, where):
    cfg, _ = finished
    canary_file, canary_dir = _canary(tmp_path)
    target = canary_dir if where in DIR_PATHS else canary_file
    # the finished campaign: --resume, then report
    out = _copy(finished, tmp_path)
    _plant(out / where, target)
    path = str(out / where)
    figure = where.startswith(FIGURES)
    resumed = runner.invoke(app, ["campaign", str(cfg), "--out", str(out), "--resume", "--workers", "1"])
    assert _canary_intact(tmp_path), (where, resumed.output)
    if not figure:  # a path the campaign writes or reads: refused, named, before anything is written
        assert resumed.exit_code == 2 and path in resumed.output and "Traceback" not in resumed.output, resumed.output
    reported = runner.invoke(app, ["report", str(out)])
    assert _canary_intact(tmp_path), (where, reported.output)
    if figure or where.startswith("trials") or where == "campaign.json":  # what the report writes or reads
        assert reported.exit_code != 0 and path in reported.output, (where, reported.output)
    if figure:
        return  # a fresh campaign never writes the report's figures
    # a fresh campaign into a folder with the link planted
    fresh = tmp_path / "fresh"
    _plant(fresh / where, target)
    started = runner.invoke(app, ["campaign", str(cfg), "--out", str(fresh), "--workers", "1"])
    assert started.exit_code == 2 and "Traceback" not in started.output, (where, started.output)
    assert _canary_intact(tmp_path)
    assert not [p for p in fresh.rglob("metrics.json") if not p.is_symlink()]  # no trial ran


@pytest.mark.parametrize("kind", ["fifo", "dir"])
@pytest.mark.parametrize("name", [LOCK_NAME, "campaign.json.partial", "summary.json.partial"])
@pytest.mark.timeout(60)
def test_a_fifo_or_a_folder_where_a_campaign_file_goes_is_refused_at_once(tmp_path, kind, name):
    cfg, out = _tiny(tmp_path, trials=1), tmp_path / "out"
    out.mkdir()
    os.mkfifo(out / name) if kind == "fifo" else (out / name).mkdir()
    before = time.monotonic()
    r = runner.invoke(app, ["campaign", str(cfg), "--out", str(out), "--workers", "1"])
    assert r.exit_code == 2 and str(out / name) in r.output and "Traceback" not in r.output, r.output
    assert ("a FIFO" if kind == "fifo" else "a directory") in r.output
    assert time.monotonic() - before < 30  # never blocked on the FIFO
    assert not (out / "campaign.json").exists()


@pytest.mark.timeout(300)
def test_a_trial_folder_linked_to_another_trials_is_refused_and_nothing_is_written(finished, tmp_path):
    cfg, _ = finished
    out = _copy(finished, tmp_path)
    kept = {p: p.read_bytes() for p in trial_dir(out, RUN, 0).iterdir()}
    shutil.rmtree(trial_dir(out, RUN, 1))
    trial_dir(out, RUN, 1).symlink_to(trial_dir(out, RUN, 0))  # trial 1 would be written over trial 0
    r = runner.invoke(app, ["campaign", str(cfg), "--out", str(out), "--resume", "--workers", "1"])
    assert r.exit_code == 2 and f"{trial_dir(out, RUN, 1)} is a symbolic link" in r.output, r.output
    assert {p: p.read_bytes() for p in trial_dir(out, RUN, 0).iterdir()} == kept
    assert not (out / "summary.json.partial").exists()


@pytest.mark.timeout(300)
def test_a_record_in_another_trials_folder_is_named_and_that_trial_rerun(finished, tmp_path):
    cfg, clean_out = finished
    out = _copy(finished, tmp_path)
    for name in ("config.json", "info.json", "metrics.json", "trial.mcap"):  # trial 0's files in trial 1's place
        shutil.copyfile(trial_dir(out, RUN, 0) / name, trial_dir(out, RUN, 1) / name)
    r = runner.invoke(app, ["campaign", str(cfg), "--out", str(out), "--resume", "--workers", "1"])
    assert r.exit_code == 0, r.output
    assert "0001" in r.output and "1 to run" in r.output and "the record of 'plate' #0" in r.output, r.output
    assert (out / "summary.json").read_bytes() == (clean_out / "summary.json").read_bytes()
    for name in ("metrics.json", "config.json"):
        assert (trial_dir(out, RUN, 1) / name).read_bytes() == (trial_dir(clean_out, RUN, 1) / name).read_bytes()


@pytest.mark.timeout(300)
def test_a_resume_into_another_campaigns_folder_is_refused_before_anything_is_written(finished, tmp_path):
    out = _copy(finished, tmp_path)
    before = {p: p.read_bytes() for p in out.rglob("*") if p.is_file()}
    other = _tiny(tmp_path, trials=2, name="other.toml")
    other.write_text(other.read_text().replace("[setups.plate]", '[setups.plate]\ntool = "plastic"'))
    r = runner.invoke(app, ["campaign", str(other), "--out", str(out), "--resume", "--workers", "1"])
    assert r.exit_code == 2 and "differs" in r.output and "setups" in r.output, r.output
    assert {p: p.read_bytes() for p in out.rglob("*") if p.is_file()} == before


@pytest.mark.timeout(300)
def test_a_deleted_trial_mcap_is_rerun_on_resume_and_said(finished, tmp_path):
    cfg, clean_out = finished
    out = _copy(finished, tmp_path)
    (trial_dir(out, RUN, 1) / "trial.mcap").unlink()
    r = runner.invoke(app, ["replay", str(out)])
    assert r.exit_code == 1 and "0001" in r.output and "--resume" in r.output
    r = runner.invoke(app, ["campaign", str(cfg), "--out", str(out), "--resume", "--workers", "1"])
    assert r.exit_code == 0 and "trial.mcap" in r.output and "1 to run" in r.output, r.output
    assert (trial_dir(out, RUN, 1) / "trial.mcap").is_file()
    assert (out / "summary.json").read_bytes() == (clean_out / "summary.json").read_bytes()
    assert runner.invoke(app, ["replay", str(out)]).exit_code == 0


@pytest.mark.parametrize("key", ["separation_gap_m", "impacts"])
def test_a_flipped_byte_in_an_mcaps_metadata_is_named_by_replay(finished, tmp_path, key):
    source = trial_dir(finished[1], RUN, 0) / "trial.mcap"
    assert runner.invoke(app, ["replay", str(source)]).exit_code == 0
    data = bytearray(source.read_bytes())
    at = data.find(f'"{key}":'.encode())
    assert at >= 0
    while not chr(data[at]).isdigit():
        at += 1
    data[at] = ord("7") if data[at] != ord("7") else ord("3")  # one digit of the value, changed
    damaged = tmp_path / "trial.mcap"
    damaged.write_bytes(bytes(data))
    r = runner.invoke(app, ["replay", str(damaged)])
    assert r.exit_code != 0 and "seal" in r.output and "Traceback" not in r.output, r.output


@pytest.mark.timeout(300)
def test_report_and_replay_of_a_partial_campaign_list_its_gaps_and_draw_only_when_asked(finished, tmp_path):
    out = _copy(finished, tmp_path)
    for figure in FIGURES:
        (out / figure).unlink()
    shutil.rmtree(trial_dir(out, RUN, 1))
    for command in ("report", "replay"):
        r = runner.invoke(app, [command, str(out)])
        assert r.exit_code == 1 and f"{RUN}/0001" in r.output and "missing" in r.output, (command, r.output)
        assert command == "replay" or not (out / "speeds.png").exists()  # nothing drawn
        r = runner.invoke(app, [command, str(out), "--partial"])
        assert r.exit_code == 0 and f"{RUN}/0001" in r.output, (command, r.output)
    assert (out / "speeds.png").is_file()
    # a trial whose trial.mcap is gone is a gap too
    shutil.copytree(trial_dir(finished[1], RUN, 1), trial_dir(out, RUN, 1))
    (trial_dir(out, RUN, 0) / "trial.mcap").unlink()
    r = runner.invoke(app, ["report", str(out)])
    assert r.exit_code == 1 and f"{RUN}/0000" in r.output and "trial.mcap" in r.output, r.output


# A signal at the summary: the complete summary, or the partial one with the resume hint ----------------


def _signal_at(monkeypatch, module, name: str, times: int = 1):
    """Make `module.name` send this process SIGINT `times` times as it starts (a Ctrl-C at that moment)."""
    original = getattr(module, name)

    def interrupted(*args, **kwargs):
        for _ in range(times):
            os.kill(os.getpid(), signal.SIGINT)
        return original(*args, **kwargs)

    monkeypatch.setattr(module, name, interrupted)


@pytest.mark.timeout(300)
@pytest.mark.parametrize("twice", [False, True], ids=["ctrl-c", "double-ctrl-c"])
def test_a_ctrl_c_at_the_summary_leaves_a_partial_summary_and_the_hint(finished, tmp_path, monkeypatch, twice):
    from iiwa_wipe.experiments.campaign import summary

    cfg, _ = finished
    out = _copy(finished, tmp_path)
    (out / "summary.json").unlink()
    _signal_at(monkeypatch, summary, "write_summary")
    if twice:  # and again as the stopped campaign's summary is written
        _signal_at(monkeypatch, summary, "write_stopped_summary", times=2)
    r = runner.invoke(app, ["campaign", str(cfg), "--out", str(out), "--resume", "--workers", "1"])
    assert r.exit_code == 130 and "--resume" in r.output and "partial" in r.output, r.output
    written = json.loads((out / "summary.json").read_text())
    assert written[RUN]["partial"] is True and written[RUN]["n"] == 2 and written[RUN]["missing"] == 0
    assert not list(out.glob("*.partial"))
    monkeypatch.undo()
    r = runner.invoke(app, ["campaign", str(cfg), "--out", str(out), "--resume", "--workers", "1"])
    assert r.exit_code == 0 and (out / "summary.json").read_bytes() == (finished[1] / "summary.json").read_bytes()


@pytest.mark.timeout(300)
def test_ctrl_c_as_the_last_trial_ends_never_leaves_the_folder_without_a_summary(tmp_path):
    """The moment of the issue's 4-in-8 failure, in a real process: Ctrl-C (to the group, twice, 50 ms
    apart) as soon as the last trial's record is there."""
    cfg = _tiny(tmp_path, trials=2)
    complete = []
    for attempt in range(3):
        out = tmp_path / f"out{attempt}"
        proc = _start(_args(cfg, out))
        assert _wait_until(lambda o=out: _finished(o) == 2, 120)
        for _ in range(2):
            os.killpg(proc.pid, signal.SIGINT)
            time.sleep(0.05)
        output = proc.communicate(timeout=60)[0].decode()
        summary = json.loads((out / "summary.json").read_text())
        if summary[RUN].get("partial"):  # stopped before the complete summary: the partial one, the hint
            assert proc.returncode in (130, -signal.SIGINT), output  # 130 or the default handler's own death
            # the parent counts the trials whose records it received: the last one's may be on disk, kept
            # by the resume, and not yet counted
            assert summary[RUN]["n"] in (1, 2) and "--resume" in output, output
        else:  # the complete summary was written (the Ctrl-C came after it): whatever the exit code says
            assert summary[RUN]["n"] == 2 and "missing" not in summary[RUN], output
            complete.append((out / "summary.json").read_bytes())
        assert not list(out.glob("*.partial"))
    assert len(set(complete)) <= 1  # every complete one is the same summary


# Stopping is bounded by the plan's size -----------------------------------------------------------------

POINTS = 100_000


@pytest.mark.timeout(400)
def test_a_stop_at_ten_to_the_fifth_points_takes_under_two_seconds_of_the_campaigns_cpu(tmp_path):
    """SIGTERM once the first trials are finished, with 10^5 sweep points planned: the stopped summary
    (counts only) is written and the process gone within 2 s of its own CPU time (its wall time depends
    on the machine's load; bench/stop.py prints it)."""
    values = ", ".join(f"{0.1 + 0.8 * i / POINTS:.7f}" for i in range(POINTS))
    cfg = _tiny(tmp_path, trials=1, extra=f'[sweep]\n"contact.restitution" = [{values}]\n')
    out = tmp_path / "out"
    proc = _start(_args(cfg, out))
    assert _wait_until(lambda: _finished(out) >= 2, 300), proc.stdout.read1().decode()[-2000:]
    before = 0.0  # the CPU time so far as wait4 will count it: the campaign's, its workers' (reaped as it stops)
    campaign = psutil.Process(proc.pid)
    for p in [campaign, *campaign.children(recursive=True)]:
        t = p.cpu_times()
        before += t.user + t.system + t.children_user + t.children_system
    os.kill(proc.pid, signal.SIGTERM)
    _, status, usage = os.wait4(proc.pid, 0)
    after = usage.ru_utime + usage.ru_stime
    proc.returncode = os.waitstatus_to_exitcode(status)
    assert proc.returncode == 128 + signal.SIGTERM
    assert after - before < 2.0, after - before
    summary = json.loads((out / "summary.json").read_text())
    assert len(summary) == POINTS and all(entry["partial"] for entry in summary.values())
    assert sum(entry["n"] for entry in summary.values()) >= 2


# The env ------------------------------------------------------------------------------------------------


def _finite(obs: dict) -> bool:
    return all(np.all(np.isfinite(v)) for v in obs.values())


def test_a_huge_finite_action_is_clipped_and_a_non_finite_state_ends_the_episode():
    from iiwa_wipe.sim.env import WipeEnv

    env = WipeEnv()
    env.reset(seed=1000)
    obs, _, terminated, _, info = env.step([1e307, 0.0, 0.0])
    assert info["action_clipped"] and not terminated and _finite(obs)
    for _ in range(5):
        obs, _, terminated, _, info = env.step(np.array([1e307, -1e307, 1e307]))
        assert _finite(obs) and not terminated
    obs, _, _, _, info = env.step([0.0, 0.0, -0.01])
    assert not info["action_clipped"]
    env._view.data.qvel[0] = np.nan  # the state itself broken (a plug-in's or a solver's doing)
    obs, reward, terminated, truncated, info = env.step([0.0, 0.0, -0.01])
    assert terminated and not truncated and "non-finite" in info["terminated_reason"], info
    assert _finite(obs) and reward == 0.0
    with pytest.raises(RuntimeError, match="reset"):
        env.step([0.0, 0.0, -0.01])
