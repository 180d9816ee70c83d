"""The transport seam (docs/MODEL.md §8): the `signalling` section and its old key, per-kind
transports, a registered transport's section, the ideal transport's delays, and the delivery
columns of costs.parquet and the trace rows counted from what the transports did."""

from __future__ import annotations

import math

import numpy as np
import pyarrow.parquet as pq
import pytest

from netsim.core.errors import UserError
from netsim.engine.message import Kind
from netsim.engine.simulation import Simulation
from netsim.engine.transport import TRANSPORTS, Transport, TransportParams
from netsim.scenario import config
from netsim.studies import runner

BASE = {"deployment": {"n_subnets": 3}, "frames": 25, "episodes": 2, "batch": 2}


def test_the_old_delay_key_means_the_ideal_delay():
    assert config.build({}).signalling.ideal.delay_frames == 1
    assert config.build({}).protocol.signalling_delay_frames == 1
    old = config.build({"protocol": {"signalling_delay_frames": 3}})
    new = config.build({"signalling": {"ideal": {"delay_frames": 3}}})
    assert old == new and old.signalling.ideal.delay_frames == 3 and new.protocol.signalling_delay_frames == 3
    both = config.build({"protocol": {"signalling_delay_frames": 2}, "signalling": {"ideal": {"delay_frames": 2}}})
    assert both.signalling.ideal.delay_frames == 2
    assert config.build(old.model_dump(mode="json")) == old  # a resolved scenario reads back
    with pytest.raises(UserError, match="signalling.ideal.delay_frames.*protocol.signalling_delay_frames"):
        config.build({"protocol": {"signalling_delay_frames": 2}, "signalling": {"ideal": {"delay_frames": 0}}})
    # an override of a resolved scenario (both keys written) under either name sets both
    for key in ("protocol.signalling_delay_frames", "signalling.ideal.delay_frames"):
        sc = config.build(config.apply_overrides(old.model_dump(mode="json"), {key: 5}))
        assert sc.signalling.ideal.delay_frames == sc.protocol.signalling_delay_frames == 5


def test_per_kind_transports_and_the_listed_sections():
    sc = config.build({"signalling": {"transport": "backhaul", "kinds": {"allocation": "ideal"}}})
    assert sc.signalling.transport_for("ALLOCATION") == "ideal"
    assert sc.signalling.transport_for("CHANNEL_REPORT") == "backhaul"
    sim = Simulation(config.build({**BASE, "signalling": sc.signalling.model_dump()}), [0], protocols=["sisa"])
    medium = sim.networks[0].medium
    assert sorted(t.name for t in medium.transports) == ["backhaul", "ideal"]
    assert medium.transport_of[Kind.ALLOCATION].name == "ideal"
    assert medium.transport_of[Kind.PARAMS].name == "backhaul"
    keys = config.sections()
    assert "signalling" in keys and "signalling.ideal" in keys and "signalling.backhaul" in keys
    assert config.build({}).signalling.ref_detection_db == -math.inf


def test_only_a_transport_that_delivers_messages_whole_bundles_them():
    """Messages travel as one with ``copies`` on a ``whole`` transport (ideal), never on one that may lose
    or split them (backhaul), and never while the trace records rows."""
    signalling = {"transport": "backhaul", "kinds": {"channel_report": "ideal"}}
    for trace, bundles in ((False, True), (True, False)):
        sim = Simulation(config.build({**BASE, "signalling": signalling}), [0], protocols=["sisa"], trace=trace)
        medium = sim.networks[0].medium
        assert medium.can_bundle(Kind.CHANNEL_REPORT) is bundles
        assert medium.can_bundle(Kind.ALLOCATION) is False


class Recorder(Transport):
    """A test transport: holds every message `hold_frames` frames, and records its calls."""

    name = "recorder"

    class Params(TransportParams):
        hold_frames: int = 2

    def __init__(self, host, params, kinds):
        super().__init__(host, params, kinds)
        self.calls: list[tuple[str, int]] = []
        self.held: list[tuple[int, object]] = []

    def post(self, msg, now_us):
        self.held.append((self.host.frame + self.params.hold_frames, msg))

    def step(self, frame):
        self.calls.append(("step", frame))

    def deliver(self, frame):
        self.calls.append(("deliver", frame))
        out = [m for f, m in self.held if f == frame]
        for m in out:
            m.delivered = m.lanes
        return out


def test_a_registered_transport_gets_its_section_and_carries_its_kinds():
    with TRANSPORTS.temporarily("recorder", Recorder):
        once = {"protocol": {"cadic": {"params_delivery": "once"}}}  # the paper's PARAMS, sent once (MODEL.md §7.5)
        sig = {"kinds": {"PARAMS": "recorder"}, "recorder": {"hold_frames": 3}}
        sc = config.build({**BASE, **once, "signalling": sig})
        assert sc.signalling.section("recorder").hold_frames == 3
        assert "signalling.recorder" in config.sections()
        sim = Simulation(sc, [0, 1], protocols=["cadic"], trace=True)
        tr = sim.networks[0].medium.transport_of[Kind.PARAMS]
        res = sim.run()[0]
        assert tr.calls[:4] == [("step", 0), ("deliver", 0), ("step", 1), ("deliver", 1)]
        rows = res.rows.to_pydict()
        rx = [f for e, k, f in zip(rows["event"], rows["kind"], rows["frame"]) if e == "rx" and k == "PARAMS"]
        # CADIC's parent posts its PARAMS at t = 0, before frame 0 begins (frame -1): held 3 frames
        assert rx == [2] * 3
        assert (res.transport[Kind.PARAMS]["delay_sum_us"] == 3 * 2000).all()
        with pytest.raises(UserError, match="signalling.recorder.hold_frames"):
            config.build({"signalling": {"recorder": {"hold_frames": "x"}}})
    with pytest.raises(UserError, match="signalling.recorder: unknown signalling key"):
        config.build({"signalling": {"recorder": {}}})


def _costs(tmp_path, extra) -> dict:
    sc = config.build(config.apply_overrides({**BASE, "protocols": ["sisa", "cadic", "fp"]}, extra))
    runner.run(sc, tmp_path, workers=1, progress=False)
    c = pq.read_table(tmp_path / "costs.parquet").to_pylist()
    return {(r["protocol"], r["episode"], r["kind"]): r for r in c}


@pytest.mark.parametrize("delay", [0, 1, 2])
def test_the_ideal_transport_delivers_every_lane_after_its_delay(tmp_path, delay):
    costs = _costs(tmp_path, {"signalling.ideal.delay_frames": delay})
    for (_, _, kind), r in costs.items():
        if kind in ("CHANNEL_REPORT", "ALLOCATION", "PARAMS"):
            assert r["delivered"] + r["lost"] <= r["count"] and r["lost"] == 0 and r["airtime_us"] == 0
            if r["count"] == 0:
                assert r["delivered"] == 0 and math.isnan(r["delay_us_mean"]) and math.isnan(r["delay_us_max"])
        elif kind in ("UL_DATA", "DL_CONTROL"):
            assert r["delivered"] + r["lost"] == r["count"] > 0
            assert math.isnan(r["delay_us_mean"]) and r["airtime_us"] == 0
        else:
            assert r["delivered"] == r["lost"] == 0 and math.isnan(r["delay_us_mean"])
    frame = 1000 * delay
    # SISA reports at the end of the UL slot (150 µs), the parent answers at a frame start; CADIC's
    # PARAMS leave at t = 0 before frame 0 begins (frame -1), so they arrive at frame delay - 1.
    rep, alloc = costs[("sisa", 0, "CHANNEL_REPORT")], costs[("sisa", 0, "ALLOCATION")]
    assert rep["delivered"] == rep["count"] == 3 * 3 * 3 * 3  # L N^2 per period, 3 periods in 25 frames
    assert rep["delay_us_mean"] == rep["delay_us_max"] == max(frame - 150, 0)
    assert alloc["delivered"] == alloc["count"] > 0 and alloc["delay_us_mean"] == frame
    par = costs[("cadic", 1, "PARAMS")]
    assert par["delivered"] == par["count"] == 3 and par["delay_us_max"] == max(frame - 1000, 0)
    assert costs[("fp", 0, "CHANNEL_REPORT")]["count"] == 0


def test_loss_and_hops_reach_the_trace_and_the_costs(tmp_path):
    sc = config.build(
        {
            **BASE,
            "episodes": 1,
            "protocols": ["cadic"],
            "protocol": {"cadic": {"params_delivery": "once"}},  # the paper's PARAMS, sent once (MODEL.md §7.5)
            "signalling": {"transport": "backhaul", "backhaul": {"topology": "line", "loss": 0.5, "latency_us": 100}},
        }
    )
    res = Simulation(sc, [0], trace=True).run()[0]
    rows = res.rows.to_pydict()
    ev = list(zip(rows["event"], rows["kind"], rows["reason"], rows["link"], rows["subnet"], rows["tick"]))
    ev = [e for e in ev if e[1] == "PARAMS"]
    drops = [e for e in ev if e[0] == "drop"]
    rx = [e for e in ev if e[0] == "rx"]
    assert len(drops) + len(rx) == 3 and drops  # each AP's PARAMS is delivered or dropped once (seeded)
    assert all(e[2] == "loss" and e[3] in ("parent-ap0", "ap0-ap1", "ap1-ap2") for e in drops)
    hops = [e for e in ev if e[0] == "hop"]
    assert hops[0][3] == "parent-ap0" and hops[0][5] == 100  # one hop = 100 µs
    t = res.transport[Kind.PARAMS]
    assert int(t["lost"][0]) == len(drops) and int(t["delivered"][0]) == len(rx)
    assert int(res.fail[Kind.PARAMS].sum()) == len(drops)
    np.testing.assert_array_equal(res.count[Kind.PARAMS].sum(), 3)


def test_the_overhead_table_shows_deliveries_losses_delay_and_airtime(tmp_path):
    from netsim.analysis import tables

    sc = config.build({**BASE, "protocols": ["sisa", "fp"], "signalling": {"backhaul": {"latency_us": 300}}})
    runner.run(sc, tmp_path / "run", workers=1, progress=False)
    rows = {r["protocol"]: r for r in tables.overhead_table(tables.load_run(tmp_path / "run"))}
    s, f = rows["sisa"], rows["fp"]
    assert (
        s["signalling_delivered_per_episode"] == s["signalling_per_episode"] and s["signalling_lost_per_episode"] == 0
    )
    reports, allocs = 3 * 3 * 3 * 3, 3 * 3  # three periods: L N^2 reports, N allocations
    assert s["signalling_delay_us_mean"] == pytest.approx((reports * 850 + allocs * 1000) / (reports + allocs))
    assert s["signalling_delay_us_max"] == 1000 and s["signalling_airtime_us_per_episode"] == 0
    assert f["signalling_delivered_per_episode"] == 0 and math.isnan(f["signalling_delay_us_mean"])
    old = tables.load_run(tmp_path / "run")
    old["costs"] = {k: v for k, v in old["costs"].items() if k in ("protocol", "episode", "kind", "count", "bits")}
    assert math.isnan(tables.overhead_table(old)[0]["signalling_delivered_per_episode"])  # a run made before
