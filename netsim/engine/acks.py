"""The actuators' ACKs (docs/MODEL.md §8.2): the ACK part of the UL slot, resolved once per frame."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from netsim.core.rng import LaneUniforms, lane_streams
from netsim.engine.message import BITS, Kind, Message
from netsim.engine.resolution import Resolver
from netsim.engine.slots import queue_into

if TYPE_CHECKING:
    from netsim.engine.host import MediumHost


class Acks:
    """The ACK part of a network's UL slot (on with ``radio.ack`` or for a protocol that needs ACKs):
    one ACK per subnetwork, from its actuator to its AP. ``nack``: the actuators also answer undecoded
    DLs (``radio.ack_nack``)."""

    def __init__(self, host: MediumHost, resolver: Resolver):
        self.host = host
        self.resolver = resolver
        self.R, self.N, self.L, self.K = host.R, host.N, host.L, host.K
        params = host.radio_params
        self.nack = params.ack_nack  # the actuators also answer undecoded DLs
        self.channel_uses = params.ack_channel_uses
        self._draws = LaneUniforms(lane_streams(host.seed, host.episodes, "ack_draws"), (self.N, self.L, self.K))
        self._frame = -1
        self._done: list[Message | None] = [None] * self.N
        self._new_slot()

    def _new_slot(self) -> None:
        self._power_nr = np.zeros((self.N, self.R))
        self._subbands_nr = np.zeros((self.N, self.R, self.L), bool)
        self.power_w = self._power_nr.T
        self.subbands = self._subbands_nr.transpose(1, 0, 2)
        self.msgs: list[Message | None] = [None] * self.N

    def transmit(self, msg: Message) -> None:
        """Queue subnetwork ``msg.subnet``'s ACK for this frame's ACK part."""
        queue_into(self._power_nr, self._subbands_nr, self.msgs, msg, self.host.all_lanes)

    def resolve(self) -> list[Message | None]:
        """The UL slot's ACK part, resolved once per frame (the first AP to ask after the UL slot does
        it; later calls of the frame return the same). Per subnetwork n, its ACK (``delivered`` (R,)
        set) or None.

        Actuator m -> AP n over the DL link's gain, reversed (TDD reciprocity: ``gain_dl[r, m, n]``,
        AP n -> actuator m, this frame); interference from the other actuators' ACKs on the same blocks
        only (the ACK part follows the UL data, so ACKs and UL data do not overlap); BITS[ACK] bits
        over ``radio.ack_channel_uses`` channel uses per block; success draws from the stream
        ``ack_draws``, drawn every frame (docs/MODEL.md §8.2)."""
        frame = self.host.frame
        if frame == self._frame:
            return self._done
        self._frame = frame
        u = self._draws.next()  # (R, N, L, K)
        acks = self.msgs
        if any(m is not None for m in acks):
            w = self.host.world
            gain_t = w.gain_dl_t.swapaxes(3, 4)  # (R, L, K, N_rx = AP, N_tx = actuator), zero diagonal
            self.resolver.resolve(
                self.power_w,
                self.subbands,
                acks,
                gain_t,
                w.own_dl_t,
                u,
                BITS[Kind.ACK],
                self.channel_uses,
                keep_ipn=False,  # the ACK part's interference is not read: the used blocks' only
            )
        self._done = acks
        self._new_slot()
        return acks
