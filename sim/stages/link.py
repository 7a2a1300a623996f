"""The command stage: every command at once in the ideal cell; the position interface with delay,
jitter and losses where `faults.link` turns them on (sim/faults.py CommandLink)."""

from __future__ import annotations

from iiwa_wipe.sim.faults import CommandLink
from iiwa_wipe.sim.stages.registry import stage
from iiwa_wipe.sim.trial import parts


class DirectLink:
    """Every command reaches the servo in its own tick."""

    def send(self, tick: int, command: tuple, in_contact: bool) -> tuple:
        return command

    def counts(self) -> dict:
        return {}


class FaultyLink:
    """The position interface with delay, jitter and losses (sim/faults.py CommandLink)."""

    def __init__(self, link: CommandLink):
        self.link = link

    def send(self, tick: int, command: tuple, in_contact: bool) -> tuple | None:
        return self.link.exchange(tick, command, in_contact)

    def counts(self) -> dict:
        return self.link.counts()


@stage("link", default=True)
def direct_link(cfg, ctx) -> DirectLink:
    return DirectLink()


@stage("link")
def faulty_link(cfg, ctx) -> FaultyLink | None:
    faults = parts.link_faults(cfg)
    return FaultyLink(CommandLink(faults, cfg.seed, ctx.max_ticks)) if faults.active else None
