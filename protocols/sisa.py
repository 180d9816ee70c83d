"""Centralised benchmarks SISA and SISA+PC (Paper: Benchmarks; docs/MODEL.md §7.3, §7.4, §11).

Every ``period_frames`` frames (frames 0, P, 2P, ...), after the UL slot, each AP measures the gain of
every UL link into it on every sub-band (``ctx.sense_links``: L (N - 1) CHANNEL_SENSE operations, its
own link is known from the data) and reports each of the L N gains to the parent controller in one
CHANNEL_REPORT message (payload ``(m, l, gain (R,))``: transmitter m, sub-band l). The parent receives
the reports at the next frame start (backhaul delay), runs SISA for all lanes at once and sends every
AP one ALLOCATION (payload ``(subband (R,) int, power (R,) W)``), which the AP applies when it arrives
and keeps until the next one. Before the first allocation an AP uses a random sub-band at P_max.
Per period: N L (N - 1) sensing operations and L N^2 + N signalling messages (Paper: Execution
Complexity Analysis).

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
maximise sum_n log(rate_n) (``protocols.power_control``). A subnetwork on one sub-band spreads p over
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

from typing import Literal

import numpy as np
from pydantic import Field

from netsim.engine.message import Kind
from protocols.base import PROTOCOLS, Protocol, ProtocolParams, one_hot
from protocols.power_control import subband_powers


class SisaParams(ProtocolParams):
    """Section ``protocol.sisa``, read by SISA and SISA+PC (docs/MODEL.md §7.3, §7.4)."""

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
class Sisa(Protocol):
    """SISA: centralised sub-band allocation every ``period_frames`` frames, P_max, one sub-band."""

    name = "sisa"
    display_name = "SISA"
    colour = "tab:blue"
    short_name = "SISA"
    section = "sisa"
    Params = SisaParams
    centralised = True
    power_control = False

    @staticmethod
    def paper_cost(n: int, L: int) -> tuple[float, float]:
        """L (N - 1) sensing operations per subnetwork, L N^2 reports plus N allocations per period."""
        return (L * (n - 1), L * n * n + n)

    def __init__(self, scenario, lane_params=None):
        super().__init__(scenario, lane_params)
        cfg = self.resolved_params(scenario)
        self.period = cfg.period_frames
        self.sweeps = cfg.sweeps
        self.ratio = cfg.ratio
        self.db_mean = cfg.ratio == "transmitter"  # the authors' variant averages the gains in dB
        self.pc_first_only = cfg.power_control_frames == "first"
        self.pc_solver = cfg.pc_solver
        # noise seen by the total powers: K sigma^2 (power split over K blocks), or the authors' sigma^2
        self.pc_noise_blocks = scenario.radio.blocks_per_subband if cfg.pc_noise == "split" else 1
        self.delay = scenario.protocol.signalling_delay_frames
        self.noise_block_w = scenario.radio.noise_per_block_w
        self._draws: dict = {}

    def setup(self, rngs, R, N, L, frames):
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
    def decide(self, ctx):
        st = ctx.state
        if ctx.frame == 0:
            st["pc_frame"] = -1
            ctx.allocate(np.full(ctx.R, ctx.p_max_w), one_hot(ctx.draws("init_subband")[:, ctx.n], ctx.L))
        got = ctx.take(Kind.ALLOCATION)
        if got:
            subband, power = got[-1].payload
            st["pc_frame"] = ctx.frame
            ctx.allocate(power, one_hot(subband, ctx.L))
        elif self.power_control and self.pc_first_only and st["pc_frame"] == ctx.frame - 1:
            ctx.allocate(np.full(ctx.R, ctx.p_max_w), ctx.subbands)

    def after_ul(self, ctx):
        if ctx.frame % self.period:
            return
        g = ctx.sense_links(db_mean=self.db_mean)  # (R, N_tx, L), a fresh array: the payloads may view it
        lanes = ctx.all_lanes  # reports exist in every lane (the engine only reads the mask)
        for m in range(ctx.N):
            for l in range(ctx.L):
                ctx.report(Kind.CHANNEL_REPORT, (m, l, g[:, m, l]), lanes)

    # ---- parent side --------------------------------------------------------------------------
    def allocate(self, G: np.ndarray, start: np.ndarray, p_max_w: float, K: int):
        """Sub-bands (R, N) and powers (R, N) W from the reported gains G (R, N_rx, N_tx, L)."""
        subband = sisa(G, start, self.sweeps, self.ratio)
        if self.power_control:
            power = subband_powers(G, subband, self.pc_noise_blocks * self.noise_block_w, p_max_w, self.pc_solver)
        else:
            power = np.full(subband.shape, p_max_w)
        return subband, power

    def parent(self, pctx):
        R, N, L = pctx.R, pctx.N, pctx.L
        while True:
            yield pctx.wait_frame()
            reports = pctx.take(Kind.CHANNEL_REPORT)
            if not reports:
                continue
            G = np.full((R, N, N, L), np.nan)
            for msg in reports:  # the APs report in every lane
                m, l, gain = msg.payload
                G[:, msg.subnet, m, l] = gain
            if np.isnan(G).any():
                raise RuntimeError("SISA: incomplete channel reports at the parent")
            starts = self._draws["sisa_start"]  # (R, periods, N)
            k = (pctx.frame - self.delay) // self.period  # the period whose sensing this is
            subband, power = self.allocate(G, starts[:, min(max(k, 0), starts.shape[1] - 1)], pctx.p_max_w, pctx.K)
            for n in range(N):
                pctx.send(Kind.ALLOCATION, n, (subband[:, n].copy(), power[:, n].copy()))


@PROTOCOLS.register("sisa_pc")
class SisaPC(Sisa):
    """SISA+PC: SISA, then per sub-band power control maximising the product of the rates."""

    name = "sisa_pc"
    display_name = "SISA+PC"
    colour = "tab:cyan"
    short_name = "SISA+PC"
    power_control = True
