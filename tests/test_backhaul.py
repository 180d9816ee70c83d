"""The backhaul transport (docs/MODEL.md §8): zero latency equals ideal, the star's closed form of an
allocation's application frame, loss (1 - p)^k over k hops, capacity ⌈bits / C⌉, determinism, bad input."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pyarrow.parquet as pq
import pytest
from scipy import stats

from netsim.core.errors import UserError
from netsim.engine.backhaul import Backhaul, BackhaulParams, graph, paths
from netsim.engine.message import TRANSPORTED, Kind, Message
from netsim.engine.simulation import Simulation
from netsim.engine.trace import Trace
from netsim.engine.transport import LaneUniforms
from netsim.scenario import config
from netsim.studies import runner

SMALL = {"deployment": {"n_subnets": 4}, "frames": 40, "episodes": 3, "batch": 3, "protocols": ["sisa", "cadic"]}
# the paper's model of the protocols (ideal's default): per-gain reports, a parent that allocates when a
# period's reports are in, PARAMS sent once; the deployed behaviour is the default off ideal (MODEL.md §7.3)
PAPER_MODEL = {
    "protocol.sisa.reports": "per_gain",
    "protocol.sisa.allocate": "on_reports",
    "protocol.cadic.params_delivery": "once",
    "protocol.cadic.without_params": "full_power",
}
DEPLOYED = {
    "protocol.sisa.reports": "packed",
    "protocol.sisa.allocate": "timer",
    "protocol.cadic.params_delivery": "acked",
    "protocol.cadic.without_params": "paper",
}


def _run(tmp_path, name, extra, batch=None):
    data = config.apply_overrides(SMALL, extra)
    if batch is not None:
        data["batch"] = batch
    sc = config.build(data)
    runner.run(sc, tmp_path / name, workers=1, progress=False)
    return {t: pq.read_table(tmp_path / name / f"{t}.parquet").to_pydict() for t in ("plants", "costs", "usage")}


@pytest.mark.parametrize("model", ["paper", "deployed"])
def test_zero_latency_unlimited_lossless_backhaul_equals_ideal(tmp_path, model):
    keys = PAPER_MODEL if model == "paper" else DEPLOYED
    ideal = _run(tmp_path, "ideal", {} if model == "paper" else keys)
    for topology in ("star", "line", "tree"):
        extra = {"signalling.transport": "backhaul", "signalling.backhaul.topology": topology, **keys}
        back = _run(tmp_path, topology, extra)
        for table in ideal:
            for col, values in ideal[table].items():
                np.testing.assert_array_equal(back[table][col], values, err_msg=f"{topology}: {table}.{col}")
    # the reports and allocations were carried (and their delays are the ideal's one frame)
    c = ideal["costs"]
    rows = [i for i, k in enumerate(c["kind"]) if k == "ALLOCATION" and c["protocol"][i] == "sisa"]
    assert all(c["delivered"][i] == c["count"][i] > 0 and c["delay_us_mean"][i] == 1000 for i in rows)


# ---- the fake host a transport sees (netsim.engine.host.TransportHost: what the backhaul uses) -------
def fake_net(R: int, N: int, episodes=None, seed: int = 1):
    episodes = list(range(R)) if episodes is None else list(episodes)
    all_lanes = np.ones(R, bool)
    trace = Trace("t", R, N, episodes, (), None, all_lanes)
    return SimpleNamespace(R=R, N=N, episodes=episodes, seed=seed, label="t", trace=trace, frame=0, all_lanes=all_lanes)


def report(net, n: int, now_us: int, bits: int = 32) -> Message:
    msg = Message(Kind.CHANNEL_REPORT, f"ap{n}", "parent", n, net.all_lanes, payload=n, bits=bits)
    msg.sent_us = now_us
    net.trace.sent(msg)
    return msg


def drain(net, tr, frames: range) -> list[tuple[int, Message]]:
    out = []
    for f in frames:
        net.frame = f
        tr.step(f)
        out += [(f, m) for m in tr.deliver(f)]
    return out


def test_loss_per_link_over_k_hops_delivers_one_minus_p_to_the_k():
    R, N, p, per_lane = 400, 4, 0.1, 25
    net = fake_net(R, N)
    tr = Backhaul(net, BackhaulParams(topology="line", loss=p, latency_us=10), frozenset(TRANSPORTED))
    for _ in range(per_lane):
        for n in range(N):
            tr.post(report(net, n, 150), 150)
    got = np.zeros(N)
    for _, m in drain(net, tr, range(1, 3)):
        got[m.subnet] += m.delivered.sum()
    lost = net.trace.transport[Kind.CHANNEL_REPORT]["lost"].sum()
    assert got.sum() + lost == R * per_lane * N  # every lane-message is delivered or lost, once
    for n in range(N):  # ap<n> is n + 1 hops from the parent on the line
        k, trials = n + 1, R * per_lane
        ci = stats.binomtest(int(got[n]), trials, (1 - p) ** k).proportion_ci(0.999)
        assert ci.low <= (1 - p) ** k <= ci.high, (n, got[n] / trials)


def test_a_lossless_route_never_draws_and_loss_zero_delivers_all():
    net = fake_net(5, 3)
    tr = Backhaul(net, BackhaulParams(topology="ring", latency_us=400), frozenset(TRANSPORTED))
    for n in range(3):
        tr.post(report(net, n, 150), 150)
    got = drain(net, tr, range(0, 3))
    assert [f for f, _ in got] == [1, 1, 1] and all(m.delivered is m.lanes for _, m in got)
    assert (tr.draws.pos == 0).all()


@pytest.mark.parametrize("capacity", [32, 100, 1000, 5000])
def test_capacity_delivers_a_periods_reports_within_ceil_bits_over_c_frames(capacity):
    R, N, L = 2, 5, 3
    net = fake_net(R, N)
    tr = Backhaul(net, BackhaulParams(capacity_bits_per_frame=capacity), frozenset(TRANSPORTED))
    for n in range(N):  # one period of SISA: L N reports per AP, all at the end of the UL slot
        for _ in range(L * N):
            tr.post(report(net, n, 150), 150)
    got = drain(net, tr, range(0, 200))
    bits = L * N * 32
    assert sum(int(m.delivered.sum()) for _, m in got) == R * N * L * N  # nothing is lost
    last = max(f for f, _ in got)
    assert last <= math.ceil(bits / capacity)
    # the budget of a frame opens at its start: the last bit is served in frame ceil(bits / C) - 1
    assert last == max(1, math.ceil(bits / capacity) - 1)
    # FIFO: an AP's reports are delivered in posting order
    for n in range(N):
        frames = [f for f, m in got if m.subnet == n]
        assert frames == sorted(frames)


def test_capacity_is_per_lane_and_per_direction():
    net = fake_net(2, 1)
    tr = Backhaul(net, BackhaulParams(capacity_bits_per_frame=32, latency_us=300), frozenset(TRANSPORTED))
    lane0 = np.array([True, False])
    msg = report(net, 0, 150)
    msg.lanes = lane0
    tr.post(msg, 150)  # lane 0 uses up its frame-0 budget
    tr.post(report(net, 0, 150), 150)  # waits one frame in lane 0 only
    down = Message(Kind.ALLOCATION, "parent", "ap0", 0, net.all_lanes, bits=16)
    down.sent_us = 150
    tr.post(down, 150)  # the other direction has its own budget
    got = drain(net, tr, range(0, 4))
    second = [(f, m.delivered.tolist()) for f, m in got if m.kind == Kind.CHANNEL_REPORT and m.lanes is net.all_lanes]
    assert second == [(1, [False, True]), (2, [True, False])]  # lane 0: leaves at frame 1's start, + 300 µs
    assert [f for f, m in got if m.kind == Kind.ALLOCATION] == [1]


def test_draws_do_not_depend_on_the_batch_split():
    def masks(episodes):
        net = fake_net(len(episodes), 3, episodes)
        tr = Backhaul(net, BackhaulParams(topology="line", loss=0.3, latency_us=700), frozenset(TRANSPORTED))
        for i in range(20):
            for n in range(3):
                tr.post(report(net, n, 150 + i), 150 + i)
        out = np.zeros((len(episodes), 3, 5), int)
        for f, m in drain(net, tr, range(0, 5)):
            out[:, m.subnet, f] += m.delivered
        return out

    whole = masks([0, 1, 2, 3, 4])
    split = np.concatenate([masks([0, 1]), masks([2, 3, 4])])
    np.testing.assert_array_equal(whole, split)
    assert 0 < whole.sum() < 5 * 20 * 3


@pytest.mark.parametrize("chunk", [7, 1024])
def test_lanes_out_of_step_get_what_each_lane_alone_gets(monkeypatch, chunk):
    """Messages in some lanes only (so lanes fall out of step: per-lane budgets and draw positions)
    give every lane what it gets when its episode runs alone (where it is always in step); a small
    chunk of draws makes both paths refill."""
    monkeypatch.setattr(LaneUniforms, "CHUNK", chunk)
    params = BackhaulParams(topology="line", loss=0.2, latency_us=300, capacity_bits_per_frame=64)

    def outcome(episodes):
        R = len(episodes)
        net = fake_net(R, 3, episodes)
        tr = Backhaul(net, params, frozenset(TRANSPORTED))
        for i in range(40):
            lanes = np.array([(i + e) % 3 != 0 for e in episodes])
            if not lanes.any():
                continue
            n = i % 3
            lanes = net.all_lanes if lanes.all() else lanes
            msg = Message(Kind.CHANNEL_REPORT, f"ap{n}", "parent", n, lanes, payload=i, bits=32)
            msg.sent_us = 150 + 1000 * (i // 10)
            net.frame = i // 10
            tr.post(msg, msg.sent_us)
        got = {}
        for f in range(0, 40):
            net.frame = f
            for m in tr.deliver(f):
                for r in np.flatnonzero(m.delivered):
                    got[episodes[r], m.payload] = f
        return got

    batch = outcome([0, 1, 2, 3, 4])
    alone: dict = {}
    for e in range(5):
        alone.update(outcome([e]))
    assert batch == alone
    assert 0 < len(batch) < sum((i + e) % 3 != 0 for i in range(40) for e in range(5))


def test_runs_without_loss_are_the_same_for_any_batch_split(tmp_path):
    late = {"signalling.transport": "backhaul", "signalling.backhaul": {"topology": "star", "latency_us": 1700}}
    a = _run(tmp_path, "a", {**late, "episodes": 4}, batch=4)
    b = _run(tmp_path, "b", {**late, "episodes": 4}, batch=3)
    for table in a:
        for col, values in a[table].items():
            np.testing.assert_array_equal(b[table][col], values, err_msg=f"{table}.{col}")


def test_runs_with_loss_are_the_same_for_any_batch_split(tmp_path):
    lossy = {
        "signalling.kinds": {"ALLOCATION": "backhaul", "PARAMS": "backhaul"},
        "signalling.backhaul": {"topology": "tree", "fanout": 2, "latency_us": 700, "loss": 0.3},
        "episodes": 4,
    }
    a = _run(tmp_path, "a", lossy, batch=4)
    b = _run(tmp_path, "b", lossy, batch=1)
    for table in a:
        for col, values in a[table].items():
            np.testing.assert_array_equal(b[table][col], values, err_msg=f"{table}.{col}")
    c = a["costs"]
    lost = sum(v for v, k in zip(c["lost"], c["kind"]) if k == "ALLOCATION")
    assert lost > 0


@pytest.mark.parametrize("d", [300, 850, 1000, 1500, 2600])
def test_star_closed_form_of_an_allocations_application_frame(d):
    sc = config.build(
        {
            "deployment": {"n_subnets": 3},
            "frames": 45,
            "episodes": 1,
            "protocols": ["sisa"],
            "protocol": {"sisa": {"reports": "per_gain", "allocate": "on_reports"}},
            "signalling": {"transport": "backhaul", "backhaul": {"topology": "star", "latency_us": d}},
        }
    )
    rows = Simulation(sc, [0], trace=True).run()[0].rows.to_pydict()
    ev = list(zip(rows["event"], rows["kind"], rows["tick"], rows["frame"], rows["dst"], rows["link"]))
    reports = [(tick, frame) for e, k, tick, frame, _, _ in ev if e == "tx" and k == "CHANNEL_REPORT"]
    sensing = sorted({frame for _, frame in reports})
    t = reports[0][0] - reports[0][1] * 1000  # the report's send time within its frame (µs)
    applied = sorted({frame for e, k, _, frame, _, _ in ev if e == "rx" and k == "ALLOCATION"})
    expect = [s + math.ceil((t + d) / 1000) + math.ceil(d / 1000) for s in sensing]
    assert applied == [f for f in expect if f < sc.frames] and applied
    hops = {link for e, k, *_, link in ev if e == "hop"}
    assert hops == {f"ap{n}-parent" for n in range(3)} | {f"parent-ap{n}" for n in range(3)}


def test_shortest_path_by_latency():
    p = BackhaulParams(
        topology="edges",
        edges=[
            {"a": "parent", "b": "sw", "latency_us": 10},
            {"a": "sw", "b": "ap0", "latency_us": 10},
            {"a": "parent", "b": "ap0", "latency_us": 50},
            {"a": "ap0", "b": "ap1"},
        ],
    )
    assert paths(graph(p, 2), 2) == [["ap0", "sw", "parent"], ["ap1", "ap0", "sw", "parent"]]


@pytest.mark.parametrize(
    "section, field",
    [
        ({"transport": "pigeon"}, "signalling.transport"),
        ({"kinds": {"ALLOCATION": "pigeon"}}, "signalling.kinds.ALLOCATION"),
        ({"kinds": {"UL_DATA": "backhaul"}}, "signalling.kinds.UL_DATA"),
        ({"backhaul": {"topology": "mesh"}}, "signalling.backhaul.topology"),
        ({"backhaul": {"latency_us": -1}}, "signalling.backhaul.latency_us"),
        ({"backhaul": {"capacity_bits_per_frame": -5}}, "signalling.backhaul.capacity_bits_per_frame"),
        ({"backhaul": {"loss": 1.0}}, "signalling.backhaul.loss"),
        ({"backhaul": {"loss": -0.1}}, "signalling.backhaul.loss"),
        ({"backhaul": {"topology": "edges"}}, "signalling.backhaul.edges"),
        ({"backhaul": {"edges": [{"a": "parent", "b": "ap0"}]}}, "signalling.backhaul.edges"),
        (
            {"backhaul": {"topology": "edges", "edges": [{"a": "parent", "b": "ap0"}, {"a": "ap1", "b": "ap2"}]}},
            "signalling.backhaul.edges",
        ),
        ({"backhaul": {"topology": "edges", "edges": [{"a": "parent", "b": "ap0", "loss": 2}]}}, "loss"),
        ({"backhaul": {"topology": "edges", "edges": [{"a": "parent", "b": "ap0", "latency_us": -3}]}}, "latency_us"),
        ({"backhaul": {"topology": "edges", "edges": [{"a": "parent", "b": "ap9"}]}}, "signalling.backhaul.edges"),
    ],
)
def test_bad_input_is_one_line_naming_the_field(section, field):
    with pytest.raises(UserError) as err:
        config.build({"deployment": {"n_subnets": 3}, "signalling": section})
    msg = str(err.value)
    assert "\n" not in msg and field in msg, msg


@pytest.mark.parametrize(
    "signalling",
    [
        {"transport": "backhaul", "backhaul": {"topology": "star", "loss": 0.4}},
        {"transport": "backhaul", "backhaul": {"topology": "star", "loss": 0.4, "latency_us": 3000}},
        {"transport": "air"},
    ],
    ids=["loss", "loss-and-latency", "air"],
)
def test_every_protocols_lane_is_the_same_alone_and_in_a_batch_on_a_lossy_backhaul(signalling):
    """On a lossy backhaul or the air the signalling reaches some lanes and not others (CADIC's PARAMS among them), so
    a lane's protocol state must not depend on what the other lanes of its batch received: each episode
    run alone gives its costs in a batch of four (found: cadic_dchi's DL in a lane without PARAMS was
    P_max where another lane held them, the paper's parameters where none did)."""
    from netsim.engine.simulation import Simulation
    from netsim.protocols import PROTOCOLS
    from netsim.scenario import config

    names = [n for n in PROTOCOLS.names() if not PROTOCOLS.get(n).__module__.startswith("netsim.rl")]
    sc = config.build(
        {
            "frames": 25,
            "episodes": 4,
            "deployment": {"n_subnets": 4},
            "protocols": names,
            "signalling": signalling,
        }
    )
    batch = {r.protocol: r.cost for r in Simulation(sc, [0, 1, 2, 3]).run()}
    for e in range(4):
        for r in Simulation(sc, [e]).run():
            np.testing.assert_array_equal(r.cost[0], batch[r.protocol][e], err_msg=f"{r.protocol}, episode {e}")
