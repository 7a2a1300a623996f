"""The command stage: every command at once in the ideal cell; the position interface with delay,
jitter and losses where `faults.link` turns them on (`LinkFaults`, `CommandLink`: the fault's model,
its parameters and its stage in this one module). Jitter and losses are drawn from the trial's seed on
streams of their own (LINK_STREAM)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Annotated

import numpy as np
from annotated_types import Ge, Le, Lt

from iiwa_wipe.sim.stages.registry import STAGES

LINK_STREAM = 0x11CC  # seed streams: default_rng([seed, stream, ...]), apart from the start state's default_rng(seed)


@dataclass(frozen=True)
class LinkFaults:
    """The position interface. delay_ticks: every command arrives this many ticks after it is sent;
    jitter_ticks: and up to this many more (uniform, per command); drop_rate: a command is lost with
    this probability; drop_burst_at_contact: the commands sent at the first this many ticks from the
    first contact on are lost."""

    delay_ticks: Annotated[int, Ge(0), Le(20)] = 0
    jitter_ticks: Annotated[int, Ge(0), Le(10)] = 0
    drop_rate: Annotated[float, Ge(0), Lt(1)] = 0.0
    drop_burst_at_contact: Annotated[int, Ge(0), Le(200)] = 0

    @property
    def active(self) -> bool:
        return bool(self.delay_ticks or self.jitter_ticks or self.drop_rate or self.drop_burst_at_contact)


class CommandLink:
    """Commands from the controller to the servo through a faulty link. At each tick the servo takes the
    newest command (by the tick it was sent) of those that arrived since its last, and with none it
    holds its reference, as a real position interface does when a packet is late or lost."""

    def __init__(self, faults: LinkFaults, seed: int, max_ticks: int):
        # jitter and losses on streams of their own: setting one does not move the other's draws
        jitter_rng = np.random.default_rng([seed, LINK_STREAM, 0])
        loss_rng = np.random.default_rng([seed, LINK_STREAM, 1])
        jitter = jitter_rng.integers(0, faults.jitter_ticks + 1, size=max_ticks) if faults.jitter_ticks else 0
        self.lag = faults.delay_ticks + np.zeros(max_ticks, dtype=int) + jitter
        self.lost = loss_rng.random(max_ticks) < faults.drop_rate if faults.drop_rate else np.zeros(max_ticks, bool)
        self.burst = faults.drop_burst_at_contact
        self.burst_from: int | None = None
        self.inbox: dict[int, list] = {}
        self.newest_sent = -1
        self.sent = self.dropped = self.held = 0

    def exchange(self, tick: int, command, in_contact: bool):
        """Send this tick's command; return the one the servo applies now, or None: hold."""
        if in_contact and self.burst_from is None:
            self.burst_from = tick
        burst = self.burst_from is not None and tick < self.burst_from + self.burst
        self.sent += 1
        if self.lost[tick] or burst:
            self.dropped += 1
        else:
            self.inbox.setdefault(tick + int(self.lag[tick]), []).append((tick, command))
        fresh = [(sent, cmd) for sent, cmd in self.inbox.pop(tick, []) if sent > self.newest_sent]
        if not fresh:
            self.held += 1
            return None
        sent, cmd = max(fresh, key=lambda item: item[0])
        self.newest_sent = sent
        return cmd

    def counts(self) -> dict:
        return {"commands_sent": self.sent, "commands_lost": self.dropped, "ticks_held": self.held}


class DirectLink:
    """Every command reaches the servo in its own tick."""

    def send(self, tick: int, command: tuple, in_contact: bool) -> tuple:
        return command

    def counts(self) -> dict:
        return {}


class FaultyLink:
    """The position interface with delay, jitter and losses (`CommandLink`)."""

    def __init__(self, link: CommandLink):
        self.link = link

    def send(self, tick: int, command: tuple, in_contact: bool) -> tuple | None:
        return self.link.exchange(tick, command, in_contact)

    def counts(self) -> dict:
        return self.link.counts()


@STAGES.register("direct_link", slot="link", default=True)
def direct_link(cfg, ctx) -> DirectLink:
    return DirectLink()


@STAGES.register("faulty_link", slot="link")
def faulty_link(cfg, ctx) -> FaultyLink | None:
    faults = cfg.faults.link.params()
    return FaultyLink(CommandLink(faults, cfg.seed, ctx.max_ticks)) if faults.active else None
