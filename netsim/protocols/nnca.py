"""NNCA: nearest-neighbour conflict avoidance, decentralised (docs/MODEL.md §7.8).

Follows the nearest-neighbour conflict-avoidance baseline common in the in-X subnetwork literature.
Every ``period_frames`` frames (frames 0, P, 2P, ...), after the UL slot, each AP senses the power it
receives from every other subnetwork's UL device on every sub-band (``ctx.sense_received``:
L (N - 1) CHANNEL_SENSE operations, one per link and sub-band, e.g. on the devices' pilots), rx (R, N, L)
W. Its k nearest neighbours are the ``k`` subnetworks it received most from over all sub-bands (a
silent neighbour, rx = 0, is not near); a neighbour uses the sub-bands it was received on (rx > 0).
At the start of the next frame, the AP's conflict on sub-band l is the power its k nearest
neighbours put there. When its current sub-band has a conflict, it targets the sub-band of least
conflict (0: a sub-band none of them uses), ties to the least total received power, then the
lowest index, and moves there with probability ``switch_probability`` (the random delay of Greedy,
``netsim.protocols.greedy``) when that is less conflict than it has. P_max on one sub-band. No signalling.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

import numpy as np
from pydantic import Field

from netsim.protocols.base import PROTOCOLS, ProtocolParams
from netsim.protocols.greedy import Switching

if TYPE_CHECKING:
    from netsim.engine.context import APContext, Setting


class NncaParams(ProtocolParams):
    """Section ``protocol.nnca`` (docs/MODEL.md §7.8)."""

    period_frames: int = Field(1, gt=0, description="sensing and decision period", json_schema_extra={"unit": "frames"})
    k: int = Field(2, gt=0, description="nearest (strongest-received) neighbours whose sub-bands an AP avoids")
    switch_probability: float = Field(
        0.5, gt=0, le=1, description="probability an AP leaves a conflicting sub-band in a period (random delay)"
    )

    def period(self) -> int:
        return self.period_frames


def nnca_choice(rx: np.ndarray, band: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray]:
    """From received powers rx (R, N_tx, L) W (own 0) and current sub-bands band (R,) int: the
    target (R,) int and whether to move (R,) bool."""
    R, N, L = rx.shape
    strength = rx.sum(axis=2)  # (R, N)
    order = np.argsort(-strength, axis=1, kind="stable")[:, : min(k, N - 1)]  # (R, k) strongest first
    near = np.take_along_axis(strength, order, axis=1) > 0  # silent ones are not neighbours
    conflict = np.einsum("rkl,rk->rl", np.take_along_axis(rx, order[:, :, None], axis=1), near.astype(float))
    total = rx.sum(axis=1)  # (R, L)
    least = conflict == conflict.min(axis=1, keepdims=True)
    target = np.argmin(np.where(least, total, np.inf), axis=1)  # first minimum: the lowest index
    rows = np.arange(R)
    return target, conflict[rows, target] < conflict[rows, band]


@PROTOCOLS.register("nnca")
class Nnca(Switching[NncaParams]):
    """NNCA: each AP leaves a sub-band that one of its k nearest neighbours uses."""

    max_devices = 64  # the received power aggregates each subnetwork's pairs (docs/MODEL.md §2.1)

    display_name = "NNCA"
    short_name = "NNCA"
    colour = "teal"
    section = "nnca"
    Params = NncaParams

    @staticmethod
    def paper_cost(n: int, L: int) -> tuple[float, float]:
        """L (N - 1) sensing operations per subnetwork per period, no signalling."""
        return (L * (n - 1), 0)

    def __init__(self, setting: Setting, lane_params: Mapping[str, Any] | None = None):
        super().__init__(setting, lane_params)
        self.k = self.params.k

    def sense(self, ctx: APContext) -> None:
        ctx.state["rx"] = ctx.sense_received()  # (R, N, L) W

    def choose(self, ctx: APContext, band: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return nnca_choice(ctx.state["rx"], band, self.k)
