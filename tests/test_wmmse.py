"""WMMSE (netsim/protocols/wmmse.py, docs/MODEL.md §7.9): the iteration against a reference solver (an
exhaustive grid polished by scipy's L-BFGS-B) on small instances, its monotone objective,
closed forms without interference, and batching (a lane's result does not depend on its batch)."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from scipy.optimize import minimize

from netsim.protocols.wmmse import DIM, sum_rate, wmmse, wmmse_multistart

NOISE = 4e-13  # K sigma^2 of 4 blocks of -124 dBm-ish noise, W
P_MAX = 1e-3


def _gains(rng, R, N, L, cross_db):
    """(R, N_rx, N_tx, L) linear: own links -60..-50 dB, cross links uniform in cross_db (dB)."""
    lo, hi = cross_db
    db = lo + (hi - lo) * rng.random((R, N, N, L))
    idx = np.arange(N)
    db[:, idx, idx, :] = -60.0 + 10.0 * rng.random((R, N, L))
    return 10 ** (db / 10)


def _reference(G, A, x_max, polish=2, points=41):
    """max F over the box [0, x_max] (one lane): an exhaustive grid of ``points`` per AP, then
    scipy's L-BFGS-B from the ``polish`` best grid points."""
    N = G.shape[0]
    axis = np.linspace(0.0, 1.0, points)
    Y = np.stack(np.meshgrid(*[axis] * N, indexing="ij"), axis=-1).reshape(-1, N)
    fy = sum_rate(Y * x_max, np.broadcast_to(G, (len(Y), *G.shape)), np.broadcast_to(A, (len(Y), *A.shape)), NOISE)

    def neg(y):
        return -sum_rate((y * x_max)[None], G[None], A[None], NOISE)[0]

    best = fy.max()
    for y0 in Y[np.argsort(-fy)[:polish]]:
        res = minimize(neg, y0, bounds=[(0.0, 1.0)] * N, method="L-BFGS-B")
        best = max(best, -res.fun)
    return best


@pytest.mark.parametrize("N", [2, 3])
@pytest.mark.parametrize("mode", ["all", "one"])
@pytest.mark.parametrize("cross_db", [(-90.0, -60.0), (-75.0, -50.0)])
def test_objective_within_one_percent_of_the_reference(N, mode, cross_db):
    rng = np.random.default_rng(7 + N)
    R, L = 6, 2
    G = _gains(rng, R, N, L, cross_db)
    A = np.ones((R, N, L), bool) if mode == "all" else rng.integers(0, L, (R, N))[:, :, None] == np.arange(L)
    x_max = P_MAX / A.sum(axis=2)
    vertices = np.array(list(itertools.product([DIM, 1.0], repeat=N))[:-1])  # all on/off starts but full power
    x = wmmse_multistart(G, A, x_max, NOISE, np.broadcast_to(vertices, (R, *vertices.shape)), 200, 1e-6)
    assert ((x >= 0) & (x <= x_max * (1 + 1e-12))).all()
    got = sum_rate(x, G, A, NOISE)
    ref = np.array([_reference(G[r], A[r], x_max[r]) for r in range(R)])
    assert (got >= 0.99 * ref).all(), got / ref
    assert (got <= ref * (1 + 1e-6)).all()  # the reference is a true maximum: a check on the check


def test_each_iteration_never_lowers_the_sum_rate():
    rng = np.random.default_rng(1)
    G = _gains(rng, 8, 5, 3, (-80.0, -55.0))
    A = np.ones((8, 5, 3), bool)
    x_max = np.full((8, 5), P_MAX / 3)
    prev = sum_rate(x_max, G, A, NOISE)
    for it in (1, 2, 3, 5, 10, 30):
        f = sum_rate(wmmse(G, A, x_max, NOISE, it, 0.0), G, A, NOISE)
        assert (f >= prev - 1e-9).all()
        prev = f


def test_without_interference_full_power_and_the_closed_form_rate():
    rng = np.random.default_rng(2)
    R, N, L = 3, 4, 2
    G = _gains(rng, R, N, L, (-300.0, -299.0))  # cross links -300 dB: no interference
    A = np.ones((R, N, L), bool)
    x_max = np.full((R, N), P_MAX / L)
    x = wmmse(G, A, x_max, NOISE, 100, 1e-9)
    np.testing.assert_allclose(x, x_max, rtol=1e-9)
    own = np.diagonal(G, axis1=1, axis2=2)  # (R, L, N)
    want = np.log2(1 + x_max[:, None, :] * own / NOISE).sum(axis=(1, 2))
    np.testing.assert_allclose(sum_rate(x, G, A, NOISE), want, rtol=1e-9)


def test_strong_interference_two_users_keeps_the_better_one():
    """N = 2, one sub-band, cross gain = own gain, high SNR: the optimum is the stronger user alone
    (log2(1 + P g / s2) beats 2 log2(1 + SINR) with SINR < 1); WMMSE from its vertices finds it."""
    g1, g2 = 1e-5, 2e-5
    G = np.array([[[[g1], [g1]], [[g2], [g2]]]])  # (1, 2, 2, 1): rx-major
    A = np.ones((1, 2, 1), bool)
    starts = np.array([[[DIM, 1.0], [1.0, DIM]]])
    x = wmmse_multistart(G, A, np.full((1, 2), P_MAX), NOISE, starts, 500, 1e-12)
    assert x[0, 1] == pytest.approx(P_MAX) and x[0, 0] < 1e-3 * P_MAX
    assert sum_rate(x, G, A, NOISE)[0] == pytest.approx(np.log2(1 + P_MAX * g2 / NOISE), rel=1e-3)


def test_a_lanes_result_does_not_depend_on_its_batch():
    rng = np.random.default_rng(3)
    R, N, L = 5, 6, 3
    G = _gains(rng, R, N, L, (-85.0, -55.0))
    A = rng.integers(0, L, (R, N))[:, :, None] == np.arange(L)
    x_max = P_MAX / A.sum(axis=2)
    starts = np.where(rng.random((R, 3, N)) < 0.5, DIM, 1.0)
    whole = wmmse_multistart(G, A, x_max, NOISE, starts, 100, 1e-6)
    for r in range(R):
        one = wmmse_multistart(G[r : r + 1], A[r : r + 1], x_max[r : r + 1], NOISE, starts[r : r + 1], 100, 1e-6)
        np.testing.assert_array_equal(one[0], whole[r])
