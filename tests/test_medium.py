"""netsim.engine.medium.Medium on a constructed world of three subnetworks with known gains:
delivered masks, power split, SINR and interference against the closed form, sensing answers,
reference signals and backhaul delay."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest
import simpy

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


class FakeNet:
    """The parts of a Network the medium reads: world sizes and gains, radio parameters, the success
    model, the protocol's perfect-channel flag, the backhaul delay, a trace, a clock and delivery."""

    def __init__(self, gain, perfect=False, delay=0, success="per_block", trace_lanes=()):
        self.world = SimpleNamespace(R=R, N=N, L=L, K=K, gain_ul=gain)
        self.radio_params = P
        self.scenario = SimpleNamespace(
            radio=SimpleNamespace(success=success),
            protocol=SimpleNamespace(signalling_delay_frames=delay),
            signalling=SignallingConfig(ideal={"delay_frames": delay}),
        )
        self.protocol = SimpleNamespace(perfect_channel=perfect)
        self.all_lanes = np.ones(R, bool)
        self.trace = Trace("test", R, N, list(range(R)), trace_lanes, None, self.all_lanes)
        self.env = simpy.Environment()
        self.clock = SimpleNamespace(frame=0)
        self.inbox: list[Message] = []

    def deliver(self, msg: Message) -> None:
        self.inbox.append(msg)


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


def resolve(net: FakeNet, u_value: float = 0.5):
    medium = Medium(net)
    msgs = transmit_all(medium)
    g = net.world.gain_ul
    u = np.full((R, N, L, K), u_value)
    ipn = medium.resolve(radio.interference_layout(g), np.diagonal(g, axis1=1, axis2=2).copy(), u, P.ul_bits)
    return medium, msgs, ipn


def test_interference_plus_noise_is_the_closed_form():
    g = gains()
    _, _, ipn = resolve(FakeNet(g))
    assert ipn.shape == (R, L, K, N)
    np.testing.assert_allclose(ipn, expected_ipn(g), rtol=1e-12)
    # lane 1, AP 0: nobody else on sub-band 0, so exactly the noise
    assert (ipn[1, 0, :, 0] == NOISE).all()


def test_delivered_masks_follow_the_sinr():
    g = gains()
    net = FakeNet(g)
    _, msgs, _ = resolve(net)
    # subnet 0 in lane 0 shares sub-band 0 with subnet 1, whose link into AP 0 is 10x its own
    # (SINR about -10 dB: eps = 1); everything else is far above the noise (eps = 0)
    np.testing.assert_array_equal(msgs[0].delivered, [False, True])
    np.testing.assert_array_equal(msgs[1].delivered, [True, True])
    np.testing.assert_array_equal(msgs[2].delivered, [False, True])  # no message in lane 0
    assert [m.subnet for m in net.inbox] == [0, 1, 2]
    assert net.trace.fail[Kind.UL_DATA].tolist() == [[1, 0, 0], [0, 0, 0]]


def test_perfect_channel_delivers_every_transmission():
    _, msgs, _ = resolve(FakeNet(gains(), perfect=True))
    for n in range(N):
        np.testing.assert_array_equal(msgs[n].delivered, LANES[n])


def test_recorded_sinr_is_the_worst_used_block_closed_form():
    g = gains()
    _, msgs, ipn = resolve(FakeNet(g, trace_lanes=(0, 1)))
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
    _, msgs, _ = resolve(FakeNet(gains()), u_value=1.0)
    for n in range(N):
        assert not msgs[n].delivered.any()


def test_sensing_answers():
    g = gains()
    medium, _, ipn = resolve(FakeNet(g))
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
    net = FakeNet(g)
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
    net = FakeNet(gains(), delay=delay)
    medium = net.medium = Medium(net)
    msg = Message(Kind.ALLOCATION, "parent", "ap1", 1, net.all_lanes, payload="x", bits=16)
    medium.post(msg)
    for frame in range(1, delay + 1):
        assert net.inbox == [] or delay == 0
        net.clock.frame = frame
        medium.deliver_backhaul(frame)
    assert net.inbox == [msg] and msg.delivered is msg.lanes
    assert net.trace.count[Kind.ALLOCATION].tolist() == [[0, 1, 0], [0, 1, 0]]
    assert net.trace.fail[Kind.ALLOCATION].sum() == 0
