"""CADIC and CADIC (Modified): the policy functions, the executed allocation, the χ̂ estimates and the
execution costs against the paper's complexity section."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

from netsim.engine.message import SENSING, SIGNALLING, Kind
from netsim.engine.simulation import Simulation
from netsim.protocols import PROTOCOLS
from netsim.protocols.baseline import FixedPower
from netsim.protocols.cadic import (
    initial_positions,
    n_subbands_policy,
    power_policy,
    rank_positions,
    subband_policy,
)
from netsim.scenario import config

P_MAX = 1e-3


def _scenario(**over):
    """A 4-subnetwork, 2-episode, 40-frame CADIC scenario with dotted-key overrides."""
    base = {"episodes": 2, "frames": 40, "protocols": ["cadic"], "deployment": {"n_subnets": 4}}
    return config.build(config.apply_overrides(base, over))


# ------------------------------------------------------------------------------- policy functions
def test_power_policy_is_the_logistic():
    k0, k1 = 0.49, 16.0
    chi = np.array([0.0, 5.0, 16.0, 30.0, 200.0])
    expected = [P_MAX / (1 + math.exp(-k0 * (c - k1))) for c in chi]
    np.testing.assert_allclose(power_policy(chi, P_MAX, k0, k1), expected, rtol=1e-12)
    assert power_policy(np.array([16.0]), P_MAX, k0, k1)[0] == pytest.approx(P_MAX / 2)


def test_power_policy_is_safe_at_the_limits():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        got = power_policy(np.array([np.inf, -np.inf, np.nan, -1e6, 1e6]), P_MAX, 0.49, 16.0)
        assert got.tolist() == [P_MAX, 0.0, P_MAX, 0.0, P_MAX]
        # k0 = 0 (inside the tuner's search space): the constant P_max / 2, also at χ = +inf
        np.testing.assert_allclose(power_policy(np.array([0.0, np.inf]), P_MAX, 0.0, 16.0), [P_MAX / 2] * 2)


def test_number_of_subbands_is_the_step_function():
    chi = np.array([0.0, 99.9, 100.0, 150.0, 185.99, 186.0, 1e9, np.inf])
    assert n_subbands_policy(chi, (100.0, 186.0)).tolist() == [1, 1, 2, 2, 2, 3, 3, 3]
    # general L: L - 1 thresholds, L̄ in 1..L
    chi = np.array([0.5, 1.0, 2.5, 3.0, 7.0])
    assert n_subbands_policy(chi, (1.0, 2.0, 3.0, 4.0)).tolist() == [1, 2, 3, 4, 5]


def test_subbands_are_the_lowest_running_mean_ones():
    mean = np.array([[3.0, 1.0, 2.0], [1.0, 1.0, 0.5], [5.0, 4.0, 4.0]])
    pos = rank_positions(mean)
    assert pos.tolist() == [[2, 0, 1], [1, 2, 0], [2, 0, 1]]  # ties to the lower index
    got = subband_policy(pos, np.array([1, 2, 3]))
    assert got.tolist() == [[False, True, False], [True, False, True], [True, True, True]]
    # frame 0: the random initial sub-band, then the next ones cyclically
    pos0 = initial_positions(np.array([2, 0, 1]), 3)
    assert subband_policy(pos0, np.array([1, 2, 2])).tolist() == [
        [False, False, True],
        [True, True, False],
        [False, True, True],
    ]


def test_needs_prediction_follows_the_chi_mode():
    for mode, want in (("true", False), ("predicted", True), ("received", False)):
        sc = _scenario(**{"protocol.cadic.chi": mode, "frames": 2})
        for name in ("cadic", "cadic_m"):
            proto = PROTOCOLS.get(name)(sc)
            assert proto.needs_prediction is want
        sim = Simulation(sc, [0])
        assert sim.networks[0].track_prediction is want


# ------------------------------------------------------------------------- the executed allocation
class _Recorder:
    """Observer: per frame, the true cost each AP saw at the frame start and the RSSI of the UL slot."""

    def __init__(self, sim):
        self.net = sim.networks[0]
        self.chi = [self.net.true_cost.copy()]  # chi[f]: true cost at the start of frame f
        self.rssi = []  # rssi[f]: (R, N, L) interference plus noise at each AP in frame f's UL slot

    def __call__(self, sim):
        self.chi.append(self.net.true_cost.copy())
        self.rssi.append(self.net.medium.ul_ipn.sum(axis=3).copy())


def _traced(sc, episodes):
    sim = Simulation(sc, episodes, trace=True)
    rec = _Recorder(sim)
    sim.observers.append(rec)
    res = sim.run()[0]
    return sim, rec, res


def _ul_rows(res):
    t = res.rows.to_pydict()
    keep = [i for i, (k, e) in enumerate(zip(t["kind"], t["event"])) if k == "UL_DATA" and e == "tx"]
    return [{c: t[c][i] for c in ("frame", "lane", "subnet", "power_dbm", "subbands")} for i in keep]


@pytest.mark.parametrize("name", ["cadic", "cadic_m"])
def test_allocation_follows_the_policy_on_the_true_cost(name):
    """chi = true; thresholds chosen so that both regimes occur. Every UL transmission's power and
    sub-bands are g_p, g_L̄ and the rank of the AP's running-mean RSSI, recomputed independently."""
    k0, k1, thr = 0.5, 8.0, (6.0, 30.0)
    sc = _scenario(
        **{
            "protocols": [name],
            "frames": 60,
            "deployment.n_subnets": 5,
            "control.init_range": 0.3,
            "protocol.cadic.chi": "true",
            "protocol.cadic.k0": k0,
            "protocol.cadic.k1": k1,
            "protocol.cadic.thresholds": list(thr),
            "trace.lanes": [0, 1],
        }
    )
    sim, rec, res = _traced(sc, [0, 1])
    first = sim.networks[0].protocol_draws["initial_subband"]  # (R, N)
    cum = np.cumsum(np.stack(rec.rssi), axis=0)  # cum[f]: sum over frames 0..f
    min_w = 10 ** (-25 / 10) / 1000
    rows = _ul_rows(res)
    assert len(rows) > 100
    seen_bands, seen_power = set(), []
    for row in rows:
        f, r, n = row["frame"], row["lane"], row["subnet"]
        chi = rec.chi[f][r, n]
        p = P_MAX / (1 + math.exp(-k0 * (chi - k1)))
        assert name == "cadic" or p >= min_w  # CADIC-M sends nothing below -25 dBm
        assert row["power_dbm"] == pytest.approx(10 * math.log10(p) + 30, abs=1e-9)
        nb = 1 + sum(z <= chi for z in thr)
        if f == 0:
            want = {(first[r, n] + j) % 3 for j in range(nb)}
        else:
            want = set(np.argsort(cum[f - 1][r, n], kind="stable")[:nb].tolist())
        got = {i for i, c in enumerate(row["subbands"]) if c == "1"}
        assert got == want, (f, r, n)
        seen_bands.add(nb)
        seen_power.append(p)
    assert seen_bands == {1, 2, 3}
    assert min(seen_power) < 0.1 * P_MAX and max(seen_power) > 0.9 * P_MAX


def test_forced_low_and_high_cost_plants():
    """A plant at rest (x0 = 0, no sensor noise: χ = 0 for ever) gets g_p(0) on one sub-band; plants
    started far out (χ large) get about P_max on all L sub-bands."""
    base = {"protocol.cadic.chi": "true", "frames": 20, "trace.lanes": [0, 1]}
    _, _, low = _traced(_scenario(**base, **{"control.init_range": 0.0, "control.sensor_noise": 0.0}), [0, 1])
    p0 = P_MAX / (1 + math.exp(0.49 * 16.0))
    rows = _ul_rows(low)
    assert rows
    for row in rows:
        assert row["power_dbm"] == pytest.approx(10 * math.log10(p0) + 30, abs=1e-9)
        assert row["subbands"].count("1") == 1
    assert np.all(low.cost == 0.0)
    _, rec, high = _traced(_scenario(**base, **{"control.init_range": 3.0}), [0, 1])
    rows = _ul_rows(high)
    assert rows
    for row in rows:
        if rec.chi[row["frame"]][row["lane"], row["subnet"]] >= 186.0 + 50:
            assert row["power_dbm"] == pytest.approx(0.0, abs=1e-6)
            assert row["subbands"] == "111"
    assert sum(r["subbands"] == "111" for r in rows) > len(rows) // 2


def test_parameters_arrive_by_one_params_message():
    sc = _scenario(**{"protocol.cadic.k0": 0.3, "protocol.cadic.k1": 12.0, "frames": 3})
    sim = Simulation(sc, [0, 1])
    res = sim.run()[0]
    assert res.count[Kind.PARAMS].tolist() == [[1] * 4] * 2
    assert res.fail[Kind.PARAMS].sum() == 0
    for ap in sim.networks[0].aps:
        assert ap.ctx.state["params"] == {"k0": 0.3, "k1": 12.0, "thresholds": (100.0, 186.0)}


# -------------------------------------------------------------------------------- the χ̂ estimates
class _ChiProbe(FixedPower):
    """FP that records the three χ̂ estimates of its AP every frame (test only)."""

    name = "_test_chi_probe"
    needs_prediction = True

    def decide(self, ctx):
        super().decide(ctx)
        log = ctx.state.setdefault("chi", [])
        log.append([ctx.estimated_cost(m).copy() for m in ("true", "predicted", "received")])


def _probe(sensor_noise):
    with PROTOCOLS.temporarily("_test_chi_probe", _ChiProbe):  # registered only while the scenario is built
        sc = _scenario(
            **{
                "protocols": ["_test_chi_probe"],
                "frames": 80,
                "deployment.n_subnets": 1,
                "control.sample_periods_frames": [1, 1],
                "control.sensor_noise": sensor_noise,
            }
        )
        sim = Simulation(sc, [0, 1, 2])
    xs = [sim.networks[0].x.copy()]
    sim.observers.append(lambda s: xs.append(s.networks[0].x.copy()))
    res = sim.run()[0]
    assert res.fail[Kind.UL_DATA].sum() == 0 and res.fail[Kind.DL_CONTROL].sum() == 0  # a perfect channel
    chi = np.array(sim.networks[0].aps[0].ctx.state["chi"])  # (T, 3, R)
    return chi, np.array(xs)[:, :, 0]  # x: (T + 1, R, 4)


Q = np.array([1.0, 10.0, 10.0, 100.0])


def test_estimates_agree_with_the_true_cost_on_a_perfect_channel():
    """Without sensor noise: ``received`` is exactly the cost of the state one frame old (with the
    control held now); ``predicted`` is the true cost up to one step of the linearised model."""
    chi, x = _probe(0.0)
    assert np.all(np.isinf(chi[0, 1:]))  # nothing delivered before frame 0's UL
    true, pred, recv = chi[1:, 0], chi[1:, 1], chi[1:, 2]
    assert np.all(np.isfinite(pred)) and np.all(np.isfinite(recv))
    x_now, x_before = x[1:-1], x[:-2]  # frames 1..T-1 and the frames before them
    np.testing.assert_allclose(recv - true, (x_before**2 - x_now**2) @ Q, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(pred, true, rtol=2e-2)  # nonlinear plant vs linear model, large states
    np.testing.assert_allclose(pred[10:], true[10:], rtol=2e-3)
    assert np.abs(pred - true).mean() < 0.2 * np.abs(recv - true).mean()


def test_estimates_differ_from_the_true_cost_by_the_sensor_noise_only():
    a = 0.05
    chi, x = _probe(a)
    true, pred, recv = chi[1:, 0], chi[1:, 1], chi[1:, 2]
    x_now, x_before = x[1:-1], x[:-2]
    # χ̂ - χ = (x + e)ᵀQ(x + e) - xᵀQx with |e_i| <= a (the u term is the same: the force held is
    # the control sent); the prediction's one step of dynamics scales e by at most 1 + 0.1, and the
    # linearisation adds up to 2 % (checked above)
    e = 1.1 * a
    bound = (2 * np.abs(x_now) * e + e * e) @ Q + 0.02 * true
    err = np.abs(pred - true)
    assert np.all(err <= bound)
    assert err.max() > 1e-3  # the noise does show
    recv_err = np.abs(recv - true - (x_before**2 - x_now**2) @ Q)
    assert np.all(recv_err <= (2 * np.abs(x_before) * a + a * a) @ Q + 1e-9)
    assert recv_err.max() > 1e-3


# ------------------------------------------------------------------------------------- CADIC-M
def test_cadic_m_transmits_less_than_cadic_on_the_same_worlds():
    sc = _scenario(
        **{
            "protocols": ["cadic", "cadic_m"],
            "episodes": 4,
            "frames": 100,
            "deployment.n_subnets": 6,
            "trace.lanes": [0],
        }
    )
    res = {r.protocol: r for r in Simulation(sc, [0, 1, 2, 3], trace=True).run()}
    ul = {k: int(r.count[Kind.UL_DATA].sum()) for k, r in res.items()}
    assert ul["cadic_m"] < ul["cadic"]
    assert np.all(res["cadic_m"].tx_frames <= res["cadic_m"].count[Kind.UL_DATA])
    low = [r["power_dbm"] for r in _ul_rows(res["cadic"]) if r["power_dbm"] < -25.0]
    assert low  # CADIC does transmit below -25 dBm ...
    assert all(r["power_dbm"] >= -25.0 for r in _ul_rows(res["cadic_m"]))  # ... CADIC-M never


# ----------------------------------------------------------------------- execution complexity
@pytest.mark.parametrize("N", [10, 15])
@pytest.mark.parametrize("name", ["cadic", "cadic_m"])
def test_costs_match_the_complexity_section(N, name):
    """L RSSI sensing operations per subnetwork per frame (its allocation period), independent of N;
    no signalling beyond the N one-off PARAMS messages; no channel sensing."""
    T, L, R = 12, 3, 2
    sc = _scenario(**{"protocols": [name], "frames": T, "deployment.n_subnets": N, "episodes": R})
    res = Simulation(sc, list(range(R))).run()[0]
    assert np.all(res.count[Kind.RSSI_SENSE] == L * T)
    for kind in SENSING:
        if kind != Kind.RSSI_SENSE:
            assert res.count[kind].sum() == 0
    assert np.all(res.count[Kind.PARAMS] == 1)  # N per lane, once
    for kind in SIGNALLING:
        if kind != Kind.PARAMS:
            assert res.count[kind].sum() == 0, kind
