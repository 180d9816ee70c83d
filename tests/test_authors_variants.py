"""The authors'-code model variants (docs/MODEL.md §11), each against its formula.

Already covered elsewhere and not repeated here: the dB fading term's stationary mean (~6.4 dB) and
std (~1.5 dB) of the extra loss (tests/test_channel.py::test_db_ar1_stationary_extra_loss).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats as sps

from netsim.core.rng import lane_streams
from netsim.engine.message import Kind
from netsim.engine.simulation import Simulation
from netsim.physics import radio
from netsim.physics.channel import (
    FADING,
    SHADOWING,
    Channel,
    ChannelParams,
    ChannelSetting,
    los_probability,
    pathloss_los_db,
    pathloss_nlos_db,
)
from netsim.physics.deployment import MOBILITY, Deployment, DeploymentParams, drop
from netsim.scenario import config

STREAMS = ("shadowing", "los", "fading_ul", "fading_dl")


def channel(params: ChannelParams, n: int, lanes, seed: int = 1, **models) -> Channel:
    return Channel(params, n, {k: lane_streams(seed, lanes, k) for k in STREAMS}, **models)


# --------------------------------------------------------------------------- fading in dB


def test_db_ar1_state_moments_and_autocorrelation():
    """h <- rho h + s v, v = 0.5 (x^2 + j y^2): stationary E[Re h] = E[Im h] = 0.5 s / (1 - rho),
    Var[Re h] = Var[Im h] = s^2 Var(0.5 x^2) / (1 - rho^2) = 0.5, lag-1 autocorrelation rho."""
    p = ChannelSetting(ChannelParams(dtype="float64"))
    R = 16
    model = FADING.get("db_ar1")(p, (R, 5, 5, 3, 3), lane_streams(7, range(R), "fading_ul"))
    for _ in range(200):  # forget h0 (rho^200 ~ 1e-9)
        model.step()
    hs = []
    for _ in range(1500):
        model.step()
        hs.append(model.h)
    h = np.stack(hs)  # (T, R, 5, 5, 3, 3) complex
    s = math.sqrt(1 - p.rho**2)
    mean = 0.5 * s / (1 - p.rho)
    assert mean == pytest.approx(2.22, abs=0.01)
    assert h.real.mean() == pytest.approx(mean, rel=0.01)
    assert h.imag.mean() == pytest.approx(mean, rel=0.01)
    assert h.real.var() == pytest.approx(0.5, rel=0.05)
    assert h.imag.var() == pytest.approx(0.5, rel=0.05)
    c = h - h.mean()
    lag1 = np.mean(c[1:].real * c[:-1].real) / np.mean(c.real**2)
    assert lag1 == pytest.approx(p.rho, abs=0.01)
    assert abs(np.corrcoef(c.real.ravel(), c.imag.ravel())[0, 1]) < 0.02  # x and y independent


def test_db_fading_enters_the_link_loss_in_db_and_ul_dl_are_independent():
    """gain = 10^(-(PL + S + 2|h|) / 10): no Rayleigh power factor; UL and DL terms independent."""
    p = ChannelSetting(ChannelParams(clutter_density=0.2, dtype="float64"))
    R, N = 4, 6
    ch = channel(p, N, range(R), los="median", shadowing="shared", fading="db_ar1")
    rng = np.random.default_rng(3)
    ap = rng.uniform(2, 28, (R, N, 2))
    sensor = ap + rng.uniform(-1.5, 1.5, (R, N, 2))
    actuator = ap + rng.uniform(-1.5, 1.5, (R, N, 2))
    h_ul, h_dl = [], []
    for t in range(400):
        g_ul, g_dl = ch.step(ap, sensor, actuator)
        want_ul = ch.loss_ul_db[..., None, None] + 2 * np.abs(ch.fading_ul.h)
        want_dl = ch.loss_dl_db[..., None, None] + 2 * np.abs(ch.fading_dl.h)
        np.testing.assert_allclose(-10 * np.log10(g_ul), want_ul, rtol=1e-9)
        np.testing.assert_allclose(-10 * np.log10(g_dl), want_dl, rtol=1e-9)
        if t >= 150:  # past the transient from h0 (both UL and DL rise to the stationary mean)
            h_ul.append(np.abs(ch.fading_ul.h))
            h_dl.append(np.abs(ch.fading_dl.h))
    a, b = np.stack(h_ul).ravel(), np.stack(h_dl).ravel()
    assert abs(np.corrcoef(a, b)[0, 1]) < 0.03
    # the term only attenuates (2|h| > 0 dB) and has no deep fades: P(extra loss > 15 dB) is below
    # 1e-3, where a Rayleigh power gain |h|^2 < 10^-1.5 has probability 1 - exp(-10^-1.5) = 3.1%
    extra = 2 * a
    assert extra.min() > 0.0
    assert np.mean(extra > 15.0) < 1e-3


# --------------------------------------------------------------------------- median LOS


def test_median_los_switches_exactly_at_half_through_the_channel():
    """NLOS exactly when P_LOS(d) <= 0.5 (2-D distances), beyond k ln 2 = 31.06 m for r = 0.2;
    deterministic (no draw); the link's path loss switches from PL_LOS to PL_NLOS there."""
    p = ChannelSetting(ChannelParams(clutter_density=0.2))
    k = -10.0 / math.log(0.8)
    d_star = k * math.log(2.0)
    assert d_star == pytest.approx(31.06, abs=0.005)
    # a fine grid of 2-D distances across the switch, between AP 0 and the sensor of subnetwork 1
    d = d_star + np.linspace(-0.02, 0.02, 41)
    # and the floats next to d*, among them one where P_LOS evaluates to exactly 0.5 (NLOS there)
    near = [d_star]
    for direction in (0.0, 100.0):
        x = d_star
        for _ in range(60):
            x = np.nextafter(x, direction)
            near.append(x)
    half = [x for x in near if los_probability(x, 0.2, 10.0) == 0.5]
    assert half
    d = np.concatenate([d, near])
    R = d.size
    ap = np.zeros((R, 2, 2))
    ap[:, 1] = [1.0, 1.0]
    angle = 0.7
    sensor = np.stack([ap[:, 0] + [1.0, 0.0], np.stack([d * math.cos(angle), d * math.sin(angle)], -1)], 1)
    actuator = ap + [0.0, 1.0]
    out = []
    for seed in (1, 2):
        ch = channel(p, 2, range(R), seed=seed, los="median", shadowing="shared", fading="rayleigh_ar1")
        ch.step(ap, sensor, actuator)
        np.testing.assert_allclose(ch.d_ul[:, 0, 1], d, rtol=1e-12)
        los = ch.los_ul[:, 0, 1]
        np.testing.assert_array_equal(los, los_probability(ch.d_ul[:, 0, 1], 0.2, 10.0) > 0.5)
        assert los[d < d_star - 1e-9].all() and not los[d > d_star + 1e-9].any()
        assert not los[np.isin(d, half)].any()
        pl = ch.pathloss_db(ch.d_ul, ch.los_ul)[:, 0, 1]
        np.testing.assert_allclose(pl, np.where(los, pathloss_los_db(d, 10.0, 1.0), pathloss_nlos_db(d, 10.0, 1.0)))
        out.append(los)
    np.testing.assert_array_equal(out[0], out[1])  # no randomness in the LOS state


def test_path_loss_floor_at_pl_los_1m():
    """pl_floor_los_1m: PL >= PL_LOS(1 m) = 50.84 dB, visible once distances may go below 1 m."""
    d = np.array([[[0.3, 0.6, 1.0, 2.0]]])
    los = np.array([[[True, True, True, True]]])
    free = channel(ChannelParams(min_distance_m=0.1), 4, [0]).pathloss_db(d, los)
    floored = channel(ChannelParams(min_distance_m=0.1, pl_floor_los_1m=True), 4, [0]).pathloss_db(d, los)
    assert (free[0, 0, :2] < 50.84 - 1).all()
    np.testing.assert_allclose(floored[0, 0], [50.84, 50.84, 50.84, pathloss_los_db(2.0, 10.0, 1.0)])


# --------------------------------------------------------------------------- per-packet success


def test_one_draw_per_packet_gives_one_minus_max_block_error():
    """P(delivered) = 1 - max_k eps_k over the used blocks (not prod_k (1 - eps_k)), Monte Carlo."""
    rng = np.random.default_rng(11)
    cases, draws = 40, 20_000
    eps = rng.uniform(0.0, 0.4, (cases, 1, 3, 3))
    used = rng.random((cases, 1, 3, 1)) < 0.6
    used[:, :, 0] = True  # at least one sub-band
    used = np.broadcast_to(used, eps.shape)
    want = 1 - np.where(used, eps, 0).max(axis=(-2, -1))[:, 0]
    prod = np.where(used, 1 - eps, 1).prod(axis=(-2, -1))[:, 0]
    ok = np.zeros(cases)
    for _ in range(draws // 1000):
        u = rng.random((1000, cases, 1, 3, 3))
        ok += radio.SUCCESS.get("per_packet")(np.broadcast_to(eps, u.shape), np.broadcast_to(used, u.shape), u)[
            ..., 0
        ].sum(axis=0)
    freq = ok / draws
    sigma = np.sqrt(want * (1 - want) / draws)
    assert np.all(np.abs(freq - want) < 5 * sigma)
    multi = used.sum(axis=(-2, -1))[:, 0] > 3  # more than one sub-band: the two models differ
    assert multi.sum() > 5 and np.all(np.abs(freq - prod)[multi] > 5 * sigma[multi])
    np.testing.assert_allclose(radio.success_probability(eps, used, "per_packet")[:, 0], want)


# --------------------------------------------------------------------------- shared shadowing


def test_shared_shadowing_sigma_is_the_same_for_los_and_nlos_links():
    """One sigma (3.38 dB) for every link through the two-endpoint formula; the paper's model uses 4 and
    5.7 dB by LOS state. UL and DL links read the same field."""
    p = ChannelSetting(ChannelParams(dtype="float64"))
    R, N = 3, 8
    rng = np.random.default_rng(5)
    ap = rng.uniform(2, 28, (R, N, 2))
    sensor = ap + rng.uniform(-1.5, 1.5, (R, N, 2))
    ch = channel(p, N, range(R), los="stochastic", shadowing="shared")
    ch.step(ap, sensor, sensor)  # actuator i where sensor i is: DL link j -> i has the UL link i -> j's ends
    assert ch.los_ul.any() and (~ch.los_ul).any()  # both states present
    s_ul = ch.loss_ul_db - ch.pathloss_db(ch.d_ul, ch.los_ul)
    s_dl = ch.loss_dl_db - ch.pathloss_db(ch.d_dl, ch.los_dl)
    f = ch.shadowing_model.field_at(np.concatenate([ap, sensor], axis=1))
    fa, fs = f[:, :N], f[:, N:]
    e = np.exp(-ch.d_ul / 10.0)
    want = 3.38 * (fa[:, :, None] + fs[:, None, :]) * (1 - e) / (math.sqrt(2) * np.sqrt(1 + e))
    np.testing.assert_allclose(s_ul, want, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(s_dl, s_ul.swapaxes(1, 2), rtol=1e-9, atol=1e-12)
    # the shadowing model itself ignores the LOS state; the paper's scales it by 5.7 / 4
    model = ch.shadowing_model
    d = ch.d_ul
    true, false = np.ones_like(d, bool), np.zeros_like(d, bool)
    np.testing.assert_array_equal(model.link_db(fa, fs, d, true), model.link_db(fa, fs, d, false))
    paper = SHADOWING.get("correlated").__new__(SHADOWING.get("correlated"))
    paper.params, paper.n, paper.field = p, model.n, model.field
    np.testing.assert_allclose(paper.link_db(fa, fs, d, false), 5.7 / 4 * paper.link_db(fa, fs, d, true))
    np.testing.assert_allclose(model.link_db(fa, fs, d, true), 3.38 / 4 * paper.link_db(fa, fs, d, true))


# --------------------------------------------------------------------------- centre-drift mobility


def _drift(ap0, speed=3.0, seed=0):
    R = ap0.shape[0]
    params = DeploymentParams(n_subnets=ap0.shape[1], speed_mps=speed)
    dep = Deployment(ap0=np.asarray(ap0, float), sensor_offset=np.zeros_like(ap0), actuator_offset=np.zeros_like(ap0))
    return params, MOBILITY.get("centre_drift")(params, dep, lane_streams(seed, range(R), "mobility"))


def test_centre_drift_clamps_to_2_26_and_redraws_the_heading():
    ap0 = np.array([[[27.9, 15.0], [15.0 - 0.0015, 15.0], [20.0, 26.0 - 1e-4], [2.0005, 8.0]]])
    params, mob = _drift(ap0)
    v0 = mob.velocity.copy()
    ap = mob.step()
    # AP 0 starts outside [2, 26] in x (allowed by the [2, 28] drop) and heads west: clamped to 26
    assert ap[0, 0, 0] == 26.0 and ap[0, 0, 1] == pytest.approx(15.0)
    assert not np.allclose(mob.velocity[0, 0], v0[0, 0])  # a new heading ...
    assert np.linalg.norm(mob.velocity[0, 0]) == pytest.approx(params.step_m)  # ... at the same speed
    # AP 1 passes through the centre and keeps its heading (no stop at the target)
    np.testing.assert_allclose(ap[0, 1], [15.0015, 15.0], atol=1e-12)
    np.testing.assert_allclose(mob.step()[0, 1], [15.0045, 15.0], atol=1e-12)
    # APs 2, 3 inside [2, 26] move towards the centre untouched
    np.testing.assert_allclose(ap[0, 2:], ap0[0, 2:] + v0[0, 2:])
    np.testing.assert_array_equal(mob.velocity[0, 2:], v0[0, 2:])


def test_centre_drift_new_headings_are_uniform():
    """The heading drawn at a clamp is uniform in [0, 2 pi) (KS test over many clamp events)."""
    rng = np.random.default_rng(2)
    ap0 = rng.uniform(2, 26, (8, 10, 2))
    params, mob = _drift(ap0, speed=2000.0)  # 2 m per frame: clamps all the time
    angles = []
    for _ in range(400):
        v = mob.velocity.copy()
        ap = mob.step()
        assert ap.min() >= 2.0 and ap.max() <= 26.0
        new = np.any(mob.velocity != v, axis=-1)
        # a clamped AP sits on the boundary of [2, 26] in at least one coordinate
        assert np.all(np.any((ap[new] == 2.0) | (ap[new] == 26.0), axis=-1))
        a = np.arctan2(mob.velocity[new][:, 1], mob.velocity[new][:, 0]) % (2 * np.pi)
        angles.append(a)
    angles = np.concatenate(angles)
    assert angles.size > 1000
    assert sps.kstest(angles / (2 * np.pi), "uniform").pvalue > 1e-3


def test_authors_drop_is_uniform_in_2_28():
    params = DeploymentParams()
    dep = drop(params, lane_streams(4, range(200), "deployment"))
    x = dep.ap0.ravel()
    assert x.min() >= 2.0 and x.max() <= 28.0
    assert sps.kstest((x - 2.0) / 26.0, "uniform").pvalue > 1e-3


# --------------------------------------------------------------------------- retransmission


def tiny(**kw) -> config.Scenario:
    """One Plant-2 subnetwork (sensor period 3 frames), no interference."""
    data = {
        "episodes": 6,
        "frames": 30,
        "protocols": ["fp"],
        "deployment": {"n_subnets": 1},
        "control": {"plant1_probability": 0.0},
    }
    for k, v in kw.items():
        node = data
        parts = k.split(".")
        for part in parts[:-1]:
            node = node.setdefault(part, {})
        node[parts[-1]] = v
    return config.build(data)


def _run(sc, protocols=None, episodes=range(6), **kw):
    sim = Simulation(sc, list(episodes), protocols, **kw)
    return sim, {r.protocol: r for r in sim.run()}


@pytest.mark.parametrize("retransmission", [False, True])
def test_ul_attempts_when_the_uplink_always_fails_or_always_succeeds(retransmission):
    T = 30
    # always fails: a 100 kB UL packet cannot fit in 9 blocks of 1152 channel uses (eps = 1)
    sc = tiny(**{"radio.retransmission": retransmission, "radio.ul_bytes": 100_000})
    sim, res = _run(sc, ["fp"])
    offset = sim.world.plants.offset[:, 0]
    assert (sim.world.plants.period == 3).all()
    ul = res["fp"].count[Kind.UL_DATA][:, 0]
    assert (res["fp"].fail[Kind.UL_DATA][:, 0] == ul).all()
    samples = -(-(T - offset) // 3)
    if retransmission:
        np.testing.assert_array_equal(ul, T - offset)  # resent in each following frame: 3 per 3 frames
    else:
        np.testing.assert_array_equal(ul, samples)  # 1 per 3 frames
    # always succeeds (Ideal): one attempt per sample whatever the retransmission setting
    sim, res = _run(tiny(**{"radio.retransmission": retransmission}), ["ideal"])
    np.testing.assert_array_equal(res["ideal"].count[Kind.UL_DATA][:, 0], -(-(T - sim.world.plants.offset[:, 0]) // 3))


def test_retransmissions_follow_exactly_the_failed_attempts():
    """With real interference: an attempt at frame t+1 that is not a new sample exists iff the attempt at
    t failed (the sample is resent until delivered or replaced), checked on the trace rows."""
    sc = config.build(
        {
            "episodes": 4,
            "frames": 60,
            "protocols": ["fp"],
            "deployment": {"n_subnets": 8},
            "control": {"plant1_probability": 0.0},
            "radio": {"retransmission": True},
            "trace": {"lanes": [0, 1, 2, 3], "kinds": ["UL_DATA"]},
        }
    )
    sim, res = _run(sc, ["fp"], range(4), trace=True)
    rows = res["fp"].rows.to_pylist()
    plants = sim.world.plants
    n_retx = n_fail = 0
    for lane in range(4):
        for n in range(8):
            tx = {r["frame"] for r in rows if r["lane"] == lane and r["subnet"] == n and r["event"] == "tx"}
            ok = {
                r["frame"]: r["ok"]
                for r in rows
                if r["lane"] == lane and r["subnet"] == n and r["event"] in ("rx", "drop")
            }
            off, per = plants.offset[lane, n], plants.period[lane, n]
            for t in range(60):
                sample = t >= off and (t - off) % per == 0
                if sample:
                    assert t in tx
                elif t in tx:  # a retransmission: the previous attempt failed
                    n_retx += 1
                    assert t - 1 in ok and not ok[t - 1]
                if t in ok and not ok[t] and t + 1 < 60:
                    n_fail += 1
                    assert t + 1 in tx  # resent, or replaced by a new sample in that frame
    assert n_retx > 0 and n_fail >= n_retx
    assert res["fp"].count[Kind.UL_DATA].sum() == len([r for r in rows if r["event"] == "tx"])


# --------------------------------------------------------------------------- DL interference


@pytest.mark.parametrize("mode", ["ul_active", "delivered_ul"])
def test_dl_transmissions_follow_the_ul_active_or_the_delivered(mode):
    sc = config.build(
        {
            "episodes": 4,
            "frames": 80,
            "protocols": ["fp", "random"],
            "deployment": {"n_subnets": 8},
            "radio": {"dl_interference": mode},
        }
    )
    _, res = _run(sc, None, range(4))
    for r in res.values():
        ul, ul_fail, dl = r.count[Kind.UL_DATA], r.fail[Kind.UL_DATA], r.count[Kind.DL_CONTROL]
        assert ul_fail.sum() > 0  # the two modes differ on this scenario
        if mode == "ul_active":
            np.testing.assert_array_equal(dl, ul)
        else:
            np.testing.assert_array_equal(dl, ul - ul_fail)


def test_dl_after_a_failed_ul_carries_nothing_useful():
    """ul_active: a subnetwork whose UL failed still transmits (and interferes) in the DL slot, but the
    actuator does not apply what it carries: with every UL lost no control is ever applied."""
    sc = config.build(
        {
            "episodes": 3,
            "frames": 30,
            "protocols": ["fp"],
            "deployment": {"n_subnets": 3},
            "radio": {"dl_interference": "ul_active", "ul_bytes": 100_000},
        }
    )
    sim, res = _run(sc, None, range(3))
    r = res["fp"]
    assert (r.fail[Kind.UL_DATA] == r.count[Kind.UL_DATA]).all()
    np.testing.assert_array_equal(r.count[Kind.DL_CONTROL], r.count[Kind.UL_DATA])
    assert (r.count[Kind.DL_CONTROL] - r.fail[Kind.DL_CONTROL]).sum() > 0  # DLs are delivered ...
    assert (sim.networks[0].force == 0).all()  # ... and ignored


# --------------------------------------------------------------------------- CADIC's chi


def test_chi_true_is_the_plants_instantaneous_cost_from_frame_0():
    sc = config.build(
        {
            "episodes": 2,
            "frames": 5,
            "protocols": ["cadic"],
            "deployment": {"n_subnets": 3},
            "protocol": {"cadic": {"chi": "true"}},
        }
    )
    seen = []

    def observe(sim):
        net = sim.networks[0]
        for ap in net.aps:
            est = ap.ctx.estimated_cost("true")
            np.testing.assert_array_equal(est, net.true_cost[:, ap.n])
            seen.append(est.copy())
        # the paper-text estimate is +inf until the AP has received a state
        assert all(np.isinf(ap.estimated_cost("predicted")[~ap.known]).all() for ap in net.aps)

    Simulation(sc, [0, 1], observers=[observe]).run()
    assert len(seen) == 15 and np.isfinite(np.concatenate(seen)).all()
