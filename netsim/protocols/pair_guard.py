"""CADIC with a close-pair guard (registry ``pair_guard``; not in the paper; docs/MODEL.md §7.11).

CADIC (``netsim.protocols.cadic``: χ̂ from ``protocol.pair_guard.chi``, power g_p(χ̂), count g_L̄(χ̂), the
running-mean RSSI ranking), plus one rule on the sub-bands: after every UL slot the AP keeps the L RSSI
values it senses for CADIC anyway (no further sensing); a sub-band whose last value is above
``guard_dbm`` carries a neighbour close enough to break its links, and the AP keeps off it:

- the guarded sub-bands go to the end of the ranking (CADIC's order within each part), and the AP takes
  min(g_L̄(χ̂), max(1, unguarded)) sub-bands: it never takes a guarded one unless all are guarded (then
  one, by CADIC's order);
- a guarded sub-band that the AP is on now holds a co-channel pair: both APs sense each other, so both
  would leave it, maybe for the same sub-band. Each leaves with probability ``leave_probability`` per
  frame (one uniform byte per lane, AP and frame, pre-drawn in ``setup``; a stayer treats the sub-band
  as unguarded), so the pair separates in a geometric number of frames.

Frame 0 (nothing sensed) and lanes without PARAMS are CADIC's. The guard's parameters travel in the
PARAMS with CADIC's. Costs: CADIC's (L RSSI_SENSE per AP per frame, one PARAMS per AP); no message.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING, Any, cast

import numpy as np
from pydantic import Field

from netsim.protocols.base import PROTOCOLS
from netsim.protocols.cadic import Cadic, subband_policy
from netsim.protocols.cadic_arm import CadicArm, CadicArmParams
from netsim.protocols.space import Dim, cadic_dims

if TYPE_CHECKING:
    from netsim.engine.context import APContext, Setting


class PairGuardParams(CadicArmParams):
    """Section ``protocol.pair_guard``: CADIC's (the paper's defaults; ``min_power_dbm`` is not read) and
    the guard's (docs/MODEL.md §7.11)."""

    guard_dbm: float = Field(
        -60.0,
        description="an AP keeps off a sub-band whose sensed interference plus noise was above this in the last "
        "UL slot (a close neighbour on it)",
        json_schema_extra={"unit": "dBm"},
    )
    leave_probability: float = Field(
        0.5, gt=0, le=1, description="per frame, an AP on a guarded sub-band leaves it with this probability"
    )

    @classmethod
    def search_space(cls, scenario) -> tuple:
        """CADIC's k0, k1, thresholds, then guard_dbm in [-95, -30] dBm and leave_probability in
        [0.05, 1]; all per lane."""
        return cadic_dims(scenario.radio.n_subbands - 1) + (
            Dim("guard_dbm", "guard_dbm", low=-95.0, high=-30.0),
            Dim("leave_probability", "leave_probability", low=0.05, high=1.0),
        )


def guarded_bands(
    positions: np.ndarray,
    n_bands: np.ndarray,
    last_w: np.ndarray,
    guard_w,
    current: np.ndarray,
    leave: np.ndarray,
) -> np.ndarray:
    """(R, L) bool: the guard's sub-bands. positions (R, L) CADIC's rank positions; n_bands (R,) g_L̄;
    last_w (R, L) W the last sensed RSSI; guard_w scalar or (R,) W; current (R, L) bool the sub-bands
    held; leave (R,) bool a guarded held sub-band is left this frame."""
    L = positions.shape[1]
    guard = last_w > np.asarray(guard_w, float).reshape(-1, 1)
    guard &= ~(current & ~leave[:, None])  # a stayer keeps its own guarded sub-band in play
    order = np.argsort(guard * L + positions, axis=1, kind="stable")
    pos = np.argsort(order, axis=1, kind="stable")
    free = L - guard.sum(axis=1)
    return subband_policy(pos, np.minimum(n_bands, np.maximum(free, 1)))


@PROTOCOLS.register("pair_guard")
class PairGuard(CadicArm):
    """CADIC whose APs keep off a sub-band on which they sensed a neighbour above ``guard_dbm``.
    Per-lane parameters: CADIC's, guard_dbm (R,) and leave_probability (R,)."""

    display_name = "CADIC + pair guard"
    short_name = "CADIC-G"
    colour = "goldenrod"
    section = "pair_guard"
    Params = PairGuardParams

    lane_param_shapes = {**Cadic.lane_param_shapes, "guard_dbm": ("R",), "leave_probability": ("R",)}
    max_devices = 64  # CADIC's with several pairs; the guard reads the same L RSSI values (docs/MODEL.md §7.11)

    def __init__(self, setting: Setting, lane_params: Mapping[str, Any] | None = None):
        super().__init__(setting, lane_params)
        cfg = cast(PairGuardParams, self.params)
        self.payload.update({"guard_dbm": float(cfg.guard_dbm), "leave_probability": float(cfg.leave_probability)})
        self.payload.update(self.lane_values)
        if self.fallback is not None:  # lanes without PARAMS are CADIC's: no guard
            self.fallback = {**self.fallback, "guard_dbm": float("inf"), "leave_probability": 1.0}

    def setup(self, rngs: list[np.random.Generator], R: int, N: int, L: int, frames: int) -> dict[str, np.ndarray]:
        draws = super().setup(rngs, R, N, L, frames)  # CADIC's initial sub-bands first, from each lane's stream
        draws["leave_byte"] = np.stack([g.integers(0, 256, size=(N, frames), dtype=np.uint8) for g in rngs])
        return draws

    def _bands(self, ctx: APContext, positions: np.ndarray, n_bands: np.ndarray) -> np.ndarray:
        st = ctx.state
        last = st.get("last_rssi")
        if last is None:  # frame 0: nothing sensed yet
            return subband_policy(positions, n_bands)
        prm = st.get("params")
        if prm is None:  # no PARAMS in any lane yet: CADIC's
            return subband_policy(positions, n_bands)
        guard_dbm = np.asarray(prm["guard_dbm"], float)
        if st.get("have") is not None:  # lanes still without PARAMS: no guard
            guard_dbm = np.where(st["have"], guard_dbm, np.inf)
        guard_w = 10 ** (guard_dbm / 10) / 1000
        byte = ctx.draws("leave_byte")[:, ctx.n, ctx.frame]
        leave = byte < 256 * np.asarray(prm["leave_probability"], float)
        return guarded_bands(positions, n_bands, last, guard_w, ctx.subbands, leave)

    def after_ul(self, ctx: APContext) -> None:
        ipn = ctx.sense_rssi()  # (R, L) W: CADIC's L sensing operations, kept for the guard
        st = ctx.state
        s = st.get("ipn_sum")
        st["ipn_sum"] = ipn.copy() if s is None else s + ipn
        st["n_sensed"] = st.get("n_sensed", 0) + 1
        st["last_rssi"] = ipn
