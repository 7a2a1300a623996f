"""`python -m iiwa_wipe.experiments.cli`: the `wipe` command."""

from iiwa_wipe.experiments.cli import app

app()
