"""CADIC with a device-side χ (registry ``cadic_dchi``; not in the paper; docs/MODEL.md §7.10).

CADIC's policy (``netsim.protocols.cadic``: g_p, g_L̄ and the AP's RSSI ranking), split between the AP and its
sensor. The sensor measures its own plant, so it knows the plant's cost χ in every frame, also when its
uplink is lost; the AP knows only what reaches it. Which decision uses which χ:

- **UL** (the sensor, ``device_decide``, at the UL slot's start): power g_p(χ) and sub-band count
  g_L̄(χ) from the plant's true χ at the frame start (``DeviceContext.own_cost``), taking the first
  g_L̄(χ) sub-bands of the ranking its AP sent in this frame's GRANT. The sensor puts χ in its packet,
  quantised to ``chi_bytes`` (2: float16, above 65504 it is +inf, the policy's saturated limit; 4:
  float32); every UL packet of the network is that much longer (D + chi_bytes bytes), so its BLER pays
  for the field.
- **DL** (the AP, after the UL slot): g_p and g_L̄ of the last χ it received in a packet (this frame's
  where the UL was delivered, else the newest earlier one; +inf before the first: P_max on every
  sub-band), on the same ranking.
- **The GRANT's own allocation** (the AP, at the frame start; what the ACK part uses when ACKs are on):
  the policy of the last χ received before this frame's UL.
- The ranking is CADIC's (the running mean of the L RSSI values the AP senses after every UL slot).
  The GRANT carries it, ceil(log2 L!) bits (3 at L = 3), and, in a frame where the AP took new PARAMS,
  the parameters (BITS[PARAMS] more bits): the sensor runs the parameters its AP holds, and the χ̂ =
  +inf default (P_max on every sub-band) where its AP holds none. ``protocol.cadic_dchi.chi`` is
  ``true`` only: no other χ is read.

With M > 1 devices per subnetwork (docs/MODEL.md §2.1): each device n.m decides from its own χ (in
its mini-slot, or within its share of the grant with the sub-band split) and sends it; the AP keeps each
device's last received χ (R, M) and its part reads the largest.

So where every UL is delivered, the UL is CADIC's with χ true and the DL CADIC's with χ true up to the
quantisation. Costs: CADIC's L RSSI_SENSE per AP per frame and its PARAMS, the longer UL packet and
GRANT bits (all counted by the trace); no other message.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import TYPE_CHECKING, Any, Literal, cast

import numpy as np
from pydantic import Field

from netsim.engine.message import BITS, Kind
from netsim.protocols.base import PROTOCOLS
from netsim.protocols.cadic import n_subbands_policy, power_policy, subband_policy
from netsim.protocols.cadic_arm import CadicArm, CadicArmParams

if TYPE_CHECKING:
    from netsim.engine.context import APContext, DeviceContext, Setting


class CadicDchiParams(CadicArmParams):
    """Section ``protocol.cadic_dchi``: CADIC's k0, k1 and thresholds (the paper's defaults), the χ the
    sensor reads and the size of the χ field in the UL packet (docs/MODEL.md §7.10)."""

    chi: Literal["true"] = Field("true", description="the sensor's χ: its plant's true cost (the only value)")
    chi_bytes: Literal[2, 4] = Field(
        2,
        description="bytes the χ field adds to every UL packet: 2 (float16) or 4 (float32)",
        json_schema_extra={"unit": "B"},
    )


def rank_bits(L: int) -> int:
    """Bits of a ranking of L sub-bands in the GRANT: ceil(log2 L!)."""
    return math.ceil(math.log2(math.factorial(L))) if L > 1 else 0


@PROTOCOLS.register("cadic_dchi")
class CadicDchi(CadicArm):
    """CADIC whose sensor sets its own UL power and sub-bands from its plant's true χ and sends χ in its
    packet; the AP's DL uses the last χ received. Per-lane parameters as CADIC's."""

    display_name = "CADIC (device χ)"
    short_name = "CADIC-D"
    colour = "darkgreen"
    section = "cadic_dchi"
    Params = CadicDchiParams

    device_decides = True
    max_devices = 64  # each device decides from its own χ, the AP from the largest received (docs/MODEL.md §2.1)

    def __init__(self, setting: Setting, lane_params: Mapping[str, Any] | None = None):
        super().__init__(setting, lane_params)
        cfg = cast(CadicDchiParams, self.params)
        self.needs_prediction = self.needs_ack = False
        self.ul_extra_bytes = int(cfg.chi_bytes)
        self.chi_dtype = np.float16 if cfg.chi_bytes == 2 else np.float32
        self.rank_bits = rank_bits(self.setting.L)

    # ---- the AP -------------------------------------------------------------------------------
    def _chi(self, ctx: APContext) -> np.ndarray:
        """(R,) the last χ received in a UL packet (+inf before the first); with M > 1 devices the largest
        of theirs (+inf until each one's first)."""
        chi = ctx.state.get("chi_rx")  # (R, M)
        return np.full(ctx.R, np.inf) if chi is None else chi.max(axis=1)

    def _bands(self, ctx: APContext, positions: np.ndarray, n_bands: np.ndarray) -> np.ndarray:
        ctx.state["pos"] = positions  # the frame's ranking, told to the device and used for the DL
        return subband_policy(positions, n_bands)

    def decide(self, ctx: APContext) -> None:
        st = ctx.state
        before = (st.get("params"), st.get("have"))
        st["pos"] = None
        super().decide(ctx)
        prm, have = st.get("params"), st.get("have")
        new = prm is not before[0] or have is not before[1]
        ctx.tell_device((st["pos"], prm, have), self.rank_bits + (BITS[Kind.PARAMS] if new else 0))

    def after_ul(self, ctx: APContext) -> None:
        super().after_ul(ctx)  # CADIC's L RSSI sensing operations
        got, extras = ctx.uplinks()  # (R, M), M packets' χ (None: no packet)
        st = ctx.state
        if not got.any():
            return
        inf = np.full(ctx.R, np.inf)
        chi = np.stack([inf if e is None else np.asarray(e, float) for e in extras], axis=1)
        old = st.get("chi_rx")
        st["chi_rx"] = np.where(got, chi, np.full_like(chi, np.inf) if old is None else old)
        if st["pos"] is None:  # CADIC's frame start found no parameters: its χ̂ = +inf allocation stands
            return
        power, bands = self._policy(self._chi(ctx), st.get("params"), st["pos"], st.get("have"), ctx.p_max_w, ctx.L)
        ctx.allocate(power, bands)  # the DL's

    @staticmethod
    def _policy(
        chi: np.ndarray,
        prm: Mapping[str, Any] | None,
        pos: np.ndarray | None,
        have: np.ndarray | None,
        p_max_w: float,
        L: int,
    ) -> tuple[np.ndarray, np.ndarray]:
        """(power (R,) W, sub-bands (R, L)) of CADIC's policy at χ (R,), the χ̂ = +inf default (P_max on
        every sub-band) where ``have`` (R,) is False and in every lane where ``prm`` or ``pos`` is None (no
        lane holds parameters), so a lane's allocation does not depend on the others'."""
        if prm is None or pos is None:
            return np.full(len(chi), p_max_w), np.ones((len(chi), L), bool)
        power = power_policy(chi, p_max_w, prm["k0"], prm["k1"])
        bands = subband_policy(pos, n_subbands_policy(chi, prm["thresholds"]))
        if have is not None:
            power = np.where(have, power, p_max_w)
            bands = bands | ~have[:, None]
        return power, bands

    # ---- the sensor ---------------------------------------------------------------------------
    def device_decide(self, dctx: DeviceContext) -> None:
        chi = dctx.own_cost()
        with np.errstate(over="ignore"):
            dctx.put_in_packet(chi.astype(self.chi_dtype))
        note = dctx.note()
        pos, prm, have = (None, None, None) if note is None else note
        if dctx.split:
            self._decide_share(dctx, chi, pos, prm, have)
            return
        dctx.allocate(*self._policy(chi, prm, pos, have, dctx.p_max_w, dctx.L))

    def _decide_share(self, dctx: DeviceContext, chi: np.ndarray, pos, prm, have) -> None:
        """With the sub-band split: of its share of the grant (``dctx.subbands`` (R, L)), the device takes
        the g_L̄(χ) best ranked, at g_p(χ) times its share of the granted sub-bands (L_m / L, as the split
        shares the AP's power); its share of the GRANT as it is where its AP holds no parameters."""
        if prm is None or pos is None:
            return
        share = np.asarray(dctx.subbands, bool)
        power, bands = self._policy(chi, prm, pos, have, dctx.p_max_w, dctx.L)
        order = np.argsort(np.where(share, pos, dctx.L), axis=1, kind="stable")
        in_share = np.argsort(order, axis=1, kind="stable")  # (R, L): rank among the share first
        mine = share & (in_share < bands.sum(axis=1)[:, None])
        n_grant = np.asarray(dctx.grant()[1], bool).sum(axis=1)
        dctx.allocate(power * share.sum(axis=1) / np.maximum(n_grant, 1), mine)
