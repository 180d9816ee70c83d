"""Centralised benchmarks SISA and SISA+PC (Paper: Benchmarks; docs/MODEL.md §7.3, §7.4, §11).

Every ``period_frames`` frames (frames 0, P, 2P, ...: period k = frame // P), after the UL slot, each
AP measures the gain of every UL link into it on every sub-band (``ctx.sense_links``: L (N - 1)
CHANNEL_SENSE operations, its own link is known from the data) and reports its L N gains to the
parent controller: one CHANNEL_REPORT per gain (payload ``(k, m, l, gain (R,))``: period k,
transmitter m, sub-band l; the paper's L N^2 + N signalling messages per period, Paper: Execution
Complexity Analysis) or, packed, one per AP (``(k, gains (R, N, L))``), maybe quantised
(``netsim.protocols.report_cycle``: keys ``reports``, ``gain_bits``, ``allocate``; ``auto`` is the paper's
model on the ideal transport and the deployed one off it).

The parent keeps, per lane, the last gain it received of every (receiver, transmitter, sub-band) and
the period it belongs to (a late report of an older period never replaces a newer gain). It runs SISA
for the lanes due (``allocate: on_reports``: when a period's reports are complete or a frame brings
none of them, in lanes that hold every gain; ``timer``: every period at frame k P + offset, from the
gains it holds, whatever has come) from the SISA start draws of that period, and sends every AP one
ALLOCATION in those lanes only (payload ``(k (R,) int, subband (R,) int, power (R,) W)``, k the period
it answers); it never raises on missing reports, and tells the trace the age of the gains it used.

An AP applies an ALLOCATION in the lanes where it is delivered and answers a period no older than
the one it holds, and keeps it until the next one; where one is lost it keeps its previous
allocation. Before the first allocation an AP uses a random sub-band at P_max.

SISA (Li et al. 2023): random start, ``sweeps`` Gauss-Seidel sweeps over n = 0..N-1; subnetwork n
takes the sub-band k minimising sum_{m on k, m != n} (w[n, m] + w[m, n]), one sub-band at P_max.
Ratios on sub-band k (gains g rx-major, g[n, m] = gain of transmitter m into receiver n):
- ``victim`` (default, the standard ISR): w[n, m] = g[n, m] / g[n, n], the interference victim n
  suffers from m normalised by the victim's own link; gains averaged linearly over the blocks.
- ``transmitter`` (authors' code, docs/MODEL.md §11): w[n, m] = g(n -> m) / g(n -> n) = g[m, n] / g[n, n],
  normalised by the transmitter's own link, with gains averaged in dB over the sub-band's blocks.
The cost sum_n cost_n / 2 (total ISR of co-channel pairs) is a potential: every move lowers it, so
SISA ends in an allocation that no single move improves (or after ``sweeps`` sweeps).

SISA+PC: after SISA, on each sub-band the co-channel subnetworks' total powers p in (0, P_max]
maximise sum_n log(rate_n) (``netsim.protocols.power_control``). A subnetwork on one sub-band spreads p over
its K blocks (p / K per block) and each block has noise sigma^2 (the scenario's per-block noise), so
with the reported sub-band gain g the per-block SINR is
(p_n / K) g[n, n] / (sum_m (p_m / K) g[n, m] + sigma^2) = p_n g[n, n] / (sum_m p_m g[n, m] + K sigma^2):
the total powers see noise K sigma^2 (the rate per block is the same on all K blocks, so the rate
over the sub-band is K log2(1 + SINR), a constant factor in the log objective). ``pc_noise:
unsplit`` is the authors' variant (docs/MODEL.md §11): SINR_n = p_n g_nn / (sum_m p_m g_mn + sigma^2). With
``power_control_frames: first`` (authors' variant) the optimised powers hold only in the first frame
an allocation is applied, P_max in the other frames of the period.
"""

from __future__ import annotations

from collections.abc import Generator, Mapping
from typing import TYPE_CHECKING, Any, Literal

import numpy as np
from pydantic import Field

from netsim.engine.message import Kind
from netsim.protocols.base import PROTOCOLS, Protocol, one_hot, received
from netsim.protocols.power_control import subband_powers
from netsim.protocols.report_cycle import ReportCycle, ReportParams, ReportStore
from netsim.protocols.space import Dim, period_dim

if TYPE_CHECKING:
    from netsim.engine.context import APContext, ParentContext, Setting

__all__ = ["ReportStore", "Sisa", "SisaPC", "SisaParams", "isr_weights", "sisa", "total_isr"]


class SisaParams(ReportParams):
    """Section ``protocol.sisa``, read by SISA and SISA+PC (docs/MODEL.md §7.3, §7.4); the report-cycle
    keys (reports, gain_bits, allocate, ...) are ``netsim.protocols.report_cycle``'s."""

    period_frames: int = Field(10, gt=0, description="allocation period", json_schema_extra={"unit": "frames"})
    sweeps: int = Field(10, gt=0, description="maximum Gauss-Seidel sweeps of SISA")
    ratio: Literal["victim", "transmitter"] = Field(
        "victim", description="ISR normalisation: the victim's own link, or the authors' transmitter's"
    )
    power_control_frames: Literal["period", "first"] = Field(
        "period", description="SISA+PC powers hold for the whole period, or (authors) only its first frame"
    )
    pc_solver: Literal["batched", "slsqp"] = Field("batched", description="SISA+PC power-control solver")
    pc_noise: Literal["split", "unsplit"] = Field(
        "split", description="noise of the total powers: K sigma^2 (power split), or the authors' sigma^2"
    )

    def period(self) -> int:
        return self.period_frames

    @classmethod
    def search_space(cls, scenario) -> tuple:
        """The period (1 .. 40 frames), the sweeps (1 .. 20) and the ISR normalisation; fixed per network."""
        sweeps = Dim("sweeps", "sweeps", kind="int", low=1, high=20)
        return (period_dim(), sweeps, Dim("ratio", "ratio", kind="choice", choices=("victim", "transmitter")))


def isr_weights(G: np.ndarray, ratio: str) -> np.ndarray:
    """Pairwise cost S[r, n, m, l] = w[n, m] + w[m, n] (zero diagonal) from gains G (R, N_rx, N_tx, L)."""
    N = G.shape[1]
    own = np.diagonal(G, axis1=1, axis2=2)  # (R, L, N)
    own = own.transpose(0, 2, 1)  # (R, N, L)
    if ratio == "victim":
        W = G / own[:, :, None, :]  # g[n, m] / g[n, n]
    elif ratio == "transmitter":
        W = G.swapaxes(1, 2) / own[:, :, None, :]  # g[m, n] / g[n, n]
    else:
        raise ValueError(f"unknown SISA ratio {ratio!r}")
    Sw = W + W.swapaxes(1, 2)
    Sw[:, np.arange(N), np.arange(N), :] = 0.0
    return Sw


def total_isr(Sw: np.ndarray, subband: np.ndarray) -> np.ndarray:
    """(R,) total ISR of the co-channel pairs, sum_{n < m, same sub-band} S[n, m, sub-band]."""
    L = Sw.shape[3]
    A = (subband[:, :, None] == np.arange(L)).astype(float)  # (R, N, L)
    return 0.5 * np.einsum("rnml,rnl,rml->r", Sw, A, A)


def sisa(G: np.ndarray, start: np.ndarray, sweeps: int, ratio: str) -> np.ndarray:
    """SISA for all lanes at once: gains G (R, N_rx, N_tx, L), start (R, N) int -> sub-bands (R, N) int.

    Stops early when a whole sweep changes nothing in any lane (the result is the same).
    """
    Sw = isr_weights(G, ratio)
    R, N, _, L = G.shape
    a = np.array(start, dtype=np.intp, copy=True)
    A = (a[:, :, None] == np.arange(L)).astype(float)  # (R, N, L)
    rows = np.arange(R)
    for _ in range(sweeps):
        changed = False
        for n in range(N):
            cost = np.einsum("rml,rml->rl", Sw[:, n], A)  # S[n, n] = 0: n's own row does not count
            new = np.argmin(cost, axis=1)
            if (new != a[:, n]).any():
                changed = True
                A[rows, n, a[:, n]] = 0.0
                A[rows, n, new] = 1.0
                a[:, n] = new
        if not changed:
            break
    return a


@PROTOCOLS.register("sisa")
class Sisa(Protocol[SisaParams]):
    """SISA: centralised sub-band allocation every ``period_frames`` frames, P_max, one sub-band."""

    max_devices = 64  # the AP's sensing aggregates its pairs (docs/MODEL.md §2.1)

    in_paper = True

    display_name = "SISA"
    colour = "tab:blue"
    short_name = "SISA"
    section = "sisa"
    Params = SisaParams
    centralised = True
    power_control = False
    memory_per_element = 12  # the power-control work arrays (netsim.scenario.memory)

    @staticmethod
    def paper_cost(n: int, L: int) -> tuple[float, float]:
        """L (N - 1) sensing operations per subnetwork, L N^2 reports plus N allocations per period."""
        return (L * (n - 1), L * n * n + n)

    def __init__(self, setting: Setting, lane_params: Mapping[str, Any] | None = None):
        super().__init__(setting, lane_params)
        cfg = self.params
        self.period = cfg.period_frames
        self.sweeps = cfg.sweeps
        self.ratio = cfg.ratio
        self.db_mean = cfg.ratio == "transmitter"  # the authors' variant averages the gains in dB
        self.pc_first_only = cfg.power_control_frames == "first"
        self.pc_solver = cfg.pc_solver
        # noise seen by the total powers: K sigma^2 (power split over K blocks), or the authors' sigma^2
        self.pc_noise_blocks = self.setting.K if cfg.pc_noise == "split" else 1
        self.noise_block_w = self.setting.noise_per_block_w
        self.cycle = ReportCycle.of(cfg, self.setting, self.period)
        self._draws: dict = {}

    def setup(self, rngs: list[np.random.Generator], R: int, N: int, L: int, frames: int) -> dict[str, np.ndarray]:
        periods = -(-frames // self.period)
        init = np.empty((R, N), np.intp)
        start = np.empty((R, periods, N), np.intp)
        for r, g in enumerate(rngs):
            init[r] = g.integers(0, L, size=N)
            start[r] = g.integers(0, L, size=(periods, N))
        # the parent's SISA starts are read by the protocol itself (ParentContext has no draws())
        self._draws = {"init_subband": init, "sisa_start": start}
        return {"init_subband": init}

    # ---- AP side ------------------------------------------------------------------------------
    def decide(self, ctx: APContext) -> None:
        st = ctx.state
        R = ctx.R
        if ctx.frame == 0:
            st["period"] = np.full(R, -1)  # (R,) period of the allocation held (-1: the initial one)
            st["pc_frame"] = np.full(R, -1)  # (R,) frame an allocation was last applied
            ctx.allocate(np.full(R, ctx.p_max_w), one_hot(ctx.draws("init_subband")[:, ctx.n], ctx.L))
        msgs = ctx.take(Kind.ALLOCATION)
        if not msgs and not (self.power_control and self.pc_first_only):
            return  # nothing new and nothing to revert: the allocation held stays
        applied = np.zeros(R, bool)
        power, bands = ctx.power_w, ctx.subbands
        for msg in msgs:  # in arrival order: a later one of the same period wins
            k, subband, p = msg.payload
            use = received(msg) & (k >= st["period"])
            if not use.any():
                continue
            if use.all():
                power, bands = p, one_hot(subband, ctx.L)
            else:
                power = np.where(use, p, power)
                bands = np.where(use[:, None], one_hot(subband, ctx.L), bands)
            st["period"] = np.where(use, k, st["period"])
            applied |= use
        revert = np.zeros(R, bool)
        if self.power_control and self.pc_first_only:  # the optimised powers hold for one frame only
            revert = (st["pc_frame"] == ctx.frame - 1) & ~applied
        if applied.any():
            st["pc_frame"] = np.where(applied, ctx.frame, st["pc_frame"])
        if revert.any():
            power = np.where(revert, ctx.p_max_w, power)
        if applied.any() or revert.any():
            ctx.allocate(power, bands)

    def after_ul(self, ctx: APContext) -> None:
        if ctx.frame % self.period:
            return
        k = ctx.frame // self.period  # the period these gains belong to
        g = ctx.sense_links(db_mean=self.db_mean)  # (R, N_tx, L), a fresh array: the payloads may view it
        self.cycle.send(ctx, k, g)

    # ---- parent side --------------------------------------------------------------------------
    def allocate(self, G: np.ndarray, start: np.ndarray, p_max_w: float, K: int) -> tuple[np.ndarray, np.ndarray]:
        """Sub-bands (R, N) and powers (R, N) W from the reported gains G (R, N_rx, N_tx, L)."""
        subband = sisa(G, start, self.sweeps, self.ratio)
        if self.power_control:
            power = subband_powers(G, subband, self.pc_noise_blocks * self.noise_block_w, p_max_w, self.pc_solver)
        else:
            power = np.full(subband.shape, p_max_w)
        return subband, power

    def parent(self, pctx: ParentContext) -> Generator:
        R, N, L = pctx.R, pctx.N, pctx.L
        starts = self._draws["sisa_start"]  # (R, periods, N)
        gain = ReportStore(R, N, L)
        while True:
            yield pctx.wait_frame()
            reports = pctx.take(Kind.CHANNEL_REPORT)
            if reports:
                gain.update(reports, pctx.frame)
            due = self.cycle.due(gain, pctx.frame, starts.shape[1])
            if due is None:
                continue
            run, k = due  # (R,) lanes allocated now, (R,) the period each lane answers
            G = gain.gains(run)
            self.cycle.record_age(pctx, gain, run)
            if run.all():
                subband, power = self.allocate(G, starts[np.arange(R), k], pctx.p_max_w, pctx.K)
                lanes = pctx.all_lanes
            else:
                sub_run, pow_run = self.allocate(G[run], starts[run, k[run]], pctx.p_max_w, pctx.K)
                subband, power = np.zeros((R, N), np.intp), np.full((R, N), pctx.p_max_w)
                subband[run], power[run] = sub_run, pow_run
                lanes = run
            period = np.where(run, k, -1)
            for n in range(N):
                pctx.send(Kind.ALLOCATION, n, (period, subband[:, n].copy(), power[:, n].copy()), lanes)


@PROTOCOLS.register("sisa_pc")
class SisaPC(Sisa):
    """SISA+PC: SISA, then per sub-band power control maximising the product of the rates."""

    display_name = "SISA+PC"
    colour = "tab:cyan"
    short_name = "SISA+PC"
    power_control = True
