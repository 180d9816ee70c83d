"""SISA, SISA+PC and CADIC with all, some and no signalling messages lost or late (docs/MODEL.md §7.3,
§7.5): a test transport carries the signalling in place of the scenario's and delivers each message as
a rule says (copies with ``delivered`` masks, in chosen frames), so the protocols' parent and AP code
is driven with constructed per-lane masks."""

from __future__ import annotations

import dataclasses
from collections import defaultdict

import numpy as np
import pytest

from netsim.engine.message import TRANSPORTED, Kind, Message
from netsim.engine.simulation import Simulation
from netsim.engine.transport import Transport, TransportParams
from netsim.protocols.cadic import Cadic
from netsim.protocols.sisa import sisa
from netsim.scenario import config

R, N, L, PERIOD = 3, 5, 3, 10


class TestTransport(Transport):
    """A transport that delivers each message as ``rule(msg, frame)`` says: a list of (frame at whose
    start it is delivered, (R,) bool mask), each a copy of the message with that ``delivered`` mask;
    the lanes none of them reaches lose it (reason ``loss``). Not ``whole``, so every message travels
    on its own. ``delivered``: every copy handed over, as (frame, message)."""

    __test__ = False  # not a test class
    name = "test-rule"

    def __init__(self, host, rule):
        super().__init__(host, TransportParams(), frozenset(TRANSPORTED))
        self.rule = rule
        self.pending: dict[int, list[Message]] = defaultdict(list)
        self.delivered: list[tuple[int, Message]] = []

    @classmethod
    def install(cls, sim, rule) -> TestTransport:
        """Carry every signalling kind of ``sim``'s one network (built, not yet run) by ``rule``."""
        (net,) = sim.networks
        tr = cls(net.host, rule)
        signalling = net.medium.signalling
        signalling.transports, signalling.transport_of = [tr], dict.fromkeys(tr.kinds, tr)
        return tr

    def post(self, msg, now_us):
        now = self.host.frame
        reached = np.zeros_like(msg.lanes, dtype=bool)
        for frame, mask in self.rule(msg, now):
            assert frame > now
            copy = dataclasses.replace(msg, delivered=np.asarray(mask, bool) & msg.lanes)
            reached |= copy.delivered
            self.pending[frame].append(copy)
        if (msg.lanes & ~reached).any():
            self.host.trace.lost(msg, msg.lanes & ~reached, "loss")

    def deliver(self, frame):
        out = self.pending.pop(frame, [])
        self.delivered += [(frame, msg) for msg in out]
        return out


def ideal(msg, frame):
    return [(frame + 1, np.ones(R, bool))]


def lanes(*on):
    mask = np.zeros(R, bool)
    mask[list(on)] = True
    return mask


class Watch:
    """Observer: every AP's power (R, N) and sub-bands (R, N, L) at each frame end."""

    def __init__(self):
        self.power, self.bands = [], []

    def __call__(self, sim):
        aps = sim.networks[0].aps
        self.power.append(np.stack([ap.ctx.power_w for ap in aps], axis=1))
        self.bands.append(np.stack([ap.ctx.subbands for ap in aps], axis=1))


def _scenario(protocol, frames, extra=None):
    data = {"episodes": R, "frames": frames, "protocols": [protocol], "deployment": {"n_subnets": N}}
    data.update(extra or {})
    return config.build(data)


def _run(protocol, frames=32, rule=None, proto=None, extra=None):
    sc = _scenario(protocol, frames, extra)
    if proto is None:
        sim = Simulation(sc, list(range(R)))
    else:
        sim = Simulation(sc, list(range(R)), protocols=[], variants=[(protocol, proto, sc)])
    transport = None if rule is None else TestTransport.install(sim, rule)
    watch = Watch()
    sim.observers.append(watch)
    res = sim.run()[0]
    return sim, watch, res, transport


# ---- no message lost ------------------------------------------------------------------------------
@pytest.mark.parametrize("protocol", ["sisa", "sisa_pc", "cadic"])
def test_every_message_delivered_next_frame_is_the_ideal_backhaul(protocol):
    _, w0, r0, _ = _run(protocol)
    _, w1, r1, _ = _run(protocol, rule=ideal)
    np.testing.assert_array_equal(np.array(w1.bands), np.array(w0.bands))
    np.testing.assert_array_equal(np.array(w1.power), np.array(w0.power))
    np.testing.assert_array_equal(r1.cost, r0.cost)
    for kind in (Kind.CHANNEL_REPORT, Kind.ALLOCATION, Kind.PARAMS):
        np.testing.assert_array_equal(r1.count[kind], r0.count[kind])


# ---- SISA: reports lost ---------------------------------------------------------------------------
def _sisa_report_rule(msg, frame):
    """Period 0: AP 1's report of link (m 0, sub-band 0) lost in lane 1. Period 2: every report of
    AP 3 lost in lane 2. Everything else: next frame."""
    if msg.kind == Kind.CHANNEL_REPORT:
        k, m, l, _ = msg.payload
        if k == 0 and msg.subnet == 1 and (m, l) == (0, 0):
            return [(frame + 1, lanes(0, 2))]
        if k == 2 and msg.subnet == 3:
            return [(frame + 1, lanes(0, 1))]
    return ideal(msg, frame)


def _reported(transport, k):
    """(N_rx, N_tx, L) gains of period k per lane, (R, N, N, L), from the delivered reports' payloads."""
    G = np.full((R, N, N, L), np.nan)
    for _, msg in transport.delivered:
        if msg.kind == Kind.CHANNEL_REPORT and msg.payload[0] == k:
            _, m, l, g = msg.payload
            G[:, msg.subnet, m, l] = g  # the payload holds every lane's gain, delivered or not
    return G


def test_sisa_reports_lost_in_some_lanes():
    sim, w, res, tr = _run("sisa", rule=_sisa_report_rule)
    bands = np.array(w.bands).argmax(axis=3)  # (frames, R, N)
    proto = sim.networks[0].protocol
    starts, init = proto._draws["sisa_start"], proto._draws["init_subband"]
    # lane 1 missed one gain of period 0: it never held every gain, so it does not allocate in period 0
    periods = 4  # frames 0, 10, 20, 30 of 32, allocated at frames 1, 11, 21, 31
    assert res.count[Kind.ALLOCATION][1].tolist() == [periods - 1] * N
    assert res.count[Kind.ALLOCATION][[0, 2]].tolist() == [[periods] * N] * 2
    assert (bands[:12, 1] == init[1]).all()  # the initial sub-band until period 1's allocation (frame 12)
    G0, G1, G2 = (_reported(tr, k) for k in range(3))
    for r in (0, 2):
        np.testing.assert_array_equal(bands[2, r], sisa(G0[r : r + 1], starts[r : r + 1, 0], proto.sweeps, "victim")[0])
    for r in range(R):
        np.testing.assert_array_equal(
            bands[12, r], sisa(G1[r : r + 1], starts[r : r + 1, 1], proto.sweeps, "victim")[0]
        )
    # period 2, lane 2: AP 3's gains are the last it received (period 1's)
    mixed = G2.copy()
    mixed[2, 3] = G1[2, 3]
    for r in range(R):
        want = sisa(mixed[r : r + 1], starts[r : r + 1, 2], proto.sweeps, "victim")[0]
        # lane 2 allocates at frame 22, the first frame start that brings none of its missing reports
        np.testing.assert_array_equal(bands[23 if r == 2 else 22, r], want)
    assert not np.array_equal(mixed[2], G2[2])  # the gains did differ


def test_sisa_every_report_lost_keeps_the_initial_allocation():
    def lose_reports(msg, frame):
        return [] if msg.kind == Kind.CHANNEL_REPORT else ideal(msg, frame)

    sim, w, res, _ = _run("sisa_pc", rule=lose_reports)
    init = sim.networks[0].protocol._draws["init_subband"]
    bands = np.array(w.bands)
    assert (bands.argmax(axis=3) == init[None]).all() and (bands.sum(axis=3) == 1).all()
    assert (np.array(w.power) == sim.networks[0].p_max_w).all()
    assert res.count[Kind.ALLOCATION].sum() == 0
    assert (res.count[Kind.CHANNEL_REPORT] == 4 * L * N).all()  # frames 0, 10, 20, 30


def test_sisa_reports_of_a_period_over_two_frames():
    """Half of AP 0's reports of period 1 come a frame late in lane 0: the parent waits while they are
    coming and allocates lane 0 once, at the frame that completes them (a frame after the others)."""

    def split(msg, frame):
        if msg.kind == Kind.CHANNEL_REPORT and msg.payload[0] == 1 and msg.subnet == 0 and msg.payload[1] % 2:
            return [(frame + 1, lanes(1, 2)), (frame + 2, lanes(0))]
        return ideal(msg, frame)

    _, w0, _, _ = _run("sisa")
    _, w, res, _ = _run("sisa", rule=split)
    assert res.count[Kind.ALLOCATION].tolist() == [[4] * N] * R  # one allocation per period and lane
    b0, b = np.array(w0.bands), np.array(w.bands)
    np.testing.assert_array_equal(b[13:], b0[13:])  # from the complete reports on: as if none were late
    np.testing.assert_array_equal(b[:12], b0[:12])
    np.testing.assert_array_equal(b[12, 1:], b0[12, 1:])
    np.testing.assert_array_equal(b[12, 0], b[11, 0])  # lane 0 still holds period 0's allocation


# ---- SISA: allocations lost or late ---------------------------------------------------------------
def test_lost_allocation_keeps_the_previous_one_in_exactly_those_lanes():
    _, w0, _, _ = _run("sisa")
    b0 = np.array(w0.bands)
    # an AP whose period-1 allocation (applied at frame 12) changes its sub-band in some lane
    # (the world, hence every report and allocation, does not depend on what the protocol did)
    changed = (b0[12] != b0[11]).any(axis=2)  # (R, N)
    ap = int(np.argmax(changed.any(axis=0)))
    lost = changed[:, ap].copy()
    lost[np.argmin(lost)] = False if lost.all() else lost[np.argmin(lost)]  # keep a lane that receives it
    assert lost.any() and not lost.all()

    def lose(msg, frame):
        if msg.kind == Kind.ALLOCATION and msg.subnet == ap and frame == 11:
            return [(frame + 1, ~lost)]
        return ideal(msg, frame)

    _, w, _, _ = _run("sisa", rule=lose)
    b = np.array(w.bands)
    others = [n for n in range(N) if n != ap]
    for f in range(12, 22):
        np.testing.assert_array_equal(b[f, lost, ap], b0[11, lost, ap])  # kept in exactly the lost lanes
        np.testing.assert_array_equal(b[f, ~lost, ap], b0[f, ~lost, ap])
        np.testing.assert_array_equal(b[f][:, others], b0[f][:, others])
    np.testing.assert_array_equal(b[22:], b0[22:])  # the next one applies everywhere
    np.testing.assert_array_equal(b[:12], b0[:12])


def test_late_allocation_applies_when_it_comes_and_never_over_a_newer_one():
    def late(msg, frame):
        if msg.kind == Kind.ALLOCATION and msg.subnet == 0 and frame == 1:
            return [(frame + 3, lanes(0)), (frame + 16, lanes(1)), (frame + 1, lanes(2))]
        return ideal(msg, frame)

    _, w0, _, _ = _run("sisa")
    sim, w, _, _ = _run("sisa", rule=late)
    init = sim.networks[0].protocol._draws["init_subband"]
    b0, b = np.array(w0.bands), np.array(w.bands)
    # lane 0: period 0's allocation from frame 4 instead of 2
    assert (b[2:4, 0, 0].argmax(axis=1) == init[0, 0]).all()
    np.testing.assert_array_equal(b[4:, 0], b0[4:, 0])
    # lane 1: it comes at frame 17, after period 1's (frame 12): ignored
    assert (b[2:12, 1, 0].argmax(axis=1) == init[1, 0]).all()
    np.testing.assert_array_equal(b[12:, 1], b0[12:, 1])
    np.testing.assert_array_equal(b[:, 2], b0[:, 2])


def test_sisa_pc_first_frame_powers_per_lane():
    """power_control_frames: first: the optimised powers hold one frame after each applied allocation,
    counted per lane (lane 0's allocation of period 0 comes 2 frames late)."""

    def late(msg, frame):
        if msg.kind == Kind.ALLOCATION and frame == 1:
            return [(frame + 1, lanes(1, 2)), (frame + 3, lanes(0))]
        return ideal(msg, frame)

    extra = {"deployment": {"n_subnets": 12}, "protocol": {"sisa": {"power_control_frames": "first"}}}
    sim, w, _, _ = _run("sisa_pc", frames=15, rule=late, extra=extra)
    p_max = sim.networks[0].p_max_w
    power = np.array(w.power)  # (frames, R, N)
    assert (power[:2] == p_max).all()
    assert (power[2, 1:] < p_max).any() and (power[2, 0] == p_max).all()
    assert (power[3, 1:] == p_max).all()
    assert (power[4, 0] < p_max).any() and (power[5:12] == p_max).all()


# ---- CADIC: PARAMS lost or late -------------------------------------------------------------------
def test_cadic_lanes_without_params_run_on_the_default():
    def params(msg, frame):
        assert msg.kind == Kind.PARAMS
        return [(0, lanes(0)), (5, lanes(2))]  # lost in lane 1; lane 2 from frame 5

    extra = {"protocol": {"cadic": {"chi": "true"}}}
    _, w0, r0, _ = _run("cadic", frames=20, extra=extra)
    _, w, r, _ = _run("cadic", frames=20, rule=params, extra=extra)
    p_max = 1e-3
    power, bands = np.array(w.power), np.array(w.bands)
    # lane 0: as with the ideal backhaul (lanes are independent)
    np.testing.assert_array_equal(power[:, 0], np.array(w0.power)[:, 0])
    np.testing.assert_array_equal(bands[:, 0], np.array(w0.bands)[:, 0])
    assert r.cost[0].tolist() == r0.cost[0].tolist()
    # lane 1 always, lane 2 until frame 5: P_max on every sub-band (the χ̂ = +inf allocation)
    assert (power[:, 1] == p_max).all() and bands[:, 1].all()
    assert (power[:5, 2] == p_max).all() and bands[:5, 2].all()
    assert (power[5:, 2] < p_max).any()  # the policy once the parameters are held
    assert (np.array(w0.power)[:, 1] < p_max).any()  # which lane 1 would have used


def test_cadic_params_merged_per_lane():
    """Per-lane parameters (the tuner's) delivered to different lanes at different times are each
    taken only where delivered; once every lane holds them the AP runs as if they came at once."""
    sc = _scenario("cadic", 4)
    lane_params = {
        "k0": np.array([0.1, 0.2, 0.3]),
        "k1": np.array([1.0, 2.0, 3.0]),
        "thresholds": np.arange(6.0).reshape(3, 2),
    }
    proto = Cadic(sc, lane_params=lane_params)
    payload = dict(proto.payload)
    st: dict = {}
    msg = Message(Kind.PARAMS, "parent", "ap0", 0, np.ones(R, bool), payload, 128, delivered=lanes(0, 2))
    proto._receive_params(st, msg, R)
    assert st["have"].tolist() == [True, False, True]
    assert st["params"]["k0"][[0, 2]].tolist() == [0.1, 0.3]
    np.testing.assert_array_equal(st["params"]["thresholds"][[0, 2]], lane_params["thresholds"][[0, 2]])
    msg = dataclasses.replace(msg, delivered=lanes(1))
    proto._receive_params(st, msg, R)
    assert st["have"].all()
    for key, value in lane_params.items():
        np.testing.assert_array_equal(st["params"][key], value)
    # a message delivered nowhere changes nothing; one delivered everywhere is taken as it is
    proto._receive_params(st, dataclasses.replace(msg, delivered=lanes()), R)
    assert st["have"].all()
    proto._receive_params(st, dataclasses.replace(msg, delivered=np.ones(R, bool)), R)
    assert st["params"] is payload and st["have"] is None


def test_every_message_lost_runs_without_error():
    for protocol in ("sisa", "sisa_pc", "cadic", "cadic_m"):
        _, w, res, _ = _run(protocol, frames=25, rule=lambda msg, frame: [])
        if protocol.startswith("cadic"):
            assert (np.array(w.power) == 1e-3).all() and np.array(w.bands).all()
        assert np.isfinite(res.cost).all() or res.failed.any()


def test_sisa_period_comes_from_the_payload_not_the_delay():
    """Every message 12 frames late (longer than the period): the reports of period k reach the parent
    at frame 10k + 12, after period k + 1 has been sensed, and are still allocated with period k's
    start (the old rule inferred the period from the scenario's fixed delay)."""

    def late(msg, frame):
        return [(frame + 12, np.ones(R, bool))]

    sim, w, res, tr = _run("sisa", frames=40, rule=late)
    proto = sim.networks[0].protocol
    starts = proto._draws["sisa_start"]
    bands = np.array(w.bands).argmax(axis=3)
    for k in range(2):  # sensed at 10k, allocated at 10k + 12, applied from 10k + 24
        want = sisa(_reported(tr, k), starts[:, k], proto.sweeps, "victim")
        np.testing.assert_array_equal(bands[10 * k + 24], want)
    assert (res.count[Kind.ALLOCATION] == 3).all()  # periods 0, 1, 2 (reports of frame 20 reach it at 32)
