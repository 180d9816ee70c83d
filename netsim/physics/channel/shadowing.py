"""Spatially correlated shadowing, registered in ``SHADOWING``: "correlated" (paper, sigma by LOS
state) and "shared" (authors' code, one sigma)."""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence

import numpy as np
import scipy.fft

from netsim.physics.channel.params import ChannelParams, ChannelSetting, setting
from netsim.physics.channel.registries import SHADOWING


def grid_points(factory_size_m: float, grid_step_m: float) -> int:
    """Number of grid points per axis covering [0, factory_size_m] with step grid_step_m."""
    return int(math.ceil(factory_size_m / grid_step_m - 1e-9)) + 1


@functools.lru_cache(maxsize=8)
def circulant_embedding(n: int, step_m: float, decorrelation_m: float) -> tuple[int, np.ndarray]:
    """Circulant embedding of the covariance exp(-|p - q| / decorrelation_m) of an n x n grid
    with spacing step_m (m) into an m x m torus, m >= 2 (n - 1) the smallest FFT size whose
    embedding is non-negative definite (m = 63 for the 31 x 31 grid of the paper). Cached.

    Returns (m, amplitude (m, m)) with amplitude = sqrt(eigenvalues) / m: for real xi iid
    N(0, 1) on the torus and Y = FFT2(amplitude xi), (Re Y - Im Y)[:n, :n] (a Hartley transform)
    is a Gaussian field with exactly that covariance: E[Y Y^H] is the embedded covariance and
    E[Y Y^T] is real, so it drops out of the covariance of Re((1 + j) Y)."""
    m = scipy.fft.next_fast_len(2 * (n - 1))
    while True:
        k = np.arange(m)
        lag = step_m * np.minimum(k, m - k).astype(np.float64)
        base = np.exp(-np.hypot(lag[:, None], lag[None, :]) / decorrelation_m)
        eig = scipy.fft.fft2(base).real  # base is real and even: real eigenvalues
        if eig.min() >= -1e-12 * eig.max():
            break
        if m > 16 * n:
            raise ValueError("no non-negative circulant embedding found")
        m = scipy.fft.next_fast_len(m + 1)
    amplitude = np.sqrt(np.clip(eig, 0.0, None)) / m
    amplitude.flags.writeable = False
    return m, amplitude


class _FieldShadowing:
    """Spatially correlated shadowing from one unit-variance Gaussian field per episode.

    Interface: ``Model(params, n_lanes, rngs)`` ("shadowing" streams). Per lane it draws m^2
    standard normals (m = 63 by default) and makes the field on an n x n grid (step grid_step_m,
    covering the factory) by circulant embedding, which is exact: the covariance is
    exp(-delta / decorrelation_m) at every pair of grid points. Between grid points the field is
    bilinear, and positions are clipped to the grid. ``field``: (R, n^2) grid values, x-major
    (index ix * n + iy). The same field serves UL and DL links. Circulant embedding is used
    rather than a Cholesky factor of the n^2 x n^2 grid covariance because it is several times
    faster per lane and needs no BLAS (whose threads, under load, made the Cholesky product 40x
    slower); the FFT is per lane, so a lane's field does not depend on the batch size.

    Link shadowing (dB): S_AB = sigma (f(A) + f(B)) (1 - e^{-d/dc}) / (sqrt 2 sqrt(1 + e^{-d/dc})),
    whose std is sigma (1 - e^{-d/dc}); d is the link's (unclamped) 2-D distance.
    """

    def __init__(self, params: ChannelParams | ChannelSetting, n_lanes: int, rngs: Sequence[np.random.Generator]):
        if len(rngs) != n_lanes:
            raise ValueError(f"{len(rngs)} generators for {n_lanes} lanes")
        self.params = params = setting(params)
        self.n = n = grid_points(params.factory_size_m, params.grid_step_m)
        m, amplitude = circulant_embedding(n, params.grid_step_m, params.decorrelation_m)
        self.field = np.empty((n_lanes, n * n))
        xi = np.empty((m, m))
        for r, g in enumerate(rngs):
            g.standard_normal(out=xi)
            y = scipy.fft.fft2(amplitude * xi)[:n, :n]
            self.field[r] = (y.real - y.imag).ravel()

    def field_at(self, xy: np.ndarray) -> np.ndarray:
        """Field values (R, M) at positions xy (R, M, 2) m, bilinear between grid points."""
        n, step = self.n, self.params.grid_step_m
        q = np.clip(xy / step, 0.0, n - 1.0)
        i0 = np.minimum(q.astype(np.intp), n - 2)
        t = q - i0
        idx = i0[..., 0] * n + i0[..., 1]
        idx += np.arange(0, self.field.size, n * n)[:, None]  # into the flat (R n^2) field: one gather per corner
        f = self.field.ravel()
        f00 = np.take(f, idx)
        f01 = np.take(f, idx + 1)
        f10 = np.take(f, idx + n)
        f11 = np.take(f, idx + n + 1)
        tx, ty = t[..., 0], t[..., 1]
        return (1.0 - tx) * ((1.0 - ty) * f00 + ty * f01) + tx * ((1.0 - ty) * f10 + ty * f11)

    def sigma_db(self, los: np.ndarray):
        """Shadowing std (dB) per link, broadcastable to los (R, Nrx, Ntx)."""
        raise NotImplementedError

    def link_db(self, f_rx: np.ndarray, f_tx: np.ndarray, d: np.ndarray, los: np.ndarray) -> np.ndarray:
        """Link shadowing (R, Nrx, Ntx) dB from endpoint field values f_rx (R, Nrx), f_tx
        (R, Ntx), distances d (R, Nrx, Ntx) m and LOS states los (R, Nrx, Ntx) bool."""
        e = np.exp(d * (-1.0 / self.params.decorrelation_m))
        weight = 1.0 - e
        e += 1.0
        e *= 2.0
        weight /= np.sqrt(e, out=e)  # (1 - e) / (sqrt 2 sqrt(1 + e))
        weight *= f_rx[:, :, None] + f_tx[:, None, :]
        weight *= self.sigma_db(los)
        return weight


@SHADOWING.register("correlated")
class CorrelatedShadowing(_FieldShadowing):
    """Paper: sigma = sigma_los_db (4 dB) on LOS links, sigma_nlos_db (5.7 dB) on NLOS links."""

    def sigma_db(self, los):
        return np.where(los, self.params.sigma_los_db, self.params.sigma_nlos_db)


@SHADOWING.register("shared")
class SharedShadowing(_FieldShadowing):
    """Authors' code: sigma = sigma_shared_db (3.38 dB) on every link, whatever its LOS state."""

    def sigma_db(self, los):
        return self.params.sigma_shared_db
