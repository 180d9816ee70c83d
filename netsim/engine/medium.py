"""The shared medium of one protocol network, assembled from its parts over the network's typed host
(:class:`netsim.engine.host.MediumHost`), each part one job in its own module:

- :mod:`netsim.engine.slots`: the TDD frame's radio slots (queue, mini-slots, sub-band split, delivery),
  resolved by :mod:`netsim.engine.resolution` (SINR, BLER, success draws; :mod:`netsim.engine.block_success`);
- :mod:`netsim.engine.acks`: the actuators' ACK part of the UL slot;
- :mod:`netsim.engine.sensing`: what an AP senses of the last UL slot;
- :mod:`netsim.engine.references`: Seq Greedy's reference signals;
- :mod:`netsim.engine.signalling`: the transports carrying the signalling, stepped at every frame start.

The nodes, contexts and the world process reach them through this class's methods.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING

import numpy as np

from netsim.engine.acks import Acks
from netsim.engine.block_success import per_block_ok
from netsim.engine.message import Kind, Message
from netsim.engine.references import References
from netsim.engine.resolution import Resolver
from netsim.engine.sensing import Sensing
from netsim.engine.signalling import Signalling
from netsim.engine.slots import Slots
from netsim.engine.transport import Transport

if TYPE_CHECKING:
    import simpy

    from netsim.engine.host import MediumHost

__all__ = ["Medium", "per_block_ok"]


class Medium:
    """The radio slots, ACKs, sensing, reference signals and signalling of one network over ``host``."""

    def __init__(self, host: MediumHost):
        self.host = host
        self.resolver = Resolver(host)
        self.slots = Slots(host, self.resolver)
        self.sensing = Sensing(self.slots, host.world)
        self.references = References(host)
        self.signalling = Signalling(host)
        self.M, self.split = self.slots.M, self.slots.split
        self.noise_w = self.resolver.noise_w
        # actuators' ACKs (docs/MODEL.md §8.2): on with radio.ack or for a protocol that needs them
        self.ack = bool(host.radio_params.ack or host.needs_ack)
        self.acks = Acks(host, self.resolver) if self.ack else None
        self.ack_nack = self.ack and host.radio_params.ack_nack  # the actuators also answer undecoded DLs

    # ---- radio slots -------------------------------------------------------------------------
    def transmit(self, msg: Message) -> None:
        """Queue a UL_DATA or DL_CONTROL message for the running slot, or an ACK for the UL slot's ACK
        part (one of each per subnetwork)."""
        if msg.kind is Kind.ACK:
            assert self.acks is not None, "an ACK without ACKs on"
            self.acks.transmit(msg)
        else:
            self.slots.transmit(msg)
        self.host.trace.sent(msg)

    @property
    def ul_ipn_t(self) -> np.ndarray | None:
        """(R, L, K, N) W interference plus noise of the last UL slot (:attr:`netsim.engine.slots.Slots.ul_ipn_t`)."""
        return self.slots.ul_ipn_t

    @ul_ipn_t.setter
    def ul_ipn_t(self, value: np.ndarray | Callable[[], np.ndarray] | None) -> None:
        self.slots.ul_ipn_t = value

    @property
    def ul_ipn_slots(self) -> list | None:
        """M > 1: the M mini-slots' interference plus noise of the last UL slot."""
        return self.slots.ul_ipn_slots

    @ul_ipn_slots.setter
    def ul_ipn_slots(self, value: list | None) -> None:
        self.slots.ul_ipn_slots = value

    def resolve(
        self,
        gain_t: np.ndarray,
        own_t: np.ndarray,
        u: np.ndarray,
        packet_bits: int,
        keep_ipn: bool = True,
        lazy: bool = False,
        u_t: np.ndarray | None = None,
    ) -> np.ndarray | Callable[[], np.ndarray] | None:
        """:meth:`netsim.engine.slots.Slots.resolve`."""
        return self.slots.resolve(gain_t, own_t, u, packet_bits, keep_ipn, lazy, u_t)

    def resolve_pairs(self, pairs: list[tuple], packet_bits: int, keep_ipn: bool = True) -> list:
        """:meth:`netsim.engine.slots.Slots.resolve_pairs`."""
        return self.slots.resolve_pairs(pairs, packet_bits, keep_ipn)

    def queued_subbands(self) -> np.ndarray:
        """:meth:`netsim.engine.slots.Slots.queued_subbands`."""
        return self.slots.queued_subbands()

    def resolve_acks(self) -> list[Message | None]:
        """:meth:`netsim.engine.acks.Acks.resolve` (ACKs on)."""
        assert self.acks is not None, "resolve_acks without ACKs on"
        return self.acks.resolve()

    # ---- sensing -----------------------------------------------------------------------------
    @property
    def ul_ipn(self) -> np.ndarray:
        """:attr:`netsim.engine.sensing.Sensing.ul_ipn`."""
        return self.sensing.ul_ipn

    def rssi(self, n: int) -> np.ndarray:
        """:meth:`netsim.engine.sensing.Sensing.rssi`."""
        return self.sensing.rssi(n)

    def received_power(self, n: int) -> np.ndarray:
        """:meth:`netsim.engine.sensing.Sensing.received_power`."""
        return self.sensing.received_power(n)

    def link_gains(self, n: int) -> np.ndarray:
        """:meth:`netsim.engine.sensing.Sensing.link_gains`."""
        return self.sensing.link_gains(n)

    def pair_gains(self, n: int) -> np.ndarray:
        """:meth:`netsim.engine.sensing.Sensing.pair_gains`."""
        return self.sensing.pair_gains(n)

    # ---- reference signals (Seq Greedy) -----------------------------------------------------
    @property
    def ref_detection_db(self) -> float:
        """``signalling.ref_detection_db`` (dB) of :class:`netsim.engine.references.References`."""
        return self.references.detection_db

    @ref_detection_db.setter
    def ref_detection_db(self, value: float) -> None:
        self.references.detection_db = value

    def send_reference(self, msg: Message) -> None:
        """:meth:`netsim.engine.references.References.send`."""
        self.references.send(msg)

    def reference_event(self, n: int) -> simpy.Event:
        """:meth:`netsim.engine.references.References.event`."""
        return self.references.event(n)

    def reference_sinr(self, n: int) -> dict[int, np.ndarray]:
        """:meth:`netsim.engine.references.References.sinr`."""
        return self.references.sinr(n)

    def references_detected(self, n: int) -> dict[int, np.ndarray]:
        """:meth:`netsim.engine.references.References.detected`."""
        return self.references.detected(n)

    def reference_power(self, n: int, wideband: bool = False) -> np.ndarray:
        """:meth:`netsim.engine.references.References.power`."""
        return self.references.power(n, wideband)

    def end_frame(self) -> None:
        """:meth:`netsim.engine.references.References.end_frame`."""
        self.references.end_frame()

    # ---- signalling, through the transports ---------------------------------------------------
    @property
    def transports(self) -> list[Transport]:
        """One transport per transport name the scenario uses."""
        return self.signalling.transports

    @property
    def transport_of(self) -> dict[Kind, Transport]:
        """The transport of each transported kind."""
        return self.signalling.transport_of

    def can_bundle(self, kind: Kind) -> bool:
        """:meth:`netsim.engine.signalling.Signalling.can_bundle`."""
        return self.signalling.can_bundle(kind)

    def post(self, msg: Message) -> None:
        """:meth:`netsim.engine.signalling.Signalling.post`."""
        self.signalling.post(msg)

    def deliver_backhaul(self, frame: int) -> None:
        """:meth:`netsim.engine.signalling.Signalling.step`."""
        self.signalling.step(frame)
