import os

os.environ.setdefault("MUJOCO_GL", "disable")

import pytest  # noqa: E402


def pytest_configure(config):
    config.addinivalue_line(
        "markers", "slow: starts real processes or runs long trials (deselect with -m 'not slow'; `make test` runs all)"
    )


@pytest.fixture
def stub_trials(monkeypatch):
    """Campaigns in this test run the stub trial of tests/stubs.py instead of the physics (pool workers
    fork after the patch, so they run it too); campaigns must be run with `--no-mcap`."""
    from stubs import stub_trial

    from iiwa_wipe.experiments.campaign import worker

    monkeypatch.setattr(worker, "trial_runner", stub_trial)
    return stub_trial
