"""The parent cell's radio links: each AP's UL link to the parent controller and DL link from it.

The parent controller sits at one position in the hall; its cell is on its own carrier, so the
links see noise only (no interference with the subnetworks' sub-bands). Each link uses the
scenario's own channel models (docs/MODEL.md §4, §8 "The air transport"): the InF-SL path loss by
LOS state (:meth:`netsim.physics.channel.Channel.pathloss_db`), the LOS model (its own draws, stream
"parent_los"), the shadowing of the same per-episode field as the subnetworks' links (the channel's
shadowing model's ``field_at`` at the parent's position) and the registered fading model per
frequency block (its own streams, "parent_fading_ul" and "parent_fading_dl"). Pure numpy: computed
once per frame in the World and shared by every protocol's network (common random numbers).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

import numpy as np

from netsim.physics.channel import FADING, LOS, Channel, link_distance

__all__ = ["PURPOSES", "ParentLink", "air_section", "parent_position"]

# the random-stream purposes of the parent links (appended to netsim.core.rng.PURPOSES)
PURPOSES = ("parent_los", "parent_fading_ul", "parent_fading_dl")
_LN10_OVER_10 = math.log(10.0) / 10.0


def air_section(sc):
    """The scenario's ``signalling.air`` section if some signalling kind uses the ``air`` transport,
    else None (read lazily: a scenario without a ``signalling`` section uses no air transport)."""
    sig = getattr(sc, "signalling", None)
    if sig is None:
        return None
    names = {getattr(sig, "transport", None), *dict(getattr(sig, "kinds", None) or {}).values()}
    return getattr(sig, "air", None) if "air" in names else None


def parent_position(position_m: Sequence[float] | None, factory_size_m: float) -> np.ndarray:
    """The parent controller's position (2,) m: ``position_m``, or the hall's centre if None."""
    if position_m is None:
        return np.full(2, 0.5 * factory_size_m)
    return np.asarray(position_m, dtype=float)


class ParentLink:
    """UL (AP n -> parent) and DL (parent -> AP n) channel of the parent cell in R lanes.

    ``channel``: the World's :class:`Channel` (its settings, path loss and shadowing field are
    reused); ``position_m`` (2,) m, inside the hall; ``n_blocks``: B frequency blocks of the pool
    (each fades on its own); ``rngs``: purpose -> R generators for each name in :data:`PURPOSES`.

    ``step(ap)`` with this frame's AP positions (R, N, 2) m returns ``(gain_ul, gain_dl)``, each
    (R, N, B) linear power gain (new arrays each frame, the channel's dtype): 10^(-(PL + S) / 10)
    times the fading factor of each block. After a step, diagnostics (R, N): ``d`` (m), ``los_ul``,
    ``los_dl`` (bool), ``loss_ul_db``, ``loss_dl_db`` (PL + S, dB).
    """

    def __init__(
        self,
        channel: Channel,
        position_m: np.ndarray,
        n_blocks: int,
        rngs: Mapping[str, Sequence[np.random.Generator]],
    ):
        self.channel = channel
        p = channel.params
        R, N, B = channel.n_lanes, channel.n_subnets, int(n_blocks)
        self.shape = (R, N, B)
        self.position = np.asarray(position_m, dtype=float).reshape(2)
        self._pos = np.broadcast_to(self.position, (R, 1, 2))
        self.los_model = LOS.get(p.los)(p, (R, N, 1), rngs["parent_los"])
        fading = FADING.get(p.fading)
        self.fading_ul = fading(p, (R, N, 1, 1, B), rngs["parent_fading_ul"])
        self.fading_dl = fading(p, (R, N, 1, 1, B), rngs["parent_fading_dl"])
        self.f_parent = channel.shadowing_model.field_at(np.ascontiguousarray(self._pos))  # (R, 1), fixed

    def step(self, ap: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """This frame's (gain_ul, gain_dl), each (R, N, B) linear, from the AP positions (R, N, 2) m."""
        ch = self.channel
        d = link_distance(ap, self._pos)  # (R, N, 1): AP n <-> parent (symmetric)
        los_ul, los_dl = self.los_model(d, d)
        f_ap = ch.shadowing_model.field_at(ap)  # (R, N)
        out = []
        for los, fad in ((los_ul, self.fading_ul), (los_dl, self.fading_dl)):
            loss = ch.pathloss_db(d, los) + ch.shadowing_model.link_db(f_ap, self.f_parent, d, los)
            gain = fad.step().reshape(self.shape)
            gain *= np.exp(loss * -_LN10_OVER_10).astype(gain.dtype)
            out.append((loss[..., 0], gain))
        (self.loss_ul_db, gain_ul), (self.loss_dl_db, gain_dl) = out
        self.d, self.los_ul, self.los_dl = d[..., 0], los_ul[..., 0], los_dl[..., 0]
        return gain_ul, gain_dl
