"""The actuators' ACKs (docs/MODEL.md §8.2): the ACK part of the UL slot, resolved once per frame."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from netsim.core.rng import LaneUniforms, lane_streams
from netsim.engine.message import BITS, Kind, Message
from netsim.engine.resolution import Resolver
from netsim.engine.slots import queue_into, resolve_minislots, resolve_split

if TYPE_CHECKING:
    from netsim.engine.host import MediumHost


class Acks:
    """The ACK part of a network's UL slot (on with ``radio.ack`` or for a protocol that needs ACKs):
    one ACK per device, from its actuator to its AP. ``nack``: the actuators also answer undecoded
    DLs (``radio.ack_nack``). With M > 1 pairs per subnetwork (docs/MODEL.md §2.1) the ACK part is
    shared as the UL/DL slots are (``radio.device_scheduling``): M mini-slots of Pi_ack / M channel uses,
    pair m's ACKs in mini-slot m, or the pairs' shares of the AP's sub-bands at Pi_ack."""

    def __init__(self, host: MediumHost, resolver: Resolver):
        self.host = host
        self.resolver = resolver
        self.R, self.N, self.L, self.K = host.R, host.N, host.L, host.K
        self.M = host.M
        self.split = self.M > 1 and host.radio.device_scheduling == "subband"
        params = host.radio_params
        self.nack = params.ack_nack  # the actuators also answer undecoded DLs
        self.channel_uses = params.ack_channel_uses
        self._draws = LaneUniforms(
            lane_streams(host.seed, host.episodes, "ack_draws"), (self.N * self.M, self.L, self.K)
        )
        self._frame = -1
        self._done: list[Message | None] = [None] * (self.N * self.M)
        self._new_slot()

    def _new_slot(self) -> None:
        self._power_nr = np.zeros((self.N, self.R))
        self._subbands_nr = np.zeros((self.N, self.R, self.L), bool)
        self.power_w = self._power_nr.T
        self.subbands = self._subbands_nr.transpose(1, 0, 2)
        self.msgs: list[Message | None] = [None] * self.N
        if self.M > 1:  # pair m of every subnetwork: (power (N, R), sub-bands (N, R, L), messages)
            self._pairs = [(self._power_nr, self._subbands_nr, self.msgs)] + [
                (np.zeros((self.N, self.R)), np.zeros((self.N, self.R, self.L), bool), [None] * self.N)
                for _ in range(1, self.M)
            ]

    def transmit(self, msg: Message) -> None:
        """Queue device (``msg.subnet``, ``msg.device``)'s ACK for this frame's ACK part."""
        if self.M > 1:
            queue_into(*self._pairs[msg.device], msg, self.host.all_lanes)
        else:
            queue_into(self._power_nr, self._subbands_nr, self.msgs, msg, self.host.all_lanes)

    def resolve(self) -> list[Message | None]:
        """The UL slot's ACK part, resolved once per frame (the first AP to ask after the UL slot does
        it; later calls of the frame return the same). Per device d = n M + m, its ACK (``delivered`` (R,)
        set) or None.

        Actuator m -> AP n over the DL link's gain, reversed (TDD reciprocity: ``gain_dl[r, m, n]``,
        AP n -> actuator m, this frame); interference from the other actuators' ACKs on the same blocks
        only (the ACK part follows the UL data, so ACKs and UL data do not overlap); BITS[ACK] bits
        over ``radio.ack_channel_uses`` channel uses per block; success draws from the stream
        ``ack_draws``, drawn every frame (docs/MODEL.md §8.2). M > 1: :meth:`_resolve_pairs`."""
        frame = self.host.frame
        if frame == self._frame:
            return self._done
        self._frame = frame
        u = self._draws.next()  # (R, N M, L, K)
        if self.M > 1:
            return self._resolve_pairs(u)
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

    def _resolve_pairs(self, u: np.ndarray) -> list[Message | None]:
        """M > 1: the ACK part as M mini-slots (pair m's ACKs against pair m of the other subnetworks, at
        Pi_ack / M channel uses per block) or split by sub-band (against the pair of each subnetwork holding
        the sub-band, at Pi_ack: :func:`netsim.engine.slots.resolve_split`), over each pair's DL gains
        reversed (``World.pair_dl``) and draws ``u`` (R, N M, L, K) of device d = n M + m."""
        M = self.M
        if any(msg is not None for _, _, msgs in self._pairs for msg in msgs):
            pairs = [(g.swapaxes(3, 4), own, u[:, m::M]) for m, (g, own, _) in enumerate(self.host.world.pair_dl)]
            if self.split:
                resolve_split(self.resolver, self._pairs, pairs, BITS[Kind.ACK], self.channel_uses)
            else:
                resolve_minislots(self.resolver, self._pairs, pairs, BITS[Kind.ACK], self.channel_uses / M, False)
        done = [self._pairs[d % M][2][d // M] for d in range(self.N * M)]  # device d = n M + m
        self._done = done
        self._new_slot()
        return done
