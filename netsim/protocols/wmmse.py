"""WMMSE: centralised power control by weighted-MMSE iteration (docs/MODEL.md §7.9).

Follows the WMMSE algorithm of Shi, Razaviyayn, Luo and He for the weighted sum-rate of an
interference channel, here with one real amplitude per AP shared by the sub-bands it uses (the engine
splits an AP's total power evenly over its sub-bands and blocks). Signalling and sensing are SISA's
report cycle (``netsim.protocols.reports``): per period N L (N - 1) CHANNEL_SENSE operations and
L N^2 + N messages.

Sub-bands: ``subbands: sisa`` runs SISA (``netsim.protocols.sisa.sisa``, victim ratio, ``sweeps`` sweeps,
a fresh random start per period drawn in ``setup``) on the gains first: one sub-band each;
``subbands: all``: every AP on all L sub-bands. A[n, l] (R, N, L) bool is the result, |B_n| the
number of sub-bands of n.

Problem (all lanes at once; g the reported sub-band gains, rx-major, K blocks, sigma^2 per block):
x_n = p_n / |B_n| the power per sub-band, 0 <= x_n <= P_max / |B_n|,

    maximise  F(x) = sum_n a_n sum_l A[n, l] log2(1 + SINR[n, l]),
    SINR[n, l] = x_n g[n, n, l] / (sum_{m != n} A[m, l] x_m g[n, m, l] + K sigma^2)

(the per-block SINR of the split powers; the rate over a sub-band is K times the per-block one, a
constant factor). Weights a_n = 1: the sum rate. With v_n = sqrt(x_n) and D[n, l] = sum_m A[m, l]
x_m g[n, m, l] + K sigma^2 (m = n included), one iteration is, for every (n, l) with A[n, l]:

    u[n, l] = sqrt(g[n, n, l]) v_n / D[n, l]                        (MMSE receiver)
    w[n, l] = D[n, l] / (D[n, l] - g[n, n, l] v_n^2) = 1 + SINR[n, l] (inverse MSE)
    v_n = clip(a_n sum_l A w u sqrt(g[n, n, l]) / sum_{j, l} a_j A[j, l] A[n, l] w[j, l] u[j, l]^2 g[j, n, l],
               0, sqrt(P_max / |B_n|))

until F changes by less than ``tolerance`` (relative) in every lane or after ``iterations``
iterations. Each step is the exact minimiser of the weighted MSE sum_{n,l} a_n (w e - log w) in one
block of variables, so F never decreases; it ends at a stationary point, not always the global
optimum: at high SNR the sum rate is best with some APs (nearly) off, and from full power WMMSE often
keeps the wrong ones on. So it runs from ``starts`` points at once (batched as lanes) and keeps the
best F: full power, and ``starts`` - 1 random on/off points (each AP at its bound or at 10^-3 of it,
with probability 1/2 each; drawn in ``setup`` per lane and period). Powers p_n = |B_n| x_n in
[0, P_max]; a power near 0 starves n's plant (the sum rate does not care whose rate it is).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING, Any, Literal

import numpy as np
from pydantic import Field

from netsim.protocols.base import PROTOCOLS
from netsim.protocols.report_cycle import ReportParams
from netsim.protocols.reports import ReportingProtocol
from netsim.protocols.sisa import sisa

if TYPE_CHECKING:
    from netsim.engine.context import Setting

DIM = 1e-3  # an AP "off" in a random start: this fraction of its power bound (0 would be a fixed point)


class WmmseParams(ReportParams):
    """Section ``protocol.wmmse`` (docs/MODEL.md §7.9)."""

    period_frames: int = Field(10, gt=0, description="allocation period", json_schema_extra={"unit": "frames"})
    subbands: Literal["sisa", "all"] = Field("sisa", description="sub-bands: SISA's one each, or all L")
    sweeps: int = Field(10, gt=0, description="maximum SISA sweeps (subbands: sisa)")
    iterations: int = Field(100, gt=0, description="maximum WMMSE iterations")
    tolerance: float = Field(1e-6, gt=0, le=1, description="stop when the sum rate changes by less (relative)")
    starts: int = Field(8, gt=0, description="WMMSE starts: full power and starts - 1 random ones, the best kept")

    def period(self) -> int:
        return self.period_frames


def sum_rate(x: np.ndarray, G: np.ndarray, A: np.ndarray, noise: float, weights: np.ndarray | None = None):
    """(R,) F(x) in bit/s/Hz per block: x (R, N) W per sub-band, G (R, N_rx, N_tx, L), A (R, N, L) bool."""
    Af = A.astype(float)
    gnn = np.diagonal(G, axis1=1, axis2=2).transpose(0, 2, 1)  # (R, N, L)
    D = np.einsum("rnml,rml->rnl", G, Af * x[:, :, None]) + noise
    sig = gnn * x[:, :, None]
    rate = np.where(A, np.log2(1.0 + sig / np.maximum(D - sig, 1e-300)), 0.0).sum(axis=2)  # (R, N)
    a = np.ones_like(x) if weights is None else weights
    return (a * rate).sum(axis=1)


def wmmse(
    G: np.ndarray,
    A: np.ndarray,
    x_max: np.ndarray,
    noise: float,
    iterations: int,
    tolerance: float,
    weights: np.ndarray | None = None,
    x0: np.ndarray | None = None,
) -> np.ndarray:
    """WMMSE for all lanes: gains G (R, N_rx, N_tx, L), sub-bands A (R, N, L) bool, bounds x_max (R, N) W
    per sub-band, noise (W, per sub-band of the split powers), start x0 (R, N) W (None: x_max) ->
    x (R, N) W per sub-band."""
    Af = A.astype(float)
    gnn = np.diagonal(G, axis1=1, axis2=2).transpose(0, 2, 1)  # (R, N, L)
    h = np.sqrt(gnn)
    a = np.ones(x_max.shape) if weights is None else np.asarray(weights, float)
    v_max = np.sqrt(x_max)
    v = v_max.copy() if x0 is None else np.sqrt(np.clip(x0, 0.0, x_max))
    f = sum_rate(v * v, G, A, noise, a)
    run = np.ones(len(v), bool)  # (R,) lanes still iterating: each stops on its own, whatever the batch
    for _ in range(iterations):
        D = np.einsum("rnml,rml->rnl", G, Af * (v * v)[:, :, None]) + noise  # (R, N, L)
        u = h * v[:, :, None] / D
        w = Af * D / np.maximum(D - gnn * (v * v)[:, :, None], 1e-300)
        num = a * np.einsum("rnl,rnl,rnl->rn", Af, w * u, h)
        den = np.einsum("rjl,rjnl,rnl->rn", a[:, :, None] * Af * w * u * u, G, Af)
        v = np.where(run[:, None], np.clip(num / np.maximum(den, 1e-300), 0.0, v_max), v)
        f_new = sum_rate(v * v, G, A, noise, a)
        run &= np.abs(f_new - f) > tolerance * np.maximum(np.abs(f_new), 1e-300)
        f = f_new
        if not run.any():
            break
    return v * v


def wmmse_multistart(G, A, x_max, noise, starts, iterations: int, tolerance: float, weights=None) -> np.ndarray:
    """The best (largest F) of WMMSE from full power and from ``starts`` (R, S, N) fractions of x_max:
    all R (S + 1) runs batched as lanes. Returns x (R, N) W per sub-band."""
    R, S, N = starts.shape
    frac = np.concatenate([np.ones((R, 1, N)), starts], axis=1).reshape(R * (S + 1), N)

    def rep(a):
        return None if a is None else np.repeat(a, S + 1, axis=0)

    xm, Gs, As, ws = rep(x_max), rep(G), rep(A), rep(weights)
    x = wmmse(Gs, As, xm, noise, iterations, tolerance, ws, frac * xm)
    f = sum_rate(x, Gs, As, noise, ws).reshape(R, S + 1)
    best = np.argmax(f, axis=1)  # first maximum: full power on ties
    return x.reshape(R, S + 1, N)[np.arange(R), best]


@PROTOCOLS.register("wmmse")
class Wmmse(ReportingProtocol[WmmseParams]):
    """WMMSE power control on SISA's sub-bands or all of them, every ``period_frames`` frames."""

    max_devices = 64  # the AP's sensing aggregates its pairs (docs/MODEL.md §2.1)

    display_name = "WMMSE"
    short_name = "WMMSE"
    colour = "tab:pink"
    section = "wmmse"
    Params = WmmseParams
    memory_per_element = 36  # its 8 starts' gain copies (measured at N = 120, R = 16, L = K = 3: +36 B)

    def __init__(self, setting: Setting, lane_params: Mapping[str, Any] | None = None):
        super().__init__(setting, lane_params)
        self.period = self.params.period_frames
        self.cfg = self.params
        self.noise_w = self.setting.K * self.setting.noise_per_block_w  # K sigma^2

    def parent_draws(
        self, rngs: list[np.random.Generator], R: int, N: int, L: int, frames: int
    ) -> dict[str, np.ndarray]:
        periods, S = -(-frames // self.period), self.cfg.starts - 1
        sisa_start = np.empty((R, periods, N), np.intp)
        start = np.empty((R, periods, S, N))
        for r, g in enumerate(rngs):
            sisa_start[r] = g.integers(0, L, size=(periods, N))
            start[r] = np.where(g.random((periods, S, N)) < 0.5, DIM, 1.0)
        return {"sisa_start": sisa_start, "start": start}  # (R, periods, N) int, (R, periods, S, N) fractions

    def assign(self, G: np.ndarray, lanes: np.ndarray, k: np.ndarray, p_max_w: float) -> tuple[np.ndarray, np.ndarray]:
        R, N, _, L = G.shape
        if self.cfg.subbands == "sisa":
            band = sisa(G, self._draws["sisa_start"][lanes, k], self.cfg.sweeps, "victim")
            A = band[:, :, None] == np.arange(L)
        else:
            A = np.ones((R, N, L), bool)
        n_bands = A.sum(axis=2)
        starts = self._draws["start"][lanes, k]  # (R', S, N)
        x = wmmse_multistart(G, A, p_max_w / n_bands, self.noise_w, starts, self.cfg.iterations, self.cfg.tolerance)
        return A, np.minimum(x * n_bands, p_max_w)
