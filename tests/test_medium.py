"""netsim.engine.medium.Medium over a fake of its host (netsim.engine.host.MediumHost) with a constructed
world of three subnetworks with known gains: delivered masks, power split, SINR and interference against
the closed form, sensing answers, reference signals and backhaul delay."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest
import simpy

from netsim.engine.host import MediumHost, TransportHost
from netsim.engine.medium import Medium
from netsim.engine.message import Kind, Message
from netsim.engine.trace import Trace
from netsim.physics import radio
from netsim.scenario.config import SignallingConfig

R, N, L, K = 2, 3, 3, 3
P = radio.RadioParams()
NOISE = P.noise_per_block_w
OWN = 1e-7  # own-link gain on block k: OWN * (1 + k)
CROSS = 1e-10  # weak cross gain
STRONG = 1e-6  # subnet 1 -> AP 0, lane 0 only: drowns subnet 0 on a shared sub-band


def gains() -> np.ndarray:
    """(R, N, N, L, K) rx-major UL gains: g[r, i, j] from sensor j to AP i."""
    g = np.full((R, N, N, L, K), CROSS)
    for i in range(N):
        g[:, i, i] = OWN * (1 + np.arange(K))
    g[0, 0, 1] = STRONG
    return g


class FakeHost:
    """A fake of the medium's host (netsim.engine.host.MediumHost), its members only: sizes and seed,
    the radio section and parameters, the signalling section, the protocol's flags, this frame's gains,
    a trace, the clock, events and delivery."""

    def __init__(self, gain, perfect=False, delay=0, success="per_block", trace_lanes=()):
        self.R, self.N, self.L, self.K, self.M = R, N, L, K, 1
        self.episodes, self.seed, self.label = list(range(R)), 0, "test"
        self.radio = P.model_copy(update={"success": success})
        self.radio_params = P
        self.factory_size_m = 30.0
        self.signalling = SignallingConfig(ideal={"delay_frames": delay})
        self.perfect_channel, self.needs_ack = perfect, False
        self.world = SimpleNamespace(gain_ul=gain)
        self.all_lanes = np.ones(R, bool)
        self.trace = Trace("test", R, N, self.episodes, trace_lanes, None, self.all_lanes)
        self.env = simpy.Environment()
        self.frame = 0
        self.inbox: list[Message] = []

    @property
    def now_us(self) -> int:
        return int(self.env.now)

    def event(self):
        return self.env.event()

    def deliver(self, msg: Message) -> None:
        self.inbox.append(msg)

    def hand(self, msg: Message) -> None:
        self.trace.delivered(msg, msg.delivered, self.now_us - msg.sent_us)
        self.deliver(msg)


def members(protocol: type) -> set[str]:
    """The members a typing.Protocol class declares, its own and its bases'."""
    out: set[str] = set()
    for cls in protocol.__mro__:
        if cls.__module__ == "netsim.engine.host":
            out |= set(vars(cls).get("__annotations__", {})) | {k for k in vars(cls) if not k.startswith("_")}
    return out


def test_the_host_is_what_the_fake_and_a_network_give():
    from netsim.engine.simulation import Simulation
    from netsim.scenario import config

    host = members(MediumHost)
    assert members(TransportHost) < host
    assert {"R", "seed", "radio", "trace", "frame", "hand", "world"} <= members(TransportHost)
    assert not {"scenario", "medium", "clock", "env", "protocol"} & host  # not the Network
    sc = config.build({"episodes": 1, "frames": 1, "protocols": ["sisa"], "deployment": {"n_subnets": 2}})
    for obj in (FakeHost(gains()), Simulation(sc, [0]).networks[0].host):
        missing = {m for m in host if not hasattr(obj, m)}
        assert not missing, type(obj).__name__


# Subnet 0: sub-band 0 in both lanes; subnet 1: sub-band 0 in lane 0, sub-band 1 in lane 1;
# subnet 2: sub-bands 1 and 2 in both lanes, and only lane 1 has a message. 1 mW each.
SUBBANDS = {
    0: np.array([[1, 0, 0], [1, 0, 0]], bool),
    1: np.array([[1, 0, 0], [0, 1, 0]], bool),
    2: np.array([[0, 1, 1], [0, 1, 1]], bool),
}
LANES = {0: np.ones(R, bool), 1: np.ones(R, bool), 2: np.array([False, True])}
P_TX = 1e-3


def transmit_all(medium: Medium) -> dict[int, Message]:
    msgs = {}
    for n in range(N):
        msgs[n] = Message(
            Kind.UL_DATA,
            f"sensor{n}",
            f"ap{n}",
            n,
            LANES[n],
            bits=P.ul_bits,
            subbands=SUBBANDS[n],
            power_w=np.full(R, P_TX),
        )
        medium.transmit(msgs[n])
    return msgs


def per_block_power(n: int, r: int) -> float:
    """Closed form: the total power over the used blocks, L_bar K of them."""
    return P_TX / (SUBBANDS[n][r].sum() * K) if LANES[n][r] else 0.0


def expected_ipn(g: np.ndarray) -> np.ndarray:
    """(R, L, K, N) W: sum over the other transmitters on the block of g[i, j] p_j, plus noise."""
    out = np.full((R, L, K, N), NOISE)
    for r in range(R):
        for i in range(N):
            for j in range(N):
                if j == i:
                    continue
                for sb in range(L):
                    if LANES[j][r] and SUBBANDS[j][r, sb]:
                        out[r, sb, :, i] += g[r, i, j, sb] * per_block_power(j, r)
    return out


def resolve(net: FakeHost, u_value: float = 0.5):
    medium = Medium(net)
    msgs = transmit_all(medium)
    g = net.world.gain_ul
    u = np.full((R, N, L, K), u_value)
    ipn = medium.resolve(radio.interference_layout(g), np.diagonal(g, axis1=1, axis2=2).copy(), u, P.ul_bits)
    return medium, msgs, ipn


def test_interference_plus_noise_is_the_closed_form():
    g = gains()
    _, _, ipn = resolve(FakeHost(g))
    assert ipn.shape == (R, L, K, N)
    np.testing.assert_allclose(ipn, expected_ipn(g), rtol=1e-12)
    # lane 1, AP 0: nobody else on sub-band 0, so exactly the noise
    assert (ipn[1, 0, :, 0] == NOISE).all()


def test_delivered_masks_follow_the_sinr():
    g = gains()
    net = FakeHost(g)
    _, msgs, _ = resolve(net)
    # subnet 0 in lane 0 shares sub-band 0 with subnet 1, whose link into AP 0 is 10x its own
    # (SINR about -10 dB: eps = 1); everything else is far above the noise (eps = 0)
    np.testing.assert_array_equal(msgs[0].delivered, [False, True])
    np.testing.assert_array_equal(msgs[1].delivered, [True, True])
    np.testing.assert_array_equal(msgs[2].delivered, [False, True])  # no message in lane 0
    assert [m.subnet for m in net.inbox] == [0, 1, 2]
    assert net.trace.fail[Kind.UL_DATA].tolist() == [[1, 0, 0], [0, 0, 0]]


def test_perfect_channel_delivers_every_transmission():
    _, msgs, _ = resolve(FakeHost(gains(), perfect=True))
    for n in range(N):
        np.testing.assert_array_equal(msgs[n].delivered, LANES[n])


def test_recorded_sinr_is_the_worst_used_block_closed_form():
    g = gains()
    _, msgs, ipn = resolve(FakeHost(g, trace_lanes=(0, 1)))
    ipn_ref = expected_ipn(g)
    for n in range(N):
        for r in range(R):
            if not LANES[n][r]:
                continue
            p = per_block_power(n, r)
            want = min(
                g[r, n, n, sb, k] * p / ipn_ref[r, sb, k, n] for sb in range(L) if SUBBANDS[n][r, sb] for k in range(K)
            )
            assert msgs[n].sinr_db[r] == pytest.approx(10 * math.log10(want), abs=1e-9)
    # the closed form at one point: lane 1, subnet 0 alone on sub-band 0, block 0
    assert msgs[0].sinr_db[1] == pytest.approx(10 * math.log10(OWN * P_TX / 3 / NOISE), abs=1e-9)


def test_success_draw_uses_the_bler():
    # u close to 1: only blocks with eps below 1 - u pass; with u = 1 nothing passes
    _, msgs, _ = resolve(FakeHost(gains()), u_value=1.0)
    for n in range(N):
        assert not msgs[n].delivered.any()


def test_sensing_answers():
    g = gains()
    medium, _, ipn = resolve(FakeHost(g))
    medium.ul_ipn_t = ipn
    ref = expected_ipn(g)
    for n in range(N):
        np.testing.assert_allclose(medium.rssi(n), ref[:, :, :, n].sum(axis=2), rtol=1e-12)
        np.testing.assert_allclose(medium.link_gains(n), g[:, n].mean(axis=3), rtol=1e-12)
    np.testing.assert_array_equal(medium.ul_ipn, ipn.transpose(0, 3, 1, 2))
    # lane 1, AP 0, sub-band 0: K blocks of pure noise
    assert medium.rssi(0)[1, 0] == pytest.approx(K * NOISE, rel=1e-12)


def test_reference_power_per_subband_and_wideband():
    g = gains()
    net = FakeHost(g)
    medium = Medium(net)
    bands = np.array([[1, 1, 0], [0, 0, 1]], bool)  # subnet 1: two sub-bands in lane 0, one in lane 1
    medium.send_reference(
        Message(Kind.REF_SIGNAL, "sensor1", "*", 1, net.all_lanes, subbands=bands, power_w=np.full(R, P_TX))
    )
    assert medium.reference_event(1).triggered
    got = medium.reference_power(0)
    want = np.full((R, L), K * NOISE)
    for r in range(R):
        for sb in range(L):
            if bands[r, sb]:
                want[r, sb] += P_TX / (bands[r].sum() * K) * g[r, 0, 1, sb].sum()
    np.testing.assert_allclose(got, want, rtol=1e-12)
    wide = medium.reference_power(0, wideband=True)
    np.testing.assert_allclose(wide, bands * g[:, 0, 1].sum(axis=(1, 2))[:, None], rtol=1e-12)
    assert (medium.reference_power(1) == K * NOISE).all()  # its own reference is not heard
    medium.end_frame()
    assert (medium.reference_power(0) == K * NOISE).all()


@pytest.mark.parametrize("delay", [0, 2])
def test_backhaul_delivers_after_the_delay(delay):
    net = FakeHost(gains(), delay=delay)
    medium = Medium(net)
    msg = Message(Kind.ALLOCATION, "parent", "ap1", 1, net.all_lanes, payload="x", bits=16)
    medium.post(msg)
    for frame in range(1, delay + 1):
        assert net.inbox == [] or delay == 0
        net.frame = frame
        medium.deliver_backhaul(frame)
    assert net.inbox == [msg] and msg.delivered is msg.lanes
    assert net.trace.count[Kind.ALLOCATION].tolist() == [[0, 1, 0], [0, 1, 0]]
    assert net.trace.fail[Kind.ALLOCATION].sum() == 0
