"""Moved to iiwa_wipe.sim.record.sinks (issue 22); this path works for one release."""

from iiwa_wipe._moved import moved

moved(__name__, "iiwa_wipe.sim.record.sinks")
