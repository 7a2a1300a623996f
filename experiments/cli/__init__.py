"""The `wipe` command line: one module per command group (`run`, `campaign`, `inspect`: report, replay and
scene export; `reproduce`, `droptest`), the app and its shared options in `app`, every printed table in
`tables`."""

from iiwa_wipe.experiments.cli.app import app, fail

# isort: off
# the commands, in the order `wipe --help` lists them
from iiwa_wipe.experiments.cli import run  # noqa: F401, E402
from iiwa_wipe.experiments.cli import campaign  # noqa: F401, E402
from iiwa_wipe.experiments.cli import inspect  # noqa: F401, E402
from iiwa_wipe.experiments.cli import reproduce  # noqa: F401, E402
from iiwa_wipe.experiments.cli import droptest  # noqa: F401, E402
# isort: on

__all__ = ["app", "fail"]
