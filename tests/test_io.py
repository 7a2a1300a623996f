"""sim/io.py: atomic writes, JSON that is always valid, folder names from values, output checks."""

import json

import numpy as np
import pytest

from iiwa_wipe.sim.io import OutputError, atomic_open, check_output_dir, slug, write_json
from iiwa_wipe.sim.record.sizes import trial_output_bytes


def test_an_interrupted_write_leaves_the_old_file_and_no_partial(tmp_path):
    path = tmp_path / "a.json"
    write_json(path, {"v": 1})
    with pytest.raises(KeyboardInterrupt), atomic_open(path) as fh:
        fh.write(b'{"v": 2')
        raise KeyboardInterrupt  # a signal mid-write
    assert json.loads(path.read_text()) == {"v": 1} and not list(tmp_path.glob("*.partial"))


def test_a_signal_as_the_partial_file_is_made_leaves_no_partial(tmp_path, monkeypatch):
    """A Ctrl-C between the partial file's open and the write that follows it (once the campaign's
    summary was written, a clean-clone run left perf.json.partial behind that way)."""
    import os

    real_fstat = os.fstat
    closed = []
    real_close = os.close

    def interrupted(fd):
        monkeypatch.setattr(os, "fstat", real_fstat)
        raise KeyboardInterrupt

    monkeypatch.setattr(os, "fstat", interrupted)
    monkeypatch.setattr(os, "close", lambda fd: (closed.append(fd), real_close(fd)))
    with pytest.raises(KeyboardInterrupt):
        write_json(tmp_path / "perf.json", {"v": 1})
    assert not list(tmp_path.iterdir()) and len(closed) == 1  # no file, and its descriptor closed


def test_json_is_written_valid_whatever_the_values(tmp_path):
    path = write_json(tmp_path / "m.json", {"a": np.float64(1.5), "b": float("nan"), "c": [np.int64(2), float("inf")]})
    assert json.loads(path.read_text()) == {"a": 1.5, "b": None, "c": [2, None]}


@pytest.mark.parametrize("name", ["../x", "a/b", ".hidden", "", "x" * 300, "plate@controller=path/to/p.py:Hover"])
def test_a_slug_is_one_safe_name_and_different_names_stay_apart(name):
    s = slug(name)
    assert s and "/" not in s and not s.startswith(".") and len(s) <= 120
    assert slug(name + "!") != s  # a dropped character changes the hash
    assert slug("plate-0001") == "plate-0001"  # a safe name is itself


def test_the_output_folder_is_checked_before_any_work(tmp_path):
    a_file = tmp_path / "f"
    a_file.write_text("")
    with pytest.raises(OutputError, match="is a file"):
        check_output_dir(a_file)
    with pytest.raises(OutputError, match="free"):
        check_output_dir(tmp_path / "out", needed_bytes=1e18)
    assert check_output_dir(tmp_path / "out").is_dir()


def test_the_size_estimate_grows_with_the_simulated_time_and_the_files():
    base = trial_output_bytes(3.0, 200.0, 0.00025, ())
    mcap = trial_output_bytes(3.0, 200.0, 0.00025, ("mcap",))
    assert base < mcap < trial_output_bytes(3.0, 200.0, 0.00025, ("mcap", "rrd"))
    assert trial_output_bytes(6.0, 200.0, 0.00025, ("mcap",)) > 1.9 * (mcap - base)
