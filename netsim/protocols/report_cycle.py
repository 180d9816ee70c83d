"""The report cycle of SISA, SISA+PC, CGC and WMMSE as a deployed system runs it (docs/MODEL.md §7.3).

Keys (in each protocol's section, ``protocol.sisa``, ``protocol.cgc``, ``protocol.wmmse``); ``auto``
means the deployed behaviour where CHANNEL_REPORT or ALLOCATION travels on a transport other than
``ideal``, and the paper's model (today's, bit for bit) where both are on ``ideal``:

- ``reports``: ``per_gain`` (the paper's count: one 32-bit CHANNEL_REPORT per gain, L N per AP and
  period) or ``packed`` (one CHANNEL_REPORT per AP and period with its L N gains, L N ``gain_bits``
  bits; the gains' order is fixed, so the report needs no link ids). Either way costs.parquet's
  ``values`` counts the L N gains (the paper's L N^2 per period).
- ``gain_bits``: the quantisation of a reported gain: ``full`` (no error; 32 bits in a packed report),
  or b bits, uniform steps in dB over ``gain_range_db`` (clipped to it; step
  (hi - lo) / (2^b - 1), rounded to the nearest level): the parent sees the quantised gain.
  ``auto``: 8 in packed reports, ``full`` in per-gain ones.
- ``allocate``: ``on_reports`` (the paper's model: the parent allocates a period when its reports are
  complete, or at the first frame start that brings none of them, :meth:`ReportStore.due`) or
  ``timer`` (at the start of frame k P + ``timer_offset_frames`` of every period k, from the gains it
  holds, whatever has arrived: stale where a report is missing, :func:`fill_missing` where it never
  came; a lane that holds no gain at all does not allocate).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Literal

import numpy as np
from pydantic import Field, field_validator, model_validator

from netsim.core.schema import field_error
from netsim.engine.message import Kind
from netsim.protocols.base import ProtocolParams, received

if TYPE_CHECKING:
    from netsim.engine.context import APContext, ParentContext, Setting


class ReportParams(ProtocolParams):
    """The report-cycle keys shared by SISA, SISA+PC, CGC and WMMSE (module docstring)."""

    reports: Literal["auto", "per_gain", "packed"] = Field(
        "auto", description="one CHANNEL_REPORT per gain (paper), or one per AP and period with its L N gains"
    )
    gain_bits: int | Literal["auto", "full"] = Field(
        "auto", description="bits per reported gain, uniform in dB over gain_range_db (full: no quantisation)"
    )
    gain_range_db: tuple[float, float] = Field(
        (-140.0, -20.0), description="range of the gain quantiser (lo, hi)", json_schema_extra={"unit": "dB"}
    )
    allocate: Literal["auto", "on_reports", "timer"] = Field(
        "auto", description="the parent allocates when a period's reports are in (paper), or on a timer every period"
    )
    timer_offset_frames: int = Field(
        1, ge=0, description="timer: period k is allocated at frame k P + this", json_schema_extra={"unit": "frames"}
    )

    @field_validator("gain_bits")
    @classmethod
    def _bits(cls, v):
        if isinstance(v, int) and not 1 <= v <= 32:
            raise ValueError("between 1 and 32 bits, or auto or full")
        return v

    @model_validator(mode="after")
    def _range(self):
        lo, hi = self.gain_range_db
        if not (np.isfinite(lo) and np.isfinite(hi) and lo < hi):
            raise field_error("gain_range_db", f"({lo}, {hi}) is not a finite range lo < hi")
        return self


def deployed(setting: Setting) -> bool:
    """True where CHANNEL_REPORT or ALLOCATION travels on a transport other than ``ideal``."""
    return setting.deployed(Kind.CHANNEL_REPORT, Kind.ALLOCATION)


def quantise_db(g: np.ndarray, bits: int, lo_db: float, hi_db: float) -> np.ndarray:
    """Gains g (linear, any shape) on a uniform dB grid of 2^bits levels over [lo_db, hi_db]."""
    step = (hi_db - lo_db) / (2**bits - 1)
    with np.errstate(divide="ignore"):
        db = np.clip(10.0 * np.log10(g), lo_db, hi_db)
    return 10.0 ** ((lo_db + np.round((db - lo_db) / step) * step) / 10.0)


def fill_missing(G: np.ndarray) -> np.ndarray:
    """Gains (R, N_rx, N_tx, L) with NaN where never received -> what the parent allocates from: a
    missing interfering gain counts as 0 (no interference known), and where a receiver's own gain on a
    sub-band is missing its row counts nothing there (its interfering gains 0, its own 1). G itself
    when nothing is missing."""
    miss = np.isnan(G)
    if not miss.any():
        return G
    N = G.shape[1]
    idx = np.arange(N)
    own_missing = miss[:, idx, idx, :]  # (R, N, L)
    out = np.where(miss | own_missing[:, :, None, :], 0.0, G)
    out[:, idx, idx, :] = np.where(own_missing, 1.0, out[:, idx, idx, :])
    return out


@dataclass(frozen=True)
class ReportCycle:
    """The resolved keys of a protocol's report cycle (module docstring) and its two halves."""

    period: int
    packed: bool
    gain_bits: int | None  # None: full precision
    gain_range_db: tuple[float, float]
    timer: bool
    offset: int

    @classmethod
    def of(cls, cfg: ReportParams, setting: Setting, period: int) -> ReportCycle:
        """The cycle of section ``cfg`` with its ``auto`` keys resolved under ``setting``."""
        dep = deployed(setting)
        packed = cfg.reports == "packed" or (cfg.reports == "auto" and dep)
        bits: int | None
        if cfg.gain_bits == "auto":
            bits = 8 if packed else None
        elif cfg.gain_bits == "full":
            bits = None
        else:
            bits = int(cfg.gain_bits)
        timer = cfg.allocate == "timer" or (cfg.allocate == "auto" and dep)
        lo, hi = cfg.gain_range_db
        return cls(period, packed, bits, (float(lo), float(hi)), timer, cfg.timer_offset_frames)

    @property
    def report_bits(self) -> int:
        """Bits per reported gain in a packed report."""
        return 32 if self.gain_bits is None else self.gain_bits

    # ---- AP side ------------------------------------------------------------------------------
    def send(self, ctx: APContext, k: int, g: np.ndarray) -> None:
        """AP ``ctx.n`` reports the gains g (R, N_tx, L) of period k (quantised as configured)."""
        if self.gain_bits is not None:
            g = quantise_db(g, self.gain_bits, *self.gain_range_db)
        lanes = ctx.all_lanes  # reports exist in every lane (the transport decides where they arrive)
        if self.packed:
            n_values = ctx.N * ctx.L
            ctx.report(Kind.CHANNEL_REPORT, (k, g), lanes, bits=n_values * self.report_bits, values=n_values)
            return
        if ctx.can_bundle(Kind.CHANNEL_REPORT):  # the L N per-gain reports, all delivered at once: one object
            ctx.report(Kind.CHANNEL_REPORT, (k, g), lanes, copies=ctx.N * ctx.L)
            return
        for m in range(ctx.N):
            for l in range(ctx.L):
                ctx.report(Kind.CHANNEL_REPORT, (k, m, l, g[:, m, l]), lanes)

    # ---- parent side --------------------------------------------------------------------------
    def due(self, store: ReportStore, frame: int, periods: int) -> tuple[np.ndarray, np.ndarray] | None:
        """(lanes (R,) bool, period k (R,) int) to allocate at the start of ``frame``, or None."""
        if self.timer:
            if frame < self.offset or (frame - self.offset) % self.period:
                return None
            run: np.ndarray = np.asarray((store.period >= 0).reshape(len(store.newest), -1).any(axis=1))
            k = np.full(len(run), min((frame - self.offset) // self.period, periods - 1))
        else:
            run = store.due(frame)
            k = np.minimum(store.newest, periods - 1)
        if not run.any():
            return None
        store.allocated = np.where(run, store.newest, store.allocated)
        return run, k

    def record_age(self, pctx: ParentContext, store: ReportStore, run: np.ndarray) -> None:
        """Tell the trace the age (frames since sensed) of the gains the parent allocates from."""
        R = len(run)
        held = store.period.reshape(R, -1)
        age = np.where(held >= 0, pctx.frame - held * self.period, np.nan)
        n = (held >= 0).sum(axis=1)
        with np.errstate(invalid="ignore"):
            mean = np.where(n > 0, np.nansum(age, axis=1) / np.maximum(n, 1), np.nan)
        mx = np.where(n > 0, np.max(np.where(held >= 0, age, -np.inf), axis=1), np.nan)
        pctx.record_gain_age(mean, mx, run)


class ReportStore:
    """The parent's view of the channel, per lane: the last received gain of every (receiver n,
    transmitter m, sub-band l), ``G`` (R, N_rx, N_tx, L) linear (NaN: never received), the period of
    each, ``period`` (R, N, N, L) int (-1: never), ``newest`` (R,) the newest period heard of,
    ``last_frame`` (R,) the last frame a report of it arrived, and ``allocated`` (R,) the newest
    period allocated (-1: none).

    Reports are per gain (payload ``(k, m, l, gain (R,))``) or packed (``(k, gains (R, N_tx, L))``,
    the receiver's whole row; also the L N per-gain reports of one row on a transport that delivers
    messages whole (the ideal one), sent as one message with ``copies``, which arrive together and set
    the row whole as well). With
    ``allocate: on_reports`` a lane's newest period is allocated once
    (:meth:`due`): at the frame start that completes its L N^2 gains, or, when some are lost or still
    on their way, at the first frame start that brings none of them, on the last gains received (a
    missing gain is the last one of that link). A lane allocates only once it holds every gain at
    least once."""

    def __init__(self, R: int, N: int, L: int):
        self.G = np.full((R, N, N, L), np.nan)
        self.period = np.full((R, N, N, L), -1)
        self.newest = np.full(R, -1)
        self.last_frame = np.full(R, -1)
        self.allocated = np.full(R, -1)

    def gains(self, run: np.ndarray) -> np.ndarray:
        """(R, N, N, L) what the parent allocates from in the lanes ``run``: ``G`` itself where every
        gain has come once, else :func:`fill_missing`'s."""
        if not np.isnan(self.G[run]).any():
            return self.G
        return fill_missing(self.G)

    def update(self, reports, frame: int) -> None:
        """Store CHANNEL_REPORTs delivered at the start of ``frame``, in the lanes where each was
        delivered, unless a newer gain of that link is held."""
        if len(reports[0].payload) == 2:
            self._update_packed(reports, frame)
            return
        if self._update_at_once(reports, frame):
            return
        newest = self.newest.copy()
        arrived = [(msg.payload[0], received(msg)) for msg in reports]
        for msg in reports:
            k, m, l, g = msg.payload
            n, lanes = msg.subnet, received(msg)
            held = self.period[:, n, m, l]
            if lanes.all() and (held <= k).all():
                self.G[:, n, m, l] = g
                self.period[:, n, m, l] = k
            else:
                use = lanes & (held <= k)
                self.G[:, n, m, l] = np.where(use, g, self.G[:, n, m, l])
                self.period[:, n, m, l] = np.where(use, k, held)
            newest = np.where(lanes, np.maximum(newest, k), newest)
        self.newest = newest
        for k, lanes in arrived:
            self.last_frame = np.where(lanes & (newest == k), frame, self.last_frame)

    def _update_packed(self, reports, frame: int) -> None:
        """:meth:`update` for packed reports: each sets its receiver's whole row (R, N_tx, L)."""
        newest = self.newest.copy()
        for msg in reports:
            k, g = msg.payload
            n, lanes = msg.subnet, received(msg)
            use = lanes & (self.period[:, n, 0, 0] <= k)  # a row is always set whole
            self.G[:, n] = np.where(use[:, None, None], g, self.G[:, n])
            self.period[:, n] = np.where(use[:, None, None], k, self.period[:, n])
            newest = np.where(lanes, np.maximum(newest, k), newest)
        self.newest = newest
        for msg in reports:
            hit = received(msg) & (newest == msg.payload[0])
            self.last_frame = np.where(hit, frame, self.last_frame)

    def _update_at_once(self, reports, frame: int) -> bool:
        """:meth:`update` on arrays, when no link is reported twice (then the order of the reports does
        not matter); False (nothing done) otherwise."""
        R, N, _, L = self.G.shape
        n = np.array([msg.subnet for msg in reports], np.intp)
        k, m, l = (np.array(v, np.int64) for v in zip(*[msg.payload[:3] for msg in reports]))
        key = (n * N + m) * L + l
        if len(np.unique(key)) < len(key):
            return False
        lanes = np.stack([received(msg) for msg in reports], axis=1)  # (R, B)
        g = np.stack([msg.payload[3] for msg in reports], axis=1)  # (R, B)
        held = self.period[:, n, m, l]  # (R, B)
        use = lanes & (held <= k)
        self.G[:, n, m, l] = np.where(use, g, self.G[:, n, m, l])
        self.period[:, n, m, l] = np.where(use, k, held)
        newest = np.maximum(self.newest, np.where(lanes, k, -1).max(axis=1))
        self.newest = newest
        hit = (lanes & (k == newest[:, None])).any(axis=1)
        self.last_frame = np.where(hit, frame, self.last_frame)
        return True

    def due(self, frame: int) -> np.ndarray:
        """(R,) bool: the lanes whose newest period is to be allocated at the start of ``frame``."""
        fresh = self.newest > self.allocated
        if not fresh.any():
            return fresh
        R = len(self.newest)
        held = self.period.reshape(R, -1)
        complete = (held == self.newest[:, None]).all(axis=1)
        stopped = frame > self.last_frame  # this frame brought none of its reports
        return fresh & (held >= 0).all(axis=1) & (complete | stopped)
