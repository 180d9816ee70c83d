"""Closed-form tests of netsim.physics.control (linearisation, LQR, Lyapunov cost, stability, guards)."""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.linalg as sl

from netsim.physics.control import (
    ControlParams,
    control_force,
    draw_plants,
    draw_sensor_noise,
    dynamics,
    failed,
    gain_table,
    instantaneous_cost,
    linearise,
    lqr_gain,
    predict,
    sensor_reading,
    step,
)

P = ControlParams()
K_EXPECTED = {
    0.05: np.array([-3.1623, -12.5765, -96.0126, -32.5741]),
    0.1: np.array([-3.1623, -12.6073, -97.2166, -33.5452]),
}


# ------------------------------------------------------------------------------------------ model
@pytest.mark.parametrize("l", [0.05, 0.1])
def test_lqr_gains_match_design(l):
    k = lqr_gain(l, P)
    assert k.shape == (4,)
    np.testing.assert_allclose(k, K_EXPECTED[l], atol=1e-3)
    assert lqr_gain(l, P) is k  # cached
    assert not k.flags.writeable


@pytest.mark.parametrize("l, r", [(0.05, 0.1), (0.1, 0.1), (0.02, 1.0), (0.3, 0.01)])
def test_lqr_gain_is_python_controls_to_the_bit(l, r):
    """The scipy solve is python-control's ``lqr`` (without slycot): the same bits, so numbers do not move."""
    ct = pytest.importorskip("control")
    params = P.model_copy(update={"r": r})
    A, B = linearise(l, params)
    K, _, _ = ct.lqr(A, B, params.Q, np.array([[params.r]]))
    assert lqr_gain(l, params).tobytes() == np.asarray(K, dtype=float).reshape(4).tobytes()


def test_gain_table_order():
    np.testing.assert_allclose(gain_table(P), np.stack([K_EXPECTED[0.05], K_EXPECTED[0.1]]), atol=1e-3)


def test_linearisation_matches_paper_table():
    A1, B1 = linearise(0.05, P)
    A2, B2 = linearise(0.1, P)
    for A in (A1, A2):
        assert A[0, 1] == 1 and A[2, 3] == 1
        assert A[1, 2] == pytest.approx(-1.4, abs=1e-9)
    assert A1[3, 2] == pytest.approx(168.0, abs=1e-9)
    assert A2[3, 2] == pytest.approx(84.0, abs=1e-9)
    assert B1[1, 0] == pytest.approx(1.90, abs=0.005) and B2[1, 0] == pytest.approx(1.90, abs=0.005)
    assert B1[3, 0] == pytest.approx(-28.57, abs=0.005)
    assert B2[3, 0] == pytest.approx(-14.29, abs=0.005)
    for A in (A1, A2):
        mask = np.ones((4, 4), bool)
        mask[0, 1] = mask[2, 3] = mask[1, 2] = mask[3, 2] = False
        assert np.all(A[mask] == 0)
    assert B1[0, 0] == 0 and B1[2, 0] == 0


@pytest.mark.parametrize("l", [0.05, 0.1])
def test_linearisation_is_jacobian_of_nonlinear_model(l):
    h = 1e-6
    A, B = linearise(l, P)
    J = np.zeros((4, 4))
    for c in range(4):
        e = np.zeros(4)
        e[c] = h
        J[:, c] = (dynamics(e, 0.0, l, P) - dynamics(-e, 0.0, l, P)) / (2 * h)
    Bn = (dynamics(np.zeros(4), h, l, P) - dynamics(np.zeros(4), -h, l, P)) / (2 * h)
    np.testing.assert_allclose(J, A, atol=1e-6)
    np.testing.assert_allclose(Bn, B[:, 0], atol=1e-6)


def test_nonlinear_step_agrees_with_linear_predict_to_first_order():
    rng = np.random.default_rng(0)
    hl = np.array([[0.05, 0.1, 0.05]])
    x = rng.uniform(-1, 1, size=(1, 3, 4))
    f = rng.uniform(-1, 1, size=(1, 3))
    errs = []
    for s in (1e-2, 1e-3):
        d_nl = step(s * x, s * f, hl, P) - s * x
        d_lin = predict(s * x, s * f, hl, P) - s * x
        errs.append(np.max(np.abs(d_nl - d_lin)) / np.max(np.abs(d_lin)))
    assert errs[1] < 1e-5
    assert errs[1] < errs[0] / 50  # the mismatch is second order (drops ~100x per decade)


# ------------------------------------------------------------------------------------------ Lyapunov
def _closed_loop(l):
    A, B = linearise(l, P)
    K = lqr_gain(l, P)
    Ad = np.eye(4) + P.frame_s * (A - B @ K[None, :])
    W = P.Q + P.r * np.outer(K, K)
    Pl = sl.solve_discrete_lyapunov(Ad.T, W)  # Pl = Ad^T Pl Ad + W
    return Ad, W, Pl, K


SIGMA2 = 0.4**2 / 12  # variance of U(-0.2, 0.2)


@pytest.mark.parametrize("l", [0.05, 0.1])
def test_linear_closed_loop_cost_equals_lyapunov(l):
    """Exact propagation of the simulator's linearised step: sum_t chi_t = trace(P Sigma0)."""
    Ad, W, Pl, K = _closed_loop(l)
    assert np.max(np.abs(np.linalg.eigvals(Ad))) < 1
    # x0 columns sqrt(sigma2) e_i as four subnets: E[sum chi] = sum over columns
    x = math.sqrt(SIGMA2) * np.eye(4)[None]  # (1, 4, 4)
    hl = np.full((1, 4), l)
    gain = np.broadcast_to(K, (1, 4, 4))
    total = 0.0
    total_1000 = None
    horizon = 40_000  # slow closed-loop pole -0.316/s: cost decays as exp(-0.63 t)
    for t in range(horizon):
        f = control_force(x, gain, P)
        total += instantaneous_cost(x, f, P).sum()
        x = predict(x, f, hl, P)
        if t == 999:
            total_1000 = total
    S0 = SIGMA2 * np.eye(4)
    assert total == pytest.approx(np.trace(Pl @ S0), rel=1e-6)
    AH = np.linalg.matrix_power(Ad, 1000)
    assert total_1000 == pytest.approx(np.trace((Pl - AH.T @ Pl @ AH) @ S0), rel=1e-9)


@pytest.mark.parametrize("l", [0.05, 0.1])
def test_nonlinear_closed_loop_cost_matches_lyapunov(l):
    """Monte Carlo of the nonlinear step from x0 ~ U(-0.2, 0.2)^4 over T = 1000 frames."""
    Ad, W, Pl, K = _closed_loop(l)
    T = 1000
    AT = np.linalg.matrix_power(Ad, T)
    PT = Pl - AT.T @ Pl @ AT
    expected = np.trace(PT) * SIGMA2
    rng = np.random.default_rng(5)
    M = 2000
    x0 = rng.uniform(-0.2, 0.2, size=(1, M, 4))
    x = x0.copy()
    hl = np.full((1, M), l)
    cost = np.zeros((1, M))
    for _ in range(T):
        f = control_force(x, K, P)
        cost += instantaneous_cost(x, f, P)
        x = step(x, f, hl, P)
    quad = np.einsum("rmi,ij,rmj->rm", x0, PT, x0)  # per-sample linear prediction
    # nonlinear vs linear on the same samples: only the nonlinearity separates them
    assert cost.mean() == pytest.approx(quad.mean(), rel=0.02)
    # the sample mean of the quadratic form estimates trace(P Sigma0)
    se = quad.std() / math.sqrt(M)
    assert abs(quad.mean() - expected) < 4 * se
    assert abs(cost.mean() - expected) < 4 * se + 0.02 * expected
    # and small states agree with the linear prediction tightly (first order)
    s = 1e-4
    x = s * x0[:, :50]
    c = np.zeros((1, 50))
    for _ in range(T):
        f = control_force(x, K, P)
        c += instantaneous_cost(x, f, P)
        x = step(x, f, hl[:, :50], P)
    np.testing.assert_allclose(c / s**2, quad[:, :50], rtol=1e-4)


# ------------------------------------------------------------------------------------------ stability
def _run_perfect_channel(
    plant_type: int, lanes: int, frames: int = 1000, zero_force: bool = False, period: int | None = None
):
    rngs = [np.random.default_rng(100 + r) for r in range(lanes)]
    params = ControlParams(plant1_probability=1.0 if plant_type == 0 else 0.0)
    if period is not None:
        sp = list(params.sample_periods)
        sp[plant_type] = period
        params = ControlParams(plant1_probability=params.plant1_probability, sample_periods_frames=tuple(sp))
    ps = draw_plants(params, 4, rngs)
    assert np.all(ps.plant_type == plant_type)
    noise_rngs = [np.random.default_rng(900 + r) for r in range(lanes)]
    x = ps.x0.copy()
    force = np.zeros(x.shape[:2])
    cost = np.zeros(x.shape[:2])
    fail = np.zeros(x.shape[:2], bool)
    for t in range(frames):
        noise = draw_sensor_noise(noise_rngs, 4, params)
        if not zero_force:
            due = ps.due(t)
            force = np.where(due, control_force(sensor_reading(x, noise), ps.gain, params), force)
        x = step(x, force, ps.half_length, params)
        cost += instantaneous_cost(x, force, params)
        fail |= failed(x, params)
    return cost / frames, fail, x


@pytest.mark.parametrize("plant_type", [0, 1])
def test_plants_stable_under_perfect_channel(plant_type):
    cost, fail, x = _run_perfect_channel(plant_type, lanes=25)
    assert not fail.any()
    assert cost.mean() < 15.0 and cost.max() < 40.0
    assert np.all(np.abs(x[..., 2]) < 0.1)


@pytest.mark.parametrize("plant_type", [0, 1])
def test_open_loop_plant_falls(plant_type):
    cost, fail, x = _run_perfect_channel(plant_type, lanes=5, frames=1000, zero_force=True)
    assert fail.all()


def test_plant1_needs_fast_sampling():
    """Paper Fig. interarrival: Plant 1 needs updates at least every 2 ms; much slower sampling fails."""
    cost_ok, fail_ok, _ = _run_perfect_channel(0, lanes=5, frames=300)
    cost_slow, fail_slow, _ = _run_perfect_channel(0, lanes=5, frames=300, period=8)
    assert not fail_ok.any()
    assert fail_slow.any() or cost_slow.mean() > 10 * cost_ok.mean()


# ------------------------------------------------------------------------------------------ pieces
def test_draw_plants_deterministic_across_batch_sizes():
    def rngs(idx):
        return [np.random.default_rng(np.random.SeedSequence(7, spawn_key=(e, 6))) for e in idx]

    big = draw_plants(P, 15, rngs(range(8)))
    one = draw_plants(P, 15, rngs([5]))
    for name in ("plant_type", "half_length", "period", "offset", "gain", "x0"):
        np.testing.assert_array_equal(getattr(one, name)[0], getattr(big, name)[5])
    assert big.x0.shape == (8, 15, 4) and big.gain.shape == (8, 15, 4)
    assert big.plant_type.shape == (8, 15) and big.offset.dtype.kind == "i"


def test_draw_plants_distribution():
    rngs = [np.random.default_rng(r) for r in range(400)]
    ps = draw_plants(P, 15, rngs)
    n = ps.plant_type.size
    assert abs((ps.plant_type == 0).mean() - 0.5) < 5 * math.sqrt(0.25 / n)
    np.testing.assert_array_equal(ps.half_length, np.where(ps.plant_type == 0, 0.05, 0.1))
    np.testing.assert_array_equal(ps.period, np.where(ps.plant_type == 0, 1, 3))
    assert np.all((ps.offset >= 0) & (ps.offset < ps.period))
    off2 = ps.offset[ps.plant_type == 1]
    for v in (0, 1, 2):
        assert abs((off2 == v).mean() - 1 / 3) < 0.03
    assert np.all(np.abs(ps.x0) <= 0.2) and ps.x0.max() > 0.19 and ps.x0.min() < -0.19
    np.testing.assert_allclose(
        ps.gain[ps.plant_type == 0], np.broadcast_to(K_EXPECTED[0.05], (n - off2.size, 4)), atol=1e-3
    )
    # due(): Plant 2 samples in every third frame starting at its offset
    due = np.stack([ps.due(t) for t in range(6)])
    assert np.all(due[:, ps.plant_type == 0])
    assert np.all(due.sum(axis=0)[ps.plant_type == 1] == 2)


def test_control_force_sign_and_clip():
    x = np.array([[[0.1, 0.0, 0.05, 0.0]]])
    k = lqr_gain(0.05, P)
    f = control_force(x, k[None, None], P)
    assert f.shape == (1, 1)
    assert f[0, 0] == pytest.approx(-(k[0] * 0.1 + k[2] * 0.05))
    assert f[0, 0] > 0  # pole leaning +theta: push the cart toward +x (B[3] < 0 restores)
    assert control_force(1e3 * x, k, P)[0, 0] == P.max_force


def test_instantaneous_cost_closed_form_and_failure():
    x = np.array([[[1.0, 2.0, 3.0, 4.0], [0.0, 0.0, 0.0, 0.0]]])
    f = np.array([[2.0, 10.0]])
    np.testing.assert_allclose(instantaneous_cost(x, f, P), [[1 + 40 + 90 + 1600 + 0.4, 10.0]])
    th = math.radians(20.0)
    xs = np.array([[[0, 0, th * 0.99, 0], [0, 0, -th * 1.01, 0], [2.99, 0, 0, 0], [-3.01, 0, 0, 0]]])
    np.testing.assert_array_equal(failed(xs, P), [[False, True, False, True]])


def test_step_guards():
    hl = np.array([[0.05, 0.05]])
    x = np.zeros((1, 2, 4))
    # force clipped to max_force
    np.testing.assert_array_equal(
        step(x, np.array([[1e6, 1e3]]), hl, P)[0, 0], step(x, np.array([[1e3, 1e3]]), hl, P)[0, 1]
    )
    # position clipped to |x| <= max_x
    x = np.array([[[99.99, 100.0, 0, 0], [-99.99, -100.0, 0, 0]]])
    xn = step(x, np.zeros((1, 2)), hl, P)
    np.testing.assert_allclose(xn[0, :, 0], [100.0, -100.0])
    assert xn[0, 0, 1] == pytest.approx(100.0)  # velocity untouched
    # angle reset to 0 past 2 pi
    x = np.array([[[0, 0, 2 * math.pi - 1e-4, 1.0], [0, 0, 1.0, 0.0]]])
    xn = step(x, np.zeros((1, 2)), hl, P)
    assert xn[0, 0, 2] == 0.0 and xn[0, 1, 2] == pytest.approx(1.0)
    # explicit Euler: position advances with the old velocity
    x = np.array([[[0.0, 1.0, 0.0, 2.0], [0, 0, 0, 0]]])
    xn = step(x, np.zeros((1, 2)), hl, P)
    assert xn[0, 0, 0] == pytest.approx(1e-3) and xn[0, 0, 2] == pytest.approx(2e-3)


def test_sensor_reading_and_noise():
    rngs = [np.random.default_rng(r) for r in range(3)]
    n = draw_sensor_noise(rngs, 5, P)
    assert n.shape == (3, 5, 4) and np.all(np.abs(n) <= P.sensor_noise)
    x = np.ones((3, 5, 4))
    np.testing.assert_allclose(sensor_reading(x, n), x + n)


def test_sensor_noise_is_uniform_bit_for_bit_and_fills_out():
    a = P.sensor_noise
    want = np.stack([np.random.default_rng(r).uniform(-a, a, size=(5, 4)) for r in range(3)])
    out = np.empty((3, 5, 4))
    got = draw_sensor_noise([np.random.default_rng(r) for r in range(3)], 5, P, out=out)
    assert got is out
    np.testing.assert_array_equal(got, want)  # the same bits as rng.uniform(-a, a)
