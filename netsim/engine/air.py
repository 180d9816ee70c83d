"""The ``air`` signalling transport: the parent cell on its own carrier (docs/MODEL.md §8, "The air
transport").

The APs' reports (UL, AP n -> parent) and the parent's allocations and parameters (DL, parent ->
AP n) share a pool of ``resource_blocks`` resource blocks (RBs) per frame, each ``block_bandwidth_hz``
wide and one slot of ``slot_us`` long, with Pi = 2 B tau channel uses: ``frequency_blocks`` RBs side by
side in each slot, the slots one after the other in the frame's free time. RB j of the pool lies on
frequency block j mod ``frequency_blocks``; the RBs of one frequency block share its fading within
the frame (the coherence time, about 1 / f_D = 10 ms, is far longer than the 800 µs free time).
A message of D bits needs n = ceil(D / (R_c Pi)) RBs (R_c = ``radio.code_rate``) and carries
b = D / (R_c n) bits on each; it is received with probability prod over its RBs of
(1 - eps(SNR, b, Pi)) (the finite-blocklength BLER, ``netsim.physics.radio.bler``), SNR = P_max g / (N0 B NF)
on the RB's parent-link gain g (``World.parent_gain_ul`` / ``parent_gain_dl``,
netsim/physics/parent_link.py; no interference: its own carrier).

Per frame f and lane, the queued messages posted by ``UL_END_US`` of frame f (later ones wait for
frame f + 1) are scheduled in round-robin order over N + 1 queues (the N APs' UL queues and the
parent's DL queue), FIFO within a queue: round k serves the k-th message of each queue, from the
lane's round-robin pointer on. RBs are taken in that order until the first message that does not fit
(strict order: it and everything after it wait for the next frame, and the pointer starts there).
A served message costs n RBs x slot of airtime per attempt; one uniform per lane and attempt
("transport" stream, name "air") decides it. A failed attempt is retransmitted in the next frame's
pool, up to ``max_retx`` times, then lost ("sinr"). A delivered message reaches its node at the
start of frame f + 1 (the same one-frame delay as ``ideal``'s default when it fits at once). Losses
for "capacity": a message needing more RBs than the pool has never fits (lost when posted), and a
message still undelivered ``max_wait_frames`` frames after the frame it was posted in is dropped
(a queue bound, so that a load beyond the pool does not grow the queue without end).
"""

from __future__ import annotations

import dataclasses
import math
from typing import TYPE_CHECKING

import numpy as np
from pydantic import Field, field_validator, model_validator

from netsim.core.errors import UserError
from netsim.core.rng import lane_streams
from netsim.core.schema import field_error
from netsim.core.timing import DL_END_US, DL_START_US, FRAME_US, UL_END_US, UL_START_US
from netsim.engine.message import Kind, Message
from netsim.engine.transport import TRANSPORTS, Transport, TransportParams
from netsim.physics import radio

if TYPE_CHECKING:
    from netsim.engine.host import TransportHost

__all__ = ["FREE_US", "AirParams", "AirTransport", "resource_blocks_needed"]

# the frame's free time: what the subnetworks' UL and DL slots leave of the frame (800 µs)
FREE_US = FRAME_US - (UL_END_US - UL_START_US) - (DL_END_US - DL_START_US)


class AirParams(TransportParams):
    """Scenario section ``signalling.air``: the parent cell's position and resource pool.

    Defaults from the subnetworks' numerology (docs/MODEL.md §5): an RB is one channel block,
    12 subcarriers x 480 kHz = 5.76 MHz, for one slot of 100 µs (Pi = 1152 channel uses, so every
    signalling message of docs/MODEL.md §8 fits one RB at R_c = 1/2); the pool is 12 RBs in
    frequency (a 69.12 MHz carrier) times the 8 slots of 100 µs in the frame's 800 µs free time.
    """

    position_m: tuple[float, float] | None = Field(
        None,
        description="parent controller position (x, y) in the hall (None: the centre)",
        json_schema_extra={"unit": "m"},
    )
    resource_blocks: int = Field(96, gt=0, description="resource blocks in the parent cell's pool per frame")
    frequency_blocks: int = Field(
        12, gt=0, description="resource blocks side by side in one slot (the carrier is this many blocks wide)"
    )
    block_bandwidth_hz: float = Field(
        5.76e6,
        gt=0,
        allow_inf_nan=False,
        description="bandwidth of one resource block",
        json_schema_extra={"unit": "Hz"},
    )
    slot_us: int = Field(
        100,
        gt=0,
        description="duration of one resource block (at most the frame's free time)",
        json_schema_extra={"unit": "µs"},
    )
    max_retx: int = Field(2, ge=0, description="retransmissions of a message after a failed attempt, then lost")
    max_wait_frames: int = Field(
        100,
        gt=0,
        description="a message undelivered this long after it was posted is dropped",
        json_schema_extra={"unit": "frames"},
    )

    @field_validator("slot_us")
    @classmethod
    def _fits_free_time(cls, v: int) -> int:
        if v > FREE_US:
            raise ValueError(
                f"{v} µs is longer than the frame's free time ({FREE_US} µs: the frame less its UL and DL slots)"
            )
        return v

    @model_validator(mode="after")
    def _slots_fit(self) -> AirParams:
        slots = -(-self.resource_blocks // self.frequency_blocks)
        if slots * self.slot_us > FREE_US:
            raise field_error(
                "resource_blocks",
                f"{self.resource_blocks} blocks in {slots} slots of {self.slot_us} µs"
                f" ({self.frequency_blocks} per slot) do not fit in the frame's free time ({FREE_US} µs)",
            )
        return self

    @property
    def fading_blocks(self) -> int:
        """C: frequency blocks the pool uses, min(frequency_blocks, resource_blocks)."""
        return min(self.frequency_blocks, self.resource_blocks)

    @property
    def channel_uses(self) -> float:
        """Pi = 2 B tau channel uses per resource block (1152 by default)."""
        return 2.0 * self.block_bandwidth_hz * self.slot_us * 1e-6

    def position_error(self, factory_size_m: float) -> str | None:
        """Why ``position_m`` is not in the hall [0, factory_size_m]^2, or None if it is."""
        if self.position_m is None:
            return None
        x, y = self.position_m
        if not (0.0 <= x <= factory_size_m and 0.0 <= y <= factory_size_m):
            return f"({x}, {y}) is outside the hall [0, {factory_size_m}]^2"
        return None

    def check_scenario(self, scenario, where: str) -> None:
        """Cross-section check: the parent position lies in the hall (``deployment.factory_size_m``)."""
        err = self.position_error(scenario.deployment.factory_size_m)
        if err is not None:
            raise field_error(f"{where}.position_m", err)


def resource_blocks_needed(bits: int, code_rate: float, channel_uses: float) -> int:
    """n = ceil(D / (R_c Pi)) RBs for a message of D bits (at least 1)."""
    return max(1, math.ceil(bits / (code_rate * channel_uses) - 1e-12))


@TRANSPORTS.register("air")
class AirTransport(Transport):
    """The parent cell's shared resource pool (module docstring). Per-lane state, vectorised over
    lanes: each lane has its own queue positions, round-robin pointer and draws.

    Queue of M messages (posting order): ``_pend`` (R, M) bool where a message still waits (or is
    retransmitted), ``_att`` (R, M) failed attempts; per message its queue ``_flow`` (0..N-1 the UL of
    AP n, N the parent's DL), AP ``_node``, direction ``_ul``, RBs ``_nrb``, bits per RB ``_brb``,
    first eligible frame ``_elig`` and posting frame ``_posted``.
    """

    Params = AirParams

    def __init__(self, host: TransportHost, params: AirParams, kinds: frozenset[Kind]):
        super().__init__(host, params, kinds)
        err = params.position_error(host.factory_size_m)
        if err is not None:
            raise UserError(f"signalling.air.position_m: {err}")
        rp = host.radio
        self.R, self.N = host.R, host.N
        self.pool = params.resource_blocks
        self.n_freq = params.fading_blocks
        self.slot_us = params.slot_us
        self.max_retx = params.max_retx
        self.max_wait = params.max_wait_frames
        self.channel_uses = params.channel_uses
        self.code_rate = rp.code_rate
        noise_dbm = rp.noise_psd_dbm_hz + 10.0 * math.log10(params.block_bandwidth_hz) + rp.noise_figure_db
        self.snr_per_gain = rp.p_max_w / float(radio.dbm_to_w(noise_dbm))  # P_max / (N0 B NF)
        self.rngs = lane_streams(host.seed, host.episodes, "transport", "air")
        self.ptr = np.zeros(self.R, np.int64)  # round-robin pointer per lane (a queue index 0..N)
        self._msgs: list[Message] = []
        self._flow = np.zeros(0, np.int64)
        self._node = np.zeros(0, np.int64)
        self._ul = np.zeros(0, bool)
        self._nrb = np.zeros(0, np.int64)
        self._brb = np.zeros(0)
        self._elig = np.zeros(0, np.int64)
        self._posted = np.zeros(0, np.int64)
        self._nlanes = np.zeros(0, np.int64)  # lanes where the message exists
        self._pend = np.zeros((self.R, 0), bool)
        self._att = np.zeros((self.R, 0), np.int64)
        self._new: list[tuple[Message, int, int, int]] = []
        self._gains: tuple[np.ndarray, np.ndarray] | None = None
        self._ready: dict[int, list[Message]] = {}

    # ---- the Transport interface ------------------------------------------------------------
    def post(self, msg: Message, now_us: int) -> None:
        """Queue ``msg`` (posted at tick ``now_us``) in the lanes ``msg.lanes``."""
        frame = now_us // FRAME_US
        elig = frame if now_us - frame * FRAME_US <= UL_END_US else frame + 1
        nrb = resource_blocks_needed(msg.bits, self.code_rate, self.channel_uses)
        if nrb > self.pool:  # never fits
            self.host.trace.lost(msg, np.array(msg.lanes, bool), "capacity")
            return
        self._new.append((msg, elig, frame, nrb))

    def step(self, frame: int) -> None:
        """Resolve the pool of the frame before (with its gains), then take this frame's gains."""
        if self._gains is not None:
            self._schedule(frame - 1, *self._gains)
        w = self.host.world
        ul, dl = w.parent_gain_ul, w.parent_gain_dl
        if ul is None or dl is None:
            raise RuntimeError("air transport: the world has no parent link (signalling.air not in the scenario)")
        self._gains = (ul, dl)

    def deliver(self, frame: int) -> list[Message]:
        return self._ready.pop(frame, [])

    # ---- the queue ---------------------------------------------------------------------------
    def _absorb(self) -> None:
        """Append the messages posted since the last schedule to the queue arrays."""
        if not self._new:
            return
        new, self._new = self._new, []
        N = self.N
        msgs = [m for m, *_ in new]
        ul = np.array([m.dst == "parent" for m in msgs])
        node = np.array([m.subnet for m in msgs], np.int64)
        nrb = np.array([n for *_, n in new], np.int64)
        bits = np.array([m.bits for m in msgs], float)
        self._msgs += msgs
        self._flow = np.concatenate([self._flow, np.where(ul, node, N)])
        self._node = np.concatenate([self._node, node])
        self._ul = np.concatenate([self._ul, ul])
        self._nrb = np.concatenate([self._nrb, nrb])
        self._brb = np.concatenate([self._brb, bits / (self.code_rate * nrb)])
        self._elig = np.concatenate([self._elig, np.array([e for _, e, _, _ in new], np.int64)])
        self._posted = np.concatenate([self._posted, np.array([f for _, _, f, _ in new], np.int64)])
        lanes = np.stack([np.asarray(m.lanes, bool) for m in msgs], axis=1)  # (R, new)
        self._nlanes = np.concatenate([self._nlanes, lanes.sum(axis=0)])
        self._pend = np.concatenate([self._pend, lanes], axis=1)
        self._att = np.concatenate([self._att, np.zeros(lanes.shape, np.int64)], axis=1)

    def _compact(self) -> None:
        keep = self._pend.any(axis=0)
        if keep.all():
            return
        idx = np.flatnonzero(keep)
        self._msgs = [self._msgs[i] for i in idx]
        for name in ("_flow", "_node", "_ul", "_nrb", "_brb", "_elig", "_posted", "_nlanes"):
            setattr(self, name, getattr(self, name)[idx])
        self._pend, self._att = self._pend[:, idx], self._att[:, idx]

    def _order(self, elig: np.ndarray) -> np.ndarray:
        """(R, S) message indices per lane in round-robin order, the first S = min(pool + 1, M) of it
        (eligible ones first; keys are distinct among eligible messages, so the order is unique)."""
        Fq = self.N + 1
        order = np.argsort(self._flow, kind="stable")  # by queue, FIFO within (posting order)
        fo = self._flow[order]
        # a lower bound on a message's place in every lane's round-robin order: with k its position in
        # its queue and n_j the eligible messages of queue j, place = sum_j min(n_j, k + [j before it])
        # >= sum_j min(n_all_j, rank), where rank <= k and n_all_j <= n_j count the messages eligible in
        # every lane. A message whose bound exceeds the pool is never among the first pool + 1; the
        # kept set holds every earlier message of a kept one's queue, so the positions below are exact.
        everywhere = elig[:, order].all(axis=0)
        start = np.r_[True, fo[1:] != fo[:-1]]
        seg = np.cumsum(start) - 1
        before: np.ndarray = np.cumsum(everywhere) - everywhere  # earlier messages eligible everywhere, any queue
        rank: np.ndarray = before - before[start][seg]
        n_all = np.bincount(fo[everywhere], minlength=Fq)
        bound = np.minimum(n_all[None, :], rank[:, None]).sum(axis=1)
        keep = bound <= self.pool
        if not keep.all():
            order, fo = order[keep], fo[keep]
        M = len(order)
        e = elig[:, order].astype(np.int64)
        c = np.cumsum(e, axis=1)
        start = np.r_[True, fo[1:] != fo[:-1]]
        seg = np.cumsum(start) - 1
        base = (c - e)[:, start]  # eligible messages before each queue's first
        k = c - 1 - base[:, seg]  # position within its queue, per lane
        key = k * Fq + (fo[None, :] - self.ptr[:, None]) % Fq
        key = np.where(e > 0, key, np.iinfo(np.int64).max)
        # at most pool messages are served (each takes >= 1 RB): the pool + 1 first ones are enough
        k_first = min(self.pool + 1, M)
        if k_first < M:
            part = np.argpartition(key, k_first - 1, axis=1)[:, :k_first]
            by_key = np.argsort(np.take_along_axis(key, part, axis=1), axis=1, kind="stable")
            return order[np.take_along_axis(part, by_key, axis=1)]
        return order[np.argsort(key, axis=1, kind="stable")]

    def _schedule(self, f: int, gain_ul: np.ndarray, gain_dl: np.ndarray) -> None:
        """Frame f's pool: schedule, decode, retransmit or lose; deliveries at frame f + 1."""
        self._absorb()
        if not self._msgs:
            return
        trace, R = self.host.trace, self.R
        old = (f - self._posted) >= self.max_wait
        for j in np.flatnonzero(old & self._pend.any(axis=0)):
            trace.lost(self._msgs[j], self._pend[:, j].copy(), "capacity")
            self._pend[:, j] = False
        elig = self._pend & (self._elig <= f)[None, :]
        if not elig.any():
            self._compact()
            return
        rows = np.arange(R)[:, None]
        sm = self._order(elig)  # (R, S)
        se = elig[rows, sm]
        cum = np.cumsum(self._nrb[sm] * se, axis=1)
        served = se & (cum <= self.pool)
        waiting = se & ~served
        has = waiting.any(axis=1)
        first = np.argmax(waiting, axis=1)
        self.ptr = np.where(has, self._flow[sm[np.arange(R), first]], self.ptr)
        rr, ss = np.nonzero(served)  # lane-major, in serving order
        m = sm[rr, ss]
        n = self._nrb[m]
        start = cum[rr, ss] - n  # first RB of the pool each served message takes
        off = np.cumsum(n) - n
        rep = np.repeat(np.arange(len(m)), n)
        pos = (start[rep] + np.arange(len(rep)) - off[rep]) % self.n_freq  # the RB's frequency block
        node, lane = self._node[m][rep], rr[rep]
        g = np.where(self._ul[m][rep], gain_ul[lane, node, pos], gain_dl[lane, node, pos]).astype(float)
        eps = radio.bler(g * self.snr_per_gain, self._brb[m][rep], self.channel_uses)
        p_ok = np.multiply.reduceat(1.0 - eps, off) if len(m) else np.zeros(0)
        u = np.empty(len(m))
        counts = served.sum(axis=1)
        at = 0
        for r in np.flatnonzero(counts):
            u[at : at + counts[r]] = self.rngs[r].random(counts[r])
            at += counts[r]
        ok = u < p_ok
        airtime = np.zeros((R, len(self._msgs)), np.int64)
        airtime[rr, m] = n * self.slot_us
        got = np.zeros((R, len(self._msgs)), bool)
        got[rr[ok], m[ok]] = True
        self._att[rr[~ok], m[~ok]] += 1
        failed = np.zeros_like(got)
        failed[rr[~ok], m[~ok]] = True
        lost = failed & (self._att > self.max_retx)
        self._pend &= ~(got | lost)
        ready = self._ready.setdefault(f + 1, [])
        tried = np.flatnonzero(airtime.any(axis=0))
        # airtime is counted per kind and lane: one call per kind, with the sum over its messages
        kinds = np.array([self._msgs[j].kind.value for j in tried])
        for kind in dict.fromkeys(kinds.tolist()):
            cols = tried[kinds == kind]
            trace.airtime(self._msgs[cols[0]], airtime[:, cols].sum(axis=1))
        n_got = got[:, tried].sum(axis=0)
        for j, whole in zip(tried[n_got > 0].tolist(), (n_got == self._nlanes[tried])[n_got > 0].tolist()):
            msg = self._msgs[j]
            if whole:  # delivered everywhere it exists, at once: the posted message itself
                msg.delivered = msg.lanes
                ready.append(msg)
            else:  # delivered in some lanes now: a copy sharing the payload
                ready.append(dataclasses.replace(msg, delivered=got[:, j].copy()))
        for j in tried[lost[:, tried].any(axis=0)]:
            trace.lost(self._msgs[j], lost[:, j].copy(), "sinr")
        if trace.recording and hasattr(trace, "queued"):
            tick = np.full(R, f * FRAME_US + UL_END_US)
            for j in np.flatnonzero((elig & ~(got | failed)).any(axis=0)):
                msg = self._msgs[j]
                link = f"ap{msg.subnet}-parent" if self._ul[j] else f"parent-ap{msg.subnet}"
                trace.queued(msg, elig[:, j] & ~(got[:, j] | failed[:, j]), link, tick)
        self._compact()
