"""Message trace: counters of every message kind and sensing operation (always on), and full
per-event rows for selected lanes (only when asked).

The counters are filled by the engine from what was actually sent and sensed; protocols never
report their own costs. The rows' schema is :data:`netsim.core.results.TRACE_SCHEMA` (docs/MODEL.md §8):
``lane`` is the episode index of the lane, ``event`` one of tx, rx, drop, sense, hop, queue,
``reason`` (drop and queue rows) one of loss, sinr, capacity, and ``link`` the transport link
("parent-ap3") of hop, queue and drop rows of a transport.

Signalling transports also count, per kind and lane, the deliveries and their delay (µs from the
posting tick to the delivering frame start), the lanes lost and the airtime (:meth:`Trace.delivered`,
:meth:`Trace.lost`, :meth:`Trace.airtime`; :attr:`Trace.transport`).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, cast

import numpy as np
import pyarrow as pa

from netsim.core.results import PLANT_TRACE_SCHEMA, TRACE_SCHEMA
from netsim.engine.clock import FRAME_US
from netsim.engine.message import Kind, Message

ROW_SCHEMA = TRACE_SCHEMA  # trace.parquet's columns (netsim/core/results.py)
REASONS = ("loss", "sinr", "capacity")


PLANT_SCHEMA = PLANT_TRACE_SCHEMA  # plant_trace.parquet's columns (netsim/core/results.py)


def plant_table(rows: list[tuple]) -> pa.Table:
    """Per-frame plant rows (protocol, lane = episode, frame, subnet, cost, force, x, theta, and the AP's
    interference_w, power_w, ap_x, ap_y)."""
    cols: list[Sequence[Any]] = list(zip(*rows)) if rows else [[] for _ in PLANT_SCHEMA]
    return pa.table({f.name: pa.array(c, f.type) for f, c in zip(PLANT_SCHEMA, cols)}, schema=PLANT_SCHEMA)


class Trace:
    """Per-network trace.

    count[kind], bits[kind], fail[kind]: (R, N) int64 arrays indexed by lane and the subnetwork
    that sent the message (or performed the sensing operation). With ``devices`` = M > 1 pairs per
    subnetwork they are (R, N M), indexed by the device d = n M + m a message is of (``Message.device``;
    0, the AP's first pair, for the AP's own messages and sensing).
    """

    def __init__(
        self,
        protocol: str,
        n_lanes: int,
        n_subnets: int,
        episodes: Sequence[int],
        row_lanes: Sequence[int] = (),
        row_kinds: Sequence[str] | None = None,
        all_lanes: np.ndarray | None = None,
        devices: int = 1,
    ):
        self.protocol = protocol
        self._m = devices
        n_subnets *= devices
        self.held = np.zeros((n_lanes, n_subnets), np.int64)  # samples an event-triggered sensor kept (R, N)
        shape = (n_subnets, n_lanes)  # subnet-major inside, so each update touches one row
        self._count = {k: np.zeros(shape, np.int64) for k in Kind}
        self._bits = {k: np.zeros(shape, np.int64) for k in Kind}
        self._fail = {k: np.zeros(shape, np.int64) for k in Kind}
        # messages that exist in every lane (the network's shared all-lanes mask) counted as ints
        self._all = all_lanes
        self._count_all = {k: [0] * n_subnets for k in Kind}
        self._bits_all = {k: [0] * n_subnets for k in Kind}
        # transport accounting per kind, (R,) per lane (summed over subnetworks), and all-lane scalars
        self._dlv = {k: np.zeros(n_lanes, np.int64) for k in Kind}
        self._dsum = {k: np.zeros(n_lanes, np.int64) for k in Kind}
        self._dmax = {k: np.full(n_lanes, -1, np.int64) for k in Kind}
        self._lost = {k: np.zeros(n_lanes, np.int64) for k in Kind}
        self._air = {k: np.zeros(n_lanes) for k in Kind}
        # values beyond one per message (a packed CHANNEL_REPORT carries L N), per kind and lane
        self._xval = {k: np.zeros(n_lanes, np.int64) for k in Kind}
        # age (frames) of the gains a parent allocated from: sum of each allocation's mean, allocations, max
        self._age_sum = np.zeros(n_lanes)
        self._age_n = np.zeros(n_lanes, np.int64)
        self._age_max = np.full(n_lanes, np.nan)
        self._dlv_all = dict.fromkeys(Kind, 0)
        self._dsum_all = dict.fromkeys(Kind, 0)
        self._dmax_all = dict.fromkeys(Kind, -1)
        self._next_id = 0
        episode_to_lane = {int(e): i for i, e in enumerate(episodes)}
        self._row_lanes = [(episode_to_lane[e], e) for e in row_lanes if e in episode_to_lane]
        self._row_kinds = None if row_kinds is None else {Kind(k) for k in row_kinds}
        self.rows: list[tuple] = []
        self.now = lambda: 0  # the engine sets this to its integer-microsecond clock

    @property
    def recording(self) -> bool:
        return bool(self._row_lanes)

    @property
    def row_lanes(self) -> list[tuple[int, int]]:
        """(lane index, episode) of the lanes whose rows are recorded."""
        return self._row_lanes

    def _wants(self, kind: Kind) -> bool:
        return bool(self._row_lanes) and (self._row_kinds is None or kind in self._row_kinds)

    def sent(self, msg: Message) -> None:
        """A message leaves its source (counted in every lane where it exists)."""
        msg.msg_id = self._next_id
        self._next_id += 1
        kind, n, c = msg.kind, msg.subnet * self._m + msg.device, msg.copies
        if msg.lanes is self._all:
            self._count_all[kind][n] += c
            self._bits_all[kind][n] += c * msg.bits
        else:
            self._count[kind][n] += c * msg.lanes
            if msg.bits:
                np.add(self._bits[kind][n], c * msg.bits, out=self._bits[kind][n], where=msg.lanes)
        if msg.values != 1:
            self._xval[kind] += c * (msg.values - 1) * np.asarray(msg.lanes, np.int64)
        if self._row_lanes and self._wants(kind):
            self._rows(msg, "tx", None)

    def received(self, msg: Message) -> None:
        """The medium has decided delivery (msg.delivered); failures are counted per lane."""
        if msg.delivered is not msg.lanes:
            self._fail[msg.kind][msg.subnet * self._m + msg.device] += msg.copies * (msg.lanes > msg.delivered)
        if self._row_lanes and self._wants(msg.kind):
            self._rows(msg, "rx", True)
            self._rows(msg, "drop", False)

    # ---- signalling transports ----------------------------------------------------------------
    def delivered(self, msg: Message, mask: np.ndarray, delay_us) -> None:
        """A transport delivers ``msg`` now in the lanes ``mask`` (R,) bool, ``delay_us`` (int, or
        (R,) int) µs after it was posted: counted per lane (deliveries, delay sum and maximum)."""
        kind, c = msg.kind, msg.copies
        if mask is self._all and np.ndim(delay_us) == 0:
            d = int(delay_us)
            self._dlv_all[kind] += c
            self._dsum_all[kind] += c * d
            if d > self._dmax_all[kind]:
                self._dmax_all[kind] = d
        else:
            d_arr = np.broadcast_to(np.asarray(delay_us, np.int64), mask.shape)
            self._dlv[kind] += c * mask
            self._dsum[kind] += c * np.where(mask, d_arr, 0)
            np.maximum(self._dmax[kind], np.where(mask, d_arr, -1), out=self._dmax[kind])
        if self._row_lanes and self._wants(kind):
            self._rows(msg, "rx", True, mask=mask)

    def lost(self, msg: Message, mask: np.ndarray, reason: str, link: str | None = None, tick=None) -> None:
        """``msg`` is lost in the lanes ``mask`` (R,) bool for ``reason`` (loss, sinr or capacity), on
        ``link`` at ``tick`` (int or (R,) µs, default now): counted per lane (also as failures)."""
        if reason not in REASONS:
            raise ValueError(f"unknown loss reason {reason!r} (known: {', '.join(REASONS)})")
        self._lost[msg.kind] += msg.copies * mask
        self._fail[msg.kind][msg.subnet * self._m + msg.device] += msg.copies * mask
        if self._row_lanes and self._wants(msg.kind):
            self._rows(msg, "drop", False, mask=mask, reason=reason, link=link, tick=tick)

    def airtime(self, msg: Message, airtime_us: np.ndarray) -> None:
        """``msg`` occupied ``airtime_us`` (R,) µs of resources (summed per lane)."""
        self._air[msg.kind] += airtime_us

    def gain_age(self, mean_frames: np.ndarray, max_frames: np.ndarray, lanes: np.ndarray) -> None:
        """A parent allocated in the lanes ``lanes`` (R,) bool from gains whose age (frames from the
        frame they were sensed in to this one) is ``mean_frames`` (R,) on average, ``max_frames`` (R,)
        at most."""
        self._age_sum += np.where(lanes, mean_frames, 0.0)
        self._age_n += lanes
        self._age_max = np.where(lanes, np.fmax(self._age_max, max_frames), self._age_max)

    @property
    def ages(self) -> tuple[np.ndarray, np.ndarray]:
        """(R,) mean over a lane's allocations of the mean age of the gains each used, and (R,) the
        oldest gain used (frames; NaN where the parent never allocated)."""
        with np.errstate(invalid="ignore", divide="ignore"):
            mean = np.where(self._age_n > 0, self._age_sum / np.maximum(self._age_n, 1), np.nan)
        return mean, self._age_max.copy()

    def hop(self, msg: Message, mask: np.ndarray, link: str, tick) -> None:
        """Traced lanes only: ``msg`` crosses ``link``, arriving at its far end at ``tick`` ((R,) µs)."""
        if self._row_lanes and self._wants(msg.kind):
            self._rows(msg, "hop", True, mask=mask, link=link, tick=tick)

    def queued(self, msg: Message, mask: np.ndarray, link: str, tick) -> None:
        """Traced lanes only: ``msg`` waits for ``link``'s capacity from ``tick`` ((R,) µs) on."""
        if self._row_lanes and self._wants(msg.kind):
            self._rows(msg, "queue", None, mask=mask, reason="capacity", link=link, tick=tick)

    @property
    def transport(self) -> dict[Kind, dict[str, np.ndarray]]:
        """Per kind, (R,) arrays: ``delivered`` (lane-deliveries), ``lost``, ``delay_sum_us``,
        ``delay_max_us`` (-1 where nothing was delivered), ``airtime_us`` and ``extra_values`` (the
        values sent beyond one per message: :attr:`Message.values` - 1, summed)."""
        out = {}
        for k in Kind:
            dlv = self._dlv[k] + self._dlv_all[k]
            dmax = np.maximum(self._dmax[k], self._dmax_all[k])
            out[k] = {
                "delivered": dlv,
                "lost": self._lost[k].copy(),
                "delay_sum_us": self._dsum[k] + self._dsum_all[k],
                "delay_max_us": dmax,
                "airtime_us": self._air[k].copy(),
                "extra_values": self._xval[k].copy(),
            }
        return out

    def sensed(self, kind: Kind, subnet: int, n_ops: int, lanes: np.ndarray | None = None) -> None:
        """``n_ops`` sensing operations by ``subnet`` in every lane (or the lanes given)."""
        if lanes is None:
            self._count_all[kind][subnet * self._m] += n_ops
        else:
            self._count[kind][subnet * self._m] += lanes * n_ops
        if self._row_lanes and self._wants(kind):
            for lane, episode in self._row_lanes:
                if lanes is None or lanes[lane]:
                    tick = self.now()
                    self.rows.append(
                        (
                            self.protocol,
                            tick,
                            tick // FRAME_US,
                            episode,
                            "sense",
                            kind.value,
                            -1,
                            f"ap{subnet}",
                            "",
                            subnet,
                            "",
                            0,
                            None,
                            None,
                            None,
                            None,
                            None,
                        )
                    )

    def _rows(
        self,
        msg: Message,
        event: str,
        ok: bool | None,
        mask: np.ndarray | None = None,
        reason: str | None = None,
        link: str | None = None,
        tick: np.ndarray | int | None = None,
    ) -> None:
        """Rows of the traced lanes where the message exists (and, with ``ok``, was delivered or not;
        with ``mask`` (R,) bool, only those lanes); ``tick``: int or (R,) µs (default: now)."""
        delivered = cast(np.ndarray, msg.delivered)  # set by the medium whenever ok is given
        for lane, episode in self._row_lanes:
            if not msg.lanes[lane]:
                continue
            if mask is not None:
                if not mask[lane]:
                    continue
            elif ok is not None and bool(delivered[lane]) != ok:
                continue
            sub = "" if msg.subbands is None else "".join("1" if b else "0" for b in msg.subbands[lane])
            power = None
            if msg.power_w is not None and msg.power_w[lane] > 0:
                power = float(10 * np.log10(msg.power_w[lane]) + 30)
            sinr = None if msg.sinr_db is None or event == "tx" else float(msg.sinr_db[lane])
            t = self.now() if tick is None else int(np.broadcast_to(tick, msg.lanes.shape)[lane])
            self.rows.append(
                (
                    self.protocol,
                    t,
                    t // FRAME_US,
                    episode,
                    event,
                    msg.kind.value,
                    msg.msg_id,
                    msg.src,
                    msg.dst,
                    msg.subnet,
                    sub,
                    msg.bits,
                    power,
                    sinr,
                    None if ok is None else ok,
                    reason,
                    link,
                )
            )

    def row_table(self) -> pa.Table:
        cols: list[Sequence[Any]] = list(zip(*self.rows)) if self.rows else [[] for _ in ROW_SCHEMA]
        return pa.table({f.name: pa.array(c, f.type) for f, c in zip(ROW_SCHEMA, cols)}, schema=ROW_SCHEMA)

    @property
    def count(self) -> dict[Kind, np.ndarray]:
        """Per kind, (R, N) number of messages sent (or sensing operations made) per lane and subnet."""
        return {k: (self._count[k] + np.asarray(self._count_all[k])[:, None]).T for k in Kind}

    @property
    def bits(self) -> dict[Kind, np.ndarray]:
        """Per kind, (R, N) bits sent."""
        return {k: (self._bits[k] + np.asarray(self._bits_all[k])[:, None]).T for k in Kind}

    @property
    def fail(self) -> dict[Kind, np.ndarray]:
        """Per kind, (R, N) messages not delivered."""
        return {k: self._fail[k].T.copy() for k in Kind}
