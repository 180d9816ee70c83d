"""The reference signals of Seq Greedy (docs/MODEL.md §7.2): on the air from their sending until the
frame ends, heard by a listener where their SINR exceeds ``signalling.ref_detection_db``, and the power
a listener senses of them."""

from __future__ import annotations

from typing import TYPE_CHECKING, cast

import numpy as np

from netsim.engine.message import Message
from netsim.physics import radio

if TYPE_CHECKING:
    import simpy

    from netsim.engine.host import MediumHost


class References:
    """The reference signals of the running frame of a network over ``host``."""

    def __init__(self, host: MediumHost):
        self.host = host
        self.R, self.L, self.K = host.R, host.L, host.K
        self.noise_w = host.radio_params.noise_per_block_w
        self._refs: dict[int, Message] = {}
        self._events: dict[int, simpy.Event] = {}
        # reference signals are heard where their SINR exceeds this (dB; -inf: always, as before)
        self.detection_db = float(host.signalling.ref_detection_db)
        self._missed: dict[int, np.ndarray] = {}  # m -> (R,) lanes where a listener missed m's signal
        # a missed reference signal's power still reaches the listener (signalling.ref_missed)
        self.missed_sensed = host.signalling.missed_references_sensed()

    def send(self, msg: Message) -> None:
        """A reference signal from subnetwork msg.subnet's UL device, active until the frame ends.

        Its event (:meth:`event`) fires now in every lane, whether or not a listener will
        detect it: a listener that misses it goes on with what it heard."""
        msg.delivered = msg.lanes
        self._refs[msg.subnet] = msg
        self.host.trace.sent(msg)
        self.event(msg.subnet).succeed(msg)

    def event(self, n: int) -> simpy.Event:
        """The event of subnetwork n's reference signal of this frame going on the air."""
        ev = self._events.get(n)
        if ev is None:
            ev = self._events[n] = self.host.event()
        return ev

    def _ref_rx(self, n: int) -> dict[int, np.ndarray]:
        """(R, L) W received at AP n from each active reference signal m != n on each of its sub-bands
        (power split evenly over the blocks of its sub-bands, summed over the sub-band's K blocks)."""
        gain = self.host.world.gain_ul[:, n]  # (R, N_tx, L, K)
        out = {}
        for m, msg in self._refs.items():
            if m == n:
                continue
            on = msg.subbands & msg.lanes[:, None]  # (R, L)
            power_w = cast(np.ndarray, msg.power_w)  # reference signals are radio messages
            p_sub, _ = radio.subband_power(power_w[:, None], on[:, None, :], self.K)  # (R, L, 1)
            out[m] = p_sub[:, :, 0] * gain[:, m].sum(axis=2)
        return out

    def sinr(self, n: int) -> dict[int, np.ndarray]:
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

    def detected(self, n: int) -> dict[int, np.ndarray]:
        """(R,) bool per active reference signal m != n: heard at AP n now, i.e. its SINR
        (:meth:`sinr`) exceeds ``signalling.ref_detection_db``; a miss is recorded, and the
        trace counts the signal as not delivered in those lanes at the frame end."""
        if self.detection_db == float("-inf"):
            return {m: msg.lanes for m, msg in self._refs.items() if m != n}
        threshold = 10 ** (self.detection_db / 10) if self.detection_db < float("inf") else float("inf")
        out = {}
        for m, sinr in self.sinr(n).items():
            lanes = self._refs[m].lanes
            heard = lanes & (sinr > threshold)
            missed = lanes & ~heard
            if missed.any():
                prev = self._missed.get(m)
                self._missed[m] = missed if prev is None else prev | missed
            out[m] = heard
        return out

    def power(self, n: int, wideband: bool = False) -> np.ndarray:
        """(R, L) W received at AP n from the active reference signals of other subnetworks: those it
        hears (all of them with the default ``signalling.ref_detection_db`` = -inf; a missed signal's
        power is absent), or all of them with ``signalling.ref_missed: sensed`` (detection is still
        resolved, for the trace: it only tells the listener who sent a signal).

        Per sub-band (default): power on that sub-band's blocks. ``wideband``: the authors' variant,
        every sub-band's gains from the subnetworks active on it summed, no noise.
        """
        gain = self.host.world.gain_ul[:, n]  # (R, N_tx, L, K)
        heard = None if self.detection_db == float("-inf") else self.detected(n)
        if self.missed_sensed:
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
        if self.detection_db != float("-inf"):
            for m, msg in self._refs.items():
                missed = self._missed.get(m)
                if missed is None:
                    msg.delivered = msg.lanes
                    continue
                msg.delivered = msg.lanes & ~missed
                if (msg.lanes & missed).any():
                    self.host.trace.lost(msg, msg.lanes & missed, "sinr")
        self._refs.clear()
        self._events.clear()
        self._missed.clear()
