"""The engine's fast paths give exactly what the reference functions give (speed only, same numbers)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from netsim.engine.medium import per_block_ok
from netsim.physics import radio


def test_per_block_ok_is_success_per_block_of_bler_fast():
    rng = np.random.default_rng(3)
    R, L, K, N = 7, 3, 2, 5
    gain_t = rng.exponential(1e-9, (R, L, K, N, N))
    gain_t[..., np.arange(N), np.arange(N)] = 0.0
    own_t = rng.exponential(1e-7, (R, L, K, N))
    sub = rng.random((R, N, L)) < 0.5
    sub[0, 0] = False  # a silent transmitter
    power_w = rng.uniform(0, 1e-3, (R, N))
    p_sub, n_used = radio.subband_power(power_w, sub, K)
    ipn = radio.interference_plus_noise_fast(gain_t, p_sub, 1e-13)
    used_t = np.broadcast_to(sub.transpose(0, 2, 1)[:, :, None, :], (R, L, K, N))
    bits = np.asarray(radio.bits_per_block(512, n_used))
    u = rng.random((R, 2, N, L, K))[:, 0]  # a strided view, as the world's draws
    eps = radio.bler_fast(own_t, p_sub, ipn, used_t, bits, 1152.0)
    want = radio.success_per_block(eps.transpose(0, 3, 1, 2), used_t.transpose(0, 3, 1, 2), u)
    got = per_block_ok(own_t, p_sub, ipn, used_t, bits, 1152.0, u) & (n_used > 0)
    assert want.any() and not want.all()  # the case decides something
    assert (got == want).all()


def test_report_store_at_once_equals_the_sequential_update():
    from types import SimpleNamespace

    from netsim.protocols.sisa import ReportStore

    rng = np.random.default_rng(5)
    R, N, L = 6, 3, 2

    def reports(k, lossy):
        out = []
        for n in range(N):
            for m in range(N):
                for l in range(L):
                    lanes = rng.random(R) < 0.7 if lossy else np.ones(R, bool)
                    out.append(SimpleNamespace(subnet=n, payload=(k, m, l, rng.random(R)), lanes=lanes, delivered=None))
        return out

    fast, slow = ReportStore(R, N, L), ReportStore(R, N, L)
    slow._update_at_once = lambda reports, frame: False  # always the sequential loop
    for frame, (k, lossy) in enumerate([(0, False), (2, True), (1, True), (3, True)]):  # a late period 1
        batch = reports(k, lossy)
        for store in (fast, slow):
            store.update(batch, frame)
    assert fast._update_at_once(reports(4, True) + reports(4, True), 9) is False  # a link twice: not at once
    for key in ("G", "period", "newest", "last_frame"):
        np.testing.assert_array_equal(getattr(fast, key), getattr(slow, key))
    assert (fast.period == 3).any() and (fast.period == 2).any()  # the lossy periods left older gains


def test_interference_at_the_used_blocks_is_the_whole_calls_bit_for_bit():
    """The used-blocks path (DL slots, and UL slots nobody senses) gives exactly the full einsum's numbers,
    in both dtypes and at several N (numpy's strided einsum loop sums over the transmitters in order)."""
    rng = np.random.default_rng(11)
    for dtype in (np.float32, np.float64):
        for R, L, K, N in ((5, 3, 3, 5), (9, 3, 3, 15), (4, 2, 3, 20), (2, 4, 2, 50)):
            gain = rng.exponential(1e-9, (R, N, N, L, K)).astype(dtype)
            gain_t = radio.interference_layout(gain)
            sub = rng.random((R, N, L)) < 0.4
            p_sub, _ = radio.subband_power(rng.uniform(0, 1e-3, (R, N)), sub, K, dtype)
            assert radio.sequential_sum(p_sub)
            used_t = np.broadcast_to(sub.transpose(0, 2, 1)[:, :, None, :], (R, L, K, N))
            idx = np.flatnonzero(used_t)
            for g in (gain_t, gain_t.swapaxes(3, 4)):  # the ACKs' layout too: each block's matrix transposed
                assert radio.block_matrices(g)
                whole = radio.interference_plus_noise_fast(g, p_sub, 2.3e-13)
                got = radio.interference_plus_noise_at(g, p_sub, 2.3e-13, idx)
                assert got.dtype == whole.dtype and len(idx) > 0
                np.testing.assert_array_equal(got, whole.ravel()[idx])
            assert not radio.block_matrices(gain_t.transpose(1, 0, 2, 3, 4))
    one, _ = radio.subband_power(np.ones((2, 3)), np.ones((2, 3, 1), bool), 2, np.float32)
    assert not radio.sequential_sum(one)  # L = 1: contiguous powers, einsum's SIMD loop: the whole call


def test_per_block_ok_from_the_used_blocks_equals_the_whole_slot():
    rng = np.random.default_rng(4)
    R, L, K, N = 6, 3, 3, 8
    gain_t = radio.interference_layout(rng.exponential(1e-9, (R, N, N, L, K)).astype(np.float32))
    own_t = rng.exponential(1e-8, (R, L, K, N)).astype(np.float32)
    sub = rng.random((R, N, L)) < 0.5
    p_sub, n_used = radio.subband_power(rng.uniform(0, 1e-3, (R, N)), sub, K, np.float32)
    ipn = radio.interference_plus_noise_fast(gain_t, p_sub, 1e-13)
    used_t = np.broadcast_to(sub.transpose(0, 2, 1)[:, :, None, :], (R, L, K, N))
    bits = np.asarray(radio.bits_per_block(256, n_used))
    u = rng.random((R, 2, N, L, K))[:, 1]
    want = per_block_ok(own_t, p_sub, ipn, used_t, bits, 1152.0, u)
    idx = np.flatnonzero(used_t)
    at = radio.interference_plus_noise_at(gain_t, p_sub, 1e-13, idx)
    got = per_block_ok(own_t, p_sub, None, used_t, bits, 1152.0, u, idx, at, u.transpose(0, 2, 3, 1).copy())
    assert want.any() and not want.all()
    assert (got == want).all()


def test_block_lost_is_the_draw_against_one_minus_bler_bit_for_bit():
    from scipy.special import ndtr

    x = np.concatenate([-np.logspace(np.log10(9.0), 3, 20001), [-np.inf]])  # the normal tail it skips
    assert (1.0 - ndtr(x) == 1.0).all() and (x <= radio._SURE_X).all()
    rng = np.random.default_rng(8)
    g = np.concatenate([rng.exponential(2.0, 20000), rng.exponential(200.0, 20000), [0.0, np.nan, 1e300, 0.3]])
    bits = np.where(rng.random(g.size) < 0.5, 512 / 1.5, 512 / 4.5)
    bits[-1] = np.inf  # a silent transmitter's
    u = rng.random(g.size)
    u[:50] = np.nextafter(1.0, 0.0)  # draws at the top of [0, 1)
    want = ~(u < 1.0 - radio.bler(g, bits, 1152.0))
    got = radio.block_lost(g, bits, 1152.0, u)
    assert want.any() and not want.all()
    np.testing.assert_array_equal(got, want)


def test_cadic_power_policy_with_scalar_parameters_is_the_general_formula_bit_for_bit():
    from netsim.protocols.cadic import power_policy

    def general(chi, p_max_w, k0, k1):  # the formula for any parameters (per-lane arrays, k0 = 0)
        chi = np.where(np.isnan(chi), np.inf, np.asarray(chi, float))
        k0 = np.asarray(k0, float)
        with np.errstate(over="ignore", invalid="ignore"):
            p = p_max_w / (1.0 + np.exp(-k0 * (chi - k1)))
        return np.where(k0 == 0, 0.5 * p_max_w, p)

    rng = np.random.default_rng(2)
    chi = np.concatenate([rng.exponential(30.0, 5000), [np.inf, -np.inf, np.nan, 0.0, 16.0, 1e308, -1e308]])
    for k0, k1 in ((0.49, 16.0), (1e-9, 0.0), (3.0, -5.0), (50.0, 186.0), (0.0, 16.0), (np.inf, 16.0)):
        want, got = general(chi, 1e-3, k0, k1), power_policy(chi, 1e-3, k0, k1)
        np.testing.assert_array_equal(got, want)  # NaN where the formula gives NaN (k0 = inf at chi = k1)


def test_float32_arithmetic_runs_the_medium_in_float32_and_decides_as_float64():
    """radio.arithmetic: float32 reaches every network's resolver (the BLER in float32) and, on a
    batch of the paper scenario, delivers the same packets as float64 but for a few near the threshold."""
    from netsim.engine.message import Kind
    from netsim.engine.simulation import Simulation
    from netsim.scenario import config

    paper = Path(__file__).resolve().parents[1] / "scenarios" / "paper-n15.yaml"
    fails = {}
    for arith in ("float64", "float32"):
        sc = config.load(paper, overrides={"frames": 40, "radio.arithmetic": arith})
        sim = Simulation(sc, list(range(8)), protocols=["fp", "cadic"])
        assert {net.medium.resolver.arithmetic for net in sim.networks} == {np.dtype(arith)}
        fails[arith] = [int(r.fail[k].sum()) for r in sim.run() for k in (Kind.UL_DATA, Kind.DL_CONTROL)]
    assert min(fails["float64"]) > 20
    for a, b in zip(fails["float32"], fails["float64"]):
        assert abs(a - b) <= 0.01 * b, fails
