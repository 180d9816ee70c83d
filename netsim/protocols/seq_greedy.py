"""Sequential Greedy distributed sub-band selection (Paper: Benchmarks, after Bagheri 2024; docs/MODEL.md §7.2).

Every ``period_frames`` frames (from frame 0), within that frame's decision phase, the subnetworks
decide one after another in the fixed order 0, 1, ..., N-1. Subnetwork i > 0 waits until the
reference signal of subnetwork i-1 is on the air, then senses the power the reference signals already
on the air put on each sub-band (L sensing operations; plus noise per sub-band by default, or the
authors' wideband sum without noise, ``interference: wideband``, docs/MODEL.md §11), takes the
least-interfered sub-band (ties to the lowest index, so the first L subnetworks take distinct
sub-bands) and sends its own reference signal on it, at P_max. The reference signals stay on the air
until the frame's decision phase is over (the engine clears them at the frame end).

A listener hears a reference signal only in the lanes where its SINR at the listener's AP exceeds
``signalling.ref_detection_db`` (default -inf: every signal is heard; docs/MODEL.md §7.2): a missed
signal's power is absent from what it senses. Subnetwork i's wait ends when i-1's signal goes on the
air, heard or not (the end of i-1's reference slot), so a missed signal never stalls the sequence; with
nothing heard a subnetwork picks as if alone (the least noisy sub-band: ties to the lowest index).

Allocation: P_max on the one chosen sub-band, held until the next period.

Costs per period (counted by the engine): N REF_SIGNAL messages and N L RSSI_SENSE operations, i.e.
L per subnetwork, but the round-robin makes subnetwork i wait for the i subnetworks before it: the
total sensing (and the decision latency) grows linearly with N.
"""

from __future__ import annotations

from collections.abc import Generator, Mapping
from typing import TYPE_CHECKING, Any, Literal

import numpy as np
from pydantic import Field

from netsim.protocols.base import PROTOCOLS, Protocol, ProtocolParams, one_hot
from netsim.protocols.space import period_dim

if TYPE_CHECKING:
    from netsim.engine.context import APContext, Setting


class SeqGreedyParams(ProtocolParams):
    """Section ``protocol.seq_greedy`` (docs/MODEL.md §7.2)."""

    period_frames: int = Field(10, gt=0, description="allocation period", json_schema_extra={"unit": "frames"})
    interference: Literal["per_subband", "wideband"] = Field(
        "per_subband", description="sensed power: per sub-band plus noise, or the authors' wideband sum"
    )

    def period(self) -> int:
        return self.period_frames

    @classmethod
    def search_space(cls, scenario) -> tuple:
        """The period (1 .. 40 frames), fixed per network."""
        return (period_dim(),)


@PROTOCOLS.register("seq_greedy")
class SeqGreedy(Protocol[SeqGreedyParams]):
    in_paper = True
    max_devices = 64  # the subnetwork's reference signal is its pair 0's (docs/MODEL.md §2.1)
    display_name = "Seq Greedy"
    colour = "tab:brown"
    short_name = "Seq G."
    section = "seq_greedy"
    Params = SeqGreedyParams

    @staticmethod
    def paper_cost(n: int, L: int) -> tuple[float, float]:
        """L sensing operations per subnetwork, N reference signals per period."""
        return (L, n)

    def __init__(self, setting: Setting, lane_params: Mapping[str, Any] | None = None):
        super().__init__(setting, lane_params)
        self.period = int(self.params.period_frames)
        self.wideband = self.params.interference == "wideband"

    def decide(self, ctx: APContext) -> Generator | None:
        if ctx.frame % self.period:
            return None  # keep the allocation between periods
        if ctx.n == 0:
            self._choose(ctx)
            return None
        return self._after_predecessor(ctx)

    def _after_predecessor(self, ctx: APContext) -> Generator:
        yield ctx.reference_heard(ctx.n - 1)
        self._choose(ctx)

    def _choose(self, ctx: APContext) -> None:
        heard = ctx.sense_references(wideband=self.wideband)  # (R, L) W
        pick = np.argmin(heard, axis=1)  # first minimum: ties to the lowest index
        bands = one_hot(pick, ctx.L)
        power = np.full(ctx.R, ctx.p_max_w)
        ctx.send_reference(bands, power)
        ctx.allocate(power, bands)
