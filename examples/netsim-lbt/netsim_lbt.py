"""Listen before talk (LBT): an example protocol from outside netsim (docs/PROTOCOLS.md).

Every ``period_frames`` frames, AP n of every lane decides on its own: it keeps its sub-band while
the interference plus noise it sensed there stays below ``threshold_dbm``, and otherwise moves to
the quietest sub-band it sensed; always at P_max on one sub-band. At frame 0 it takes a random
sub-band (its own stream per lane). It senses all L sub-bands (``sense_rssi``) after the UL slot of
the last frame of each period, so L sensing operations per AP per period and no signalling.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

import numpy as np
from pydantic import Field

from netsim.protocols.base import PROTOCOLS, Protocol, ProtocolParams, one_hot

if TYPE_CHECKING:
    from netsim.engine.context import APContext, Setting


class LbtParams(ProtocolParams):
    """Section ``protocol.lbt``."""

    period_frames: int = Field(
        5, gt=0, description="frames between two decisions", json_schema_extra={"unit": "frames"}
    )
    threshold_dbm: float = Field(
        -85.0, description="move when the own sub-band is louder than this", json_schema_extra={"unit": "dBm"}
    )

    def period(self) -> int:
        return self.period_frames


@PROTOCOLS.register("lbt")
class Lbt(Protocol[LbtParams]):
    """Listen before talk: leave a sub-band louder than a threshold for the quietest one."""

    name, display_name, short_name = "lbt", "LBT (example)", "LBT"
    section, Params, colour, in_paper = "lbt", LbtParams, "tab:olive", False

    def __init__(self, setting: Setting, lane_params: Mapping[str, Any] | None = None):
        super().__init__(setting, lane_params)  # self.params: the section protocol.lbt
        self.period = self.params.period()
        self.threshold_w = 10 ** (self.params.threshold_dbm / 10) / 1000

    @staticmethod
    def paper_cost(n: int, L: int) -> tuple[float, float]:
        """L sensing operations per subnetwork per period, no signalling."""
        return (L, 0)

    def setup(self, rngs: list[np.random.Generator], R: int, N: int, L: int, frames: int) -> dict[str, np.ndarray]:
        self._check_lanes(R)
        return {"first": np.stack([g.integers(0, L, size=N) for g in rngs])}  # (R, N) initial sub-band

    def decide(self, ctx: APContext) -> None:
        if ctx.frame == 0:
            ctx.state["band"] = ctx.draws("first")[:, ctx.n]
        elif ctx.frame % self.period == 0:
            ipn = ctx.state["ipn"]  # (R, L) W, sensed at the end of the last period
            band = ctx.state["band"]
            loud = ipn[np.arange(ctx.R), band] > self.threshold_w
            ctx.state["band"] = np.where(loud, ipn.argmin(axis=1), band)
        else:
            return  # keep the allocation within a period
        ctx.allocate(np.full(ctx.R, ctx.p_max_w), one_hot(ctx.state["band"], ctx.L))

    def after_ul(self, ctx: APContext) -> None:
        if (ctx.frame + 1) % self.period == 0:
            ctx.state["ipn"] = ctx.sense_rssi()  # L sensing operations
