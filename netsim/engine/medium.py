"""The shared medium of one protocol network.

It collects the radio transmissions of a slot and resolves them in one vectorised call (SINR per
block, BLER, per-block success draws from the shared world), delivers each message with a per-lane
mask, answers the sensing operations of the slot, and hands the signalling between the APs and the
parent controller to the transport of its kind (``signalling.transport``, ``signalling.kinds``;
netsim/engine/transport.py), whose deliveries it gives to their nodes at every frame start.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import cast

import numpy as np

from netsim.core.rng import lane_streams
from netsim.engine.message import BITS, TRANSPORTED, Kind, Message
from netsim.engine.transport import Transport, registry
from netsim.physics import radio


def per_block_ok(
    own_t: np.ndarray,
    p_sub: np.ndarray,
    ipn_t: np.ndarray | None,
    used_t: np.ndarray,
    bits: np.ndarray,
    channel_uses: float,
    u: np.ndarray,
    index: np.ndarray | None = None,
    ipn_used: np.ndarray | None = None,
    u_t: np.ndarray | None = None,
) -> np.ndarray:
    """(R, N) bool: no used block of the packet is lost, by :func:`netsim.physics.radio.success_per_block`'s
    rule (a used block is received iff its draw is below 1 - eps, eps of :func:`netsim.physics.radio.bler_fast`),
    evaluated on the used blocks only with the same float operations (so the same booleans). AND it
    with "a block is used" to get ``success_per_block``.

    own_t, ipn_t, used_t (bool): (R, L, K, N); p_sub: (R, L, N) W; bits: (R, N); u: (R, N, L, K) draws.
    Given by a caller that has them: ``index`` the flat (r, l, k, n) indices of the used blocks
    (``np.flatnonzero(used_t)``), ``ipn_used`` the interference plus noise at them (then ``ipn_t`` may be
    None), ``u_t`` the draws' block-major copy (R, L, K, N) (the world's ``u_ul_t``, shared by every
    network). Only the used blocks are gathered: no full-size copy.
    """
    R, L, K, N = used_t.shape
    idx = np.flatnonzero(used_t) if index is None else index  # flat (r, l, k, n) of the used blocks
    if ipn_used is None:
        ipn_used = np.take(cast(np.ndarray, ipn_t).ravel(), idx)
    n = idx % N
    rl = idx // (K * N)  # r L + l
    signal = np.take(own_t.ravel(), idx) * np.take(np.ascontiguousarray(p_sub).ravel(), rl * N + n)
    if u_t is None:
        u_t = u.transpose(0, 2, 3, 1)  # block-major (ravel copies it)
    bits_used = np.take(bits.ravel(), rl // L * N + n)
    lost = idx[radio.block_lost(signal / ipn_used, bits_used, channel_uses, np.take(u_t.ravel(), idx))]  # the few
    ok = np.ones((R, N), bool)
    ok[lost // (L * K * N), lost % N] = False
    return ok


# the used blocks' interference alone only where they are at most this share of the slot's blocks (gathering
# them costs more per block than the whole einsum: a protocol on every sub-band is cheaper in one call)
_GATHER_SHARE = 0.6


class Medium:
    def __init__(self, net):
        self.net = net
        w = net.world
        R, N, L, K = w.R, w.N, w.L, w.K
        self.R, self.N, self.L, self.K = R, N, L, K
        self.M = getattr(w, "M", 1)  # pairs per subnetwork: M > 1 resolves one mini-slot per pair index
        self.split = self.M > 1 and net.scenario.radio.device_scheduling == "subband"  # ... or splits the sub-bands
        self.params = net.radio_params
        self.noise_w = self.params.noise_per_block_w
        self.channel_uses = self.params.channel_uses
        self.success = radio.SUCCESS.get(net.scenario.radio.success)
        self.perfect = net.protocol.perfect_channel
        self._new_slot()
        self._ul_ipn: np.ndarray | Callable[[], np.ndarray] | None = None  # ul_ipn_t, or what computes it
        self._ul_ipn_read = False  # ul_ipn_t was read once: compute it with the slot from then on
        self.ul_ipn_slots: list | None = None  # M > 1: the M mini-slots' (ul_ipn_t is pair 0's)
        self.transports, self.transport_of = self._transports(net)
        self._refs: dict[int, Message] = {}
        self._ref_events: dict[int, object] = {}
        # reference signals are heard where their SINR exceeds this (dB; -inf: always, as before)
        self.ref_detection_db = float(net.scenario.signalling.ref_detection_db)
        self._ref_missed: dict[int, np.ndarray] = {}  # m -> (R,) lanes where a listener missed m's signal
        # a missed reference signal's power still reaches the listener (signalling.ref_missed)
        self.ref_missed_sensed = net.scenario.signalling.missed_references_sensed()
        # actuators' ACKs (docs/MODEL.md §8.2): on with radio.ack or for a protocol that needs them
        self.ack = bool(self.params.ack or getattr(net.protocol, "needs_ack", False))
        self.ack_nack = self.ack and self.params.ack_nack  # the actuators also answer undecoded DLs
        if self.ack:
            self.ack_channel_uses = self.params.ack_channel_uses
            self._ack_rngs = lane_streams(net.scenario.seed, w.episodes, "ack_draws")
            self._ack_u = np.empty((R, N, L, K))
            self._ack_frame = -1
            self._acks_done: list[Message | None] = [None] * N
            self._new_ack_slot()

    # ---- radio slots -------------------------------------------------------------------------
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
        """Queue a UL_DATA or DL_CONTROL message for the running slot, or an ACK for the UL slot's ACK
        part (one of each per subnetwork)."""
        n = msg.subnet
        if msg.kind is Kind.ACK:
            power_w, subbands, msgs = self._ack_power_nr, self._ack_subbands_nr, self.acks
        elif self.M > 1:
            power_w, subbands, msgs = self._minislots[msg.device]
        else:
            power_w, subbands, msgs = self._power_nr, self._subbands_nr, self.msgs
        # radio messages carry power_w and subbands; the slot's row n is zero before
        lanes = msg.lanes
        if lanes is self.net.all_lanes:
            power_w[n] = cast(np.ndarray, msg.power_w)
            subbands[n] = cast(np.ndarray, msg.subbands)
        else:
            np.copyto(power_w[n], cast(np.ndarray, msg.power_w), where=lanes)
            np.copyto(subbands[n], cast(np.ndarray, msg.subbands), where=lanes[:, None])
        msgs[n] = msg
        self.net.trace.sent(msg)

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
        ipn = self._resolve(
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
                self.net.deliver(msg)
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
        out = []
        for (power_nr, subbands_nr, msgs), (gain_t, own_t, u) in zip(self._minislots, pairs):
            out.append(
                self._resolve(
                    power_nr.T, subbands_nr.transpose(1, 0, 2), msgs, gain_t, own_t, u, packet_bits, uses, keep_ipn
                )
            )
        self._close_pairs_slot()
        return out

    def _close_pairs_slot(self) -> None:
        """M > 1: deliver every pair's resolved messages, keep the slot's allocations for received_power
        (``slot_pairs``; pair 0's as ``slot_power_w`` / ``slot_subbands``) and open the next slot."""
        for _, _, msgs in self._minislots:
            for msg in msgs:
                if msg is not None:
                    self.net.deliver(msg)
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
        on sub-band l the transmitter of subnetwork j is the pair holding l, so the slot is resolved as
        that of M = 1 over the gains of those pairs (``pairs`` as :meth:`resolve_minislots`'), each
        pair's packet over its own sub-bands' blocks (b = D / (R_c L_m K)) at Pi channel uses. Returns
        the slot's interference plus noise (R, L, K, N) W, once per pair."""
        R, L, K, N = self.R, self.L, self.K, self.N
        dtype = pairs[0][0].dtype
        subs = [sub_nr.transpose(1, 0, 2) for _, sub_nr, _ in self._minislots]  # (R, N, L) each
        shares = [radio.subband_power(p_nr.T, sub, K, dtype) for (p_nr, _, _), sub in zip(self._minislots, subs)]
        p_sub = np.sum([ps for ps, _ in shares], axis=0)  # (R, L, N) W: the pairs' sub-bands are disjoint
        gain_t, own_t = pairs[0][0].copy(), pairs[0][1].copy()
        for m in range(1, self.M):
            holds = subs[m].transpose(0, 2, 1)  # (R, L, N): pair m of subnetwork j holds sub-band l
            np.copyto(gain_t, pairs[m][0], where=holds[:, :, None, None, :])  # by the transmitter j
            np.copyto(own_t, pairs[m][1], where=holds[:, :, None, :])  # by the receiving AP's own pair
        ipn = radio.interference_plus_noise_fast(gain_t, p_sub, self.noise_w)
        for m, ((_, _, msgs), sub, (_, n_used)) in enumerate(zip(self._minislots, subs, shares)):
            active = n_used > 0
            used_t = np.broadcast_to(sub.transpose(0, 2, 1)[:, :, None, :], (R, L, K, N))
            bits = cast(np.ndarray, radio.bits_per_block(packet_bits, n_used, self.params))
            u = pairs[m][2]
            if self.perfect:
                ok = active
            elif self.success is radio.success_per_block:
                ok = per_block_ok(own_t, p_sub, ipn, used_t, bits, self.channel_uses, u) & active
            else:
                eps = radio.bler_fast(own_t, p_sub, ipn, used_t, bits, self.channel_uses)
                ok = self.success(eps.transpose(0, 3, 1, 2), used_t.transpose(0, 3, 1, 2), u) & active
            self._settle(msgs, ok, own_t, p_sub, ipn, used_t)
        self._close_pairs_slot()
        return [ipn] * self.M

    def queued_subbands(self) -> np.ndarray:
        """(R, L) int: the transmitters queued on each sub-band in the running slot (every mini-slot)."""
        if self.M == 1:
            return self.subbands.sum(axis=1)
        return np.sum([sub.sum(axis=0) for _, sub, _ in self._minislots], axis=0)

    def _resolve(
        self,
        power_w: np.ndarray,
        subbands: np.ndarray,
        msgs: list[Message | None],
        gain_t: np.ndarray,
        own_t: np.ndarray,
        u: np.ndarray,
        packet_bits: int,
        channel_uses: float,
        keep_ipn: bool = True,
        lazy: bool = False,
        u_t: np.ndarray | None = None,
    ) -> np.ndarray | Callable[[], np.ndarray] | None:
        """SINR, BLER and success draws of one slot's transmitters (power_w (R, N) W, subbands (R, N, L));
        sets each message's ``delivered`` (and ``sinr_db`` when recording) and tells the trace. Returns the
        interference plus noise (R, L, K, N) W, or what computes it (``lazy``), or None (see :meth:`resolve`)."""
        R, L, K, N = self.R, self.L, self.K, self.N
        sub = subbands  # (R, N, L)
        p_sub, n_used = radio.subband_power(power_w, sub, K, gain_t.dtype)  # (R, L, N) W per block
        active = n_used > 0
        record = self.net.trace.recording
        noise_w = self.noise_w
        later = lazy and not record  # the whole ipn only if asked for

        def whole() -> np.ndarray:
            return radio.interference_plus_noise_fast(gain_t, p_sub, noise_w)  # (R, L, K, N)

        if self.perfect and not record and (later or not keep_ipn):
            ok = active
            for n, msg in enumerate(msgs):
                if msg is not None:
                    msg.delivered = msg.lanes & ok[:, n]
                    self.net.trace.received(msg)
            return whole if later else None
        used_t = np.broadcast_to(sub.transpose(0, 2, 1)[:, :, None, :], (R, L, K, N))
        at_used = (  # the slot needs its used blocks only, and they give the whole call's numbers
            (later or not keep_ipn)
            and not record
            and not self.perfect
            and self.success is radio.success_per_block
            and gain_t.flags.c_contiguous
            and radio.sequential_sum(p_sub)
        )
        idx = np.flatnonzero(used_t) if at_used else None
        if idx is not None and idx.size <= _GATHER_SHARE * used_t.size:
            ipn_used = radio.interference_plus_noise_at(gain_t, p_sub, noise_w, idx)
            bits = cast(np.ndarray, radio.bits_per_block(packet_bits, n_used, self.params))  # (R, N), inf where silent
            ok = per_block_ok(own_t, p_sub, None, used_t, bits, channel_uses, u, idx, ipn_used, u_t) & active
            self._settle(msgs, ok, own_t, p_sub, None, used_t)  # not recording: no SINR kept
            return whole if later else None
        ipn = whole()
        if self.perfect:
            ok = active
        elif self.success is radio.success_per_block:  # the paper's model, on the used blocks only
            bits = cast(np.ndarray, radio.bits_per_block(packet_bits, n_used, self.params))  # (R, N), inf where silent
            ok = per_block_ok(own_t, p_sub, ipn, used_t, bits, channel_uses, u, idx, u_t=u_t) & active  # a block used
        else:
            bits = cast(np.ndarray, radio.bits_per_block(packet_bits, n_used, self.params))  # (R, N), inf where silent
            eps = radio.bler_fast(own_t, p_sub, ipn, used_t, bits, channel_uses)
            ok = self.success(eps.transpose(0, 3, 1, 2), used_t.transpose(0, 3, 1, 2), u) & active
        self._settle(msgs, ok, own_t, p_sub, ipn, used_t)
        return ipn

    def _settle(self, msgs: list[Message | None], ok: np.ndarray, own_t, p_sub, ipn, used_t) -> None:
        """Each message's ``delivered`` from ``ok`` (R, N) bool, and when recording its ``sinr_db`` (R,)
        (the worst of its used blocks); the trace is told."""
        record = self.net.trace.recording
        if record:
            with np.errstate(divide="ignore"):
                sinr = np.where(used_t, radio.sinr_fast(own_t, p_sub, ipn), np.inf).min(axis=(1, 2))  # (R, N)
                sinr_db = 10 * np.log10(sinr)
        for n, msg in enumerate(msgs):
            if msg is None:
                continue
            msg.delivered = msg.lanes & ok[:, n]
            if record:
                msg.sinr_db = sinr_db[:, n]
            self.net.trace.received(msg)

    # ---- the actuators' ACKs ------------------------------------------------------------------
    def _new_ack_slot(self) -> None:
        self._ack_power_nr = np.zeros((self.N, self.R))
        self._ack_subbands_nr = np.zeros((self.N, self.R, self.L), bool)
        self.ack_power_w = self._ack_power_nr.T
        self.ack_subbands = self._ack_subbands_nr.transpose(1, 0, 2)
        self.acks: list[Message | None] = [None] * self.N

    def resolve_acks(self) -> list[Message | None]:
        """The UL slot's ACK part, resolved once per frame (the first AP to ask after the UL slot does
        it; later calls of the frame return the same). Per subnetwork n, its ACK (``delivered`` (R,)
        set) or None.

        Actuator m -> AP n over the DL link's gain, reversed (TDD reciprocity: ``gain_dl[r, m, n]``,
        AP n -> actuator m, this frame); interference from the other actuators' ACKs on the same blocks
        only (the ACK part follows the UL data, so ACKs and UL data do not overlap); BITS[ACK] bits
        over ``radio.ack_channel_uses`` channel uses per block; success draws from the stream
        ``ack_draws``, drawn every frame (docs/MODEL.md §8.2)."""
        frame = self.net.clock.frame
        if frame == self._ack_frame:
            return self._acks_done
        self._ack_frame = frame
        for r, g in enumerate(self._ack_rngs):
            g.random(out=self._ack_u[r])
        acks = self.acks
        if any(m is not None for m in acks):
            w = self.net.world
            gain_t = w.gain_dl_t.swapaxes(3, 4)  # (R, L, K, N_rx = AP, N_tx = actuator), zero diagonal
            self._resolve(
                self.ack_power_w,
                self.ack_subbands,
                acks,
                gain_t,
                w.own_dl_t,
                self._ack_u,
                BITS[Kind.ACK],
                self.ack_channel_uses,
            )
        self._acks_done = acks
        self._new_ack_slot()
        return acks

    # ---- sensing -----------------------------------------------------------------------------
    @property
    def ul_ipn(self) -> np.ndarray:
        """(R, N, L, K) W interference plus noise of the last UL slot (a view)."""
        return cast(np.ndarray, self.ul_ipn_t).transpose(0, 3, 1, 2)  # set once the first UL slot resolved

    def rssi(self, n: int) -> np.ndarray:
        """(R, L) W: interference plus noise summed over each sub-band's blocks at AP n, last UL slot
        (with M > 1 pairs: its mean over the M mini-slots; the slot's with a split of the sub-bands)."""
        if self.M > 1 and not self.split:
            slots = cast(list, self.ul_ipn_slots)
            return np.mean([ipn[:, :, :, n].sum(axis=2) for ipn in slots], axis=0)
        return cast(np.ndarray, self.ul_ipn_t)[:, :, :, n].sum(axis=2)

    def received_power(self, n: int) -> np.ndarray:
        """(R, N_tx, L) W received at AP n from every UL device in the last resolved slot, summed over
        each sub-band's blocks (0 from silent devices and from n's own)."""
        if self.M > 1:
            return self._received_pairs(n)
        p_sub, _ = radio.subband_power(self.slot_power_w, self.slot_subbands, self.K)  # (R, L, N) W per block
        rx = self.net.world.gain_ul[:, n].sum(axis=3) * p_sub.transpose(0, 2, 1)
        rx[:, n] = 0.0
        return rx

    def _received_pairs(self, n: int) -> np.ndarray:
        """:meth:`received_power` with M > 1 pairs: from subnetwork j, the mean over the mini-slots of
        what its pair m sent in mini-slot m (the slot's sum over its pairs with the sub-band split)."""
        gains = self.pair_gains(n).sum(axis=4)  # (R, M, N_tx, L)
        rx = np.zeros((self.R, self.N, self.L))
        for m, (power_w, subbands) in enumerate(self.slot_pairs):
            p_sub, _ = radio.subband_power(power_w, subbands, self.K)  # (R, L, N) W per block
            rx += gains[:, m] * p_sub.transpose(0, 2, 1)
        if not self.split:
            rx /= self.M
        rx[:, n] = 0.0
        return rx

    def link_gains(self, n: int) -> np.ndarray:
        """(R, N, L) linear UL gain from every sensor to AP n, averaged over each sub-band's blocks (with
        M > 1 pairs: from every subnetwork, averaged over its pairs too)."""
        if self.M > 1:
            return self.pair_gains(n).mean(axis=(1, 4))
        return self.net.world.gain_ul[:, n].mean(axis=3)

    def pair_gains(self, n: int) -> np.ndarray:
        """M > 1: (R, M, N_tx, L, K) linear UL gains into AP n from pair m of every subnetwork (its own
        pairs' at n), this frame."""
        out = []
        for gain_t, own_t, _ in self.net.world.pair_ul:
            g = gain_t[:, :, :, n, :].transpose(0, 3, 1, 2).copy()  # (R, N_tx, L, K), 0 at n
            g[:, n] = own_t[:, :, :, n]
            out.append(g)
        return np.stack(out, axis=1)

    # ---- reference signals (Seq Greedy) -----------------------------------------------------
    def send_reference(self, msg: Message) -> None:
        """A reference signal from subnetwork msg.subnet's UL device, active until the frame ends.

        Its event (:meth:`reference_event`) fires now in every lane, whether or not a listener will
        detect it: a listener that misses it goes on with what it heard."""
        msg.delivered = msg.lanes
        self._refs[msg.subnet] = msg
        self.net.trace.sent(msg)
        self.reference_event(msg.subnet).succeed(msg)

    def reference_event(self, n: int):
        """The event of subnetwork n's reference signal of this frame going on the air."""
        ev = self._ref_events.get(n)
        if ev is None:
            ev = self._ref_events[n] = self.net.env.event()
        return ev

    def _ref_rx(self, n: int) -> dict[int, np.ndarray]:
        """(R, L) W received at AP n from each active reference signal m != n on each of its sub-bands
        (power split evenly over the blocks of its sub-bands, summed over the sub-band's K blocks)."""
        gain = self.net.world.gain_ul[:, n]  # (R, N_tx, L, K)
        out = {}
        for m, msg in self._refs.items():
            if m == n:
                continue
            on = msg.subbands & msg.lanes[:, None]  # (R, L)
            power_w = cast(np.ndarray, msg.power_w)  # reference signals are radio messages
            p_sub, _ = radio.subband_power(power_w[:, None], on[:, None, :], self.K)  # (R, L, 1)
            out[m] = p_sub[:, :, 0] * gain[:, m].sum(axis=2)
        return out

    def reference_sinr(self, n: int) -> dict[int, np.ndarray]:
        """SINR (R,) linear of every active reference signal m != n at AP n (docs/MODEL.md §7.2):
        over m's sub-bands B_m, S = sum_{l in B_m} P_m,l and
        I = sum_{l in B_m} (sum_{m' != m, n} P_m',l + K sigma^2), P_m,l the power received from m on l
        (:meth:`_ref_rx`); 0 in lanes where m's signal does not exist."""
        rx = self._ref_rx(n)
        out = {}
        for m, msg in self._refs.items():
            if m == n:
                continue
            on = msg.subbands & msg.lanes[:, None]  # (R, L)
            interference = np.full((self.R, self.L), self.noise_w * self.K)
            for m2, p in rx.items():
                if m2 != m:
                    interference = interference + p
            signal = (rx[m] * on).sum(axis=1)
            ipn = (interference * on).sum(axis=1)
            with np.errstate(divide="ignore", invalid="ignore"):
                out[m] = np.where(on.any(axis=1), signal / ipn, 0.0)
        return out

    def references_detected(self, n: int) -> dict[int, np.ndarray]:
        """(R,) bool per active reference signal m != n: heard at AP n now, i.e. its SINR
        (:meth:`reference_sinr`) exceeds ``signalling.ref_detection_db``; a miss is recorded, and the
        trace counts the signal as not delivered in those lanes at the frame end."""
        if self.ref_detection_db == float("-inf"):
            return {m: msg.lanes for m, msg in self._refs.items() if m != n}
        threshold = 10 ** (self.ref_detection_db / 10) if self.ref_detection_db < float("inf") else float("inf")
        out = {}
        for m, sinr in self.reference_sinr(n).items():
            lanes = self._refs[m].lanes
            heard = lanes & (sinr > threshold)
            missed = lanes & ~heard
            if missed.any():
                prev = self._ref_missed.get(m)
                self._ref_missed[m] = missed if prev is None else prev | missed
            out[m] = heard
        return out

    def reference_power(self, n: int, wideband: bool = False) -> np.ndarray:
        """(R, L) W received at AP n from the active reference signals of other subnetworks: those it
        hears (all of them with the default ``signalling.ref_detection_db`` = -inf; a missed signal's
        power is absent), or all of them with ``signalling.ref_missed: sensed`` (detection is still
        resolved, for the trace: it only tells the listener who sent a signal).

        Per sub-band (default): power on that sub-band's blocks. ``wideband``: the authors' variant,
        every sub-band's gains from the subnetworks active on it summed, no noise.
        """
        gain = self.net.world.gain_ul[:, n]  # (R, N_tx, L, K)
        heard = None if self.ref_detection_db == float("-inf") else self.references_detected(n)
        if self.ref_missed_sensed:
            heard = None  # the energy of every signal on the air is sensed, heard or not
        out = np.zeros((self.R, self.L))
        for m, msg in self._refs.items():
            if m == n:
                continue
            on = msg.subbands & msg.lanes[:, None]  # (R, L)
            if heard is not None:
                on = on & heard[m][:, None]
            if wideband:
                out += on * gain[:, m].sum(axis=(1, 2))[:, None]
            else:
                power_w = cast(np.ndarray, msg.power_w)  # reference signals are radio messages
                p_sub, _ = radio.subband_power(power_w[:, None], on[:, None, :], self.K)  # (R, L, 1)
                out += p_sub[:, :, 0] * gain[:, m].sum(axis=2)
        if not wideband:
            out += self.noise_w * self.K
        return out

    def end_frame(self) -> None:
        """The frame's reference signals go off the air. With a finite ``ref_detection_db`` each is
        resolved in the trace: delivered in the lanes where no listener missed it, lost (reason
        ``sinr``) in the others."""
        if self.ref_detection_db != float("-inf"):
            for m, msg in self._refs.items():
                missed = self._ref_missed.get(m)
                if missed is None:
                    msg.delivered = msg.lanes
                    continue
                msg.delivered = msg.lanes & ~missed
                if (msg.lanes & missed).any():
                    self.net.trace.lost(msg, msg.lanes & missed, "sinr")
        self._refs.clear()
        self._ref_events.clear()
        self._ref_missed.clear()

    # ---- signalling, through the transports ---------------------------------------------------
    @staticmethod
    def _transports(net) -> tuple[list[Transport], dict[Kind, Transport]]:
        """One transport instance per transport name the scenario uses, and the one of each kind."""
        sig = net.scenario.signalling
        reg = registry()
        by_name: dict[str, set[Kind]] = {}
        for kind in TRANSPORTED:
            by_name.setdefault(sig.transport_for(kind.value), set()).add(kind)
        made = {name: reg.get(name)(net, sig.section(name), frozenset(kinds)) for name, kinds in by_name.items()}
        return list(made.values()), {k: t for t in made.values() for k in t.kinds}

    def can_bundle(self, kind: Kind) -> bool:
        """True where messages of ``kind`` posted at once may travel as one counted as ``copies``
        (``Message.copies``): ``kind``'s transport delivers every message whole
        (:attr:`netsim.engine.transport.Transport.whole`) and the trace records no rows (no message
        ids to keep apart)."""
        return self.transport_of[kind].whole and not self.net.trace.recording

    def post(self, msg: Message) -> None:
        """Send a signalling message (CHANNEL_REPORT, ALLOCATION, PARAMS) through its kind's transport."""
        now = int(self.net.env.now)
        msg.sent_us = now
        self.net.trace.sent(msg)
        self.transport_of[msg.kind].post(msg, now)

    def deliver_backhaul(self, frame: int) -> None:
        """Frame start: every transport steps, then its messages due now go to their nodes."""
        for t in self.transports:
            t.step(frame)
        for t in self.transports:
            for msg in t.deliver(frame):
                self.hand(msg)

    def hand(self, msg: Message) -> None:
        """Give a delivered signalling message (``msg.delivered`` (R,) set) to its node now; the
        trace counts the delivery and its delay (now minus the posting tick)."""
        self.net.trace.delivered(msg, cast(np.ndarray, msg.delivered), int(self.net.env.now) - msg.sent_us)
        self.net.deliver(msg)
