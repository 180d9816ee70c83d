"""The TDD frame's radio slots of one network: the UL_DATA or DL_CONTROL messages queued for the running
slot, its resolution (one slot, M mini-slots of the M pairs per subnetwork, or the pairs splitting the
sub-bands: ``radio.device_scheduling``), delivery to the nodes, and what the last slot leaves for sensing
(its allocations and interference plus noise)."""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, cast

import numpy as np

from netsim.engine.message import Message
from netsim.engine.resolution import Resolver
from netsim.physics import radio

if TYPE_CHECKING:
    from netsim.engine.host import MediumHost


def queue_into(power_nr: np.ndarray, subbands_nr: np.ndarray, msgs: list[Message | None], msg: Message, all_lanes):
    """Put radio message ``msg`` in row ``msg.subnet`` of a slot's transmitter-major buffers (power (N, R) W,
    sub-bands (N, R, L) bool, zero there before) and its message list."""
    n = msg.subnet
    lanes = msg.lanes
    if lanes is all_lanes:
        power_nr[n] = cast(np.ndarray, msg.power_w)
        subbands_nr[n] = cast(np.ndarray, msg.subbands)
    else:
        np.copyto(power_nr[n], cast(np.ndarray, msg.power_w), where=lanes)
        np.copyto(subbands_nr[n], cast(np.ndarray, msg.subbands), where=lanes[:, None])
    msgs[n] = msg


class Slots:
    """The running radio slot of a network over ``host`` (a :class:`~netsim.engine.host.MediumHost`),
    resolved by ``resolver``."""

    def __init__(self, host: MediumHost, resolver: Resolver):
        self.host = host
        self.resolver = resolver
        self.R, self.N, self.L, self.K = host.R, host.N, host.L, host.K
        self.M = host.M  # pairs per subnetwork: M > 1 resolves one mini-slot per pair index
        self.split = self.M > 1 and host.radio.device_scheduling == "subband"  # ... or splits the sub-bands
        self.params = host.radio_params
        self.channel_uses = self.params.channel_uses
        self._ul_ipn: np.ndarray | Callable[[], np.ndarray] | None = None  # ul_ipn_t, or what computes it
        self._ul_ipn_read = False  # ul_ipn_t was read once: compute it with the slot from then on
        self.ul_ipn_slots: list | None = None  # M > 1: the M mini-slots' (ul_ipn_t is pair 0's)
        self._new_slot()

    def _new_slot(self) -> None:
        # transmitter-major buffers (N, R), (N, R, L), so that each message fills one contiguous row;
        # power_w (R, N) and subbands (R, N, L) are their views
        self._power_nr = np.zeros((self.N, self.R))
        self._subbands_nr = np.zeros((self.N, self.R, self.L), bool)
        self.power_w = self._power_nr.T
        self.subbands = self._subbands_nr.transpose(1, 0, 2)
        self.msgs: list[Message | None] = [None] * self.N
        if self.M > 1:  # mini-slot m: (power (N, R), sub-bands (N, R, L), messages) of pair m of every subnetwork
            self._minislots = [(self._power_nr, self._subbands_nr, self.msgs)] + [
                (np.zeros((self.N, self.R)), np.zeros((self.N, self.R, self.L), bool), [None] * self.N)
                for _ in range(1, self.M)
            ]

    def transmit(self, msg: Message) -> None:
        """Queue a UL_DATA or DL_CONTROL message (one per device) for the running slot."""
        if self.M > 1:
            power_w, subbands, msgs = self._minislots[msg.device]
        else:
            power_w, subbands, msgs = self._power_nr, self._subbands_nr, self.msgs
        queue_into(power_w, subbands, msgs, msg, self.host.all_lanes)

    @property
    def ul_ipn_t(self) -> np.ndarray | None:
        """(R, L, K, N) W interference plus noise of the last UL slot (None before the first). Computed on
        first read where the slot itself needed only its used blocks (:meth:`resolve` with ``lazy``)."""
        v = self._ul_ipn
        if callable(v):
            v = self._ul_ipn = v()
            self._ul_ipn_read = True
        return v

    @ul_ipn_t.setter
    def ul_ipn_t(self, value: np.ndarray | Callable[[], np.ndarray] | None) -> None:
        self._ul_ipn = value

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
        """Resolve the running slot and deliver every queued message.

        gain_t: (R, L, K, N_rx, N_tx) gains with a zero diagonal (radio.interference_layout);
        own_t: (R, L, K, N) own-link gains; u: (R, N, L, K) success draws (``u_t``: their block-major
        copy, if the caller has it). Works in the block-major layout (R, L, K, N) and returns the
        interference plus noise per block in it. ``keep_ipn`` False: the caller does not use it (the
        DL slot), so the slot computes it on the used blocks only (a network with a perfect channel that
        records nothing not at all) and returns None. ``lazy``: the caller may not read it (the UL slot,
        kept as ``ul_ipn_t``): as with ``keep_ipn`` False, but returns what computes the whole array
        when asked, until a network has asked once (the same numbers either way).
        """
        lazy = lazy and keep_ipn and not self._ul_ipn_read
        ipn = self.resolver.resolve(
            self.power_w,
            self.subbands,
            self.msgs,
            gain_t,
            own_t,
            u,
            packet_bits,
            self.channel_uses,
            keep_ipn,
            lazy,
            u_t,
        )
        for msg in self.msgs:
            if msg is not None:
                self.host.deliver(msg)
        self.slot_power_w, self.slot_subbands = self.power_w, self.subbands  # kept for received_power
        self._new_slot()
        return ipn

    def resolve_minislots(self, pairs: list[tuple], packet_bits: int, keep_ipn: bool = True) -> list:
        """M > 1 pairs per subnetwork: resolve the running slot as M mini-slots and deliver every queued
        message. ``pairs``: per mini-slot m, (gain_t, own_t, u) of pair m of every subnetwork (as
        :meth:`resolve`'s arguments; ``World.pair_ul``, ``pair_dl``), each resolved on its own at
        Pi / M channel uses per block (``RadioParams.minislot_channel_uses``). Returns the M
        interference-plus-noise arrays (R, L, K, N) W (None each where not kept)."""
        uses = self.params.minislot_channel_uses(self.M)
        out = resolve_minislots(self.resolver, self._minislots, pairs, packet_bits, uses, keep_ipn)
        self._close_pairs_slot()
        return out

    def _close_pairs_slot(self) -> None:
        """M > 1: deliver every pair's resolved messages, keep the slot's allocations for received_power
        (``slot_pairs``; pair 0's as ``slot_power_w`` / ``slot_subbands``) and open the next slot."""
        for _, _, msgs in self._minislots:
            for msg in msgs:
                if msg is not None:
                    self.host.deliver(msg)
        self.slot_power_w, self.slot_subbands = self.power_w, self.subbands  # pair 0's, for received_power
        self.slot_pairs = [(p_nr.T, sub_nr.transpose(1, 0, 2)) for p_nr, sub_nr, _ in self._minislots]
        self._new_slot()

    def resolve_pairs(self, pairs: list[tuple], packet_bits: int, keep_ipn: bool = True) -> list:
        """M > 1: the running slot by ``radio.device_scheduling`` (:meth:`resolve_minislots` or
        :meth:`resolve_split`); returns the M interference-plus-noise arrays (R, L, K, N) W."""
        if self.split:
            return self.resolve_split(pairs, packet_bits)
        return self.resolve_minislots(pairs, packet_bits, keep_ipn)

    def resolve_split(self, pairs: list[tuple], packet_bits: int) -> list:
        """M > 1 pairs sharing the slot on disjoint sub-bands (``radio.device_scheduling: subband``):
        :func:`resolve_split` of the running slot at Pi channel uses per block. Returns the slot's
        interference plus noise (R, L, K, N) W, once per pair."""
        ipn = resolve_split(self.resolver, self._minislots, pairs, packet_bits, self.channel_uses)
        self._close_pairs_slot()
        return [ipn] * self.M

    def queued_subbands(self) -> np.ndarray:
        """(R, L) int: the transmitters queued on each sub-band in the running slot (every mini-slot)."""
        if self.M == 1:
            return self.subbands.sum(axis=1)
        return np.sum([sub.sum(axis=0) for _, sub, _ in self._minislots], axis=0)


def resolve_minislots(
    resolver: Resolver,
    minislots: list[tuple],
    pairs: list[tuple],
    packet_bits: int,
    channel_uses: float,
    keep_ipn: bool = True,
) -> list:
    """One slot of M pairs per subnetwork as M mini-slots: pair m of every subnetwork resolved on its own
    at ``channel_uses`` per block (Pi / M); settles every message. ``minislots`` and ``pairs`` as
    :func:`resolve_split`'s. Returns the M interference-plus-noise arrays (R, L, K, N) W (None each
    where not kept)."""
    return [
        resolver.resolve(
            power_nr.T, subbands_nr.transpose(1, 0, 2), msgs, gain_t, own_t, u, packet_bits, channel_uses, keep_ipn
        )
        for (power_nr, subbands_nr, msgs), (gain_t, own_t, u) in zip(minislots, pairs)
    ]


def resolve_split(
    resolver: Resolver, minislots: list[tuple], pairs: list[tuple], packet_bits: int, channel_uses: float
) -> np.ndarray:
    """One slot of M pairs per subnetwork on disjoint sub-bands: on sub-band l the transmitter of
    subnetwork j is the pair holding l, so the slot is resolved as that of M = 1 over the gains of those
    pairs, each pair's packet over its own sub-bands' blocks (b = D / (R_c L_m K)); settles every message.
    ``minislots``: per pair m, (power (N, R) W, sub-bands (N, R, L) bool, its N messages); ``pairs``: per
    pair m, (gain_t (R, L, K, N_rx, N_tx), own_t (R, L, K, N), u (R, N, L, K)). Returns the interference
    plus noise (R, L, K, N) W."""
    R, L, K, N = resolver.R, resolver.L, resolver.K, resolver.N
    dtype = pairs[0][0].dtype
    subs = [sub_nr.transpose(1, 0, 2) for _, sub_nr, _ in minislots]  # (R, N, L) each
    shares = [radio.subband_power(p_nr.T, sub, K, dtype) for (p_nr, _, _), sub in zip(minislots, subs)]
    p_sub = np.sum([ps for ps, _ in shares], axis=0)  # (R, L, N) W: the pairs' sub-bands are disjoint
    gain_t, own_t = pairs[0][0].copy(), pairs[0][1].copy()
    for m in range(1, len(minislots)):
        holds = subs[m].transpose(0, 2, 1)  # (R, L, N): pair m of subnetwork j holds sub-band l
        np.copyto(gain_t, pairs[m][0], where=holds[:, :, None, None, :])  # by the transmitter j
        np.copyto(own_t, pairs[m][1], where=holds[:, :, None, :])  # by the receiving AP's own pair
    ipn = radio.interference_plus_noise_fast(gain_t, p_sub, resolver.noise_w)
    for m, ((_, _, msgs), sub, (_, n_used)) in enumerate(zip(minislots, subs, shares)):
        active = n_used > 0
        used_t = np.broadcast_to(sub.transpose(0, 2, 1)[:, :, None, :], (R, L, K, N))
        bits = cast(np.ndarray, radio.bits_per_block(packet_bits, n_used, resolver.params))
        ok = resolver.ok(own_t, p_sub, ipn, used_t, bits, channel_uses, pairs[m][2], active)
        resolver.settle(msgs, ok, own_t, p_sub, ipn, used_t)
    return ipn
