"""Reference signals that can be missed (docs/MODEL.md §7.2): a listener hears subnetwork m's
reference signal only where its SINR exceeds ``signalling.ref_detection_db``; a missed signal is
absent from what it senses, its wait does not stall, and the trace counts the signal as not
delivered in those lanes."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest
import simpy

from netsim.engine.medium import Medium
from netsim.engine.message import Kind, Message
from netsim.engine.simulation import Simulation
from netsim.engine.trace import Trace
from netsim.physics import radio
from netsim.scenario import config
from netsim.scenario.config import SignallingConfig

P = radio.RadioParams()
NOISE = P.noise_per_block_w
P_TX = 1e-3


# ---- the medium on constructed gains ---------------------------------------------------------------
class FakeHost:
    """A fake of the medium's host (netsim.engine.host.MediumHost), as its reference-signal methods read it."""

    def __init__(self, gain):
        R, N, L, K = gain.shape[0], gain.shape[1], gain.shape[3], gain.shape[4]
        self.R, self.N, self.L, self.K, self.M = R, N, L, K, 1
        self.episodes, self.seed, self.label = list(range(R)), 0, "test"
        self.radio = self.radio_params = P
        self.factory_size_m = 30.0
        self.signalling = SignallingConfig()
        self.perfect_channel, self.needs_ack = False, False
        self.world = SimpleNamespace(gain_ul=gain)
        self.all_lanes = np.ones(R, bool)
        self.trace = Trace("test", R, N, list(range(R)), (), None, self.all_lanes)
        self.env = simpy.Environment()
        self.frame = 0

    def event(self):
        return self.env.event()

    def deliver(self, msg):
        pass


def _ref(m, bands, R):
    return Message(Kind.REF_SIGNAL, f"sensor{m}", "*", m, np.ones(R, bool), subbands=bands, power_w=np.full(R, P_TX))


def test_constructed_case_one_signal_below_and_one_above():
    """AP 0 listens to subnetworks 1 (strong) and 2 (weak). Lane 0: 1 on sub-band 0, 2 on sub-band 1
    (no overlap: each against noise). Lane 1: both on sub-band 0 (each against the other plus noise)."""
    R, N, L, K = 2, 3, 3, 2
    A, B = 1e-9, 1e-11  # gains per block into AP 0 from subnetworks 1 and 2
    g = np.full((R, N, N, L, K), 1e-15)
    g[:, 0, 1], g[:, 0, 2] = A, B
    net = FakeHost(g)
    medium = Medium(net)
    noise = K * NOISE
    # SINRs by hand: power P_TX split over the K blocks of one sub-band, received sum_k (P/K) g = P g
    s1 = np.array([P_TX * A / noise, P_TX * A / (P_TX * B + noise)])
    s2 = np.array([P_TX * B / noise, P_TX * B / (P_TX * A + noise)])
    thr_db = 10 * np.log10(np.sqrt(s1.min() * s2.max()))  # between 2's best and 1's worst
    assert s2.max() < 10 ** (thr_db / 10) < s1.min()
    medium.ref_detection_db = thr_db
    medium.send_reference(_ref(1, np.array([[1, 0, 0], [1, 0, 0]], bool), R))
    medium.send_reference(_ref(2, np.array([[0, 1, 0], [1, 0, 0]], bool), R))
    sinr = medium.reference_sinr(0)
    np.testing.assert_allclose(sinr[1], s1, rtol=1e-12)
    np.testing.assert_allclose(sinr[2], s2, rtol=1e-12)
    heard = medium.references_detected(0)
    assert heard[1].tolist() == [True, True] and heard[2].tolist() == [False, False]
    got = medium.reference_power(0)  # 2's power is absent: only 1's on sub-band 0, and noise
    want = np.full((R, L), noise)
    want[:, 0] += P_TX * A * np.ones(R)
    np.testing.assert_allclose(got, want, rtol=1e-12)
    wide = medium.reference_power(0, wideband=True)
    np.testing.assert_allclose(
        wide, np.array([[1, 0, 0], [1, 0, 0]]) * L * K * A, rtol=1e-12
    )  # gains summed over all blocks
    # both events fired: a listener waiting on 2 goes on
    assert medium.reference_event(1).triggered and medium.reference_event(2).triggered
    medium.end_frame()
    fail = net.trace.fail[Kind.REF_SIGNAL]
    assert fail[:, 1].tolist() == [0, 0] and fail[:, 2].tolist() == [1, 1]


def test_threshold_between_the_lanes():
    """Lane 0 hears the weak signal (against noise only), lane 1 does not (it overlaps the strong one)."""
    R, N, L, K = 2, 3, 3, 2
    A, B = 1e-9, 1e-11
    g = np.full((R, N, N, L, K), 1e-15)
    g[:, 0, 1], g[:, 0, 2] = A, B
    net = FakeHost(g)
    medium = Medium(net)
    noise = K * NOISE
    s2 = np.array([P_TX * B / noise, P_TX * B / (P_TX * A + noise)])
    medium.ref_detection_db = 10 * np.log10(np.sqrt(s2[0] * s2[1]))
    medium.send_reference(_ref(1, np.array([[1, 0, 0], [1, 0, 0]], bool), R))
    medium.send_reference(_ref(2, np.array([[0, 1, 0], [1, 0, 0]], bool), R))
    assert medium.references_detected(0)[2].tolist() == [True, False]
    got = medium.reference_power(0)
    assert got[0, 1] == pytest.approx(noise + P_TX * B, rel=1e-12)
    assert got[1, 0] == pytest.approx(noise + P_TX * A, rel=1e-12)  # 2's power absent in lane 1
    medium.end_frame()
    assert net.trace.fail[Kind.REF_SIGNAL][:, 2].tolist() == [0, 1]
    assert medium.reference_power(0).tolist() == [[noise] * L] * R  # nothing on the air


def test_minus_infinity_is_every_signal_heard_and_no_trace_change():
    R, N, L, K = 2, 3, 3, 2
    g = np.full((R, N, N, L, K), 1e-20)  # far below the noise: heard all the same
    net = FakeHost(g)
    medium = Medium(net)
    assert medium.ref_detection_db == float("-inf")  # the default without a signalling section
    medium.send_reference(_ref(1, np.array([[1, 0, 0], [0, 1, 0]], bool), R))
    got = medium.reference_power(0)
    assert got[0, 0] == pytest.approx(K * NOISE + P_TX * 1e-20, rel=1e-12)
    medium.end_frame()
    assert net.trace.fail[Kind.REF_SIGNAL].sum() == 0


# ---- Seq Greedy in the simulator -------------------------------------------------------------------
def _scenario(N=7, frames=25, episodes=3, **extra):
    data = {"episodes": episodes, "frames": frames, "protocols": ["seq_greedy"], "deployment": {"n_subnets": N}}
    data.update(extra)
    return config.build(data)


class _Watch:
    def __init__(self, sim):
        self.net = sim.networks[0]
        self.bands, self.gain = [], []

    def __call__(self, sim):
        self.bands.append(np.stack([ap.ctx.subbands for ap in self.net.aps], axis=1))  # (R, N, L)
        self.gain.append(sim.world.gain_ul.copy())


def _run(sc, threshold_db=None):
    sim = Simulation(sc, list(range(sc.episodes)))
    if threshold_db is not None:
        for net in sim.networks:
            net.medium.ref_detection_db = threshold_db
    watch = _Watch(sim)
    sim.observers.append(watch)
    return sim, watch, sim.run()[0]


def _expected_choice(bands, g, i, p_max, K, noise, threshold_db):
    """Subnetwork i's pick (R,) from the reference signals of 0..i-1 (bands (R, N, L)), by the rule of
    docs/MODEL.md §7.2, recomputed from the gains g (R, N_rx, N_tx, L, K); and the (R, i) heard mask."""
    R, _, L = bands.shape
    rx = [bands[:, m] * (p_max / K) * g[:, i, m].sum(axis=2) for m in range(i)]  # (R, L) each
    heard = np.zeros((R, i), bool)
    sensed = np.full((R, L), noise * K)
    for m in range(i):
        on = bands[:, m]
        ipn = noise * K + sum((rx[m2] for m2 in range(i) if m2 != m), np.zeros((R, L)))
        sinr = (rx[m] * on).sum(axis=1) / (ipn * on).sum(axis=1)
        heard[:, m] = sinr > 10 ** (threshold_db / 10)
        sensed = sensed + rx[m] * heard[:, m][:, None]
    best = sensed.min(axis=1, keepdims=True)
    return np.argmax(sensed <= best, axis=1), heard


def test_minus_infinity_threshold_is_today():
    sc = _scenario()
    _, w0, r0 = _run(sc)
    _, w1, r1 = _run(sc, float("-inf"))
    np.testing.assert_array_equal(np.array(w1.bands), np.array(w0.bands))
    np.testing.assert_array_equal(r1.cost, r0.cost)
    assert r1.fail[Kind.REF_SIGNAL].sum() == 0


def test_plus_infinity_nobody_hears_anybody():
    N, L, T, period = 7, 3, 25, 10
    sc = _scenario(N=N, frames=T)
    sim, w, res = _run(sc, float("inf"))  # no deadlock: the run ends
    periods = -(-T // period)
    for f in range(0, T, period):
        # every AP picks as if alone: noise only, the same on every sub-band, so the lowest index
        assert (np.array(w.bands[f]).argmax(axis=2) == 0).all()
    assert (res.count[Kind.REF_SIGNAL] == periods).all()
    fail = res.fail[Kind.REF_SIGNAL]
    assert (fail[:, : N - 1] == periods).all()  # missed by every later listener
    assert (fail[:, N - 1] == 0).all()  # the last one has no listener
    assert (res.count[Kind.RSSI_SENSE] == L * periods).all()


def test_finite_threshold_against_the_recomputed_rule():
    N, T, period = 8, 21, 10
    sc = _scenario(N=N, frames=T, episodes=4)
    sim, w, res = _run(sc, 10.0)
    net = sim.networks[0]
    p_max, K, noise = net.p_max_w, net.world.K, net.medium.noise_w
    missed = np.zeros((4, N), int)  # periods in which some listener missed m's signal
    heard_any = 0
    for f in range(0, T, period):
        bands = np.array(w.bands[f])
        pick = bands.argmax(axis=2)
        missed_now = np.zeros((4, N), bool)
        for i in range(N):
            want, heard = _expected_choice(bands, w.gain[f], i, p_max, K, noise, 10.0)
            np.testing.assert_array_equal(pick[:, i], want, err_msg=f"frame {f} subnet {i}")
            missed_now[:, :i] |= ~heard
            heard_any += int(heard.sum())
        missed += missed_now
    np.testing.assert_array_equal(res.fail[Kind.REF_SIGNAL], missed)
    assert missed.any() and heard_any > 0  # the threshold splits: some heard, some missed


def test_threshold_from_the_signalling_section():
    """``signalling.ref_detection_db`` of the scenario reaches the medium."""
    sc = _scenario(signalling={"ref_detection_db": 10.0})
    sim = Simulation(sc, [0, 1, 2])
    assert sim.networks[0].medium.ref_detection_db == 10.0
