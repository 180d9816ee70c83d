"""Channel closed forms: path loss, LOS, shadowing field, fading statistics, determinism."""

from __future__ import annotations

import math

import numpy as np
import pytest

from netsim.core.rng import lane_streams
from netsim.physics.channel import (
    FADING,
    LOS,
    SHADOWING,
    Channel,
    ChannelParams,
    ChannelSetting,
    DbAR1,
    RayleighAR1,
    ar1_coefficient,
    circulant_embedding,
    grid_points,
    los_probability,
    pathloss_los_db,
    pathloss_nlos_db,
)
from netsim.physics.deployment import DeploymentParams, drop

STREAMS = ("shadowing", "los", "fading_ul", "fading_dl")


def channel_rngs(seed, episodes):
    return {k: lane_streams(seed, episodes, k) for k in STREAMS}


# --------------------------------------------------------------------------- closed forms


def test_pathloss_los_values():
    # 31.84 + 21.5 log10 d + 19 log10 10
    assert pathloss_los_db(1.0, 10.0, 1.0) == pytest.approx(50.84, abs=1e-9)
    assert pathloss_los_db(10.0, 10.0, 1.0) == pytest.approx(72.34, abs=1e-9)
    assert pathloss_los_db(30.0, 10.0, 1.0) == pytest.approx(50.84 + 21.5 * 1.4771212547, abs=1e-6)
    assert pathloss_los_db(30.0, 10.0, 1.0) == pytest.approx(82.5981, abs=1e-3)


def test_pathloss_nlos_values():
    # max(LOS, 33 + 25.5 log10 d + 20 log10 10); the NLOS formula dominates for d >= 1 m
    assert pathloss_nlos_db(1.0, 10.0, 1.0) == pytest.approx(53.0, abs=1e-9)
    assert pathloss_nlos_db(10.0, 10.0, 1.0) == pytest.approx(78.5, abs=1e-9)
    assert pathloss_nlos_db(30.0, 10.0, 1.0) == pytest.approx(90.6665, abs=1e-3)
    # the max() matters where the NLOS formula is below LOS (very low carrier, short distance):
    # at 50 MHz, 1 m: LOS 31.84 + 19 log10 0.05 = 7.120 > NLOS 33 + 20 log10 0.05 = 6.979
    assert pathloss_nlos_db(1.0, 0.05, 1.0) == pytest.approx(7.1204, abs=1e-3)


def test_pathloss_clamped_below_min_distance():
    d = np.array([0.0, 0.3, 0.999, 1.0])
    np.testing.assert_allclose(pathloss_los_db(d, 10.0, 1.0), 50.84)
    np.testing.assert_allclose(pathloss_nlos_db(d, 10.0, 1.0), 53.0)
    assert pathloss_los_db(0.5, 10.0, min_distance_m=0.5) == pytest.approx(50.84 + 21.5 * math.log10(0.5))


def test_los_probability_values():
    # k = -10 / ln(0.65): P(10) = 0.65 exactly, P(30) = 0.65^3, P(1) = 0.65^(1/10)
    assert los_probability(1.0, 0.35, 10.0) == pytest.approx(0.65**0.1, rel=1e-12)
    assert los_probability(1.0, 0.35, 10.0) == pytest.approx(0.957836, abs=1e-6)
    assert los_probability(10.0, 0.35, 10.0) == pytest.approx(0.65, rel=1e-12)
    assert los_probability(30.0, 0.35, 10.0) == pytest.approx(0.274625, rel=1e-9)


def test_doppler_and_ar1_coefficient():
    p = ChannelSetting(ChannelParams())
    assert p.doppler_hz == pytest.approx(100.07, abs=0.01)
    assert p.rho == pytest.approx(0.9036, abs=1e-4)
    assert ar1_coefficient(0.0, 1e-3) == 1.0
    assert ar1_coefficient(100.0, 1e-3) == pytest.approx(0.903713, abs=1e-6)  # J0(0.2 pi)


# --------------------------------------------------------------------------- LOS


def test_median_los_switches_at_half():
    p = ChannelSetting(ChannelParams(clutter_density=0.2))
    d_star = 10.0 / -math.log(0.8) * math.log(2.0)
    assert d_star == pytest.approx(31.06, abs=0.005)
    model = LOS.get("median")(p, (1, 1, 2), [np.random.default_rng(0)])
    d = np.array([[[d_star * (1 - 1e-9), d_star * (1 + 1e-9)]]])
    los_ul, los_dl = model(d, d[:, :, ::-1])
    assert los_ul.tolist() == [[[True, False]]]
    assert los_dl.tolist() == [[[False, True]]]
    # at a distance where P_LOS evaluates to exactly 0.5 the link is NLOS
    near = [d_star]
    for direction in (0.0, 100.0):
        x = d_star
        for _ in range(50):
            x = np.nextafter(x, direction)
            near.append(x)
    half = [x for x in near if los_probability(x, 0.2, 10.0) == 0.5]
    assert half
    assert not model(np.array([[[half[0], 1.0]]]), np.ones((1, 1, 2)))[0][0, 0, 0]
    # with the paper's r = 0.35 the switch is at k ln 2 = 16.09 m
    model = LOS.get("median")(ChannelParams(), (1, 1, 2), [np.random.default_rng(0)])
    assert model(np.array([[[16.0, 16.2]]]), np.zeros((1, 1, 2)))[0].tolist() == [[[True, False]]]


def test_stochastic_los_fraction_matches_probability():
    p = ChannelSetting(ChannelParams())
    R, N = 40, 25
    model = LOS.get("stochastic")(p, (R, N, N), lane_streams(1, range(R), "los"))
    for d in (1.0, 10.0, 30.0):
        dd = np.full((R, N, N), d)
        los_ul, los_dl = model(dd, dd)
        expected = los_probability(d, 0.35, 10.0)
        assert los_ul.mean() == pytest.approx(expected, abs=0.015)
        assert los_dl.mean() == pytest.approx(expected, abs=0.015)
    # one u per link per episode: a link LOS at 30 m is LOS at 10 m; UL and DL independent
    ul30, dl30 = model(np.full((R, N, N), 30.0), np.full((R, N, N), 30.0))
    ul10, _ = model(np.full((R, N, N), 10.0), np.full((R, N, N), 10.0))
    assert np.all(ul10[ul30])
    assert abs(np.corrcoef(model.u[:, 0].ravel(), model.u[:, 1].ravel())[0, 1]) < 0.03


# --------------------------------------------------------------------------- shadowing


def test_circulant_embedding_is_exact():
    n, step, dc = 31, 1.0, 10.0
    m, amplitude = circulant_embedding(n, step, dc)
    assert m >= 2 * (n - 1) and np.all(amplitude >= 0)
    # covariance of the field (Re - Im of FFT2(amplitude xi)) between torus points 0 and (a, b) is
    # Re IFFT2(m^2 amplitude^2)[a, b]; it must equal exp(-step |(a, b)| / dc) at every grid lag
    cov = np.fft.ifft2((m * amplitude) ** 2).real[:n, :n]
    a, b = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")
    np.testing.assert_allclose(cov, np.exp(-step * np.hypot(a, b) / dc), atol=1e-12)
    assert circulant_embedding(n, step, dc)[1] is amplitude  # cached
    m2, amp2 = circulant_embedding(6, 2.0, 10.0)
    cov2 = np.fft.ifft2((m2 * amp2) ** 2).real[:6, :6]
    a, b = np.meshgrid(np.arange(6), np.arange(6), indexing="ij")
    np.testing.assert_allclose(cov2, np.exp(-2.0 * np.hypot(a, b) / 10.0), atol=1e-12)


@pytest.fixture(scope="module")
def many_fields():
    R = 3000  # fields are strongly correlated within the 30 m factory: many needed for 10%
    p = ChannelSetting(ChannelParams())
    model = SHADOWING.get("correlated")(p, R, lane_streams(11, range(R), "shadowing"))
    n = grid_points(p.factory_size_m, p.grid_step_m)
    return p, model, model.field.reshape(R, n, n)


def test_field_variance_and_correlation(many_fields):
    _, _, f = many_fields
    assert f.shape[1:] == (31, 31)
    assert f.var() == pytest.approx(1.0, rel=0.1)
    for ix, iy in ((0, 0), (15, 15), (30, 7), (30, 30)):  # stationary: unit variance everywhere
        assert f[:, ix, iy].var() == pytest.approx(1.0, rel=0.1)
    assert abs(f.mean()) < 0.1
    for lag, expected in ((10, math.exp(-1.0)), (5, math.exp(-0.5))):
        cx = np.mean(f[:, :-lag, :] * f[:, lag:, :])
        cy = np.mean(f[:, :, :-lag] * f[:, :, lag:])
        assert cx == pytest.approx(expected, rel=0.1)
        assert cy == pytest.approx(expected, rel=0.1)


def test_field_interpolation(many_fields):
    _, model, f = many_fields
    xy = np.array([[3.0, 7.0], [3.5, 7.0], [3.5, 7.5], [30.0, 30.0], [31.0, -1.0]])
    vals = model.field_at(np.broadcast_to(xy, (f.shape[0], *xy.shape)))
    np.testing.assert_allclose(vals[:, 0], f[:, 3, 7])
    np.testing.assert_allclose(vals[:, 1], 0.5 * (f[:, 3, 7] + f[:, 4, 7]))
    np.testing.assert_allclose(vals[:, 2], 0.25 * (f[:, 3, 7] + f[:, 4, 7] + f[:, 3, 8] + f[:, 4, 8]))
    np.testing.assert_allclose(vals[:, 3], f[:, 30, 30])
    np.testing.assert_allclose(vals[:, 4], f[:, 30, 0])  # clipped to the grid


@pytest.mark.parametrize("name", ["correlated", "shared"])
@pytest.mark.parametrize("d", [3.0, 10.0, 20.0])
def test_link_shadowing_std(many_fields, name, d):
    p, model, f = many_fields
    # same field, other sigma rule: sigma = 4 (LOS) / 5.7 (NLOS), or 3.38 for every link
    model_cls = SHADOWING.get(name)
    view = model_cls.__new__(model_cls)
    view.params, view.n, view.field = p, model.n, model.field
    R = f.shape[0]
    step = int(d)
    a = np.array([[2.0 + i, 2.0 + j] for i in range(0, 8, 2) for j in range(0, 27, 4)])
    b = a + [step, 0.0]
    fa = view.field_at(np.broadcast_to(a, (R, *a.shape)))
    fb = view.field_at(np.broadcast_to(b, (R, *b.shape)))
    m = a.shape[0]
    dist = np.full((R, m, m), d)
    for los, sigma in ((True, p.sigma_los_db), (False, p.sigma_nlos_db)):
        if name == "shared":
            sigma = p.sigma_shared_db
        s = view.link_db(fa, fb, dist, np.full((R, m, m), los))
        pairs = s[:, np.arange(m), np.arange(m)]  # the link (a_i, b_i), distance d
        assert pairs.std() == pytest.approx(sigma * (1 - math.exp(-d / 10.0)), rel=0.1)


# --------------------------------------------------------------------------- fading


def run_fading(name, shape, frames, seed=5, dtype="float32"):
    p = ChannelSetting(ChannelParams(dtype=dtype))
    model = FADING.get(name)(p, shape, lane_streams(seed, range(shape[0]), "fading_ul"))
    return p, model


@pytest.mark.parametrize("dtype", ["float32", "float64"])
def test_rayleigh_power_and_autocorrelation(dtype):
    p, model = run_fading("rayleigh_ar1", (8, 4, 4, 3, 3), 0, dtype=dtype)
    first = model.step()
    np.testing.assert_allclose(first, np.abs(model.h) ** 2, rtol=1e-5)
    power, power2, lag1 = [], [], []
    prev = model.h
    for _ in range(800):
        factor = model.step()
        h = model.h
        power.append(factor.mean())
        power2.append(np.mean(factor.astype(np.float64) ** 2))
        lag1.append(np.mean(h * prev.conj()))
        prev = h
    assert np.mean(power) == pytest.approx(1.0, rel=0.02)
    assert np.mean(power2) == pytest.approx(2.0, rel=0.05)  # |h|^2 ~ Exp(1)
    rho_hat = np.mean(lag1) / np.mean(power)
    assert rho_hat.real == pytest.approx(p.rho, rel=0.02)
    assert abs(rho_hat.imag) < 0.01


def test_rayleigh_initial_draw_is_unit_power():
    _, model = run_fading("rayleigh_ar1", (64, 5, 5, 3, 3), 0)
    f = model.step()
    assert f.mean() == pytest.approx(1.0, rel=0.02)
    assert np.mean(f.astype(np.float64) ** 2) == pytest.approx(2.0, rel=0.05)


def test_db_ar1_stationary_extra_loss():
    p, model = run_fading("db_ar1", (8, 5, 5, 3, 3), 0)
    first = model.step()
    np.testing.assert_allclose(first, 10 ** (-0.2 * np.abs(model.h)), rtol=1e-5)
    for _ in range(100):
        model.step()
    loss = np.array([-10 * np.log10(model.step().astype(np.float64)) for _ in range(1500)])
    assert loss.mean() == pytest.approx(6.4, abs=0.1)
    assert loss.std() == pytest.approx(1.5, abs=0.06)
    # against the literal x, y ~ N(0, 1) recursion of docs/MODEL.md §11
    rng = np.random.default_rng(0)
    s = math.sqrt(1 - p.rho**2)
    x, y = rng.standard_normal((2, 20000))
    h = np.sqrt(0.5 * (x**2 + 1j * y**2))
    ref = []
    for t in range(300):
        x, y = rng.standard_normal((2, 20000))
        h = p.rho * h + s * 0.5 * (x**2 + 1j * y**2)
        if t >= 100:
            ref.append(2 * np.abs(h))
    assert loss.mean() == pytest.approx(np.mean(ref), abs=0.04)
    assert loss.std() == pytest.approx(np.std(ref), abs=0.04)


def test_db_ar1_initial_state_is_principal_sqrt():
    _, model = run_fading("db_ar1", (16, 5, 5, 3, 3), 0, dtype="float64")
    h0 = model.h
    assert np.all(h0.real >= 0) and np.all(h0.imag >= 0)  # first quadrant: sqrt of Re, Im >= 0
    v = h0**2
    assert np.mean(v.real) == pytest.approx(0.5, rel=0.1)  # E[0.5 x^2] = 0.5
    assert np.mean(v.imag) == pytest.approx(0.5, rel=0.1)


def test_fading_out_argument_and_validation():
    _, model = run_fading("rayleigh_ar1", (2, 3, 3, 3, 3), 0)
    out = np.empty((2, 3, 3, 3, 3), np.float32)
    assert model.step(out=out) is out
    with pytest.raises(ValueError):
        model.step(out=np.empty((2, 3, 3, 3, 3)))  # float64 for a float32 model


# --------------------------------------------------------------------------- Channel


def make_world(seed, episodes, n=6, **channel_kw):
    overrides = channel_kw.pop("params", {})
    dep = drop(DeploymentParams(n_subnets=n), lane_streams(seed, episodes, "deployment"))
    ch = Channel(ChannelParams(**overrides), n, channel_rngs(seed, episodes), **channel_kw)
    return dep, ch


PROFILES = [
    dict(),
    dict(los="median", shadowing="shared", fading="db_ar1", params=dict(clutter_density=0.2, pl_floor_los_1m=True)),
]


@pytest.mark.parametrize("kw", PROFILES)
def test_channel_step_shapes_and_consistency(kw):
    dep, ch = make_world(3, [0, 1, 2], **dict(kw))
    ap = dep.ap0
    for _ in range(3):
        gain_ul, gain_dl = ch.step(ap, dep.sensor(ap), dep.actuator(ap))
    for g in (gain_ul, gain_dl):
        assert g.shape == (3, 6, 6, 3, 3) and g.dtype == np.float32
        assert np.all(np.isfinite(g)) and np.all(g > 0)
    for loss in (ch.loss_ul_db, ch.loss_dl_db):
        assert loss.shape == (3, 6, 6) and np.all(np.isfinite(loss))
    # geometry: UL rx AP i / tx sensor j; DL rx actuator i / tx AP j
    sensor, actuator = dep.sensor(ap), dep.actuator(ap)
    np.testing.assert_allclose(ch.d_ul[:, 1, 2], np.linalg.norm(ap[:, 1] - sensor[:, 2], axis=-1))
    np.testing.assert_allclose(ch.d_dl[:, 1, 2], np.linalg.norm(actuator[:, 1] - ap[:, 2], axis=-1))
    # gain = 10^(-(PL + S)/10) x fading factor
    if ch.fading_ul.__class__ is RayleighAR1:
        factor = np.abs(ch.fading_ul.h) ** 2
    else:
        assert ch.fading_ul.__class__ is DbAR1
        factor = 10 ** (-0.2 * np.abs(ch.fading_ul.h))
    expected = 10 ** (-ch.loss_ul_db / 10)[..., None, None] * factor
    np.testing.assert_allclose(gain_ul, expected, rtol=1e-4)
    # the own link (1-2 m) is far stronger than interference on average
    diag = np.arange(6)
    assert np.median(ch.loss_ul_db[:, diag, diag]) < np.median(ch.loss_ul_db) - 10
    # UL and DL fading independent
    assert not np.allclose(ch.fading_ul.h, ch.fading_dl.h)


def test_channel_pathloss_by_los_state():
    dep, ch = make_world(4, [0, 1], n=8)
    ap = dep.ap0
    ch.step(ap, dep.sensor(ap), dep.actuator(ap))
    pl = ch.pathloss_db(ch.d_ul, ch.los_ul)
    p = ch.params
    los_pl, nlos_pl = pathloss_los_db(ch.d_ul, p.fc_ghz, 1.0), pathloss_nlos_db(ch.d_ul, p.fc_ghz, 1.0)
    np.testing.assert_allclose(pl, np.where(ch.los_ul, los_pl, nlos_pl))
    floor = Channel(ChannelParams(min_distance_m=0.1, pl_floor_los_1m=True), 8, channel_rngs(4, [0, 1]))
    assert floor.pathloss_db(np.array([[[0.2]]]), np.array([[[True]]])) == pytest.approx(50.84)


@pytest.mark.parametrize("kw", PROFILES)
def test_channel_determinism_across_batch_sizes(kw):
    seed, R, lane = 9, 8, 5
    dep8, ch8 = make_world(seed, list(range(R)), **dict(kw))
    dep1, ch1 = make_world(seed, [lane], **dict(kw))
    np.testing.assert_array_equal(dep1.ap0[0], dep8.ap0[lane])
    for t in range(3):
        ap8 = dep8.ap0 + 0.01 * t
        ap1 = dep1.ap0 + 0.01 * t
        g8 = ch8.step(ap8, dep8.sensor(ap8), dep8.actuator(ap8))
        g1 = ch1.step(ap1, dep1.sensor(ap1), dep1.actuator(ap1))
        for a, b in zip(g1, g8):
            np.testing.assert_array_equal(a[0], b[lane])
    np.testing.assert_array_equal(ch1.loss_dl_db[0], ch8.loss_dl_db[lane])


def test_unknown_model_name():
    with pytest.raises(KeyError):
        make_world(0, [0], fading="nakagami")
