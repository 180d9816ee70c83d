"""The centralised report-allocate cycle shared by CGC and WMMSE (docs/MODEL.md §7.6, §7.9).

It is SISA's cycle (``netsim.protocols.sisa``, docs/MODEL.md §7.3) with a sub-band mask in the ALLOCATION:
every ``period_frames`` frames (frames 0, P, 2P, ...; period k = frame // P), after the UL slot, each
AP senses the UL gain of every link into it on every sub-band (``ctx.sense_links``: L (N - 1)
CHANNEL_SENSE operations) and reports its L N gains to the parent, per gain or packed and quantised
(``netsim.protocols.report_cycle``, the keys ``reports``, ``gain_bits``, ``allocate`` of the protocol's
section). The parent keeps them in a :class:`netsim.protocols.report_cycle.ReportStore` and, for the lanes
due (when a period's reports are in, or on a timer), calls :meth:`ReportingProtocol.assign` on the
gains it holds and sends every AP one ALLOCATION in those lanes (payload ``(k (R,) int, subbands
(R, L) bool, power (R,) W)``). Per period: N L (N - 1) sensing operations and L N^2 + N of the
paper's signalling messages (costs.parquet's ``values``).

An AP applies an ALLOCATION in the lanes where it is delivered and that hold no newer period, and
keeps it until the next one; where one is lost it keeps its previous allocation. Before the first
allocation it uses a random sub-band (drawn in :meth:`setup`) at P_max.
"""

from __future__ import annotations

from collections.abc import Generator
from typing import TYPE_CHECKING, TypeVar

import numpy as np

from netsim.engine.message import Kind
from netsim.protocols.base import Protocol, one_hot, received
from netsim.protocols.report_cycle import ReportCycle, ReportParams, ReportStore

if TYPE_CHECKING:
    from netsim.engine.context import APContext, ParentContext

R_ = TypeVar("R_", bound=ReportParams)


class ReportingProtocol(Protocol[R_]):
    """Base of a centralised protocol on SISA's report cycle, its section a :class:`ReportParams`;
    subclasses set ``period`` in ``__init__`` and implement :meth:`assign`."""

    centralised = True
    period: int = 10
    cycle: ReportCycle

    @staticmethod
    def paper_cost(n: int, L: int) -> tuple[float, float]:
        """L (N - 1) sensing operations per subnetwork, L N^2 reports plus N allocations per period."""
        return (L * (n - 1), L * n * n + n)

    def setup(self, rngs: list[np.random.Generator], R: int, N: int, L: int, frames: int) -> dict[str, np.ndarray]:
        self._check_lanes(R)
        # the resolved report-cycle keys of the protocol's section (netsim.protocols.report_cycle)
        self.cycle = ReportCycle.of(self.params, self.setting, self.period)
        self._draws = self.parent_draws(rngs, R, N, L, frames)
        return {"init_subband": np.stack([g.integers(0, L, size=N) for g in rngs])}  # (R, N)

    def parent_draws(
        self, rngs: list[np.random.Generator], R: int, N: int, L: int, frames: int
    ) -> dict[str, np.ndarray]:
        """Randomness the parent's :meth:`assign` reads (drawn before the APs' initial sub-bands)."""
        return {}

    def assign(self, G: np.ndarray, lanes: np.ndarray, k: np.ndarray, p_max_w: float) -> tuple[np.ndarray, np.ndarray]:
        """The allocation of the lanes ``lanes`` (R',) int answering periods ``k`` (R',) int from
        their held gains G (R', N_rx, N_tx, L) linear: (sub-bands (R', N, L) bool, powers (R', N) W)."""
        raise NotImplementedError

    # ---- AP side ------------------------------------------------------------------------------
    def decide(self, ctx: APContext) -> None:
        st = ctx.state
        R = ctx.R
        if ctx.frame == 0:
            st["period"] = np.full(R, -1)  # (R,) period of the allocation held (-1: the initial one)
            ctx.allocate(np.full(R, ctx.p_max_w), one_hot(ctx.draws("init_subband")[:, ctx.n], ctx.L))
        if not ctx.inbox:
            return
        power, bands, applied = ctx.power_w, ctx.subbands, False
        for msg in ctx.take(Kind.ALLOCATION):  # in arrival order: a later one of the same period wins
            k, sub, p = msg.payload
            use = received(msg) & (k >= st["period"])
            if use.any():
                power = np.where(use, p, power)
                bands = np.where(use[:, None], sub, bands)
                st["period"] = np.where(use, k, st["period"])
                applied = True
        if applied:
            ctx.allocate(power, bands)

    def after_ul(self, ctx: APContext) -> None:
        if ctx.frame % self.period:
            return
        k = ctx.frame // self.period
        g = ctx.sense_links()  # (R, N_tx, L), a fresh array: the payloads may view it
        self.cycle.send(ctx, k, g)

    # ---- parent side --------------------------------------------------------------------------
    def parent(self, pctx: ParentContext) -> Generator:
        R, N, L = pctx.R, pctx.N, pctx.L
        periods = -(-pctx.frames // self.period)
        store = ReportStore(R, N, L)
        while True:
            yield pctx.wait_frame()
            reports = pctx.take(Kind.CHANNEL_REPORT)
            if reports:
                store.update(reports, pctx.frame)
            due = self.cycle.due(store, pctx.frame, periods)
            if due is None:
                continue
            run, k = due
            self.cycle.record_age(pctx, store, run)
            idx = np.flatnonzero(run)
            sub_run, pow_run = self.assign(store.gains(run)[idx], idx, k[idx], pctx.p_max_w)
            bands = np.zeros((R, N, L), bool)
            power = np.full((R, N), pctx.p_max_w)
            bands[idx], power[idx] = sub_run, pow_run
            period = np.where(run, k, -1)
            lanes = pctx.all_lanes if run.all() else run
            for n in range(N):
                pctx.send(Kind.ALLOCATION, n, (period, bands[:, n].copy(), power[:, n].copy()), lanes)
