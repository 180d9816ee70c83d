"""SISA and SISA+PC: complexity counters, the SISA iteration, and the power-control solvers."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from netsim.engine.message import Kind
from netsim.engine.simulation import Simulation
from netsim.protocols.power_control import U_MIN, _fgh, _prep, objective, solve_batched, solve_slsqp, subband_powers
from netsim.protocols.sisa import isr_weights, sisa, total_isr
from netsim.scenario import config


def _gains(rng, R, N, L, spread_db=30.0, selectivity_db=3.0):
    """Random gains (R, N_rx, N_tx, L), linear: own links -60..-50 dB, cross links -90..-60 dB, plus
    an independent per-sub-band variation of ``selectivity_db`` std (frequency-selective fading)."""
    db = -90.0 + spread_db * rng.random((R, N, N, 1))
    idx = np.arange(N)
    db[:, idx, idx, :] = -60.0 + 10.0 * rng.random((R, N, 1))
    db = db + selectivity_db * rng.standard_normal((R, N, N, L))
    return 10 ** (db / 10)


def _run(protocols, N, frames, episodes=2, sisa_cfg=None, observers=()):
    data = {"episodes": episodes, "frames": frames, "protocols": list(protocols), "deployment": {"n_subnets": N}}
    if sisa_cfg:
        data["protocol"] = {"sisa": sisa_cfg}
    sim = Simulation(config.build(data), list(range(episodes)), observers=observers)
    return sim, sim.run()


# ---- the paper's execution-complexity figures -----------------------------------------------------
@pytest.mark.parametrize("N", [10, 15])
def test_counters_equal_complexity_formulas(N):
    L, periods = 3, 3
    _, results = _run(["sisa", "sisa_pc"], N, frames=10 * periods)
    for res in results:
        sense = res.count[Kind.CHANNEL_SENSE]
        reports, allocs = res.count[Kind.CHANNEL_REPORT], res.count[Kind.ALLOCATION]
        # per subnetwork and period: L (N - 1) sensings, L N reports, one allocation
        assert (sense == periods * L * (N - 1)).all(), res.protocol
        assert (reports == periods * L * N).all(), res.protocol
        assert (allocs == periods).all(), res.protocol
        # in all, per period: N L (N - 1) sensings and L N^2 + N signalling messages
        assert (sense.sum(axis=1) == periods * N * L * (N - 1)).all()
        assert ((reports + allocs).sum(axis=1) == periods * (L * N * N + N)).all()
        assert res.count[Kind.RSSI_SENSE].sum() == 0 and res.count[Kind.REF_SIGNAL].sum() == 0
        assert res.fail[Kind.CHANNEL_REPORT].sum() == 0 and res.fail[Kind.ALLOCATION].sum() == 0


# ---- SISA ---------------------------------------------------------------------------------------
def test_isr_weights_by_hand():
    G = np.array([[[1.0, 0.2, 0.03], [0.1, 2.0, 0.5], [0.4, 0.06, 4.0]]])[..., None]  # (1, 3, 3, 1)
    v, t = isr_weights(G, "victim")[0, :, :, 0], isr_weights(G, "transmitter")[0, :, :, 0]
    # victim: w[n, m] = g[n, m] / g[n, n]
    assert v[0, 1] == pytest.approx(0.2 / 1.0 + 0.1 / 2.0)
    assert v[0, 2] == pytest.approx(0.03 / 1.0 + 0.4 / 4.0)
    assert v[1, 2] == pytest.approx(0.5 / 2.0 + 0.06 / 4.0)
    # transmitter: w[n, m] = g(n -> m) / g(n -> n) = g[m, n] / g[n, n]
    assert t[0, 1] == pytest.approx(0.1 / 1.0 + 0.2 / 2.0)
    assert t[1, 2] == pytest.approx(0.06 / 2.0 + 0.5 / 4.0)
    assert np.allclose(v, v.T) and np.allclose(t, t.T) and (np.diag(v) == 0).all()


@pytest.mark.parametrize("N,L", [(2, 3), (3, 3), (4, 4), (5, 6)])
def test_sisa_no_sharing_when_n_le_l(N, L):
    rng = np.random.default_rng(N * 10 + L)
    R = 100
    start = rng.integers(0, L, size=(R, N))
    for ratio in ("victim", "transmitter"):
        a = sisa(_gains(rng, R, N, L), start, sweeps=10, ratio=ratio)
        for row in a:
            assert len(set(row.tolist())) == N


def test_sisa_end_to_end_n_le_l_disjoint():
    """N = L = 3 in the simulator: once the allocations arrive, no two subnetworks share a sub-band."""
    seen = []

    def obs(sim):
        if sim.clock.frame >= 2:
            for net in sim.networks:
                sub = np.stack([ap.ctx.subbands for ap in net.aps], axis=1)  # (R, N, L)
                seen.append(sub.sum(axis=1).max())
                assert (sub.sum(axis=2) == 1).all()

    _run(["sisa", "sisa_pc"], 3, frames=25, episodes=4, observers=[obs])
    assert seen and max(seen) == 1


@pytest.mark.parametrize("selectivity_db,min_global", [(0.0, 0.7), (3.0, 0.3)])
def test_sisa_objective_vs_start_and_brute_force(selectivity_db, min_global):
    """N = 4, L = 2: never worse than the random start; the brute-force optimum, or else a local optimum
    that no single move improves. (With frequency-selective gains the optimum's mirror image, which
    single moves cannot reach, is a different allocation, so about half the lanes end there.)"""
    rng = np.random.default_rng(7)
    R, N, L = 300, 4, 2
    G = _gains(rng, R, N, L, selectivity_db=selectivity_db)
    start = rng.integers(0, L, size=(R, N))
    allocs = np.array(list(itertools.product(range(L), repeat=N)))  # (L^N, N)
    for ratio in ("victim", "transmitter"):
        Sw = isr_weights(G, ratio)
        a = sisa(G, start, sweeps=10, ratio=ratio)
        obj, obj0 = total_isr(Sw, a), total_isr(Sw, start)
        assert (obj <= obj0 + 1e-12).all()
        brute = np.stack([total_isr(Sw, np.broadcast_to(c, (R, N))) for c in allocs], axis=1).min(axis=1)
        assert (obj >= brute * (1 - 1e-12)).all()
        is_global = np.isclose(obj, brute, rtol=1e-9, atol=0)
        for r in np.flatnonzero(~is_global):
            for n in range(N):
                for k in range(L):
                    b = a[r : r + 1].copy()
                    b[0, n] = k
                    assert total_isr(Sw[r : r + 1], b)[0] >= obj[r] * (1 - 1e-12)
        assert is_global.mean() > min_global, (ratio, is_global.mean())


def test_sisa_improves_dense_instances():
    rng = np.random.default_rng(3)
    R, N, L = 64, 15, 3
    G = _gains(rng, R, N, L)
    start = rng.integers(0, L, size=(R, N))
    Sw = isr_weights(G, "victim")
    one, ten = sisa(G, start, sweeps=1, ratio="victim"), sisa(G, start, sweeps=10, ratio="victim")
    assert (total_isr(Sw, ten) <= total_isr(Sw, one) + 1e-12).all()
    assert (total_isr(Sw, one) <= total_isr(Sw, start) + 1e-12).all()
    assert total_isr(Sw, ten).mean() < 0.5 * total_isr(Sw, start).mean()


# ---- SISA+PC power control ----------------------------------------------------------------------
def _pc_instances(rng, B=40, S=6):
    """Normalised problems a = g P_max / s2: own SNR 15..45 dB, cross -10..40 dB, 2..S members."""
    own_db = rng.uniform(15, 45, (B, S))
    a = 10 ** (rng.uniform(-10, 40, (B, S, S)) / 10)
    idx = np.arange(S)
    a[:, idx, idx] = 10 ** (own_db / 10)
    size = rng.integers(2, S + 1, size=B)
    member = np.arange(S)[None, :] < size[:, None]
    perm = rng.permuted(np.tile(np.arange(S), (B, 1)), axis=1)  # members anywhere in the padding
    member = np.take_along_axis(member, perm, axis=1)
    return a, member


def test_batched_pc_reaches_slsqp_objective():
    rng = np.random.default_rng(11)
    a, member = _pc_instances(rng)
    ub, us = solve_batched(a, member), solve_slsqp(a, member)
    fb, fs = objective(ub, a, member), objective(us, a, member)
    assert len(fb) >= 20
    assert (fb >= fs - 0.01 * np.abs(fs) - 1e-9).all(), np.c_[fb, fs][fb < fs - 0.01 * np.abs(fs)]
    # powers in (0, P_max] for members, 0 elsewhere; some optima are interior
    assert (ub[member] >= U_MIN).all() and (ub[member] <= 1.0).all() and (ub[~member] == 0).all()
    assert (ub[member] < 0.99).mean() > 0.2
    # the batched solution is a KKT point of the concave problem in log-power
    own, cross, mem = _prep(a, member)
    _, g, _ = _fgh(np.log(np.where(member, ub, 1.0)), own, cross, mem)
    x = np.log(np.where(member, ub, 1.0))
    interior = member & (x < -1e-9) & (x > np.log(U_MIN) + 1e-9)
    assert np.abs(g[interior]).max() < 1e-6
    assert (g[member & (x >= -1e-9)] >= -1e-6).all()


def test_subband_powers_scatter_and_bounds():
    rng = np.random.default_rng(5)
    R, N, L, p_max, noise = 6, 9, 3, 1e-3, 3 * 2.29e-13
    G = _gains(rng, R, N, L)
    sub = rng.integers(0, L, size=(R, N))
    sub[0] = [0, 1, 1, 2, 2, 2, 0, 0, 0]
    pb, ps = subband_powers(G, sub, noise, p_max, "batched"), subband_powers(G, sub, noise, p_max, "slsqp")
    assert (pb > 0).all() and (pb <= p_max).all() and (ps > 0).all() and (ps <= p_max).all()
    # a lone subnetwork on its sub-band keeps P_max (no interference: rate increases with power)
    counts = (sub[:, :, None] == np.arange(L)).sum(axis=1)
    alone = np.take_along_axis(counts, sub, axis=1) == 1
    assert (pb[alone] == p_max).all()
    # lane 0, sub-band 2 = subnetworks 3, 4, 5 solved on their own gives the same powers
    m = np.array([3, 4, 5])
    a = G[0][np.ix_(m, m)][..., 2] * p_max / noise
    u = solve_batched(a[None], np.ones((1, 3), bool))[0]
    assert np.allclose(pb[0, m], u * p_max, rtol=1e-9)


def test_power_control_first_frame_only():
    """power_control_frames: first holds the optimised powers only where an allocation is applied."""
    p_max = 1e-3
    log = {"period": [], "first": []}

    def obs_for(key):
        def obs(sim):
            net = sim.networks[0]
            log[key].append(np.stack([ap.ctx.power_w for ap in net.aps], axis=1).copy())

        return obs

    for key in log:
        _run(["sisa_pc"], 12, frames=32, episodes=2, sisa_cfg={"power_control_frames": key}, observers=[obs_for(key)])
    period, first = np.array(log["period"]), np.array(log["first"])  # (T, R, N)
    arrive = [2, 12, 22]
    assert (period[:2] == p_max).all() and (first[:2] == p_max).all()
    assert (period[arrive] < p_max).any()
    for f0 in arrive:  # the powers of an allocation hold through its period
        assert (period[f0 : f0 + 10] == period[f0]).all()
    assert np.array_equal(first[arrive], period[arrive])
    others = [f for f in range(2, 32) if f not in arrive]
    assert (first[others] == p_max).all()


def test_sense_links_db_mean_is_geometric():
    """The transmitter-ratio variant reports gains averaged in dB: never above the linear mean."""
    got = {}

    def obs(sim):
        if sim.clock.frame == 0:
            ctx = sim.networks[0].aps[1].ctx
            got["lin"], got["db"] = ctx.sense_links(), ctx.sense_links(db_mean=True)

    _run(["sisa"], 4, frames=2, observers=[obs])
    assert got["lin"].shape == got["db"].shape == (2, 4, 3)
    assert (got["db"] <= got["lin"] * (1 + 1e-12)).all() and (got["db"] < got["lin"]).any()


def test_pc_noise_is_per_block_noise_times_k():
    """Total powers split over K blocks see K times the per-block noise (-96.4 dBm per block)."""
    from netsim.physics.radio import RadioParams
    from netsim.protocols.sisa import SisaPC

    sc = config.build({"protocols": ["sisa_pc"], "deployment": {"n_subnets": 8}})
    proto = SisaPC(sc)
    rng = np.random.default_rng(2)
    R, N, L, K, p_max = 8, 8, 3, 3, 1e-3
    G = _gains(rng, R, N, L) * 10 ** (-2.0)  # own SNR 11..21 dB: noise and interference both matter
    start = rng.integers(0, L, size=(R, N))
    sub, power = proto.allocate(G, start, p_max, K)
    assert np.array_equal(sub, sisa(G, start, 10, "victim"))
    noise = RadioParams().noise_per_block_w
    assert noise == pytest.approx(10 ** ((-96.4 - 30) / 10), rel=1e-2)
    assert np.allclose(power, subband_powers(G, sub, K * noise, p_max), rtol=1e-9)
    assert (power < p_max).any()
    assert not np.allclose(power, subband_powers(G, sub, noise, p_max), rtol=1e-3)


def test_pc_noise_unsplit_changes_the_optimised_powers():
    """protocol.sisa.pc_noise: unsplit (the authors' sigma^2 for the total powers) is wired through."""
    from netsim.engine.simulation import Simulation as _Simulation
    from netsim.scenario import config as _config

    def ul_powers(pc_noise):
        sc = _config.build(
            {
                "episodes": 2,
                "frames": 12,
                "protocols": ["sisa_pc"],
                "deployment": {"n_subnets": 8},
                "protocol": {"sisa": {"pc_noise": pc_noise}},
                "trace": {"lanes": [0, 1]},
            }
        )
        rows = _Simulation(sc, [0, 1], trace=True).run()[0].rows.to_pylist()
        return [
            (r["lane"], r["frame"], r["subnet"], r["power_dbm"])
            for r in rows
            if r["kind"] == "UL_DATA" and r["event"] == "tx" and r["frame"] >= 2
        ]

    split, unsplit = ul_powers("split"), ul_powers("unsplit")
    assert [k[:3] for k in split] == [k[:3] for k in unsplit]  # same transmissions
    assert any(abs(a[3] - b[3]) > 1e-6 for a, b in zip(split, unsplit))
    assert all(p <= 1e-9 for *_, p in unsplit)  # still within (0, P_max]


def test_sense_links_db_mean_of_an_exact_zero_gain_is_zero_without_warning():
    """Episode 1657 of seed 6200 (paper-n15) draws an exactly-zero float32 UL fading block at frame 0
    (sensor 13 -> AP 10, sub-band 0; docs/MODEL.md §4.5.1): its dB mean is 0 W, with no log-0 warning."""
    import warnings

    overrides = {"seed": 6200, "frames": 1, "protocols": ["sisa"], "protocol.sisa.ratio": "transmitter"}
    sc = config.load("scenarios/paper-n15.yaml", overrides)
    got = {}

    def obs(sim):
        got["g"] = sim.world.gain_ul[0, 10, 13, 0].copy()
        got["db"] = sim.networks[0].aps[10].ctx.sense_links(db_mean=True)

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        Simulation(sc, [1657], observers=[obs]).run()
    assert (got["g"] == 0).sum() == 1  # one of the sub-band's 3 blocks
    assert got["db"][0, 13, 0] == 0.0 and (np.delete(got["db"][0], 13, axis=0) > 0).all()
