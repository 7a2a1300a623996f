"""Results that cannot be silently wrong (issue 19): each numbered case of the issue, rerun. Real processes
where the fault is a process's (signals, two writers, a full or size-limited file system, a hanging
plug-in), each with a timeout; the rest in-process."""

import json
import multiprocessing
import os
import random
import resource
import shutil
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from iiwa_wipe.experiments.campaign import load_campaign, plan, trial_dir, write_plan
from iiwa_wipe.experiments.cli import app
from iiwa_wipe.experiments.configs import ConfigError
from iiwa_wipe.experiments.records import check_record, seal
from iiwa_wipe.sim.io import slug

pytestmark = pytest.mark.slow  # real processes: signals, two writers, a full file system, hanging plug-ins

ROOT = Path(__file__).resolve().parents[1]
WIPE = [sys.executable, "-m", "iiwa_wipe.experiments.cli"]
runner = CliRunner()

# Short trials (about 0.3 s of wall time each on a 2-core machine): the approach from 5-6 cm, a 0.1 s
# press and a 0.2 s wipe.
TINY = """
name = "tiny"
trials = {trials}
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
"""

HOVER = """
import numpy as np

class Hover:
    def __call__(self, state):
        return -20.0 * state.v_mps
"""


def _file(tmp: Path, text: str, name: str) -> Path:
    path = tmp / name
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(textwrap.dedent(text))
    return path


def _tiny(tmp: Path, trials: int = 8, extra: str = "", name: str = "tiny.toml") -> Path:
    return _file(tmp, TINY.format(trials=trials) + extra, name)


def _args(cfg: Path, out: Path, *extra: str, workers: int = 1) -> list[str]:
    return [*WIPE, "campaign", str(cfg), "--out", str(out), "--workers", str(workers), "--no-mcap", *extra]


def _start(args: list[str], **kw) -> subprocess.Popen:
    # a session of its own: a signal to its group reaches it and its workers, as Ctrl-C in a terminal does
    return subprocess.Popen(
        args, cwd=kw.pop("cwd", ROOT), stdout=subprocess.PIPE, stderr=subprocess.STDOUT, start_new_session=True, **kw
    )


def _finished(out: Path) -> int:
    return len(list((out / "trials").glob("*/*/metrics.json"))) if (out / "trials").is_dir() else 0


def _wait_until(predicate, timeout_s: float) -> bool:
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        if predicate():
            return True
        time.sleep(0.02)
    return predicate()


def _records(out: Path) -> list[dict]:
    return [json.loads(p.read_text()) for p in sorted((out / "trials").glob("*/*/metrics.json"))]


@pytest.fixture(scope="module")
def clean(tmp_path_factory):
    """A clean run of the 8-trial tiny campaign: the summary every faulted run must end with."""
    tmp = tmp_path_factory.mktemp("clean")
    cfg = _tiny(tmp)
    out = tmp / "out"
    subprocess.run(_args(cfg, out, workers=2), cwd=ROOT, check=True, capture_output=True, timeout=240)
    return cfg, (out / "summary.json").read_bytes()


# 1. A signal is never a trial's result ---------------------------------------------------------------


@pytest.mark.timeout(240)
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_a_signal_stops_a_one_worker_campaign_and_is_never_recorded(clean, tmp_path, sig):
    cfg, clean_summary = clean
    out = tmp_path / "out"
    proc = _start(_args(cfg, out))
    assert _wait_until(lambda: _finished(out) >= 2, 120), "the campaign did not start"
    t0 = time.monotonic()
    os.killpg(proc.pid, sig) if sig == signal.SIGINT else os.kill(proc.pid, sig)
    assert proc.wait(timeout=30) == 128 + sig
    assert time.monotonic() - t0 < 2.0
    output = proc.stdout.read().decode()
    assert "--resume" in output and "Traceback" not in output
    summary = json.loads((out / "summary.json").read_text())
    assert summary["plate"]["partial"] is True and summary["plate"]["failed"] == 0
    assert all(r["status"] == "ok" for r in _records(out))  # nothing recorded the signal
    resumed = subprocess.run(_args(cfg, out, "--resume"), cwd=ROOT, capture_output=True, timeout=120)
    assert resumed.returncode == 0, resumed.stderr.decode()
    assert (out / "summary.json").read_bytes() == clean_summary


SWALLOW = """
import time
import numpy as np

class Swallow:
    '''Sleeps in every tick and swallows whatever is raised there, a stop request included.'''
    def __call__(self, state):
        try:
            time.sleep(0.004)
        except BaseException:
            pass
        return -20.0 * state.v_mps
"""


@pytest.mark.timeout(120)
def test_a_plugin_that_swallows_the_stop_request_does_not_keep_the_campaign_running(tmp_path):
    plugin = _file(tmp_path, SWALLOW, "swallow.py")
    cfg = _tiny(tmp_path, trials=6, extra=f'controller = "{plugin}:Swallow"\napproach_timeout_s = 0.5\n')
    out = tmp_path / "out"
    proc = _start(_args(cfg, out))
    assert _wait_until(lambda: _finished(out) >= 1 or proc.poll() is not None, 90), "the campaign did not start"
    assert proc.poll() is None, proc.stdout.read().decode()
    os.kill(proc.pid, signal.SIGTERM)
    assert proc.wait(timeout=30) == 143
    assert _finished(out) < 6  # it stopped after the trial in flight, which is not kept
    assert all(r["status"] == "ok" for r in _records(out))


RAISERS = """
import sys
import numpy as np

class Interrupts:
    def __call__(self, state):
        if state.t_s > 0.05:
            raise KeyboardInterrupt
        return -20.0 * state.v_mps

class Exits:
    def __call__(self, state):
        if state.t_s > 0.05:
            sys.exit(3)
        return -20.0 * state.v_mps
"""


@pytest.mark.timeout(120)
def test_a_plugins_own_interrupt_or_exit_fails_its_trial_and_the_campaign_goes_on(tmp_path):
    plugin = _file(tmp_path, RAISERS, "raisers.py")
    text = TINY.format(trials=2) + textwrap.dedent(f"""
        [setups.interrupts]
        controller = "{plugin}:Interrupts"
        [setups.exits]
        controller = "{plugin}:Exits"
    """)
    cfg = _file(tmp_path, text, "c.toml")
    out = tmp_path / "out"
    done = subprocess.run(_args(cfg, out), cwd=ROOT, capture_output=True, timeout=100)
    assert done.returncode == 0, done.stderr.decode()
    summary = json.loads((out / "summary.json").read_text())
    assert summary["plate"]["n"] == 2 and summary["plate"]["failed"] == 0
    assert [f["reason"] for f in summary["interrupts"]["failures"]] == ["KeyboardInterrupt"] * 2
    assert [f["reason"] for f in summary["exits"]["failures"]] == ["SystemExit: 3"] * 2


@pytest.mark.timeout(420)
def test_any_sequence_of_signals_and_resumes_ends_with_the_clean_summary(clean, tmp_path):
    cfg, clean_summary = clean
    out = tmp_path / "out"
    rng = random.Random(19)  # the sequence is drawn, seeded: the same test every run
    for _ in range(3):
        workers = rng.choice([1, 2])
        sig = rng.choice([signal.SIGINT, signal.SIGTERM, signal.SIGKILL])
        before = _finished(out)
        if before >= 7:
            break
        proc = _start(_args(cfg, out, "--resume", workers=workers))
        _wait_until(lambda b=before: _finished(out) > b, 120)
        if sig == signal.SIGINT:
            os.killpg(proc.pid, sig)
        else:
            os.kill(proc.pid, sig)
        code = proc.wait(timeout=60)
        assert code in (0, 128 + sig, -sig), (workers, sig, code)
        if sig == signal.SIGKILL:  # its workers die with it (PR_SET_PDEATHSIG): give them the moment
            time.sleep(0.5)
        else:  # a stop it could react to leaves no torn file
            assert not list(out.rglob("*.partial")), (workers, sig)
    resumed = subprocess.run(_args(cfg, out, "--resume", workers=2), cwd=ROOT, capture_output=True, timeout=120)
    assert resumed.returncode == 0, resumed.stdout.decode()[-2000:] + resumed.stderr.decode()[-2000:]
    assert (out / "summary.json").read_bytes() == clean_summary
    assert all(r["status"] == "ok" for r in _records(out))


# 2. An I/O error is infrastructure, never a trial's result -----------------------------------------


def _limit_file_size(limit: int):
    def apply() -> None:
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # a write past the limit fails with EFBIG instead
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))

    return apply


@pytest.mark.timeout(240)
def test_a_file_too_large_marks_its_trials_infrastructure_and_resume_runs_them(clean, tmp_path):
    cfg, clean_summary = clean
    out = tmp_path / "out"
    args = [a for a in _args(cfg, out, "--trials", "2") if a != "--no-mcap"]  # trial.mcap: about 0.7 MB
    done = subprocess.run(args, cwd=ROOT, capture_output=True, timeout=120, preexec_fn=_limit_file_size(300_000))
    assert done.returncode == 1, done.stderr.decode()
    assert "have no result" in done.stderr.decode() and "--resume" in done.stderr.decode()
    records = _records(out)
    assert len(records) == 2 and all(r["infrastructure"] and "trial.mcap" in r["reason"] for r in records)
    assert "File too large" in records[0]["reason"]
    summary = json.loads((out / "summary.json").read_text())
    assert summary["plate"]["partial"] and summary["plate"]["missing"] == 2 and summary["plate"]["failed"] == 0
    assert not list(out.rglob("*.partial"))
    again = subprocess.run(args + ["--resume"], cwd=ROOT, capture_output=True, timeout=120)
    assert again.returncode == 0, again.stderr.decode()
    assert all(r["status"] == "ok" for r in _records(out)) and (trial_dir(out, "plate", 1) / "trial.mcap").is_file()


def _namespace() -> list[str] | None:
    """A command prefix that runs a shell in a mount namespace of its own (to mount a small tmpfs), or
    None where this machine allows none."""
    if shutil.which("unshare") is None:
        return None
    for prefix in (["unshare", "--user", "--map-root-user", "--mount"], ["unshare", "--mount"]):
        probe = subprocess.run([*prefix, "true"], capture_output=True, timeout=30)
        if probe.returncode == 0:
            return prefix
    return None


@pytest.mark.timeout(300)
def test_a_full_disk_stops_the_campaign_at_once_and_resume_finishes_it(clean, tmp_path):
    prefix = _namespace()
    if prefix is None:
        pytest.skip("no mount namespace here (unshare is missing or not permitted), so no small file system")
    cfg, clean_summary = clean
    disk, host = tmp_path / "disk", tmp_path / "host"
    disk.mkdir()
    host.mkdir()
    campaign = " ".join(WIPE) + f" campaign {cfg} --out {disk}/out --workers 1"
    script = f"""
        set -u
        mount -t tmpfs -o size=48m tmpfs {disk} || exit 99
        {campaign} > {host}/first.log 2>&1 &
        pid=$!
        while [ "$(find {disk}/out -name metrics.json 2>/dev/null | wc -l)" -lt 2 ]; do sleep 0.02; done
        dd if=/dev/zero of={disk}/fill bs=64k 2>/dev/null
        wait $pid; echo $? > {host}/first.rc
        find {disk}/out -name '*.partial' > {host}/partials
        find {disk}/out -name metrics.json | wc -l > {host}/kept
        rm {disk}/fill
        {campaign} --resume > {host}/second.log 2>&1; echo $? > {host}/second.rc
        cp {disk}/out/summary.json {host}/summary.json
    """
    done = subprocess.run([*prefix, "bash", "-c", script], cwd=ROOT, capture_output=True, timeout=280)
    if done.returncode == 99:
        pytest.skip(f"tmpfs cannot be mounted here: {done.stderr.decode()[-300:]}")
    first = (host / "first.log").read_text()
    assert (host / "first.rc").read_text().strip() == "1", first[-3000:]
    assert f"no space left in {disk}/out" in first and "MB" in first and "Traceback" not in first
    assert int((host / "kept").read_text()) < 8
    assert (host / "partials").read_text() == ""  # the failed writes left nothing behind
    assert (host / "second.rc").read_text().strip() == "0", (host / "second.log").read_text()[-3000:]
    assert (host / "summary.json").read_bytes() == clean_summary


def test_the_free_space_check_estimates_from_the_simulated_duration(tmp_path, monkeypatch, stub_trials):
    from iiwa_wipe.sim.record.sizes import trial_output_bytes

    short, long = trial_output_bytes(3.4, 200, 0.00025, ("mcap",)), trial_output_bytes(300, 200, 0.00025, ("mcap",))
    assert 2.17e6 < short < 4.5e6 and 0.97e6 * 300 < long < 1.2e6 * 300  # bounds the measured files
    assert trial_output_bytes(300, 200, 0.00025, ()) < 0.2e6  # no MCAP: the JSON files alone
    # a disk with 1 GB free, and 100 trials of up to 123 s each (about 14 GB of MCAP): refused at once
    monkeypatch.setattr(shutil, "disk_usage", lambda path: shutil._ntuple_diskusage(2e9, 1e9, 1e9))
    cfg = _tiny(tmp_path)
    cfg.write_text(cfg.read_text().replace("duration_s = 0.2", "duration_s = 120.0"))
    r = runner.invoke(app, ["campaign", str(cfg), "--out", str(tmp_path / "o"), "--trials", "100"])
    assert r.exit_code == 2 and "1000 MB free, the planned output needs about 1" in r.output, r.output
    assert not list((tmp_path / "o").rglob("metrics.json"))
    # without MCAP they fit (the stub trials take microseconds)
    r = runner.invoke(app, ["campaign", str(cfg), "--out", str(tmp_path / "p"), "--trials", "100", "--no-mcap"])
    assert r.exit_code == 0 and len(list((tmp_path / "p").rglob("metrics.json"))) == 100, r.output


# 3. One writer per folder ------------------------------------------------------------------------------


def _open_files(conn) -> None:
    conn.send(sorted(os.path.realpath(f"/proc/self/fd/{fd}") for fd in os.listdir("/proc/self/fd")))


@pytest.mark.timeout(60)
def test_a_forked_worker_does_not_hold_the_folders_lock(tmp_path):
    """A worker forked while the campaign holds its lock closes its copy of the descriptor at once, so a
    campaign killed with SIGKILL frees its folder as it dies, not when its workers notice."""
    from iiwa_wipe.experiments.campaign.lock import LOCK_NAME, campaign_lock

    fork = multiprocessing.get_context("fork")
    out = tmp_path / "out"
    with campaign_lock(out):
        ours, theirs = fork.Pipe(duplex=False)
        child = fork.Process(target=_open_files, args=(theirs,))
        child.start()
        held = ours.recv()
        child.join(timeout=30)
        mine = [os.path.realpath(f"/proc/self/fd/{fd}") for fd in os.listdir("/proc/self/fd")]
    lock = str((out / LOCK_NAME).resolve())
    assert lock in mine and lock not in held


@pytest.mark.timeout(180)
def test_a_second_campaign_into_the_same_folder_is_refused_naming_the_holder(tmp_path):
    cfg = _tiny(tmp_path, trials=60)
    out = tmp_path / "out"
    first = _start(_args(cfg, out))
    assert _wait_until(lambda: _finished(out) >= 1, 120)
    rivals = [_start(_args(cfg, out, "--resume")), _start(_args(cfg, out, "--robot", "ur5"))]  # both at once
    for rival in rivals:
        assert rival.wait(timeout=60) == 2
        assert f"in use by another campaign: PID {first.pid}" in rival.stdout.read().decode()
    assert first.poll() is None  # it was never disturbed
    os.kill(first.pid, signal.SIGTERM)
    assert first.wait(timeout=30) == 143
    # the holder died without a word (SIGKILL): its lock file still names it; the next one takes over
    (out / ".campaign.lock").write_text(json.dumps({"pid": 1 << 22, "host": "h", "started": "t", "command": "x"}))
    resumed = runner.invoke(app, ["campaign", str(cfg), "--out", str(out), "--workers", "1", "--no-mcap", "--resume"])
    assert resumed.exit_code == 0 and f"took over {out / '.campaign.lock'}" in resumed.output
    assert (out / ".campaign.lock").read_text() == ""  # released on a clean exit


# 4. Data never runs code -------------------------------------------------------------------------------

MARKER = """
from pathlib import Path
import numpy as np

Path(__file__).with_suffix(".ran").write_text("imported")

class Hover:
    def __call__(self, state):
        return -20.0 * state.v_mps
"""


@pytest.mark.timeout(240)
def test_replay_and_report_never_import_a_plugin(tmp_path, capsys):
    plugin = _file(tmp_path, MARKER, "marker.py")
    cfg = _tiny(tmp_path, trials=1)
    cfg.write_text(cfg.read_text().replace('scene = "plane"', f'scene = "plane"\ncontroller = "{plugin}:Hover"'))
    out = tmp_path / "out"
    r = runner.invoke(app, ["campaign", str(cfg), "--out", str(out), "--workers", "1"])
    assert r.exit_code == 0, r.output
    marker = plugin.with_suffix(".ran")
    assert marker.is_file()  # running the campaign ran it, as it says
    marker.unlink()
    mcap = trial_dir(out, "plate", 0) / "trial.mcap"
    for args in (["replay", str(out)], ["replay", str(mcap)], ["report", str(out)]):
        done = subprocess.run([*WIPE, *args], cwd=ROOT, capture_output=True, timeout=120)
        assert done.returncode == 0, (args, done.stderr.decode()[-2000:])
        assert not marker.exists(), f"wipe {' '.join(args)} imported the plug-in"
    from iiwa_wipe.sim.config import TrialConfig

    capsys.readouterr()
    TrialConfig(controller="this:X")  # a name only: `import this` would print the Zen of Python
    assert capsys.readouterr().out == "" and "this" not in sys.modules


# 5. Names are data, not paths --------------------------------------------------------------------------


def test_slugs_are_safe_bounded_and_distinct():
    assert slug("plate@contact.restitution=0.3,modulation.sigma_m=0.005") == (
        "plate@contact.restitution=0.3,modulation.sigma_m=0.005"
    )  # a safe name is itself: older campaign folders keep their names
    names = ['p@controller="../x.py:A"', 'p@controller="..;x.py:A"', "p@x=" + "9" * 400, ".hidden", "", "a/b"]
    slugs = [slug(n) for n in names]
    assert len(set(slugs)) == len(slugs)
    for s in slugs:
        assert s and len(s) <= 120 and not s.startswith(".") and "/" not in s
        assert set(s) <= set("abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789-_.=@,")


def test_sweep_values_never_place_files_outside_out_or_nest_folders(tmp_path, monkeypatch):
    work = tmp_path / "work"
    work.mkdir()
    _file(tmp_path, HOVER, "plug/hover.py")
    monkeypatch.chdir(work)
    cfg = _tiny(tmp_path, trials=1, name="work/tiny.toml")  # plug-in paths are relative to this file
    names = ["../plug/hover.py:Hover", "x/../../plug/hover.py:Hover", "../../" + tmp_path.name + "/plug/hover.py:Hover"]
    cfg.write_text(cfg.read_text() + "[sweep]\ncontroller = " + json.dumps(names) + "\n")
    out = tmp_path / "out"
    before = set(tmp_path.rglob("*"))
    r = runner.invoke(app, ["campaign", str(cfg), "--out", str(out), "--workers", "1"])
    assert r.exit_code == 0, r.output
    created = {p for p in set(tmp_path.rglob("*")) - before if out not in p.parents and p != out}
    assert created <= {tmp_path / "plug" / "__pycache__"} | set((tmp_path / "plug" / "__pycache__").glob("*"))
    folders = [p.relative_to(out / "trials") for p in (out / "trials").glob("*/*")]
    # the three spellings name one file, relative to the campaign file (issue 21): one point, run once
    assert len(folders) == 1 and all(len(f.parts) == 2 and f.parts[1] == "0000" for f in folders)
    summary = json.loads((out / "summary.json").read_text())
    plugin = (tmp_path / "plug" / "hover.py").resolve()
    assert [v["point"]["controller"] for v in summary.values()] == [f"{plugin}:Hover"]  # the full point stays
    replayed = runner.invoke(app, ["replay", str(out)])
    assert replayed.exit_code == 0 and "matches" in replayed.output


# 6. Sweeps that mean what they say ---------------------------------------------------------------------


def test_a_sweep_over_the_seed_is_refused(tmp_path):
    cfg = _tiny(tmp_path, extra="[sweep]\nseed = [5, 500]\n")
    with pytest.raises(ConfigError, match="the seed is the plan's"):
        load_campaign(cfg)


def test_a_huge_product_is_refused_before_it_is_expanded(tmp_path):
    values = json.dumps(list(range(1000)))
    table = "".join(f'"start.lateral_m" = {values}\n'.replace("start.lateral_m", p) for p in ("a", "b", "c"))
    cfg = _tiny(tmp_path, extra="[sweep]\n" + table)
    t0 = time.monotonic()
    with pytest.raises(ConfigError, match=r"plans 1e\+09 runs"):
        load_campaign(cfg)
    assert time.monotonic() - t0 < 5.0
    # the caps themselves: 100 000 runs, 500 000 trials (spec.py: a budget of 60 s of planning)
    at_cap = _tiny(tmp_path, trials=6, extra=f'[sweep]\n"contact.restitution" = {json.dumps([0.5] * 100_000)}\n')
    with pytest.raises(ConfigError, match=r"plans 6e\+05 trials.*more than the 500,000"):
        load_campaign(at_cap)
    over = _tiny(tmp_path, trials=1, extra=f'[sweep]\n"contact.restitution" = {json.dumps([0.5] * 100_001)}\n')
    with pytest.raises(ConfigError, match=r"plans 1e\+05 runs.*more than the 100,000"):
        load_campaign(over)


def test_the_same_point_in_two_tables_runs_once_whatever_the_order_of_its_keys(tmp_path):
    extra = textwrap.dedent("""
        [[sweeps]]
        "contact.restitution" = [0.3]
        "modulation.sigma_m" = [0.005, 0.01]
        [[sweeps]]
        "modulation.sigma_m" = [0.01]
        "contact.restitution" = [0.3]
    """)
    cfg = load_campaign(_tiny(tmp_path, extra=extra))
    assert list(cfg.runs()) == [
        "plate@contact.restitution=0.3,modulation.sigma_m=0.005",
        "plate@contact.restitution=0.3,modulation.sigma_m=0.01",
    ]


# 7. A trial timeout ------------------------------------------------------------------------------------

STUCK = """
import os
import sys
import time
import numpy as np

class CLoop:
    '''Stuck in one C call that holds the GIL: no signal handler and no other thread runs meanwhile.'''
    def __call__(self, state):
        return sum(range(10**12))

class SwallowAll:
    '''Spins for ever, swallowing whatever is raised in it (a stop request, a timeout, SystemExit).'''
    def __call__(self, state):
        while True:
            try:
                while True:
                    pass
            except BaseException:
                pass

class Sleeps:
    '''Asleep for ever: it spends no CPU time, so it never reaches a CPU limit.'''
    def __call__(self, state):
        time.sleep(1e9)

class ExitsQuietly:
    '''Ends its process with exit code 0 mid-trial, as a library calling os._exit might.'''
    def __call__(self, state):
        os._exit(0)

class MovesAway:
    '''Changes the working folder of the process that runs it, then behaves.'''
    def __call__(self, state):
        os.chdir(os.environ["MOVE_TO"])
        return -20.0 * state.v_mps
"""


def _stuck(tmp_path: Path, kind: str, trials: int = 2) -> Path:
    plugin = _file(tmp_path, STUCK, "stuck.py")
    return _file(tmp_path, TINY.format(trials=trials) + f'[setups.stuck]\ncontroller = "{plugin}:{kind}"\n', "c.toml")


@pytest.mark.timeout(200)
@pytest.mark.parametrize("workers, kind", [(1, "CLoop"), (2, "SwallowAll")])
def test_a_plugin_stuck_in_c_code_or_swallowing_everything_times_out_on_its_cpu_time(tmp_path, workers, kind):
    out = tmp_path / "out"
    t0 = time.monotonic()
    done = subprocess.run(_args(_stuck(tmp_path, kind), out, "--trial-timeout", "2", workers=workers), cwd=ROOT,
                          capture_output=True, timeout=180)  # fmt: skip
    assert done.returncode == 0, done.stderr.decode()[-3000:]
    assert time.monotonic() - t0 < 90
    summary = json.loads((out / "summary.json").read_text())
    reasons = [f["reason"] for f in summary["stuck"]["failures"]]
    assert len(reasons) == 2 and all(r.startswith("timeout after 2 s of CPU time") for r in reasons), reasons
    assert summary["plate"]["failed"] == 0 and summary["plate"]["n"] == 2


@pytest.mark.timeout(120)
def test_a_plugin_that_swallows_everything_cannot_keep_the_campaign_from_stopping(tmp_path):
    out = tmp_path / "out"
    proc = _start(_args(_stuck(tmp_path, "SwallowAll"), out))
    assert _wait_until(lambda: _finished(out) >= 2, 90), "the plate trials did not finish"
    time.sleep(0.5)  # the stuck set-up's trial is spinning
    t0 = time.monotonic()
    os.kill(proc.pid, signal.SIGTERM)
    assert proc.wait(timeout=30) == 143 and time.monotonic() - t0 < 2.0
    assert not list(out.rglob("*.partial")) and all(r["status"] == "ok" for r in _records(out))
    assert psutil_children_gone(proc.pid)


def psutil_children_gone(pid: int) -> bool:
    """No process of the campaign's session is left (its workers died with it)."""
    import psutil

    return _wait_until(lambda: not [p for p in psutil.process_iter(["pid"]) if _session(p) == pid], 5.0)


def _session(p) -> int | None:
    try:
        return os.getsid(p.pid)
    except OSError:
        return None


@pytest.mark.timeout(120)
def test_a_worker_that_sleeps_for_ever_is_an_infrastructure_failure_not_a_timeout(tmp_path):
    # it spends no CPU time, so the limit never passes; awake but silent for 10 times the limit of wall
    # time, it is ended, and the trial is the machine's to rerun, never a result
    out = tmp_path / "out"
    done = subprocess.run(_args(_stuck(tmp_path, "Sleeps", trials=1), out, "--trial-timeout", "1", workers=2),
                          cwd=ROOT, capture_output=True, timeout=100)  # fmt: skip
    assert done.returncode == 1 and "--resume" in done.stderr.decode(), done.stderr.decode()[-3000:]
    (record,) = [r for r in _records(out) if r["setup"] == "stuck"]
    assert record["infrastructure"] is True and record["reason"].startswith("the worker did not respond"), record
    assert "timeout" not in record and "did not respond" in done.stderr.decode()


@pytest.mark.timeout(120)
def test_a_plugin_that_exits_with_code_0_is_an_infrastructure_failure(tmp_path):
    out = tmp_path / "out"
    done = subprocess.run(_args(_stuck(tmp_path, "ExitsQuietly", trials=1), out), cwd=ROOT, capture_output=True,
                          timeout=100)  # fmt: skip
    assert done.returncode == 1, done.stderr.decode()[-3000:]
    summary = json.loads((out / "summary.json").read_text())
    assert summary["plate"]["n"] == 1 and summary["plate"]["failed"] == 0 and summary["stuck"]["missing"] == 1
    (record,) = [r for r in _records(out) if r["setup"] == "stuck"]
    assert record["infrastructure"] is True and "exit code 0" in record["reason"] and "3 tries" in record["reason"]


@pytest.mark.timeout(120)
def test_a_plugin_that_changes_its_working_folder_moves_no_output(tmp_path):
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    cfg = _stuck(tmp_path, "MovesAway")
    done = subprocess.run(_args(cfg, Path("out")), cwd=tmp_path, capture_output=True, timeout=100,
                          env={**os.environ, "MOVE_TO": str(elsewhere)})  # fmt: skip
    assert done.returncode == 0, done.stderr.decode()[-3000:]
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summary["stuck"]["n"] == 2 and summary["stuck"]["failed"] == 0
    assert not list(elsewhere.iterdir())


PLUGIN_PIDS = """
import os
with open(os.environ["PIDS"], "a") as fh:
    fh.write(f"{os.getpid()}\\n")

class Hover:
    def __call__(self, state):
        return -20.0 * state.v_mps
"""


@pytest.mark.timeout(120)
def test_the_campaigns_own_process_never_imports_a_plugin(tmp_path):
    plugin = _file(tmp_path, PLUGIN_PIDS, "pids.py")
    cfg = _file(tmp_path, TINY.format(trials=2) + f'[setups.p]\ncontroller = "{plugin}:Hover"\n', "c.toml")
    pids = tmp_path / "pids.txt"
    proc = _start(_args(cfg, tmp_path / "out"), env={**os.environ, "PIDS": str(pids)})
    assert proc.wait(timeout=100) == 0, proc.stdout.read().decode()[-3000:]
    imported = {int(line) for line in pids.read_text().split()}
    assert imported and proc.pid not in imported  # the check before the trials, and each worker, but not it


@pytest.mark.parametrize("value", ["inf", "1e300", "nan", "0", "-1"])
def test_a_trial_timeout_out_of_the_files_bound_is_refused_on_the_command_line(tmp_path, value):
    r = runner.invoke(app, ["campaign", str(_tiny(tmp_path)), "--out", str(tmp_path / "o"), "--trial-timeout", value])
    assert r.exit_code == 2 and "the trial timeout must be" in r.output, r.output
    assert not (tmp_path / "o").exists()
    text = _tiny(tmp_path).read_text().replace('name = "tiny"', f'name = "tiny"\ntrial_timeout_s = {value}')
    r = runner.invoke(app, ["campaign", str(_file(tmp_path, text, "t.toml")), "--out", str(tmp_path / "o")])
    assert r.exit_code == 2 and "trial_timeout_s" in r.output, r.output


def _worker_pids(pid: int) -> list[int]:
    import psutil

    try:
        return [c.pid for c in psutil.Process(pid).children()]
    except psutil.NoSuchProcess:
        return []


@pytest.mark.timeout(300)
@pytest.mark.parametrize("whom", ["campaign", "worker"])
def test_a_pause_longer_than_the_trial_timeout_changes_nothing(clean, tmp_path, whom):
    # SIGSTOP to the whole campaign (Ctrl-Z, a suspended laptop), or to one worker, for twice the trial
    # timeout, then SIGCONT: its CPU time did not move, so no trial times out; the summary is the clean one
    cfg, clean_summary = clean
    out = tmp_path / "out"
    proc = _start(_args(cfg, out, "--trial-timeout", "2", workers=2))
    assert _wait_until(lambda: _finished(out) >= 1 and len(_worker_pids(proc.pid)) == 2, 120), "no workers"
    if whom == "campaign":
        os.killpg(proc.pid, signal.SIGSTOP)
        time.sleep(4.0)
        os.killpg(proc.pid, signal.SIGCONT)
    else:
        target = _worker_pids(proc.pid)[0]
        os.kill(target, signal.SIGSTOP)
        time.sleep(4.0)
        os.kill(target, signal.SIGCONT)
    assert proc.wait(timeout=120) == 0
    output = proc.stdout.read().decode()
    assert (out / "summary.json").read_bytes() == clean_summary, output[-3000:]
    assert all(r["status"] == "ok" for r in _records(out))
    if whom == "worker":
        assert "is stopped: waiting for it" in output, output[-3000:]


def test_a_timeout_under_a_shorter_limit_runs_again_on_resume(tmp_path):
    cfg = load_campaign(_tiny(tmp_path, trials=1))
    out = tmp_path / "out"
    the_plan = plan(cfg, out, trial_timeout_s=1.0)
    (job,) = the_plan.jobs()
    write_plan(cfg, out, 1, the_plan.plugins)
    d = Path(job.out_dir)
    d.mkdir(parents=True)
    (d / "config.json").write_text(json.dumps(job.config()))
    record = {"setup": "plate", "trial": 0, "seed": 0, "status": "failed", "reason": "timeout after 1 s",
              "timeout_s": 1.0}  # fmt: skip
    (d / "metrics.json").write_text(json.dumps(seal(record)))
    kept = plan(cfg, out, resume=True, trial_timeout_s=1.0)
    assert kept.kept == 1 and kept.to_run == 0 and check_record(d).record == seal(record)  # the same limit: kept
    notes = []
    longer = plan(cfg, out, resume=True, trial_timeout_s=5.0, notes=notes)
    assert longer.to_run == 1 and not longer.kept and "timed out at 1 s" in notes[0]


# 8. Resume verifies ------------------------------------------------------------------------------------


@pytest.mark.timeout(300)
def test_resume_verifies_the_plugin_and_every_record(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    plugin = _file(tmp_path, HOVER, "hover.py")
    cfg = _tiny(tmp_path, trials=4)
    cfg.write_text(cfg.read_text().replace('scene = "plane"', 'scene = "plane"\ncontroller = "hover.py:Hover"'))
    out = tmp_path / "out"

    def campaign(*extra):
        return runner.invoke(app, ["campaign", str(cfg), "--out", str(out), "--workers", "1", *extra])

    assert campaign().exit_code == 0
    clean = (out / "summary.json").read_bytes()
    plugin.write_text(HOVER.replace("-20.0", "-25.0"))
    r = campaign("--resume")
    assert r.exit_code == 2 and f"'{plugin}:Hover' has changed since" in r.output
    plugin.write_text(HOVER)
    paths = [trial_dir(out, "plate", i) / "metrics.json" for i in range(4)]
    paths[0].write_text("[]")
    paths[1].write_text('{"status": "ok"}')
    edited = json.loads(paths[2].read_text())
    edited["stable"] = not edited["stable"]
    paths[2].write_text(json.dumps(edited))
    r = campaign("--resume")
    assert r.exit_code == 0, r.output
    for problem in ("holds a JSON list", "lacks setup, trial", "does not match its sha256"):
        assert problem in r.output
    assert (out / "summary.json").read_bytes() == clean
    assert all(check_record(p.parent).final for p in paths)
    # a damaged record whose trial.mcap is gone too: the folder was changed by hand; refused, named
    paths[3].write_text(paths[3].read_text().replace('"status": "ok"', '"status": "ok", "x": 1'))
    (paths[3].parent / "trial.mcap").unlink()
    r = campaign("--resume")
    assert r.exit_code == 2 and "trial.mcap is gone too" in r.output and "0003" in r.output
    shutil.rmtree(paths[3].parent)
    (paths[1].parent / "config.json").unlink()
    r = campaign("--resume")
    assert r.exit_code == 2 and f"{paths[1].parent / 'config.json'} is missing" in r.output


# 9. The smaller items ----------------------------------------------------------------------------------


def test_an_import_error_in_a_plugin_is_one_line(tmp_path):
    bad = _file(tmp_path, "import nosuchmodule_xyz\n", "bad.py")
    syntax = _file(tmp_path, "def broken(:\n", "syntax.py")
    for path, what in ((bad, "ModuleNotFoundError: No module named 'nosuchmodule_xyz'"), (syntax, "SyntaxError")):
        r = runner.invoke(app, ["run", "--controller", f"{path}:X"])
        assert r.exit_code == 2 and what in r.output and "Traceback" not in r.output, r.output
        assert len(r.output.strip().splitlines()) == 1


PRINTS = """
import numpy as np

class Chatty:
    def __call__(self, state):
        if state.t_s == 0.0:
            print("hello from the plug-in")
        return -20.0 * state.v_mps
"""


def test_a_plugins_print_goes_to_its_trials_log_not_the_summary(tmp_path):
    plugin = _file(tmp_path, PRINTS, "chatty.py")
    cfg = _tiny(tmp_path, trials=1)
    cfg.write_text(cfg.read_text().replace('scene = "plane"', f'scene = "plane"\ncontroller = "{plugin}:Chatty"'))
    out = tmp_path / "out"
    r = runner.invoke(app, ["campaign", str(cfg), "--out", str(out), "--workers", "1", "--no-mcap"])
    assert r.exit_code == 0 and "hello from the plug-in" not in r.output
    assert (trial_dir(out, "plate", 0) / "trial.log").read_text() == "hello from the plug-in\n"
    r = runner.invoke(app, ["run", "--controller", f"{plugin}:Chatty", "--out", str(tmp_path / "run"), "--no-mcap"])
    assert r.exit_code == 0 and (tmp_path / "run" / "trial.log").read_text() == "hello from the plug-in\n"


def test_the_env_refuses_non_finite_or_misshapen_actions():
    from iiwa_wipe.sim.env import WipeEnv

    env = WipeEnv()
    env.reset(seed=1000)
    for bad in ([np.nan, 0.0, 0.0], [np.inf, 0.0, 0.0], [0.0, 0.0], "fast"):
        with pytest.raises(ValueError, match="action must"):
            env.step(bad)
    env.step([0.0, 0.0, -0.01])  # a good one still steps


def test_an_mcap_without_physics_samples_is_named(tmp_path):
    from mcap.writer import Writer

    from iiwa_wipe.sim.config import TrialConfig

    path = tmp_path / "bare.mcap"
    with open(path, "wb") as fh:
        writer = Writer(fh)
        writer.start()
        writer.add_metadata("trial", {"config": TrialConfig().model_dump_json(), "seed": "0"})
        writer.finish()
    r = runner.invoke(app, ["replay", str(path)])
    assert r.exit_code == 2 and "no /physics/samples" in r.output and "Traceback" not in r.output


@pytest.fixture(scope="module")
def small_campaign(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("small")
    out = tmp / "out"
    r = runner.invoke(app, ["campaign", str(_tiny(tmp, trials=2)), "--out", str(out), "--workers", "1"])
    assert r.exit_code == 0, r.output
    return out


def test_replay_of_a_folder_names_every_missing_or_differing_trial(small_campaign, tmp_path):
    out = tmp_path / "copy"
    shutil.copytree(small_campaign, out)
    assert runner.invoke(app, ["replay", str(out)]).exit_code == 0
    shutil.rmtree(trial_dir(out, "plate", 1))
    r = runner.invoke(app, ["replay", str(out)])
    assert r.exit_code == 1 and "plate/0001: missing" in r.output and "DIFFERS FROM" in r.output
    record = trial_dir(out, "plate", 0) / "metrics.json"
    changed = json.loads(record.read_text())
    changed["impacts"] += 1
    record.write_text(json.dumps(seal(changed)))  # sealed again: only the replay can tell
    r = runner.invoke(app, ["replay", str(out)])
    assert r.exit_code == 1 and "differ from metrics.json in impacts" in r.output


def test_report_warns_of_a_truncated_mcap(small_campaign, tmp_path):
    out = tmp_path / "copy"
    shutil.copytree(small_campaign, out)
    mcap = trial_dir(out, "plate", 1) / "trial.mcap"
    mcap.write_bytes(mcap.read_bytes()[: mcap.stat().st_size // 2])
    r = runner.invoke(app, ["report", str(out)])
    assert r.exit_code == 0 and "warning:" in r.output and "truncated" in r.output and "0001/trial.mcap" in r.output


def test_scene_export_to_a_file_and_droptest_to_a_bad_path_fail_before_work(tmp_path):
    folder = tmp_path / "dir"
    folder.mkdir()
    r = runner.invoke(app, ["scene", "export", "--out", str(folder / "scene.xml")])  # the old grammar: a file
    assert r.exit_code == 2 and "names a file" in r.output
    assert not list(tmp_path.rglob("*.partial")) and not list(folder.iterdir())
    a_file = tmp_path / "file"
    a_file.write_text("x")
    t0 = time.monotonic()
    r = runner.invoke(app, ["droptest", "--out", str(a_file / "below")])
    assert r.exit_code == 2 and str(a_file) in r.output and time.monotonic() - t0 < 5.0


def _burn(cpu_s: float) -> None:
    end = time.process_time() + cpu_s
    while time.process_time() < end:
        pass


def test_a_workers_set_up_freezes_what_it_loaded():
    """The real runner's prepare() leaves the worker's modules to the collector's permanent generation
    (a full pass then skips them); in a process of its own, as a worker's."""
    script = (
        "import gc\n"
        "from iiwa_wipe.experiments.campaign import worker\n"
        "before = gc.get_freeze_count()\n"
        "worker.RealTrial().prepare()\n"
        "print(before, gc.get_freeze_count())\n"
    )
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120, check=True)
    before, after = map(int, out.stdout.split())
    assert before == 0 and after > 50_000


@pytest.mark.timeout(120)
def test_a_forking_pool_prepares_once_in_its_own_process_before_its_first_fork(tmp_path, monkeypatch):
    # the runner's prepare() runs in the pool's process once, with the first job, before the first fork
    # (its workers inherit what it loaded); a spawning pool leaves it to its workers
    from stubs import stub_trial

    from iiwa_wipe.experiments.campaign import pool, worker

    marks = tmp_path / "prepared"
    marks.mkdir()

    class Counting:
        def prepare(self, job=None):
            (marks / f"{os.getpid()}-{job.seed}").touch()

        def __call__(self, cfg):
            return stub_trial(cfg)

    cfg = load_campaign(_tiny(tmp_path, trials=3))
    jobs = list(plan(cfg, tmp_path / "out", sinks=()).jobs())
    monkeypatch.setattr(worker, "trial_runner", Counting())
    records = list(pool.WatchedPool(2, context=multiprocessing.get_context("fork")).run(jobs))
    assert [r["status"] for r in records] == ["ok"] * 3
    here = sorted(p.name for p in marks.iterdir() if p.name.startswith(f"{os.getpid()}-"))
    workers = [p.name for p in marks.iterdir() if not p.name.startswith(f"{os.getpid()}-")]
    assert here == [f"{os.getpid()}-{jobs[0].seed}"] and len(workers) == 2  # and each worker's own, once
    for p in marks.iterdir():
        p.unlink()
    pool.WatchedPool(1, context=multiprocessing.get_context("spawn"))._prepare_here(jobs[0])
    assert not any(marks.iterdir())


def test_a_workers_set_up_is_not_on_its_first_trials_clock(tmp_path, monkeypatch):
    # the runner's prepare() (MuJoCo's import, for the real one) runs before the trial's limit of CPU
    # time starts: a set-up that burns more than the limit does not time the trial out, a trial that
    # burns more than it does
    from stubs import stub_trial

    from iiwa_wipe.experiments.campaign import pool, worker

    fork = multiprocessing.get_context("fork")  # the workers inherit the test's local runner class

    class SlowStart:
        def __init__(self, trial_cpu_s: float):
            self.trial_cpu_s = trial_cpu_s

        def prepare(self, job=None):
            worker.RealTrial().prepare(job)  # the real machinery's import, as a real worker's set-up does
            _burn(1.5)

        def __call__(self, cfg):
            _burn(self.trial_cpu_s)
            return stub_trial(cfg)

    cfg = load_campaign(_tiny(tmp_path, trials=2))
    jobs = list(plan(cfg, tmp_path / "out", trial_timeout_s=1.0, sinks=()).jobs())
    monkeypatch.setattr(worker, "trial_runner", SlowStart(0.0))
    assert [r["status"] for r in pool.WatchedPool(1, context=fork).run(jobs)] == ["ok", "ok"]
    for job in jobs:
        shutil.rmtree(job.out_dir)
    monkeypatch.setattr(worker, "trial_runner", SlowStart(1.5))
    records = list(pool.WatchedPool(2, context=fork).run(jobs))
    assert [r["reason"][:30] for r in records] == ["timeout after 1 s of CPU time "] * 2, records
