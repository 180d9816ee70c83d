"""A network's signalling between the APs and the parent controller: one transport per transport name
the scenario uses (``signalling.transport``, ``signalling.kinds``; netsim/engine/transport.py), each built
on the network's :class:`~netsim.engine.host.TransportHost`, stepped at every frame start, its deliveries
handed to their nodes."""

from __future__ import annotations

from typing import TYPE_CHECKING

from netsim.engine.message import TRANSPORTED, Kind, Message
from netsim.engine.transport import Transport, registry

if TYPE_CHECKING:
    from netsim.engine.host import MediumHost


class Signalling:
    """The transports of a network over ``host``: ``transports`` (one per name used) and
    ``transport_of`` (the one of each transported kind)."""

    def __init__(self, host: MediumHost):
        self.host = host
        sig = host.signalling
        reg = registry()
        by_name: dict[str, set[Kind]] = {}
        for kind in TRANSPORTED:
            by_name.setdefault(sig.transport_for(kind.value), set()).add(kind)
        made = {name: reg.get(name)(host, sig.section(name), frozenset(kinds)) for name, kinds in by_name.items()}
        self.transports: list[Transport] = list(made.values())
        self.transport_of: dict[Kind, Transport] = {k: t for t in made.values() for k in t.kinds}

    def can_bundle(self, kind: Kind) -> bool:
        """True where messages of ``kind`` posted at once may travel as one counted as ``copies``
        (``Message.copies``): ``kind``'s transport delivers every message whole
        (:attr:`netsim.engine.transport.Transport.whole`) and the trace records no rows (no message
        ids to keep apart)."""
        return self.transport_of[kind].whole and not self.host.trace.recording

    def post(self, msg: Message) -> None:
        """Send a signalling message (CHANNEL_REPORT, ALLOCATION, PARAMS) through its kind's transport."""
        now = self.host.now_us
        msg.sent_us = now
        self.host.trace.sent(msg)
        self.transport_of[msg.kind].post(msg, now)

    def step(self, frame: int) -> None:
        """Frame start: every transport steps, then its messages due now go to their nodes."""
        for t in self.transports:
            t.step(frame)
        for t in self.transports:
            for msg in t.deliver(frame):
                self.host.hand(msg)
