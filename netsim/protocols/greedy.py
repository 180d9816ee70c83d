"""Greedy: decentralised least-interfered sub-band selection with a random switching delay
(docs/MODEL.md §7.7).

Follows the greedy sub-band selection baseline common in the in-X subnetwork literature. Every
``period_frames`` frames (frames 0, P, 2P, ...: period k = frame // P), after the UL slot, each AP
senses the interference plus noise on every sub-band (``ctx.sense_rssi``: L RSSI_SENSE operations);
at the start of the next frame (kP + 1) it considers the least-interfered sub-band (ties to the lowest
index). If that is below the sensed power on its current sub-band by more than ``hysteresis_db``, it
moves there with probability ``switch_probability`` (one uniform per lane, AP and period, drawn in
``setup``), else it stays: the number of periods an AP waits before it follows a better sub-band is
geometric, so neighbours that see the same quiet sub-band do not all jump to it at once (ping-pong).
P_max on one sub-band; frame 0 to kP: a random initial sub-band. No signalling.

:class:`Switching` is the shared part (period, draws, initial sub-band, the switching rule), also
used by NNCA (``netsim.protocols.nnca``).
"""

from __future__ import annotations

import typing
from collections.abc import Mapping
from typing import TYPE_CHECKING, Any, TypeVar, cast

import numpy as np
from pydantic import Field

from netsim.protocols.base import PROTOCOLS, Protocol, ProtocolParams, one_hot

if TYPE_CHECKING:
    from netsim.engine.context import APContext, Setting


class GreedyParams(ProtocolParams):
    """Section ``protocol.greedy`` (docs/MODEL.md §7.7)."""

    period_frames: int = Field(1, gt=0, description="sensing and decision period", json_schema_extra={"unit": "frames"})
    switch_probability: float = Field(
        0.5, gt=0, le=1, description="probability an AP follows a better sub-band in a period (random delay)"
    )
    hysteresis_db: float = Field(
        0.0, ge=0, description="a move needs this much less sensed power", json_schema_extra={"unit": "dB"}
    )

    def period(self) -> int:
        return self.period_frames


class _SwitchingFields(typing.Protocol):
    """What :class:`Switching` reads of its section."""

    period_frames: int
    switch_probability: float


S = TypeVar("S", bound=ProtocolParams)


class Switching(Protocol[S]):
    """Decentralised one-sub-band protocol: senses in ``after_ul`` of frames kP (:meth:`sense`), and
    at frame kP + 1 moves to :meth:`choose`'s sub-band with probability ``switch_probability``."""

    def __init__(self, setting: Setting, lane_params: Mapping[str, Any] | None = None):
        super().__init__(setting, lane_params)
        cfg = cast(_SwitchingFields, self.params)
        self.period = cfg.period_frames
        self.p_switch = cfg.switch_probability

    def setup(self, rngs: list[np.random.Generator], R: int, N: int, L: int, frames: int) -> dict[str, np.ndarray]:
        self._check_lanes(R)
        periods = -(-frames // self.period)
        init = np.empty((R, N), np.intp)
        u = np.empty((R, periods, N))
        for r, g in enumerate(rngs):
            init[r] = g.integers(0, L, size=N)
            u[r] = g.random((periods, N))
        return {"init_subband": init, "switch_u": u}

    def sense(self, ctx: APContext) -> None:
        """Sense (counted through the context) and keep what :meth:`choose` needs in ``ctx.state``."""
        raise NotImplementedError

    def choose(self, ctx: APContext, band: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(target sub-band (R,) int, want to move (R,) bool) from the sensing and the current ``band``."""
        raise NotImplementedError

    def decide(self, ctx: APContext) -> None:
        st = ctx.state
        if ctx.frame == 0:
            st["band"] = ctx.draws("init_subband")[:, ctx.n].copy()
            ctx.allocate(np.full(ctx.R, ctx.p_max_w), one_hot(st["band"], ctx.L))
            return
        if (ctx.frame - 1) % self.period:
            return
        target, want = self.choose(ctx, st["band"])
        k = (ctx.frame - 1) // self.period
        move = want & (ctx.draws("switch_u")[:, k, ctx.n] < self.p_switch)
        if move.any():
            st["band"] = np.where(move, target, st["band"])
            ctx.allocate(np.full(ctx.R, ctx.p_max_w), one_hot(st["band"], ctx.L))

    def after_ul(self, ctx: APContext) -> None:
        if ctx.frame % self.period == 0:
            self.sense(ctx)


@PROTOCOLS.register("greedy")
class Greedy(Switching[GreedyParams]):
    """Greedy: each AP moves to its least-interfered sub-band, after a random (geometric) delay."""

    max_devices = 64  # the AP's sensing aggregates its pairs (docs/MODEL.md §2.1)

    display_name = "Greedy"
    short_name = "Greedy"
    colour = "tab:gray"
    section = "greedy"
    Params = GreedyParams

    @staticmethod
    def paper_cost(n: int, L: int) -> tuple[float, float]:
        """L sensing operations per subnetwork per period, no signalling."""
        return (L, 0)

    def __init__(self, setting: Setting, lane_params: Mapping[str, Any] | None = None):
        super().__init__(setting, lane_params)
        self.margin = 10 ** (-self.params.hysteresis_db / 10)

    def sense(self, ctx: APContext) -> None:
        ctx.state["rssi"] = ctx.sense_rssi()  # (R, L) W

    def choose(self, ctx: APContext, band: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        rssi = ctx.state["rssi"]
        best = np.argmin(rssi, axis=1)  # first minimum: ties to the lowest index
        rows = np.arange(ctx.R)
        return best, rssi[rows, best] < self.margin * rssi[rows, band]
