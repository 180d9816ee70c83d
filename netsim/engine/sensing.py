"""What an AP senses of the last UL slot: interference plus noise per block and per sub-band, the power
received from every UL device, and the UL link gains (docs/MODEL.md §7)."""

from __future__ import annotations

from typing import TYPE_CHECKING, cast

import numpy as np

from netsim.engine.slots import Slots
from netsim.physics import radio

if TYPE_CHECKING:
    from netsim.engine.host import WorldGains


class Sensing:
    """The sensing answers of a network at AP n, from its radio ``slots`` and this frame's ``world`` gains."""

    def __init__(self, slots: Slots, world: WorldGains):
        self.slots = slots
        self.world = world
        self.R, self.N, self.L, self.K, self.M = slots.R, slots.N, slots.L, slots.K, slots.M
        self._rssi_of: np.ndarray | None = None  # the UL slot's ipn that _rssi_all sums (one sum for all APs)
        self._rssi_all = np.empty(0)

    @property
    def ul_ipn(self) -> np.ndarray:
        """(R, N, L, K) W interference plus noise of the last UL slot (a view)."""
        return cast(np.ndarray, self.slots.ul_ipn_t).transpose(0, 3, 1, 2)  # set once the first UL slot resolved

    def rssi(self, n: int) -> np.ndarray:
        """(R, L) W: interference plus noise summed over each sub-band's blocks at AP n, last UL slot
        (with M > 1 pairs: its mean over the M mini-slots; the slot's with a split of the sub-bands)."""
        if self.M > 1 and not self.slots.split:
            slots = cast(list, self.slots.ul_ipn_slots)
            return np.mean([ipn[:, :, :, n].sum(axis=2) for ipn in slots], axis=0)
        ipn = cast(np.ndarray, self.slots.ul_ipn_t)
        if ipn is not self._rssi_of:  # every AP's sums of the slot at once (the same sums, in block order)
            self._rssi_of, self._rssi_all = ipn, ipn.sum(axis=2)  # (R, L, N)
        return self._rssi_all[:, :, n].copy()

    def received_power(self, n: int) -> np.ndarray:
        """(R, N_tx, L) W received at AP n from every UL device in the last resolved slot, summed over
        each sub-band's blocks (0 from silent devices and from n's own)."""
        if self.M > 1:
            return self._received_pairs(n)
        p_sub, _ = radio.subband_power(self.slots.slot_power_w, self.slots.slot_subbands, self.K)  # (R, L, N) W
        rx = self.world.gain_ul[:, n].sum(axis=3) * p_sub.transpose(0, 2, 1)
        rx[:, n] = 0.0
        return rx

    def _received_pairs(self, n: int) -> np.ndarray:
        """:meth:`received_power` with M > 1 pairs: from subnetwork j, the mean over the mini-slots of
        what its pair m sent in mini-slot m (the slot's sum over its pairs with the sub-band split)."""
        gains = self.pair_gains(n).sum(axis=4)  # (R, M, N_tx, L)
        rx = np.zeros((self.R, self.N, self.L))
        for m, (power_w, subbands) in enumerate(self.slots.slot_pairs):
            p_sub, _ = radio.subband_power(power_w, subbands, self.K)  # (R, L, N) W per block
            rx += gains[:, m] * p_sub.transpose(0, 2, 1)
        if not self.slots.split:
            rx /= self.M
        rx[:, n] = 0.0
        return rx

    def link_gains(self, n: int) -> np.ndarray:
        """(R, N, L) linear UL gain from every sensor to AP n, averaged over each sub-band's blocks (with
        M > 1 pairs: from every subnetwork, averaged over its pairs too)."""
        if self.M > 1:
            return self.pair_gains(n).mean(axis=(1, 4))
        return self.world.gain_ul[:, n].mean(axis=3)

    def pair_gains(self, n: int) -> np.ndarray:
        """M > 1: (R, M, N_tx, L, K) linear UL gains into AP n from pair m of every subnetwork (its own
        pairs' at n), this frame."""
        out = []
        for gain_t, own_t, _ in self.world.pair_ul:
            g = gain_t[:, :, :, n, :].transpose(0, 3, 1, 2).copy()  # (R, N_tx, L, K), 0 at n
            g[:, n] = own_t[:, :, :, n]
            out.append(g)
        return np.stack(out, axis=1)
