"""The air transport (netsim/engine/air.py) and the parent cell's links (netsim/physics/parent_link.py):
path loss against the InF-SL closed forms, the finite-blocklength BLER through the transport, airtime
equals the resources scheduled, round-robin and capacity waits, retransmissions, queue bounds, bad
input and determinism (docs/MODEL.md §8, "The air transport")."""

from __future__ import annotations

import math
import sys
import types
from types import SimpleNamespace

import numpy as np
import pytest
from pydantic import ValidationError
from scipy.optimize import brentq

from netsim.core.errors import UserError
from netsim.core.registry import Registry
from netsim.core.rng import lane_streams
from netsim.core.schema import Section
from netsim.physics import radio
from netsim.physics.channel import Channel, ChannelParams, ChannelSetting, pathloss_los_db, pathloss_nlos_db
from netsim.physics.deployment import DeploymentParams
from netsim.physics.radio import RadioParams

try:  # helper F's transport base (issue #13); a minimal stand-in of its interface until it is merged
    import netsim.engine.transport  # noqa: F401
except ImportError:  # pragma: no cover - only before the merge
    stub = types.ModuleType("netsim.engine.transport")

    class TransportParams(Section):
        pass

    class Transport:
        name = ""
        Params = TransportParams

        def __init__(self, host, params, kinds):
            self.host, self.params, self.kinds = host, params, kinds

    stub.TRANSPORTS = Registry("signalling transport")  # type: ignore[attr-defined]
    stub.Transport = Transport  # type: ignore[attr-defined]
    stub.TransportParams = TransportParams  # type: ignore[attr-defined]
    sys.modules["netsim.engine.transport"] = stub

from netsim.engine.air import FREE_US, AirParams, AirTransport, resource_blocks_needed  # noqa: E402
from netsim.engine.message import Kind, Message  # noqa: E402
from netsim.physics.parent_link import ParentLink  # noqa: E402

FRAME = 1000


# ---------------------------------------------------------------------------------- fakes
class FakeTrace:
    recording = False

    def __init__(self, R):
        self.lost_by = {"loss": np.zeros(R, int), "sinr": np.zeros(R, int), "capacity": np.zeros(R, int)}
        self.air = np.zeros(R, np.int64)

    def lost(self, msg, mask, reason, link=None, tick=None):
        self.lost_by[reason] += mask

    def airtime(self, msg, airtime_us):
        self.air += airtime_us


def fake_net(R, N, B, gain=1.0, episodes=None, seed=3):
    """A host stand-in (netsim.engine.host.TransportHost: what the air transport uses): the world's
    parent-link gains are ``gain`` (scalar or (R, N, B))."""
    g = np.broadcast_to(np.asarray(gain, float), (R, N, B)).copy()
    world = SimpleNamespace(parent_gain_ul=g, parent_gain_dl=g.copy())
    return SimpleNamespace(
        R=R,
        N=N,
        episodes=list(range(R)) if episodes is None else episodes,
        seed=seed,
        factory_size_m=DeploymentParams().factory_size_m,
        radio=RadioParams(),
        world=world,
        trace=FakeTrace(R),
    )


class Driver:
    """Runs the transport frame by frame: posts given per frame, deliveries collected per frame."""

    def __init__(self, net, **params):
        self.net = net
        self.t = AirTransport(net, AirParams(**params), frozenset(Kind))
        self.got: dict[int, list[Message]] = {}

    def frame(self, f, posts=(), at_us=150):
        self.t.step(f)
        self.got[f] = self.t.deliver(f)
        for msg in posts:
            self.t.post(msg, f * FRAME + at_us)

    def run(self, frames, posts_by_frame=None):
        for f in range(frames):
            self.frame(f, (posts_by_frame or {}).get(f, ()))


def report(n, lanes, bits=32):
    return Message(Kind.CHANNEL_REPORT, f"ap{n}", "parent", n, lanes, None, bits)


def allocation(n, lanes, bits=16):
    return Message(Kind.ALLOCATION, "parent", f"ap{n}", n, lanes, None, bits)


def snr_for(eps, bits_per_rb, channel_uses):
    """The SNR (linear) at which the finite-blocklength BLER is ``eps``."""
    return brentq(lambda g: radio.bler(g, bits_per_rb, channel_uses) - eps, 1e-6, 1e6)


def binomial_ok(k, n, p, z=4.5):
    return abs(k - n * p) <= z * math.sqrt(n * p * (1 - p)) + 1


# ---------------------------------------------------------------------------------- the parent link
def _channel(R, N, B, **kw):
    cp = ChannelParams(**kw)
    rngs = {p: lane_streams(1, range(R), p) for p in ("shadowing", "los", "fading_ul", "fading_dl")}
    ch = Channel(ChannelSetting(cp, DeploymentParams(n_subnets=N)), N, rngs)
    link_rngs = {p: lane_streams(1, range(R), p) for p in ("parent_los", "parent_fading_ul", "parent_fading_dl")}
    return ch, link_rngs


def test_parent_link_path_loss_is_the_closed_form():
    """No shadowing, median LOS: PL + S is the InF-SL LOS formula inside k ln 2, NLOS beyond."""
    R, B = 3, 4
    dist = np.array([0.5, 2.0, 5.0, 9.0, 14.0, 21.0])
    N = len(dist)
    ch, rngs = _channel(R, N, B, los="median", sigma_los_db=0.0, sigma_nlos_db=0.0, clutter_density=0.6)
    parent = np.array([4.0, 4.0])
    link = ParentLink(ch, parent, B, rngs)
    ap = np.broadcast_to(np.c_[4.0 + dist / math.sqrt(2), 4.0 + dist / math.sqrt(2)], (R, N, 2)).copy()
    gu, gd = link.step(ap)
    assert gu.shape == gd.shape == (R, N, B)
    p = ch.params
    los = dist < -p.clutter_size_m / math.log1p(-p.clutter_density) * math.log(2.0)
    assert los.any() and (~los).any()
    want = np.where(
        los,
        pathloss_los_db(dist, p.fc_ghz, p.min_distance_m),
        pathloss_nlos_db(dist, p.fc_ghz, p.min_distance_m),
    )
    np.testing.assert_allclose(link.loss_ul_db, np.broadcast_to(want, (R, N)), atol=1e-9)
    np.testing.assert_allclose(link.loss_dl_db, np.broadcast_to(want, (R, N)), atol=1e-9)
    np.testing.assert_allclose(link.d, np.broadcast_to(dist, (R, N)), rtol=1e-12)
    # the gain is the large-scale loss times the fading factor: divided out, the factor is positive
    fad = gu / 10 ** (-want[None, :, None] / 10)
    assert np.all(fad > 0)


def test_parent_link_fading_and_shadowing():
    """Rayleigh factors average 1; the shadowing is the channel field's link shadowing."""
    R, N, B = 400, 3, 12
    ch, rngs = _channel(R, N, B, los="median")
    link = ParentLink(ch, np.array([15.0, 15.0]), B, rngs)
    ap = np.broadcast_to(np.array([[5.0, 5.0], [20.0, 12.0], [15.5, 15.0]]), (R, N, 2)).copy()
    gu, gd = link.step(ap)
    d = link.d[..., None]
    los = link.los_ul[..., None]
    shadow = ch.shadowing_model.link_db(
        ch.shadowing_model.field_at(ap), ch.shadowing_model.field_at(np.full((R, 1, 2), 15.0)), d, los
    )[..., 0]
    np.testing.assert_allclose(link.loss_ul_db - ch.pathloss_db(d, los)[..., 0], shadow, atol=1e-9)
    for g, loss in ((gu, link.loss_ul_db), (gd, link.loss_dl_db)):
        fad = g / 10 ** (-loss[..., None] / 10)
        n = fad.size
        assert abs(fad.mean() - 1.0) < 4.5 / math.sqrt(n)  # Exp(1): mean 1, std 1
    assert not np.allclose(gu, gd)  # UL and DL fade independently


def test_world_builds_the_parent_link_only_with_air():
    from netsim.physics.world import World
    from netsim.scenario.config import Scenario

    base = Scenario(frames=2, episodes=3, batch=3, deployment={"n_subnets": 4})
    w = World(base, [0, 1, 2])
    w.advance()
    assert w.parent_gain_ul is None and w.parent_link is None
    if "signalling" in Scenario.model_fields:  # the signalling section of issue #13
        data = base.model_dump()
        data["signalling"] = {"transport": "air", "air": {"resource_blocks": 5}}
        sc = Scenario.model_validate(data)
    else:  # before it is merged: the same attributes on a stand-in
        fields = {k: getattr(base, k) for k in type(base).model_fields}
        fields["signalling"] = SimpleNamespace(transport="air", kinds={}, air=AirParams(resource_blocks=5))
        sc = SimpleNamespace(**fields)
    worlds = [World(sc, [0, 1, 2]), World(sc, [2])]
    for w in worlds:
        w.advance()
        w.advance()
    assert worlds[0].parent_gain_ul.shape == (3, 4, 5)
    np.testing.assert_array_equal(worlds[0].parent_gain_ul[2], worlds[1].parent_gain_ul[0])
    np.testing.assert_array_equal(worlds[0].parent_gain_dl[2], worlds[1].parent_gain_dl[0])
    # the subnetworks' channel is unchanged by the parent link (its own streams)
    w_plain = World(base, [0, 1, 2])
    w_plain.advance()
    w_plain.advance()
    np.testing.assert_array_equal(worlds[0].gain_ul, w_plain.gain_ul)
    np.testing.assert_allclose(worlds[0].parent_link.position, [15.0, 15.0])
    from netsim.physics.tiled import TiledWorld

    tiled = TiledWorld(worlds[1], 3)
    tiled.advance()
    assert tiled.parent_gain_ul.shape == (3, 4, 5)
    np.testing.assert_array_equal(tiled.parent_gain_dl[2], worlds[1].parent_gain_dl[0])
    assert TiledWorld(w_plain, 2).parent_gain_ul is None


# ---------------------------------------------------------------------------------- the transport
def test_resource_blocks_needed():
    pi = AirParams().channel_uses
    assert pi == pytest.approx(1152.0)
    assert resource_blocks_needed(32, 0.5, pi) == 1
    assert resource_blocks_needed(576, 0.5, pi) == 1
    assert resource_blocks_needed(577, 0.5, pi) == 2
    assert resource_blocks_needed(2000, 0.5, pi) == 4


@pytest.mark.parametrize("eps", [0.05, 0.3])
def test_bler_at_a_known_snr(eps):
    """One message in every lane at a known SNR: delivered with probability 1 - eps, lost ("sinr")
    with eps (max_retx 0); with one retransmission 1 - eps^2."""
    R, N = 4000, 2
    rp = RadioParams()
    p = AirParams(resource_blocks=4, max_retx=0)
    b = 32 / (rp.code_rate * 1)
    snr = snr_for(eps, b, p.channel_uses)
    noise_w = radio.dbm_to_w(rp.noise_psd_dbm_hz + 10 * math.log10(p.block_bandwidth_hz) + rp.noise_figure_db)
    gain = snr * noise_w / rp.p_max_w
    for retx, p_ok in ((0, 1 - eps), (1, 1 - eps**2)):
        net = fake_net(R, N, 4, gain)
        d = Driver(net, resource_blocks=4, max_retx=retx)
        d.run(4, {0: [report(1, np.ones(R, bool))]})
        delivered = sum(m.delivered.astype(int) for f in d.got for m in d.got[f])
        assert binomial_ok(delivered.sum(), R, p_ok)
        np.testing.assert_array_equal(delivered + net.trace.lost_by["sinr"], 1)


def test_airtime_equals_the_resources_scheduled():
    R, N, B = 64, 4, 6
    rng = np.random.default_rng(5)
    net = fake_net(R, N, B, gain=rng.uniform(1e-12, 3e-10, (R, N, B)))  # lossy: some attempts fail
    d = Driver(net, resource_blocks=B, max_retx=0, slot_us=120)
    posts = {}
    sizes = {}
    for f in range(4):
        posts[f] = []
        for n in range(N):
            lanes = rng.random(R) < 0.7
            bits = int(rng.choice([32, 700, 2000]))
            msg = report(n, lanes, bits) if n % 2 else allocation(n, lanes, bits)
            sizes[id(msg)] = (lanes, resource_blocks_needed(bits, 0.5, d.t.channel_uses))
            posts[f].append(msg)
    d.run(40, posts)
    # with max_retx 0 every message is attempted once: delivered or lost for "sinr"
    want = sum(lanes * n * 120 for lanes, n in sizes.values())
    np.testing.assert_array_equal(net.trace.air, want)
    got = sum(m.delivered.astype(int) for f in d.got for m in d.got[f])
    total = sum(lanes.astype(int) for lanes, _ in sizes.values())
    np.testing.assert_array_equal(got + net.trace.lost_by["sinr"], total)
    assert net.trace.lost_by["sinr"].sum() > 0 and got.sum() > 0


def test_a_pool_of_one_block_serves_one_message_per_frame_round_robin():
    R, N = 2, 3
    net = fake_net(R, N, 1, gain=1.0)  # no errors
    d = Driver(net, resource_blocks=1)
    lanes = np.ones(R, bool)
    msgs = [report(0, lanes), report(0, lanes), report(1, lanes), allocation(2, lanes), report(2, lanes)]
    d.run(8, {0: msgs})
    order = [(f, m.kind.value, m.subnet) for f in sorted(d.got) for m in d.got[f]]
    # round 0: AP0, AP1, AP2, parent; round 1: AP0 — one per frame, delivered at the next frame start
    assert order == [
        (1, "CHANNEL_REPORT", 0),
        (2, "CHANNEL_REPORT", 1),
        (3, "CHANNEL_REPORT", 2),
        (4, "ALLOCATION", 2),
        (5, "CHANNEL_REPORT", 0),
    ]
    assert all(m.delivered.all() for f in d.got for m in d.got[f])
    np.testing.assert_array_equal(net.trace.air, 5 * 100)


def test_messages_wait_when_the_pool_is_used_up_and_posts_after_the_ul_slot_wait_a_frame():
    R, N = 3, 2
    net = fake_net(R, N, 2, gain=1.0)
    d = Driver(net, resource_blocks=2)
    lanes = np.array([True, False, True])
    big = report(0, lanes, bits=1000)  # 2 RBs
    small = report(1, np.ones(R, bool))
    d.frame(0, [big, small])
    for f in range(1, 4):
        d.frame(f)
    # frame 0's pool: the big one fills it in lanes 0 and 2; lane 1 has no big one, its small one goes
    assert [m.subnet for m in d.got[1]] == [0, 1]
    np.testing.assert_array_equal(d.got[1][0].delivered, lanes)
    np.testing.assert_array_equal(d.got[1][1].delivered, ~lanes)
    assert [m.subnet for m in d.got[2]] == [1]  # lanes 0 and 2 waited one frame
    np.testing.assert_array_equal(d.got[2][0].delivered, lanes)
    assert not d.got[3]
    # a post after UL_END_US goes into the next frame's pool
    net2 = fake_net(R, N, 2, gain=1.0)
    d2 = Driver(net2, resource_blocks=2)
    d2.t.step(0)
    d2.t.post(report(0, np.ones(R, bool)), 900)
    for f in range(1, 4):
        d2.frame(f)
    assert [f for f in d2.got if d2.got[f]] == [2]


def test_retransmissions_up_to_max_retx_then_lost():
    R, N = 5, 1
    for retx in (0, 2):
        net = fake_net(R, N, 3, gain=0.0)  # eps = 1
        d = Driver(net, resource_blocks=3, max_retx=retx, slot_us=50)
        d.run(10, {0: [report(0, np.ones(R, bool))]})
        assert not any(d.got.values())
        np.testing.assert_array_equal(net.trace.lost_by["sinr"], 1)
        np.testing.assert_array_equal(net.trace.air, (retx + 1) * 50)
        assert len(d.t._msgs) == 0  # the queue is empty again


def test_capacity_losses():
    R, N = 2, 3
    net = fake_net(R, N, 2, gain=1.0)
    d = Driver(net, resource_blocks=2, max_wait_frames=2)
    lanes = np.ones(R, bool)
    d.frame(0, [report(0, lanes, bits=5000)])  # needs 9 RBs: never fits
    np.testing.assert_array_equal(net.trace.lost_by["capacity"], 1)
    d2 = Driver(net, resource_blocks=1, max_wait_frames=2)
    d2.run(6, {0: [report(0, lanes), report(1, lanes), report(2, lanes)]})
    delivered = [m.subnet for f in sorted(d2.got) for m in d2.got[f]]
    assert delivered == [0, 1]  # the third waited 2 frames and was dropped
    np.testing.assert_array_equal(net.trace.lost_by["capacity"], 2)


def test_lanes_are_independent_of_the_batch():
    """A lane's queue and draws depend on its episode only."""
    R, N, B = 8, 3, 2
    rng = np.random.default_rng(1)
    gain = rng.uniform(2e-11, 2e-10, (R, N, B))
    lanes = rng.random((6, R)) < 0.6
    posts = {f: [report(f % N, lanes[f]), allocation((f + 1) % N, lanes[f])] for f in range(6)}
    full = Driver(fake_net(R, N, B, gain), resource_blocks=B)
    full.run(20, posts)
    for r in (0, 5):
        one = Driver(fake_net(1, N, B, gain[r : r + 1], episodes=[r]), resource_blocks=B)
        posts_r = {
            f: [report(f % N, lanes[f][r : r + 1]), allocation((f + 1) % N, lanes[f][r : r + 1])] for f in range(6)
        }
        one.run(20, posts_r)
        a = [(f, m.kind, m.subnet) for f in sorted(full.got) for m in full.got[f] if m.delivered[r]]
        b = [(f, m.kind, m.subnet) for f in sorted(one.got) for m in one.got[f] if m.delivered[0]]
        assert a == b
        assert full.net.trace.air[r] == one.net.trace.air[0]


# ---------------------------------------------------------------------------------- bad input
@pytest.mark.parametrize(
    "key, value, text",
    [
        ("slot_us", FREE_US + 1, "free time"),
        ("resource_blocks", 0, "greater than 0"),
        ("block_bandwidth_hz", 0.0, "greater than 0"),
        ("block_bandwidth_hz", -5.0, "greater than 0"),
        ("block_bandwidth_hz", float("inf"), "finite number"),
        ("max_retx", -1, "greater than or equal to 0"),
    ],
)
def test_bad_parameters_are_refused(key, value, text):
    with pytest.raises(ValidationError) as err:
        AirParams(**{key: value})
    first = err.value.errors()[0]
    assert first["loc"] == (key,) and text in first["msg"]


def test_a_parent_outside_the_hall_is_refused():
    assert FREE_US == 800
    AirParams(slot_us=FREE_US, resource_blocks=12)  # one slot of the whole free time is allowed
    AirParams(slot_us=100, resource_blocks=96, frequency_blocks=12)  # 8 slots of 100 µs: 800 µs
    with pytest.raises(ValidationError, match="resource_blocks.*do not fit in the frame's free time"):
        AirParams(slot_us=100, resource_blocks=97, frequency_blocks=12)  # 9 slots
    sc = SimpleNamespace(deployment=DeploymentParams())
    AirParams(position_m=(0.0, 30.0)).check_scenario(sc, "signalling.air")
    with pytest.raises(ValueError, match="position_m.*outside the hall"):
        AirParams(position_m=(31.0, 3.0)).check_scenario(sc, "signalling.air")
    net = fake_net(2, 2, 2)
    with pytest.raises(UserError, match=r"^signalling.air.position_m: \(-1.0, 3.0\) is outside the hall"):
        AirTransport(net, AirParams(position_m=(-1.0, 3.0)), frozenset(Kind))


def test_blocks_of_one_frequency_share_its_gain():
    """RB j of the pool is on frequency block j mod frequency_blocks: with block 1 dead, the 2nd and
    4th messages of a frame fail, the 1st and 3rd go through."""
    R, N = 2, 4
    gain = np.zeros((R, N, 2))
    gain[:, :, 0] = 1.0
    net = fake_net(R, N, 2, gain)
    d = Driver(net, resource_blocks=4, frequency_blocks=2, max_retx=0)
    lanes = np.ones(R, bool)
    d.run(3, {0: [report(n, lanes) for n in range(N)]})
    assert [m.subnet for m in d.got[1]] == [0, 2]
    np.testing.assert_array_equal(net.trace.lost_by["sinr"], 2)


def _merged_scenario(**air):
    """A small scenario on the air transport, or a skip before the signalling section is merged."""
    from netsim.scenario import config

    if "signalling" not in config.Scenario.model_fields:
        pytest.skip("needs the signalling section (issue #13, helper F)")
    from netsim.engine.transport import registry

    if "air" not in registry():
        pytest.skip("netsim.engine.air is not in netsim.engine.transport.MODULES yet")
    return config.build(
        {
            "frames": 40,
            "episodes": 4,
            "batch": 4,
            "deployment": {"n_subnets": 4},
            "protocols": ["cadic", "sisa"],
            "signalling": {"transport": "air", "air": air},
        }
    )


def test_end_to_end_airtime_and_batch_split():
    """Through the engine: every transported message costs slot_us per attempt (one RB each), and an
    episode's numbers do not depend on the batch it runs in."""
    from netsim.engine.simulation import Simulation

    sc = _merged_scenario(max_retx=8, slot_us=50)
    full = Simulation(sc, [0, 1, 2, 3]).run()
    alone = Simulation(sc, [2]).run()
    for a, b in zip(full, alone):
        np.testing.assert_array_equal(a.cost[2], b.cost[0])
        for kind in (Kind.CHANNEL_REPORT, Kind.ALLOCATION, Kind.PARAMS):
            t_full, t_alone = a.transport[kind], b.transport[kind]
            for key in ("delivered", "airtime_us", "delay_sum_us"):
                assert t_full[key][2] == t_alone[key][0]
            air, dlv, lost = t_full["airtime_us"], t_full["delivered"], t_full["lost"]
            # one RB of 50 µs per attempt; 1 to max_retx + 1 = 9 attempts per message
            assert np.all(air % 50 == 0) and np.all(air >= 50 * (dlv + lost)) and np.all(air <= 9 * 50 * (dlv + lost))
    assert sum(int(r.transport[Kind.CHANNEL_REPORT]["delivered"].sum()) for r in full) > 0


def _reference_schedule(posts, N, pool, frames):
    """Per-lane pure-Python round-robin (no errors): posts = {frame: [(flow, n_rb), ...]} in posting
    order, flow N the DL queue. Returns [(delivery frame, message index)] in serving order."""
    queues: list[list[tuple[int, int]]] = [[] for _ in range(N + 1)]
    ptr, out, idx = 0, [], 0
    for f in range(frames):
        for flow, n in posts.get(f, []):
            queues[flow].append((idx, n))
            idx += 1
        order = []
        rounds = max((len(q) for q in queues), default=0)
        for k in range(rounds):
            for j in range(N + 1):
                q = queues[(ptr + j) % (N + 1)]
                if k < len(q):
                    order.append(((ptr + j) % (N + 1), q[k]))
        used = 0
        for flow, (i, n) in order:
            if used + n > pool:
                ptr = flow
                break
            used += n
            out.append((f + 1, i))
            queues[flow].remove((i, n))
    return out


@pytest.mark.parametrize("p_lane", [0.7, 0.97])
@pytest.mark.parametrize("pool", [1, 3, 7, 20])
def test_round_robin_matches_a_per_lane_reference(pool, p_lane):
    """Also with most messages in every lane, where only the first few of each queue are sorted."""
    R, N, frames = 6, 4, 40
    rng = np.random.default_rng(pool)
    pi = AirParams().channel_uses
    sizes = {1: 32, 2: 600, 3: 1200}
    posts_by_lane = [dict() for _ in range(R)]
    posts = {}
    for f in range(12):
        posts[f] = []
        for _ in range(int(rng.integers(0, 9 if pool < 20 else 40))):
            flow = int(rng.integers(0, N + 1)) if rng.random() < 0.5 else 0  # queue 0 the longest
            n_rb = int(rng.choice([1, 1, 1, 2, 3])) if pool >= 3 else 1
            lanes = rng.random(R) < p_lane
            bits = sizes[n_rb]
            assert resource_blocks_needed(bits, 0.5, pi) == n_rb
            msg = report(flow, lanes, bits) if flow < N else allocation(int(rng.integers(0, N)), lanes, bits)
            posts[f].append(msg)
            for r in range(R):
                if lanes[r]:
                    posts_by_lane[r].setdefault(f, []).append((flow, n_rb, id(msg)))
    d = Driver(fake_net(R, N, min(pool, 12), 1.0), resource_blocks=pool, max_wait_frames=1000)
    d.run(frames, posts)
    for r in range(R):
        ids = [m for f in sorted(posts_by_lane[r]) for (_, _, m) in posts_by_lane[r][f]]
        ref_posts = {f: [(fl, n) for fl, n, _ in v] for f, v in posts_by_lane[r].items()}
        want = [(f, ids[i]) for f, i in _reference_schedule(ref_posts, N, pool, frames) if f < frames]
        got = [(f, m) for f in sorted(d.got) for m in d.got[f] if m.delivered[r]]
        # the transport delivers in posting order within a frame; compare per frame as sets of messages
        want_by_frame: dict[int, set] = {}
        for f, i in want:
            want_by_frame.setdefault(f, set()).add(i)
        got_by_frame: dict[int, set] = {}
        for f, m in got:
            got_by_frame.setdefault(f, set()).add(_origin(m, posts))
        assert got_by_frame == want_by_frame, f"lane {r}"


def _origin(m, posts):
    """id() of the posted message a delivered message is (or is a copy of)."""
    for msgs in posts.values():
        for p in msgs:
            if p is m or p.lanes is m.lanes:  # a copy shares the posted message's lanes array
                return id(p)
    raise AssertionError("not a posted message")


def test_resource_share_is_airtime_over_the_pool():
    """The share of the parent cell's pool: airtime over resource_blocks x slot_us x frames."""
    from netsim.analysis.signalling import pool_us_per_frame, resource_share

    sc = {"signalling": {"air": {"resource_blocks": 10, "slot_us": 50}}}
    assert pool_us_per_frame(sc) == 500.0 and pool_us_per_frame({}) == 96 * 100.0
    costs = {
        "protocol": np.array(["sisa"] * 4 + ["cadic"] * 2),
        "episode": np.array([0, 0, 1, 1, 0, 0]),
        "kind": np.array(["CHANNEL_REPORT", "ALLOCATION"] * 2 + ["PARAMS", "CHANNEL_REPORT"]),
        "airtime_us": np.array([1000.0, 250.0, 3000.0, 250.0, 50.0, 0.0]),
    }
    rows = {(r["protocol"], r["kind"]): r for r in resource_share(costs, sc, frames=10)}  # pool 5000 per episode
    assert rows[("sisa", "CHANNEL_REPORT")]["share"] == pytest.approx((0.2 + 0.6) / 2)
    assert rows[("sisa", "CHANNEL_REPORT")]["share_max"] == pytest.approx(0.6)
    assert rows[("sisa", "all")]["share"] == pytest.approx((0.25 + 0.65) / 2)
    assert rows[("cadic", "PARAMS")]["share"] == pytest.approx(0.01) and ("cadic", "CHANNEL_REPORT") not in rows
