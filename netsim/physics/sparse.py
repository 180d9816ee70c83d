"""Sparse interference (docs/MODEL.md §5.7): the channel computed on the kept links only.

The source ``sparse`` (``channel.source: sparse``; its sub-section ``channel.sparse``, :class:`SparseParams`).
With ``channel.sparse.floor_db`` = F (dB, <= 0) a link is *left out* when its mean received power
at P_max (path loss plus shadowing, no fading) lies at least |F| below the noise per block in every LOS
state it can take before the next refresh: its gain is 0 and no fading is drawn for it. The kept links
of each lane are chosen again every ``channel.sparse.refresh_frames`` = T frames, with a safety margin
X (dB, per lane and direction) that bounds how much any link's mean loss can fall in T frames at the
deployment speed, so a link left out at a refresh stays at least |F| below the noise until the next one.

Layout: per direction the kept links of all lanes form one flat list, lane-major and (rx, tx)-sorted
within a lane (``flat`` = lane N² + rx N + tx); the fading state is the flat form of the scenario's
fading model (netsim/physics/channel/fading.py), lane r drawing its links' uniforms from its own "fading_ul" /
"fading_dl" stream. Outputs stay dense, (R, N, N, L, K) with zeros on left-out links, so the engine
and every protocol read them as before.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, cast

import numpy as np
from pydantic import Field

from netsim.core.schema import Section
from netsim.physics.channel import (
    SOURCES,
    Channel,
    ChannelParams,
    ChannelSetting,
    MedianLos,
    StochasticLos,
    link_distance,
    pathloss_los_lg_db,
    pathloss_nlos_lg_db,
)

__all__ = ["SparseChannel", "NLOS_SLOPE_DB_PER_DECADE", "W_MAX", "W_SLOPE_MAX"]

NLOS_SLOPE_DB_PER_DECADE = 25.5  # the steepest path-loss slope of InF-SL (PL_NLOS), dB per decade of distance
W_MAX = 1.0 / math.sqrt(2.0)  # sup of the shadowing weight w(d) = (1 - e) / sqrt(2 (1 + e)), e = exp(-d / dc)
W_SLOPE_MAX = 0.5  # sup of dc |dw/dd| = e (3 + e) / (2 (1 + e))^1.5 over e in (0, 1]


@dataclass
class _Direction:
    """The kept links of one direction (UL or DL)."""

    index: int  # 0 UL, 1 DL (the LOS model's axis)
    rngs: Sequence[np.random.Generator]
    model: Any = None  # flat fading model (netsim.physics.channel.fading._Fading) of the kept links
    flat: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))  # (M,) lane N² + rx N + tx
    runs: list = field(default_factory=list)  # per lane: (kept runs, gaps) or None (many gaps), see _runs
    ends: np.ndarray = field(default_factory=lambda: np.zeros(1, np.int64))  # (R + 1,) lane r: flat[ends[r]:ends[r+1]]
    kept: np.ndarray = field(default_factory=lambda: np.zeros((0, 0, 0), bool))  # (R, N, N), last refresh
    margin_db: np.ndarray = field(default_factory=lambda: np.zeros(0))  # (R,) dB, X of the last refresh


MAX_RUNS = 64  # a lane whose kept links form more runs than this is scattered row by row


def _runs(local: np.ndarray, nn: int, offset: int):
    """The kept links ``local`` (sorted indices into a lane's nn links) as ``(kept runs, gaps)``: kept runs
    (dst, src, n) copy n rows from the flat list at offset + src to dst, gaps (dst, n) are zeroed; None
    when there are more than MAX_RUNS runs."""
    breaks = np.flatnonzero(np.diff(local) != 1) + 1
    if len(breaks) + 1 > MAX_RUNS:
        return None
    starts = np.concatenate([[0], breaks])
    stops = np.concatenate([breaks, [len(local)]])
    kept = [(int(local[i]), offset + int(i), int(j - i)) for i, j in zip(starts, stops)]
    gaps, pos = [], 0
    for dst, _, n in kept:
        if dst > pos:
            gaps.append((pos, dst - pos))
        pos = dst + n
    if pos < nn:
        gaps.append((pos, nn - pos))
    return kept, gaps


def _rows_view(a: np.ndarray) -> np.ndarray:
    """(M, L, K) float rows as (M,) opaque items of L K floats (a fast path for whole-row scatters)."""
    m = a.shape[0]
    return a.reshape(m, -1).view(np.dtype((np.void, a.itemsize * a[0].size))).reshape(m)


class SparseParams(Section):
    """Sub-section ``channel.sparse`` (``channel.source: sparse``; before it, the keys were
    ``radio.interference_floor_db``, whose number alone selected the source, and
    ``radio.neighbour_refresh_frames``, still read with the same meaning: netsim/scenario/config.py)."""

    floor_db: float = Field(
        -20.0,
        le=0,
        description="a link whose mean received power at P_max (path loss plus shadowing, no fading) lies this far "
        "below the noise is left out (docs/MODEL.md §5.7)",
        json_schema_extra={"unit": "dB"},
    )
    refresh_frames: int = Field(
        10,
        gt=0,
        description="the kept links are chosen again every this many frames",
        json_schema_extra={"unit": "frames"},
    )


@SOURCES.register("sparse")
class SparseChannel(Channel):
    """The models (:class:`Channel`) on the links above channel.sparse.floor_db only (module
    docstring). Same interface: ``step(ap, sensor, actuator) -> (gain_ul, gain_dl)`` (R, N, N, L, K)
    linear, 0 on left-out links. After a step:
    ``kept_ul``, ``kept_dl`` (R, N, N) bool (the own links are always kept), ``margin_ul_db``,
    ``margin_dl_db`` (R,) the margins X of the last refresh, and the diagnostics of :class:`Channel`
    (``loss_ul_db``, ``d_ul``, ``los_ul``, ... (R, N, N), every link)."""

    Params = SparseParams

    def __init__(
        self,
        params: ChannelParams | ChannelSetting,
        n_subnets: int,
        rngs: Mapping[str, Sequence[np.random.Generator]],
        los: str | None = None,
        shadowing: str | None = None,
        fading: str | None = None,
    ):
        super().__init__(params, n_subnets, rngs, los, shadowing, fading)
        p = self.params
        radio = p.radio
        section = cast(SparseParams, p.channel.section("sparse"))
        self.floor_db = float(section.floor_db)
        self.refresh_frames = int(section.refresh_frames)
        # left out iff P_max - loss <= noise + floor, i.e. loss >= threshold (dB)
        self.threshold_db = radio.p_max_dbm - radio.noise_per_block_dbm - self.floor_db
        self.frame = 0
        shadow = self.shadowing_model
        self._sigma = (float(shadow.sigma_db(np.True_)), float(shadow.sigma_db(np.False_)))  # (LOS, NLOS) dB
        n = shadow.n
        grid = shadow.field.reshape(self.n_lanes, n, n)
        gx = np.abs(np.diff(grid, axis=1)).max(axis=(1, 2))
        gy = np.abs(np.diff(grid, axis=2)).max(axis=(1, 2))
        self.field_gradient = np.hypot(gx, gy) / p.grid_step_m  # (R,) 1/m, sup |grad f| of the bilinear field
        self.field_max = np.abs(shadow.field).max(axis=1)  # (R,) sup |f|

    def _make_fading(self, fading_cls, rngs) -> None:
        self._fading_cls = fading_cls
        self._ul = _Direction(0, rngs["fading_ul"])
        self._dl = _Direction(1, rngs["fading_dl"])

    # ---- the kept links -----------------------------------------------------------------------
    def margin_db(self, d_out: np.ndarray) -> np.ndarray:
        """X (R,) dB: the most a link's mean loss (its smallest over the LOS states it can take) can fall in
        T frames when its distance is at least ``d_out`` (R,) m at the refresh: both ends move at most
        v T_frame per frame, so the distance changes by at most dd = 2 v T T_frame and each end's field
        value by at most |grad f| v T T_frame; path loss falls by at most 25.5 log10(d / (d - dd)) and the
        shadowing sigma w(d) (f_A + f_B) by at most sigma_max (w_max 2 |grad f| v T T_frame + 2 sup|f|
        (0.5 / dc) dd) (docs/MODEL.md §5.7)."""
        p = self.params
        step = p.speed_mps * self.refresh_frames * p.frame_s  # m, one end's displacement bound
        dd = 2.0 * step
        lo = p.min_distance_m
        with np.errstate(divide="ignore", invalid="ignore"):
            pl = NLOS_SLOPE_DB_PER_DECADE * np.log10(np.maximum(d_out, lo) / np.maximum(d_out - dd, lo))
        pl = np.where(np.isfinite(d_out), pl, 0.0)
        sigma = max(self._sigma)
        shadow = sigma * (
            W_MAX * 2.0 * self.field_gradient * step + 2.0 * self.field_max * W_SLOPE_MAX / p.decorrelation_m * dd
        )
        return pl + shadow

    def _los_possible(self, d: np.ndarray, index: int) -> np.ndarray | bool:
        """(R, N, N) bool: links that can be LOS at some distance within dd = 2 v T T_frame of d (m) before
        the next refresh. Stochastic LOS: LOS iff d < its threshold distance; median LOS: iff
        P_LOS(d) > 0.5; any other model: every link."""
        dd = 2.0 * self.params.speed_mps * self.refresh_frames * self.params.frame_s
        lm = self.los_model
        if isinstance(lm, StochasticLos):
            return lm.threshold_m[:, index] > d - dd
        if isinstance(lm, MedianLos):
            near = np.maximum(d - dd, 0.0)
            return lm(near, near)[index]
        return True

    def _optimistic_loss(self, d: np.ndarray, c: np.ndarray, los_possible: np.ndarray | bool) -> np.ndarray:
        """The smallest mean loss (R, N, N) dB over the LOS states a link can take before the next refresh,
        from distances d and the shadowing factor c = w(d) (f_rx + f_tx)."""
        p = self.params
        lg = np.log10(np.maximum(d, p.min_distance_m))
        pl_los = pathloss_los_lg_db(lg, p.fc_ghz)
        pl_nlos = np.maximum(pathloss_nlos_lg_db(lg, p.fc_ghz), pl_los)
        if p.pl_floor_los_1m:
            pl_los = np.maximum(pl_los, self._pl_floor)
            pl_nlos = np.maximum(pl_nlos, self._pl_floor)
        nlos = pl_nlos + self._sigma[1] * c
        return np.where(los_possible, np.minimum(pl_los + self._sigma[0] * c, nlos), nlos)

    def _weight(self, d: np.ndarray) -> np.ndarray:
        """Shadowing weight w(d) = (1 - e) / (sqrt 2 sqrt(1 + e)), e = exp(-d / dc), any shape."""
        e = np.exp(d * (-1.0 / self.params.decorrelation_m))
        return (1.0 - e) / np.sqrt(2.0 * (1.0 + e))

    def _select(self, st: _Direction, rx: np.ndarray, tx: np.ndarray, f_rx: np.ndarray, f_tx: np.ndarray) -> None:
        """Choose the kept links of one direction anew and carry the fading state of those kept before;
        a link that enters gets a fresh stationary state from its lane's stream (after the frame's
        innovations of the links kept before)."""
        R, N = self.n_lanes, self.n_subnets
        d = link_distance(rx, tx)  # (R, N, N)
        c = self._weight(d) * (f_rx[:, :, None] + f_tx[:, None, :])
        loss = self._optimistic_loss(d, c, self._los_possible(d, st.index))
        own = np.eye(N, dtype=bool)
        out = (loss >= self.threshold_db) & ~own
        d_out = np.where(out, d, np.inf).min(axis=(1, 2))  # (R,) the nearest left-out link (margin 0)
        st.margin_db = margin = self.margin_db(d_out)
        kept = (loss < self.threshold_db + margin[:, None, None]) | own
        flat = np.flatnonzero(kept)
        lane = flat // (N * N)
        counts = np.bincount(lane, minlength=R)
        cls, shape = self._fading_cls, (len(flat), *self.params.subband_shape)
        if st.model is None:
            model = cls(self.params, shape, st.rngs, lane_sizes=counts)
        elif np.array_equal(flat, st.flat):  # the same links: the state goes on
            st.model._advance()
            model = st.model
        else:
            st.model._advance()  # this frame's innovations of the links kept so far
            lk = math.prod(shape[1:])
            pos = np.minimum(np.searchsorted(st.flat, flat), max(len(st.flat) - 1, 0))
            stay = st.flat[pos] == flat
            kept_h = st.model._h.reshape(2, -1, lk)[:, pos[stay]]  # a copy: the old model is freed first
            st.model = None
            model = cls(self.params, shape, st.rngs, lane_sizes=counts, init=False)
            h = model._h.reshape(2, -1, lk)
            h[:, stay] = kept_h
            del kept_h
            enter = ~stay
            if enter.any():
                fresh = cls(self.params, (int(enter.sum()), *shape[1:]), st.rngs, np.bincount(lane[enter], minlength=R))
                h[:, enter] = fresh._h.reshape(2, -1, lk)
        st.model, st.flat, st.kept = model, flat, kept
        st.ends = np.concatenate([[0], np.cumsum(counts)])
        st.runs = [_runs(flat[a:b] - r * N * N, N * N, a) for r, (a, b) in enumerate(zip(st.ends[:-1], st.ends[1:]))]

    # ---- one frame ------------------------------------------------------------------------------
    def _direction(self, st: _Direction, rx, tx, f_rx, f_tx, refresh: bool) -> tuple[np.ndarray, ...]:
        """(gain (R, N, N, L, K) with zeros on the left-out links, d, los, loss (R, N, N)). The large scale
        is computed for every link, as in :class:`Channel` (N² per frame, without the L K factor of the
        fading); fading only for the kept links."""
        if refresh:
            self._select(st, rx, tx, f_rx, f_tx)
        else:
            st.model._advance()
        d = link_distance(rx, tx)
        lm = self.los_model
        los = d < lm.threshold_m[:, st.index] if isinstance(lm, StochasticLos) else lm(d, d)[st.index]
        loss, g = self._large_scale(d, los, f_rx, f_tx)
        if len(st.flat) == g.size:  # every link kept: the dense layout, no scatter
            gain = np.empty(self.gain_shape, self.dtype)
            st.model._factor(gain.reshape(st.model._tmp.shape))
            gain *= g[..., None, None]
            return gain, d, los, loss
        R, nn = self.n_lanes, self.n_subnets**2
        factor = np.empty((len(st.flat), *self.params.subband_shape), self.dtype)
        st.model._factor(factor.reshape(st.model._tmp.shape))
        gain = np.empty(self.gain_shape, self.dtype)
        rows = gain.reshape(R, nn, *self.params.subband_shape)
        for r in range(R):
            a, b = st.ends[r], st.ends[r + 1]
            runs = st.runs[r]
            if runs is None:  # many gaps: one scatter of whole (L, K) rows
                rows[r] = 0.0
                np.put(_rows_view(rows[r]), st.flat[a:b] - r * nn, _rows_view(factor[a:b]))
                continue
            kept_runs, gaps = runs  # few gaps (every link kept: one block copy)
            for dst, src, n in kept_runs:
                rows[r, dst : dst + n] = factor[src : src + n]
            for dst, n in gaps:
                rows[r, dst : dst + n] = 0.0
        gain *= g[..., None, None]
        return gain, d, los, loss

    def step(self, ap: np.ndarray, sensor: np.ndarray, actuator: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """This frame's (gain_ul, gain_dl), each (R, N, N, L, K) linear, 0 on the left-out links."""
        n = self.n_subnets
        refresh = self.frame % self.refresh_frames == 0
        self.frame += 1
        f = self.shadowing_model.field_at(np.concatenate([ap, sensor, actuator], axis=1))
        f_ap, f_sensor, f_actuator = f[:, :n], f[:, n : 2 * n], f[:, 2 * n :]
        gain_ul, self.d_ul, self.los_ul, self.loss_ul_db = self._direction(
            self._ul, ap, sensor, f_ap, f_sensor, refresh
        )
        gain_dl, self.d_dl, self.los_dl, self.loss_dl_db = self._direction(
            self._dl, actuator, ap, f_actuator, f_ap, refresh
        )
        return gain_ul, gain_dl

    @property
    def kept_ul(self) -> np.ndarray:
        return self._ul.kept

    @property
    def kept_dl(self) -> np.ndarray:
        return self._dl.kept

    @property
    def margin_ul_db(self) -> np.ndarray:
        return self._ul.margin_db

    @property
    def margin_dl_db(self) -> np.ndarray:
        return self._dl.margin_db

    @property
    def flat_ul(self) -> np.ndarray:
        return self._ul.flat

    @property
    def flat_dl(self) -> np.ndarray:
        return self._dl.flat
