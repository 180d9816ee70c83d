"""One radio slot resolved: per-block power split, interference plus noise, SINR, finite-blocklength
BLER and success draws (netsim/physics/radio.py), then each message settled (its ``delivered`` mask,
its SINR when recording, the trace told)."""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, cast

import numpy as np

from netsim.engine.block_success import per_block_ok
from netsim.engine.message import Message
from netsim.physics import radio

if TYPE_CHECKING:
    from netsim.engine.host import MediumHost

# the used blocks' interference alone only where they are at most this share of the slot's blocks (gathering
# them costs more per block than the whole einsum: a protocol on every sub-band is cheaper in one call)
_GATHER_SHARE = 0.6
# ... and this share where each block's gain matrix is transposed (the ACKs' ``gain_dl_t.swapaxes(3, 4)``): its rows
# are gathered column by column, at about twice the cost, while the whole einsum costs the same
_GATHER_SHARE_TRANSPOSED = 0.3


class Resolver:
    """Resolves the slots of one network (R lanes, N transmitters, L sub-bands of K blocks) by the
    host's success model (``radio.success``), radio parameters and perfect-channel flag."""

    def __init__(self, host: MediumHost):
        self.R, self.N, self.L, self.K = host.R, host.N, host.L, host.K
        self.trace = host.trace
        self.params = host.radio_params
        self.noise_w = self.params.noise_per_block_w
        self.arithmetic = np.dtype(self.params.arithmetic)  # the BLER's (radio.arithmetic)
        self.success = radio.SUCCESS.get(host.radio.success)
        self.perfect = host.perfect_channel

    def resolve(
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
        interference plus noise (R, L, K, N) W, or what computes it (``lazy``), or None
        (:meth:`netsim.engine.slots.Slots.resolve`)."""
        R, L, K, N = self.R, self.L, self.K, self.N
        sub = subbands  # (R, N, L)
        p_sub, n_used = radio.subband_power(power_w, sub, K, gain_t.dtype)  # (R, L, N) W per block
        active = n_used > 0
        record = self.trace.recording
        noise_w = self.noise_w
        later = lazy and not record  # the whole ipn only if asked for

        def whole() -> np.ndarray:
            return radio.interference_plus_noise_fast(gain_t, p_sub, noise_w)  # (R, L, K, N)

        if self.perfect and not record and (later or not keep_ipn):
            ok = active
            for n, msg in enumerate(msgs):
                if msg is not None:
                    msg.delivered = msg.lanes & ok[:, n]
                    self.trace.received(msg)
            return whole if later else None
        used_t = np.broadcast_to(sub.transpose(0, 2, 1)[:, :, None, :], (R, L, K, N))
        at_used = (  # the slot needs its used blocks only, and they give the whole call's numbers
            (later or not keep_ipn)
            and not record
            and not self.perfect
            and self.success is radio.success_per_block
            and radio.block_matrices(gain_t)
            and radio.sequential_sum(p_sub)
        )
        idx = np.flatnonzero(used_t) if at_used else None
        share = _GATHER_SHARE if gain_t.flags.c_contiguous else _GATHER_SHARE_TRANSPOSED
        if idx is not None and idx.size <= share * used_t.size:
            ipn_used = radio.interference_plus_noise_at(gain_t, p_sub, noise_w, idx)
            bits = cast(np.ndarray, radio.bits_per_block(packet_bits, n_used, self.params))  # (R, N), inf where silent
            ok = per_block_ok(own_t, p_sub, None, used_t, bits, channel_uses, u, idx, ipn_used, u_t, self.arithmetic)
            ok &= active
            self.settle(msgs, ok, own_t, p_sub, None, used_t)  # not recording: no SINR kept
            return whole if later else None
        ipn = whole()
        if self.perfect:
            ok = active
        elif self.success is radio.success_per_block:  # the paper's model, on the used blocks only
            bits = cast(np.ndarray, radio.bits_per_block(packet_bits, n_used, self.params))  # (R, N), inf where silent
            ok = per_block_ok(own_t, p_sub, ipn, used_t, bits, channel_uses, u, idx, u_t=u_t, precision=self.arithmetic)
            ok &= active  # a block used
        else:
            bits = cast(np.ndarray, radio.bits_per_block(packet_bits, n_used, self.params))  # (R, N), inf where silent
            eps = radio.bler_fast(own_t, p_sub, ipn, used_t, bits, channel_uses, self.arithmetic)
            ok = self.success(eps.transpose(0, 3, 1, 2), used_t.transpose(0, 3, 1, 2), u) & active
        self.settle(msgs, ok, own_t, p_sub, ipn, used_t)
        return ipn

    def ok(
        self,
        own_t: np.ndarray,
        p_sub: np.ndarray,
        ipn: np.ndarray,
        used_t: np.ndarray,
        bits: np.ndarray,
        channel_uses: float,
        u: np.ndarray,
        active: np.ndarray,
    ) -> np.ndarray:
        """(R, N) bool: the packets received, by the success model, of transmitters sending over the used
        blocks ``used_t`` (R, L, K, N) with interference plus noise ``ipn`` (R, L, K, N) W (``active`` (R, N):
        a block used)."""
        if self.perfect:
            return active
        if self.success is radio.success_per_block:
            return per_block_ok(own_t, p_sub, ipn, used_t, bits, channel_uses, u, precision=self.arithmetic) & active
        eps = radio.bler_fast(own_t, p_sub, ipn, used_t, bits, channel_uses, self.arithmetic)
        return self.success(eps.transpose(0, 3, 1, 2), used_t.transpose(0, 3, 1, 2), u) & active

    def settle(self, msgs: list[Message | None], ok: np.ndarray, own_t, p_sub, ipn, used_t) -> None:
        """Each message's ``delivered`` from ``ok`` (R, N) bool, and when recording its ``sinr_db`` (R,)
        (the worst of its used blocks); the trace is told."""
        record = self.trace.recording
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
            self.trace.received(msg)
