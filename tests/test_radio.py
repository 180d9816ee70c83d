"""Closed-form tests of netsim.physics.radio (noise, SINR, finite-blocklength BLER, success draws)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from netsim.physics import radio
from netsim.physics.radio import SUCCESS, RadioParams, bler, dbm_to_w, interference_plus_noise, sinr, w_to_dbm


# ------------------------------------------------------------------------------------------ params
def test_noise_per_block_is_minus_96_4_dbm():
    p = RadioParams()
    assert p.noise_per_block_dbm == pytest.approx(-96.4, abs=0.05)
    assert w_to_dbm(p.noise_per_block_w) == pytest.approx(-96.4, abs=0.05)
    # independent: kTB F with -174 dBm/Hz, 12 x 480 kHz, NF 10 dB
    expected_w = 1e-3 * 10 ** (-17.4) * 12 * 480e3 * 10.0
    assert p.noise_per_block_w == pytest.approx(expected_w, rel=1e-12)


def test_unit_helpers():
    assert dbm_to_w(0.0) == pytest.approx(1e-3)
    assert dbm_to_w(30.0) == pytest.approx(1.0)
    assert w_to_dbm(1e-3) == pytest.approx(0.0)
    np.testing.assert_allclose(w_to_dbm(dbm_to_w(np.array([-25.0, -96.4, 0.0]))), [-25.0, -96.4, 0.0])
    assert RadioParams().p_max_w == pytest.approx(1e-3)


def test_channel_uses_and_bits_per_block():
    p = RadioParams()
    assert p.channel_uses == pytest.approx(1152.0)
    assert p.bits_per_block(512, 1) == pytest.approx(512 / (0.5 * 1 * 3))
    assert p.bits_per_block(512, 3) == pytest.approx(512 / (0.5 * 3 * 3))
    assert p.bits_per_block(256, 2) == pytest.approx(256 / (0.5 * 2 * 3))
    np.testing.assert_allclose(radio.bits_per_block(512, np.array([[1, 2, 3]])), [[512 / 1.5, 512 / 3.0, 512 / 4.5]])
    assert p.bits_per_block(p.ul_bits, 1) == pytest.approx(341.3333333)
    assert p.bits_per_block(p.dl_bits, 1) == pytest.approx(170.6666667)


# ------------------------------------------------------------------------------------------ BLER
def _bler_reference(gamma: float, b: float, n: float = 1152.0) -> float:
    """The paper's eq. (errormodel), written independently with math.erfc."""
    c = 0.5 * math.log2(1.0 + gamma)
    v = gamma * (gamma + 2.0) / (2.0 * (gamma + 1.0) ** 2) * math.log2(math.e) ** 2
    z = (n * c - b + 0.5 * math.log2(n)) / math.sqrt(n * v)
    return 0.5 * math.erfc(z / math.sqrt(2.0))


@pytest.mark.parametrize("sinr_db", [-3.0, 0.0, 3.0])
@pytest.mark.parametrize("lbar", [1, 3])
def test_bler_matches_formula(sinr_db, lbar):
    p = RadioParams()
    b = p.bits_per_block(p.ul_bits, lbar)
    g = 10 ** (sinr_db / 10)
    ref = _bler_reference(g, b)
    got = float(bler(np.array([g]), b, p.channel_uses)[0])
    assert got == pytest.approx(ref, rel=1e-9, abs=1e-300)


def test_bler_known_magnitudes():
    # sanity of scale: UL, one sub-band: -3 dB is a coin flip, 0 dB is ~1e-15
    b = RadioParams().bits_per_block(512, 1)
    eps = bler(10 ** (np.array([-3.0, 0.0]) / 10), b)
    assert 0.3 < eps[0] < 0.7
    assert 1e-17 < eps[1] < 1e-13


def test_bler_monotone_in_sinr_and_in_subbands():
    p = RadioParams()
    g = 10 ** (np.linspace(-15, 15, 301) / 10)
    for lbar in (1, 2, 3):
        eps = bler(g, p.bits_per_block(p.ul_bits, lbar))
        assert np.all(np.diff(eps) <= 0)
        mid = eps[(eps > 1e-300) & (eps < 1 - 1e-12)]  # away from float saturation
        assert mid.size > 50 and np.all(np.diff(mid) < 0)
        assert eps[0] > 0.99 and eps[-1] < 1e-100
    # decreasing in L_bar at a fixed per-block SINR (fewer bits per block)
    for sinr_db in (-6.0, -3.0, 0.0):
        gg = np.array([10 ** (sinr_db / 10)])
        e = [float(bler(gg, p.bits_per_block(p.ul_bits, lb))[0]) for lb in (1, 2, 3)]
        assert e[0] > e[1] > e[2]


def test_bler_edge_cases_numerically_safe():
    b = RadioParams().bits_per_block(512, 1)
    g = np.array([0.0, 1e-300, 1e-12, 1e6, 1e30, 1e300, np.inf])
    with np.errstate(all="raise"):
        eps = bler(g, b)
    assert eps[0] == 1.0 and eps[1] == pytest.approx(1.0) and eps[2] == pytest.approx(1.0)
    assert np.all(eps[3:] == 0.0)
    assert np.all(np.isfinite(eps)) and np.all((eps >= 0) & (eps <= 1))
    assert isinstance(bler(1.0, b), float) and bler(1.0, b) == pytest.approx(_bler_reference(1.0, b))
    # infinite bits per block (no used sub-band) -> never delivered
    assert bler(np.array([10.0]), np.inf)[0] == pytest.approx(1.0)
    # float32 input works and broadcasting of b per subnetwork
    eps32 = bler(np.full((2, 3, 3, 3), 2.0, dtype=np.float32), np.array([341.3, 113.8])[:, None, None, None])
    assert eps32.shape == (2, 3, 3, 3) and eps32[0, 0, 0, 0] > eps32[1, 0, 0, 0]


# ------------------------------------------------------------------------------------------ SINR
def _brute_sinr(gain, p_block, noise):
    R, N, _, L, K = gain.shape
    out = np.zeros((R, N, L, K))
    ipn = np.zeros((R, N, L, K))
    for r in range(R):
        for i in range(N):
            for l in range(L):
                for k in range(K):
                    interf = 0.0
                    for j in range(N):
                        if j != i:
                            interf += p_block[r, j, l, k] * gain[r, i, j, l, k]
                    ipn[r, i, l, k] = interf + noise
                    out[r, i, l, k] = p_block[r, i, l, k] * gain[r, i, i, l, k] / (interf + noise)
    return out, ipn


def test_sinr_against_brute_force():
    rng = np.random.default_rng(1)
    R, N, L, K = 3, 5, 3, 2
    gain = rng.exponential(size=(R, N, N, L, K)) * 10 ** rng.uniform(-11, -6, size=(R, N, N, 1, 1))
    used = rng.random((R, N, L, K)) < 0.6
    p_block = used * rng.uniform(1e-5, 1e-3, size=(R, N, 1, 1))
    noise = RadioParams().noise_per_block_w
    ref, ref_ipn = _brute_sinr(gain, p_block, noise)
    np.testing.assert_allclose(sinr(gain, p_block, noise), ref, rtol=1e-12)
    np.testing.assert_allclose(interference_plus_noise(gain, p_block, noise), ref_ipn, rtol=1e-12)
    assert np.all(sinr(gain, p_block, noise)[~used] == 0.0)


def test_interference_excludes_own_link_and_is_float32_safe():
    rng = np.random.default_rng(2)
    R, N, L, K = 2, 4, 3, 3
    gain = rng.exponential(size=(R, N, N, L, K)) * 1e-10
    p_block = np.full((R, N, L, K), 1e-3 / 3)
    noise = 1e-13
    base = interference_plus_noise(gain, p_block, noise)
    g2 = gain.copy()
    idx = np.arange(N)
    g2[:, idx, idx] *= 1e6  # own links much stronger: interference must not change
    np.testing.assert_allclose(interference_plus_noise(g2, p_block, noise), base, rtol=1e-12)
    # float32 with own signal 1e9 x the interference: total-minus-own would cancel to ~0
    g32 = g2.astype(np.float32)
    p32 = p_block.astype(np.float32)
    ipn32 = interference_plus_noise(g32, p32, np.float32(noise))
    np.testing.assert_allclose(ipn32, base, rtol=1e-5)
    s32 = sinr(g32, p32, np.float32(noise))
    assert np.all(np.isfinite(s32))
    np.testing.assert_allclose(s32, sinr(g2, p_block, noise), rtol=1e-5)


def test_split_power():
    used = np.zeros((1, 3, 3, 3), bool)
    used[0, 0, 0] = True  # one sub-band
    used[0, 1] = True  # all sub-bands
    p = radio.split_power(np.array([[1e-3, 1e-3, 1e-3]]), used)
    np.testing.assert_allclose(p[0, 0, 0], 1e-3 / 3)
    np.testing.assert_allclose(p[0, 1], 1e-3 / 9)
    assert np.all(p[0, 2] == 0) and np.all(p[0, 0, 1:] == 0)


# ------------------------------------------------------------------------------------------ success
def _success_case(n_draws: int, seed: int):
    rng = np.random.default_rng(seed)
    eps = np.full((n_draws, 2, 3, 3), 0.9)  # unused blocks are very bad: must be ignored
    used = np.zeros_like(eps, dtype=bool)
    eps[:, 0, 0, :] = [0.1, 0.2, 0.05]  # subnet 0: one sub-band, three blocks
    used[:, 0, 0, :] = True
    eps[:, 1, 0, :] = [0.01, 0.02, 0.03]  # subnet 1: two sub-bands
    eps[:, 1, 2, :] = [0.3, 0.01, 0.02]
    used[:, 1, 0, :] = True
    used[:, 1, 2, :] = True
    u = rng.random(eps.shape)
    return eps, used, u


def _check_freq(freq, prob, n):
    sigma = math.sqrt(prob * (1 - prob) / n)
    assert abs(freq - prob) < 5 * sigma, (freq, prob, sigma)


def test_per_block_success_frequency():
    n = 200_000
    eps, used, u = _success_case(n, 3)
    ok = SUCCESS.get("per_block")(eps, used, u)
    assert ok.shape == (n, 2) and ok.dtype == bool
    p0 = 0.9 * 0.8 * 0.95
    p1 = 0.99 * 0.98 * 0.97 * 0.7 * 0.99 * 0.98
    _check_freq(ok[:, 0].mean(), p0, n)
    _check_freq(ok[:, 1].mean(), p1, n)
    np.testing.assert_allclose(radio.success_probability(eps[:1], used[:1], "per_block")[0], [p0, p1])
    # it is not the per-packet probability (the test can tell them apart)
    assert abs(ok[:, 0].mean() - 0.8) > 0.05


def test_per_packet_success_frequency():
    n = 200_000
    eps, used, u = _success_case(n, 4)
    ok = SUCCESS.get("per_packet")(eps, used, u)
    assert ok.shape == (n, 2)
    _check_freq(ok[:, 0].mean(), 1 - 0.2, n)
    _check_freq(ok[:, 1].mean(), 1 - 0.3, n)
    np.testing.assert_allclose(radio.success_probability(eps[:1], used[:1], "per_packet")[0], [0.8, 0.7])
    # only u[..., 0, 0] matters
    u2 = u.copy()
    u2[..., 1:, :] = 0.0
    u2[..., 0, 1:] = 0.0
    np.testing.assert_array_equal(SUCCESS.get("per_packet")(eps, used, u2), ok)


@pytest.mark.parametrize("name", ["per_block", "per_packet"])
def test_no_used_block_is_no_success(name):
    eps = np.zeros((4, 3, 3, 3))
    used = np.zeros_like(eps, dtype=bool)
    u = np.full(eps.shape, 0.5)
    assert not SUCCESS.get(name)(eps, used, u).any()
    used[:, 1, 2, 0] = True
    ok = SUCCESS.get(name)(eps, used, u)
    assert ok[:, 1].all() and not ok[:, 0].any() and not ok[:, 2].any()


def test_registry_names():
    assert set(SUCCESS.names()) >= {"per_block", "per_packet"}


# ------------------------------------------------------------------------ block-major fast path
def _random_slot(seed: int, R: int = 3, N: int = 6, L: int = 3, K: int = 3):
    """Random rx-major gains, per-transmitter powers and used sub-bands (some silent transmitters)."""
    rng = np.random.default_rng(seed)
    gain = rng.exponential(size=(R, N, N, L, K)) * 10 ** rng.uniform(-11, -6, size=(R, N, N, 1, 1))
    power = rng.uniform(1e-5, 1e-3, size=(R, N))
    sub = rng.random((R, N, L)) < 0.5
    sub[:, 0] = False  # a silent transmitter
    sub[:, 1, 0] = True  # and one surely active
    return gain, power, sub


def _rx_major_power(power, sub, K):
    used = np.broadcast_to(sub[..., None], sub.shape + (K,))
    return radio.split_power(power, used), used


def test_subband_power_is_split_power_block_major():
    gain, power, sub = _random_slot(6)
    K = gain.shape[-1]
    p_sub, n_used = radio.subband_power(power, sub, K)
    p_block, used = _rx_major_power(power, sub, K)
    assert p_sub.shape == (3, 3, 6) and p_sub.dtype == np.float64
    np.testing.assert_array_equal(n_used, sub.sum(axis=2))
    # the same numbers as the rx-major split (exactly: one division by L_bar K each)
    np.testing.assert_array_equal(np.broadcast_to(p_sub.transpose(0, 2, 1)[..., None], p_block.shape), p_block)
    # closed form: total power on every active transmitter, 1 mW over 2 sub-bands of 3 blocks
    p1, _ = radio.subband_power(np.array([[1e-3]]), np.array([[[True, False, True]]]), 3, np.float32)
    assert p1.dtype == np.float32
    np.testing.assert_allclose(p1[0, :, 0], [1e-3 / 6, 0.0, 1e-3 / 6], rtol=1e-7)


def test_fast_interference_and_sinr_match_the_rx_major_reference():
    gain, power, sub = _random_slot(5)
    K = gain.shape[-1]
    noise = RadioParams().noise_per_block_w
    p_sub, _ = radio.subband_power(power, sub, K)
    p_block, used = _rx_major_power(power, sub, K)
    gain_t = radio.interference_layout(gain)
    own_t = np.diagonal(gain, axis1=1, axis2=2).copy()  # (R, L, K, N)
    ipn_t = radio.interference_plus_noise_fast(gain_t, p_sub, noise)
    to_rx = (0, 3, 1, 2)  # (R, L, K, N) -> (R, N, L, K)
    np.testing.assert_allclose(ipn_t.transpose(to_rx), interference_plus_noise(gain, p_block, noise), rtol=1e-12)
    s_t = radio.sinr_fast(own_t, p_sub, ipn_t)
    ref = sinr(gain, p_block, noise)
    np.testing.assert_allclose(s_t.transpose(to_rx), ref, rtol=1e-12)
    assert np.all(s_t.transpose(to_rx)[~used] == 0.0)
    # the indexed form gives the same entries
    idx = np.flatnonzero(np.broadcast_to(sub.transpose(0, 2, 1)[:, :, None, :], s_t.shape))
    np.testing.assert_array_equal(radio.sinr_fast(own_t, p_sub, ipn_t, idx), s_t.ravel()[idx])
    # a lone transmitter: interference is exactly the noise everywhere (nothing cancels)
    lone = np.zeros_like(sub)
    lone[:, 0] = True
    p_lone, _ = radio.subband_power(power, lone, K)
    assert (radio.interference_plus_noise_fast(gain_t, p_lone, 2e-13)[..., 0] == 2e-13).all()


def test_fast_bler_matches_bler_of_the_reference_sinr():
    gain, power, sub = _random_slot(7)
    gain *= 1e3  # SINRs around 0 dB, where eps is neither 0 nor 1
    K = gain.shape[-1]
    p = RadioParams()
    noise = p.noise_per_block_w
    p_sub, n_used = radio.subband_power(power, sub, K)
    p_block, used = _rx_major_power(power, sub, K)
    gain_t = radio.interference_layout(gain)
    own_t = np.diagonal(gain, axis1=1, axis2=2).copy()
    ipn_t = radio.interference_plus_noise_fast(gain_t, p_sub, noise)
    bits = radio.bits_per_block(p.ul_bits, n_used, p)
    used_t = np.broadcast_to(sub.transpose(0, 2, 1)[:, :, None, :], ipn_t.shape)
    eps = radio.bler_fast(own_t, p_sub, ipn_t, used_t, bits, p.channel_uses).transpose(0, 3, 1, 2)
    ref = bler(sinr(gain, p_block, noise), bits[:, :, None, None], p.channel_uses)
    np.testing.assert_allclose(eps[used], ref[used], rtol=1e-9, atol=1e-300)
    assert np.all(eps[~used] == 0.0)
    assert ((eps[used] > 1e-6) & (eps[used] < 1 - 1e-6)).any()  # the comparison is not all 0 or 1


def test_fast_path_closed_form_two_links():
    # two subnetworks on sub-band 0 (1 mW over its 3 blocks), subnet 1 also alone on sub-band 2
    # (it splits over 2 sub-bands); gains own 1e-7, cross 1e-9, in one lane
    L = K = 3
    noise = 6e-11  # SINRs near -6 dB, where eps is neither 0 nor 1
    gain = np.full((1, 2, 2, L, K), 1e-9)
    gain[0, 0, 0] = gain[0, 1, 1] = 1e-7
    sub = np.array([[[True, False, False], [True, False, True]]])
    p_sub, n_used = radio.subband_power(np.full((1, 2), 1e-3), sub, K)
    ipn = radio.interference_plus_noise_fast(radio.interference_layout(gain), p_sub, noise)
    own_t = np.diagonal(gain, axis1=1, axis2=2).copy()
    s = radio.sinr_fast(own_t, p_sub, ipn)
    p0, p1 = 1e-3 / 3, 1e-3 / 6
    assert s[0, 0, 0, 0] == pytest.approx(1e-7 * p0 / (1e-9 * p1 + noise), rel=1e-12)
    assert s[0, 0, 0, 1] == pytest.approx(1e-7 * p1 / (1e-9 * p0 + noise), rel=1e-12)
    assert s[0, 2, 0, 1] == pytest.approx(1e-7 * p1 / noise, rel=1e-12)
    assert s[0, 1].max() == 0.0 and s[0, 2, :, 0].max() == 0.0
    bits = radio.bits_per_block(512, n_used)
    used_t = np.broadcast_to(sub.transpose(0, 2, 1)[:, :, None, :], ipn.shape)
    eps = radio.bler_fast(own_t, p_sub, ipn, used_t, bits, 1152.0)
    assert eps[0, 0, 0, 1] == pytest.approx(_bler_reference(float(s[0, 0, 0, 1]), 512 / (0.5 * 2 * 3)), rel=1e-9)
    assert 1e-6 < eps[0, 0, 0, 1] < 1 - 1e-6 and eps[0, 1].max() == 0.0


def test_float32_bler_agrees_with_float64_on_known_points():
    """radio.arithmetic: float32 (docs/MODEL.md §4.5.1): eps within 2e-6 absolute and 1e-4 relative of
    the float64 value (where eps > 1e-30), SINR 0.001 .. 1000 (-30 .. 30 dB), the UL's and DL's b at
    L_bar = 1 .. 3, and the ACK's; the edge cases give eps = 1 as in float64."""
    gamma = np.logspace(-3, 3, 60001)
    params = RadioParams()
    for packet_bits, uses in ((512, 1152.0), (256, 1152.0), (16, params.ack_channel_uses)):
        for lbar in (1, 2, 3):
            b = np.full(gamma.size, params.bits_per_block(packet_bits, lbar))
            e64 = bler(gamma, b, uses)
            e32 = bler(gamma.astype(np.float32), b.astype(np.float32), uses, np.float32)
            assert e32.dtype == np.float32
            d = np.abs(e32.astype(float) - e64)
            assert d.max() <= 2e-6, (packet_bits, lbar, d.max())
            tail = e64 > 1e-30
            assert (d[tail] <= 1e-4 * e64[tail]).all(), (packet_bits, lbar)
            assert (e64 > 0.1).any() and (e64 < 1e-9).any()  # the grid spans the waterfall
    edge = bler(
        np.array([0.0, -1.0, np.nan, 5.0], np.float32),
        np.array([100, 100, 100, np.inf], np.float32),
        precision=np.float32,
    )
    np.testing.assert_array_equal(edge, [1.0, 1.0, 1.0, 1.0])


def test_float32_block_lost_is_the_draw_against_its_own_bler():
    """The float32 success decision is ``~(u < 1 - eps)`` of the float32 eps, bit for bit (its tail
    shortcut at x <= -9 holds in float32 too), and it is the float64 one except where u is within
    the eps difference of the threshold."""
    rng = np.random.default_rng(5)
    g = rng.exponential(30.0, 200000).astype(np.float32)
    b = np.where(rng.random(g.size) < 0.5, 512 / 1.5, 512 / 4.5).astype(np.float32)
    u = rng.random(g.size)
    lost32 = radio.block_lost(g, b, 1152.0, u, np.float32)
    np.testing.assert_array_equal(lost32, ~(u < 1 - bler(g, b, 1152.0, np.float32)))
    lost64 = radio.block_lost(g, b, 1152.0, u)
    assert 0 < lost64.sum() < g.size and (lost32 != lost64).sum() <= 2


def test_float32_sinr_of_float32_gains_agrees_with_float64():
    """The SINR the float32 path decides from (channel.dtype: float32 gains, the interference summed in
    float32) is within 1e-5 relative of the float64 gains' SINR on the same gains."""
    rng = np.random.default_rng(6)
    R, L, K, N = 4, 3, 3, 15
    gain = rng.exponential(1e-9, (R, N, N, L, K)) * 10 ** rng.uniform(-3, 3, (R, N, N, 1, 1))
    sub = rng.random((R, N, L)) < 0.5
    power = rng.uniform(1e-5, 1e-3, (R, N))
    out = {}
    for dt in (np.float64, np.float32):
        g = gain.astype(dt)
        gain_t, own_t = radio.interference_layout(g), np.diagonal(g, axis1=1, axis2=2).copy()
        p_sub, _ = radio.subband_power(power, sub, K, dt)
        out[dt] = radio.sinr_fast(own_t, p_sub, radio.interference_plus_noise_fast(gain_t, p_sub, 2.29e-13))
    assert out[np.float32].dtype == np.float32
    np.testing.assert_allclose(out[np.float32], out[np.float64], rtol=1e-5, atol=0)
