"""InF-SL channel: path loss, LOS state, correlated shadowing and time-correlated fading.

Paper: Simulation Settings / Channel model and radio parameters; docs/MODEL.md §4 (paper text) and §11
(the authors'-code variants). Pure numpy/scipy.

Conventions: a leading replication axis R ("lanes"); lane r draws only from its own generator.
Gains are rx-major: ``gain[r, i, j, l, k]`` is the linear power gain from transmitter j to receiver
i on sub-band l, channel block k. UL: transmitter = sensor j, receiver = AP i. DL: transmitter =
AP j, receiver = actuator i. The own link is the diagonal i == j. Distances are 2-D, in metres.

Model variants are chosen by name from three registries:
- ``LOS``: "stochastic" (paper) or "median" (authors).
- ``SHADOWING``: "correlated" (paper, sigma by LOS state) or "shared" (authors, one sigma).
- ``FADING``: "rayleigh_ar1" (paper) or "db_ar1" (authors).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np
import scipy.fft
from pydantic import Field, field_validator
from scipy.special import j0

from netsim.radio import RadioParams
from netsim.registry import Registry
from netsim.schema import Section, field_error
from netsim.timing import FRAME_S
from netsim.world.deployment import DeploymentParams

__all__ = [
    "SPEED_OF_LIGHT_MPS",
    "ChannelParams",
    "ChannelSetting",
    "pathloss_los_db",
    "pathloss_nlos_db",
    "los_probability",
    "ar1_coefficient",
    "LOS",
    "StochasticLos",
    "MedianLos",
    "SHADOWING",
    "CorrelatedShadowing",
    "SharedShadowing",
    "circulant_embedding",
    "grid_points",
    "link_distance",
    "FADING",
    "RayleighAR1",
    "DbAR1",
    "Channel",
    "make_channel",
]

SPEED_OF_LIGHT_MPS = 299_792_458.0
_LN10_OVER_10 = math.log(10.0) / 10.0


class ChannelParams(Section):
    """Scenario section ``channel``: InF-SL path loss, LOS state, shadowing and fading (paper's Table
    "Simulation parameters"; docs/MODEL.md §4). ``los``, ``shadowing``, ``fading`` name models in
    ``LOS``, ``SHADOWING``, ``FADING``. The quantities of other sections the channel needs (speed,
    hall size, L, K) come with :class:`ChannelSetting`."""

    fc_ghz: float = Field(10.0, ge=0.1, le=1000, description="carrier frequency", json_schema_extra={"unit": "GHz"})
    clutter_density: float = Field(0.35, gt=0, lt=1, description="InF-SL clutter density r (LOS probability)")
    clutter_size_m: float = Field(
        10.0,
        gt=0,
        le=10_000,
        description="InF-SL clutter size d_clutter (LOS probability)",
        json_schema_extra={"unit": "m"},
    )
    min_distance_m: float = Field(
        1.0,
        gt=0,
        le=10_000,
        description="distances are clamped to at least this in the path loss",
        json_schema_extra={"unit": "m"},
    )
    pl_floor_los_1m: bool = Field(False, description="authors' floor: path loss >= PL_LOS(1 m)")
    los: str = Field("stochastic", description="LOS-state model (a name in LOS)")
    shadowing: str = Field("correlated", description="shadowing model (a name in SHADOWING)")
    sigma_los_db: float = Field(
        4.0, ge=0, le=30, description="shadowing std on LOS links", json_schema_extra={"unit": "dB"}
    )
    sigma_nlos_db: float = Field(
        5.7, ge=0, le=30, description="shadowing std on NLOS links", json_schema_extra={"unit": "dB"}
    )
    sigma_shared_db: float = Field(
        3.38, ge=0, le=30, description="shadowing std of the authors' shared model", json_schema_extra={"unit": "dB"}
    )
    decorrelation_m: float = Field(
        10.0,
        gt=0,
        le=10_000,
        description="shadowing decorrelation distance (at most deployment.factory_size_m)",
        json_schema_extra={"unit": "m"},
    )
    grid_step_m: float = Field(
        1.0, ge=0.001, le=10_000, description="grid step of the shadowing field", json_schema_extra={"unit": "m"}
    )
    fading: str = Field("rayleigh_ar1", description="fading model (a name in FADING)")
    dtype: Literal["float32", "float64"] = Field(
        "float32", description="float type of the fading state and the gains (float32: about 2x faster)"
    )
    source: Literal["model", "tensor"] = Field(
        "model",
        description="where the subnetworks' gains come from: the models above, or a gain tensor replayed from "
        "tensor_path (docs/MODEL.md §4.6)",
    )
    tensor_path: str | None = Field(
        None, description="gain tensor to replay (channel.source: tensor): a directory or a .npy/.npz file"
    )
    tensor_layout: Literal["netsim", "itu"] = Field(
        "netsim",
        description="netsim: a directory written by `netsim run --export-gains`; itu: (T, K, N, N) snapshots of "
        "the ITU AI/ML challenge",
    )
    tensor_hold_frames: int = Field(
        1,
        gt=0,
        description="frames each row (snapshot) of the tensor is used for: frame f replays row f // hold",
        json_schema_extra={"unit": "frames"},
    )

    def check_scenario(self, scenario, where: str) -> None:
        """Cross-section checks: with ``source: tensor``, the tensor exists and matches the scenario's
        N, L, K and frames, its gains are finite and >= 0 (netsim.world.tensor.check). With a shadowing
        field (correlated, shared): ``decorrelation_m`` at most the hall's side (beyond it the field is
        nearly constant over the hall and its circulant embedding may not exist)."""
        if self.source != "tensor":
            hall = scenario.deployment.factory_size_m
            if issubclass(SHADOWING.get(self.shadowing), _FieldShadowing) and self.decorrelation_m > hall:
                raise field_error(
                    f"{where}.decorrelation_m",
                    f"{self.decorrelation_m} m is beyond the hall's side (deployment.factory_size_m = {hall} m)",
                )
            return
        from netsim.world import tensor

        try:
            tensor.check(self, scenario)
        except tensor.TensorError as exc:
            raise field_error(f"{where}.tensor_path", str(exc)) from None

    @field_validator("los")
    @classmethod
    def _known_los(cls, v: str) -> str:
        return LOS.check(v)

    @field_validator("shadowing")
    @classmethod
    def _known_shadowing(cls, v: str) -> str:
        return SHADOWING.check(v)

    @field_validator("fading")
    @classmethod
    def _known_fading(cls, v: str) -> str:
        return FADING.check(v)


@dataclass(frozen=True)
class ChannelSetting:
    """What the channel models read: the ``channel`` section, plus the fields of other sections the
    channel needs (``deployment.speed_mps``, ``deployment.factory_size_m``, ``radio.n_subbands``,
    ``radio.blocks_per_subband``), each still defined once, in its own section. The channel section's
    fields read through (``setting.fc_ghz``)."""

    channel: ChannelParams = ChannelParams()
    deployment: DeploymentParams = DeploymentParams()
    radio: RadioParams = RadioParams()

    def __getattr__(self, name: str):
        if name.startswith("__"):
            raise AttributeError(name)
        return getattr(self.channel, name)

    @property
    def speed_mps(self) -> float:
        return self.deployment.speed_mps

    @property
    def factory_size_m(self) -> float:
        return self.deployment.factory_size_m

    @property
    def n_subbands(self) -> int:
        return self.radio.n_subbands

    @property
    def blocks_per_subband(self) -> int:
        return self.radio.blocks_per_subband

    @property
    def frame_s(self) -> float:
        """Fading update period (s): one frame."""
        return FRAME_S

    @property
    def doppler_hz(self) -> float:
        """Maximum Doppler shift f_D = v f / c (Hz): 100 Hz at 3 m/s, 10 GHz."""
        return self.speed_mps * self.fc_ghz * 1e9 / SPEED_OF_LIGHT_MPS

    @property
    def rho(self) -> float:
        """Frame-to-frame AR(1) fading coefficient J0(2 pi f_D T) (about 0.904)."""
        return ar1_coefficient(self.doppler_hz, self.frame_s)

    @property
    def subband_shape(self) -> tuple[int, int]:
        """(L, K)."""
        return (self.n_subbands, self.blocks_per_subband)


def setting(params: ChannelParams | ChannelSetting) -> ChannelSetting:
    """``params`` as a :class:`ChannelSetting` (a bare channel section gets the other sections'
    defaults)."""
    return params if isinstance(params, ChannelSetting) else ChannelSetting(params)


# --------------------------------------------------------------------------- closed forms


def pathloss_los_lg_db(lg, fc_ghz: float):
    """InF-SL LOS path loss (dB) from lg = log10 of the clamped distance (m):
    ``(31.84 + 19.00 log10 f_GHz) + 21.50 lg`` (the frequency term first, once per call)."""
    return (31.84 + 19.00 * math.log10(fc_ghz)) + 21.50 * lg


def pathloss_nlos_lg_db(lg, fc_ghz: float):
    """InF-SL NLOS formula (dB) from lg = log10 of the clamped distance (m), before the max with
    PL_LOS: ``(33.00 + 20.00 log10 f_GHz) + 25.50 lg``."""
    return (33.00 + 20.00 * math.log10(fc_ghz)) + 25.50 * lg


def pathloss_los_db(d, fc_ghz: float, min_distance_m: float):
    """InF-SL LOS path loss (dB): 31.84 + 21.50 log10 d + 19.00 log10 f_GHz, d (m) >= min."""
    return pathloss_los_lg_db(np.log10(np.maximum(d, min_distance_m)), fc_ghz)


def pathloss_nlos_db(d, fc_ghz: float, min_distance_m: float):
    """InF-SL NLOS path loss (dB): max(PL_LOS, 33.00 + 25.50 log10 d + 20.00 log10 f_GHz)."""
    lg = np.log10(np.maximum(d, min_distance_m))
    return np.maximum(pathloss_nlos_lg_db(lg, fc_ghz), pathloss_los_lg_db(lg, fc_ghz))


def _clutter_k(clutter_density: float, clutter_size_m: float) -> float:
    """k = -d_clutter / ln(1 - r) (m)."""
    return -clutter_size_m / math.log1p(-clutter_density)


def los_probability(d, r: float, d_clutter: float):
    """InF-SL LOS probability exp(-d / k), k = -d_clutter / ln(1 - r); d in m."""
    return np.exp(-np.asarray(d) / _clutter_k(r, d_clutter))


def ar1_coefficient(doppler_hz: float, frame_s: float) -> float:
    """Jakes lag-T autocorrelation J0(2 pi f_D T) used as the AR(1) coefficient."""
    return float(j0(2.0 * np.pi * doppler_hz * frame_s))


def link_distance(rx: np.ndarray, tx: np.ndarray) -> np.ndarray:
    """2-D distances (R, Nrx, Ntx) m between rx (R, Nrx, 2) and tx (R, Ntx, 2) positions (m)."""
    dx = rx[:, :, None, 0] - tx[:, None, :, 0]
    dy = rx[:, :, None, 1] - tx[:, None, :, 1]
    dx *= dx
    dy *= dy
    dx += dy
    return np.sqrt(dx, out=dx)


# --------------------------------------------------------------------------- LOS state

LOS = Registry("los model")


class _LosModel:
    """Interface: ``Model(params, shape (R, N, N), rngs)`` ("los" streams);
    ``model(d_ul, d_dl) -> (los_ul, los_dl)``: bool (R, N, N), True for LOS, for distances (m)."""

    def __init__(self, params: ChannelParams | ChannelSetting, shape, rngs: Sequence[np.random.Generator]):
        self.params = params = setting(params)
        self.shape = tuple(shape)
        self.k = _clutter_k(params.clutter_density, params.clutter_size_m)


@LOS.register("stochastic")
class StochasticLos(_LosModel):
    """Paper: one u ~ U(0, 1) per link per episode, separately for UL and DL links (per lane a
    (2, N, N) block: UL then DL); a link is LOS while u < P_LOS(d(t)).

    Implemented through the equivalent per-link threshold distance: LOS iff d < -k ln u (m).
    """

    def __init__(self, params, shape, rngs):
        super().__init__(params, shape, rngs)
        u = np.empty((len(rngs), 2, *self.shape[1:]))
        for r, g in enumerate(rngs):
            g.random(out=u[r])
        self.u = u
        with np.errstate(divide="ignore"):
            self.threshold_m = -self.k * np.log(u)  # (R, 2, N, N), inf where u == 0

    def __call__(self, d_ul: np.ndarray, d_dl: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return d_ul < self.threshold_m[:, 0], d_dl < self.threshold_m[:, 1]


@LOS.register("median")
class MedianLos(_LosModel):
    """Authors' code: deterministic, NLOS exactly when P_LOS(d) <= 0.5 (beyond k ln 2, i.e.
    31.06 m for r = 0.2, d_clutter = 10 m). No draws."""

    def __call__(self, d_ul: np.ndarray, d_dl: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        r, dc = self.params.clutter_density, self.params.clutter_size_m
        return los_probability(d_ul, r, dc) > 0.5, los_probability(d_dl, r, dc) > 0.5


# --------------------------------------------------------------------------- shadowing

SHADOWING = Registry("shadowing model")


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
        f = self.field
        f00 = np.take_along_axis(f, idx, axis=1)
        f01 = np.take_along_axis(f, idx + 1, axis=1)
        f10 = np.take_along_axis(f, idx + n, axis=1)
        f11 = np.take_along_axis(f, idx + n + 1, axis=1)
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


# --------------------------------------------------------------------------- fast fading

FADING = Registry("fading model")


class _Fading:
    """Time-correlated small-scale fading per (link, sub-band, block), AR(1) across frames.

    Interface: ``Model(params, shape (R, Nrx, Ntx, L, K), rngs)`` (one direction's streams, e.g.
    "fading_ul"); ``step(out=None) -> factor (R, Nrx, Ntx, L, K)`` linear power factor, advancing
    one frame (the first call returns the initial draw). ``out`` (same shape, ``params.dtype``,
    C-contiguous) receives the result if given.

    Speed: each frame lane r draws 2 M uniforms (M = Nrx Ntx L K) from ``rngs[r]`` into
    preallocated buffers and they are turned into the Gaussian quantities by the polar
    (Box-Muller) transform, vectorised over all lanes in ``params.dtype``. This is exactly the
    distribution of standard_normal draws, at about 40% of the cost of
    ``Generator.standard_normal`` (float64; its float32 path is slower still). float32
    uniforms have 24-bit resolution, which caps an innovation's E = -ln(1 - u) at 24 ln 2 = 16.6
    (a probability of 6e-8); the AR(1) sum smooths this out. The state is
    kept as real and imaginary parts, ``self._h`` (2, R, M), so every pass is contiguous.

    Flat form (``lane_sizes`` given, the sparse channel): ``shape`` = (M, L, K) links of all lanes in
    lane order, lane r owning ``lane_sizes[r]`` consecutive links and drawing their uniforms from
    ``rngs[r]``; ``self._h`` is (2, M L K). ``init=False`` leaves the state for the caller to set.
    """

    def __init__(
        self,
        params: ChannelParams | ChannelSetting,
        shape,
        rngs: Sequence[np.random.Generator],
        lane_sizes: Sequence[int] | None = None,
        init: bool = True,
    ):
        self.params = params = setting(params)
        self.shape = tuple(int(s) for s in shape)
        self.dtype = np.dtype(params.dtype)
        self.rho = params.rho
        self.innovation = math.sqrt(1.0 - self.rho**2)
        if lane_sizes is None:
            if len(rngs) != self.shape[0]:
                raise ValueError(f"{len(rngs)} generators for {self.shape[0]} lanes")
            n_lanes, m = self.shape[0], math.prod(self.shape[1:])
            self._u = np.empty((2, n_lanes, m), self.dtype)
            self._lane_draws = [(g.random, self._u[0, r], self._u[1, r]) for r, g in enumerate(rngs)]
            self._h = np.empty((2, n_lanes, m), self.dtype)
            self._tmp = np.empty((n_lanes, m), self.dtype)
        else:  # flat: shape (M, ...) links of all lanes in lane order, lane r owning lane_sizes[r] of them
            if len(rngs) != len(lane_sizes) or sum(lane_sizes) != self.shape[0]:
                raise ValueError(f"lane_sizes {list(lane_sizes)} do not match {len(rngs)} lanes of {self.shape[0]}")
            per_link, total = math.prod(self.shape[1:]), math.prod(self.shape)
            self._u = np.empty((2, total), self.dtype)
            ends = np.cumsum([0, *lane_sizes]) * per_link
            self._lane_draws = [
                (g.random, self._u[0, a:b], self._u[1, a:b]) for g, a, b in zip(rngs, ends[:-1], ends[1:], strict=True)
            ]
            self._h = np.empty((2, total), self.dtype)
            self._tmp = np.empty(total, self.dtype)
        self._fresh = True
        self._buffers()
        if init:
            self._init_state()
        else:
            self._fresh = False  # the caller sets the state (self._h); the next step advances it

    def _buffers(self) -> None:
        """Allocate a model's extra work buffers (before the first state)."""

    @property
    def h(self) -> np.ndarray:
        """Current complex fading state (R, Nrx, Ntx, L, K) (a complex128 copy)."""
        h = self._h[0].astype(np.complex128)
        h.imag = self._h[1]
        return h.reshape(self.shape)

    def _exp_and_angle(self) -> tuple[np.ndarray, np.ndarray]:
        """Draw 2 M uniforms per lane and transform them in place.

        Returns (a, theta), each (R, M): a = ln(1 - u1) = -E with E ~ Exp(1) (finite, since
        1 - u1 is in (0, 1]) and theta = 2 pi u2 ~ U[0, 2 pi)."""
        dtype = self.dtype
        for draw, u1, u2 in self._lane_draws:
            draw(out=u1, dtype=dtype)
            draw(out=u2, dtype=dtype)
        a, theta = self._u
        np.subtract(dtype.type(1.0), a, out=a)
        np.log(a, out=a)
        np.multiply(theta, dtype.type(2.0 * np.pi), out=theta)
        return a, theta

    def _init_state(self) -> None:  # pragma: no cover - abstract
        raise NotImplementedError

    def _advance(self) -> None:  # pragma: no cover - abstract
        raise NotImplementedError

    def _factor(self, out: np.ndarray) -> None:  # pragma: no cover - abstract
        raise NotImplementedError

    def step(self, out: np.ndarray | None = None) -> np.ndarray:
        """Advance one frame; returns the linear power factor (R, Nrx, Ntx, L, K)."""
        if self._fresh:
            self._fresh = False
        else:
            self._advance()
        if out is None:
            out = np.empty(self.shape, self.dtype)
        elif out.shape != self.shape or out.dtype != self.dtype or not out.flags.c_contiguous:
            raise ValueError(f"out must be a C-contiguous {self.dtype} array of shape {self.shape}")
        self._factor(out.reshape(self._tmp.shape))
        return out


@FADING.register("rayleigh_ar1")
class RayleighAR1(_Fading):
    """Paper: h ~ CN(0, 1), h' = rho h + sqrt(1 - rho^2) w, w ~ CN(0, 1); factor = |h|^2.

    w = sqrt(E) e^{j theta} with E ~ Exp(1), theta ~ U[0, 2 pi) (polar form of CN(0, 1))."""

    def _innovation(self, scale: float, out: np.ndarray) -> None:
        """out (2, R, M) <- scale * w (real, imaginary parts)."""
        a, theta = self._exp_and_angle()
        np.multiply(a, self.dtype.type(-scale * scale), out=a)
        np.sqrt(a, out=a)  # scale |w|
        np.cos(theta, out=out[0])
        np.sin(theta, out=out[1])
        out[0] *= a
        out[1] *= a

    def _buffers(self) -> None:
        self._w = np.empty_like(self._h)

    def _init_state(self) -> None:
        self._innovation(1.0, self._h)

    def _advance(self) -> None:
        self._innovation(self.innovation, self._w)
        self._h *= self.dtype.type(self.rho)
        self._h += self._w

    def _factor(self, out: np.ndarray) -> None:
        re, im = self._h
        np.multiply(re, re, out=out)
        np.multiply(im, im, out=self._tmp)
        out += self._tmp


@FADING.register("db_ar1")
class DbAR1(_Fading):
    """Authors' code (docs/MODEL.md §11): with x, y ~ N(0, 1) fresh each frame and
    v = 0.5 (x^2 + j y^2): h0 = sqrt(v0) (principal complex square root), then
    h <- rho h + sqrt(1 - rho^2) v; extra loss 2 |h| dB, factor = 10^(-2 |h| / 10).
    Stationary extra loss about 6.4 dB, std about 1.5 dB, no deep fades.

    v is drawn in polar form: x^2 + y^2 = 2 E with E ~ Exp(1) and x^2 = 2 E cos^2 theta, so
    v = E (1 + cos 2 theta) / 2 + j E (1 - cos 2 theta) / 2 with 2 theta ~ U[0, 2 pi) mod 2 pi
    (exactly the distribution of the x, y form, with one cosine and no sine)."""

    def _v(self, scale: float) -> tuple[np.ndarray, np.ndarray]:
        """(scale Re v, scale Im v), each (R, M), views of scratch buffers."""
        t = self.dtype.type
        a, theta = self._exp_and_angle()  # a = -E
        np.cos(theta, out=theta)
        theta += t(1.0)
        theta *= a  # -E (1 + cos)
        theta *= t(-0.5 * scale)  # scale Re v
        a *= t(-scale)  # scale E
        a -= theta  # scale Im v
        return theta, a

    def _init_state(self) -> None:
        v_re, v_im = self._v(1.0)
        h0 = np.sqrt(v_re.astype(np.complex128) + 1j * v_im)
        self._h[0] = h0.real
        self._h[1] = h0.imag

    def _advance(self) -> None:
        v_re, v_im = self._v(self.innovation)
        self._h *= self.dtype.type(self.rho)
        self._h[0] += v_re
        self._h[1] += v_im

    def _factor(self, out: np.ndarray) -> None:
        re, im = self._h
        np.multiply(re, re, out=out)
        np.multiply(im, im, out=self._tmp)
        out += self._tmp
        np.sqrt(out, out=out)  # |h|
        out *= self.dtype.type(-2.0 * _LN10_OVER_10)
        np.exp(out, out=out)

    @property
    def extra_loss_db(self) -> np.ndarray:
        """Current extra loss 2 |h| (R, Nrx, Ntx, L, K) dB."""
        return 2.0 * np.abs(self.h)


# --------------------------------------------------------------------------- composed channel


def make_channel(
    params: ChannelParams | ChannelSetting,
    n_subnets: int,
    rngs: Mapping[str, Sequence[np.random.Generator]],
    episodes: Sequence[int],
) -> Channel:
    """The channel of ``channel.source``: :class:`Channel` (the models, ``model``) or
    :class:`netsim.world.tensor.TensorChannel` (``tensor``: the gains of ``episodes`` replayed from
    ``channel.tensor_path``), or with ``radio.interference_floor_db`` set, the models on the kept links only
    (:class:`netsim.world.sparse.SparseChannel`). Same interface:
    ``step(ap, sensor, actuator) -> (gain_ul, gain_dl)``."""
    params = setting(params)
    if params.channel.source == "tensor":
        from netsim.world.tensor import TensorChannel

        return TensorChannel(params, n_subnets, rngs, episodes)
    if params.radio.sparse:
        from netsim.world.sparse import SparseChannel

        return SparseChannel(params, n_subnets, rngs)
    return Channel(params, n_subnets, rngs)


class Channel:
    """UL and DL channel of N subnetworks in R lanes, composed from named model variants.

    ``params``: a :class:`ChannelSetting` (or a bare ``ChannelParams``, with the other sections'
    defaults). ``rngs``: dict with keys "shadowing", "los", "fading_ul", "fading_dl", each a list of
    R generators (``netsim.rng.lane_streams``). ``los``, ``shadowing``, ``fading``: names in ``LOS``,
    ``SHADOWING``, ``FADING``; None (default) takes the channel section's.

    ``step(ap, sensor, actuator)`` with this frame's positions (R, N, 2) m returns
    ``(gain_ul, gain_dl)``, each (R, N, N, L, K) linear power gain (``params.dtype``, new arrays
    each frame), rx-major: 10^(-(PL + S) / 10) x fading factor, PL by each link's LOS state.
    After a step, diagnostics (R, N, N): ``loss_ul_db``, ``loss_dl_db`` (PL + S, dB),
    ``d_ul``, ``d_dl`` (m), ``los_ul``, ``los_dl`` (bool).
    """

    def __init__(
        self,
        params: ChannelParams | ChannelSetting,
        n_subnets: int,
        rngs: Mapping[str, Sequence[np.random.Generator]],
        los: str | None = None,
        shadowing: str | None = None,
        fading: str | None = None,
    ):
        self.params = params = setting(params)
        los = params.los if los is None else los
        shadowing = params.shadowing if shadowing is None else shadowing
        fading = params.fading if fading is None else fading
        self.n_subnets = n = int(n_subnets)
        self.n_lanes = n_lanes = len(rngs["fading_ul"])
        for key in ("shadowing", "los", "fading_dl"):
            if len(rngs[key]) != n_lanes:
                raise ValueError(f"rngs[{key!r}] has {len(rngs[key])} generators, not {n_lanes}")
        self.dtype = np.dtype(params.dtype)
        self.link_shape = (n_lanes, n, n)
        self.gain_shape = (n_lanes, n, n, *params.subband_shape)
        self.los_model = LOS.get(los)(params, self.link_shape, rngs["los"])
        self.shadowing_model = SHADOWING.get(shadowing)(params, n_lanes, rngs["shadowing"])
        self._pl_floor = float(pathloss_los_db(1.0, params.fc_ghz, 1.0))
        self._make_fading(FADING.get(fading), rngs)

    def _make_fading(self, fading_cls, rngs: Mapping[str, Sequence[np.random.Generator]]) -> None:
        """The UL and DL fading of every link, (R, N, N, L, K) each."""
        self.fading_ul = fading_cls(self.params, self.gain_shape, rngs["fading_ul"])
        self.fading_dl = fading_cls(self.params, self.gain_shape, rngs["fading_dl"])

    def pathloss_db(self, d: np.ndarray, los: np.ndarray) -> np.ndarray:
        """Path loss (R, Nrx, Ntx) dB: PL_LOS on LOS links, PL_NLOS elsewhere (one log10)."""
        p = self.params
        lg = np.log10(np.maximum(d, p.min_distance_m))
        pl_los = pathloss_los_lg_db(lg, p.fc_ghz)
        pl_nlos = pathloss_nlos_lg_db(lg, p.fc_ghz)
        np.maximum(pl_nlos, pl_los, out=pl_nlos)
        pl = np.where(los, pl_los, pl_nlos)
        if p.pl_floor_los_1m:
            np.maximum(pl, self._pl_floor, out=pl)
        return pl

    def _large_scale(self, d, los, f_rx, f_tx) -> tuple[np.ndarray, np.ndarray]:
        """(loss dB float64, linear gain in self.dtype), each (R, Nrx, Ntx)."""
        loss = self.pathloss_db(d, los) + self.shadowing_model.link_db(f_rx, f_tx, d, los)
        return loss, np.exp(loss * -_LN10_OVER_10).astype(self.dtype)

    def step(self, ap: np.ndarray, sensor: np.ndarray, actuator: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """This frame's (gain_ul, gain_dl), each (R, N, N, L, K) linear, from positions (m)."""
        n = self.n_subnets
        self.d_ul = link_distance(ap, sensor)  # rx AP i, tx sensor j
        self.d_dl = link_distance(actuator, ap)  # rx actuator i, tx AP j
        self.los_ul, self.los_dl = self.los_model(self.d_ul, self.d_dl)
        f = self.shadowing_model.field_at(np.concatenate([ap, sensor, actuator], axis=1))
        f_ap, f_sensor, f_actuator = f[:, :n], f[:, n : 2 * n], f[:, 2 * n :]
        self.loss_ul_db, g_ul = self._large_scale(self.d_ul, self.los_ul, f_ap, f_sensor)
        self.loss_dl_db, g_dl = self._large_scale(self.d_dl, self.los_dl, f_actuator, f_ap)
        gain_ul = self.fading_ul.step(out=np.empty(self.gain_shape, self.dtype))
        gain_ul *= g_ul[..., None, None]
        gain_dl = self.fading_dl.step(out=np.empty(self.gain_shape, self.dtype))
        gain_dl *= g_dl[..., None, None]
        return gain_ul, gain_dl
