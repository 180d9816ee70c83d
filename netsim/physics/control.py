"""Control layer: nonlinear cart-pole plants, their linearisation, LQR gains and costs.

Paper: Preliminaries / Control System (eqs. system_dynamics, inst_lqrcost, finiteLQR),
In-Factory Subnetwork Control System Model / The Communication-Control Model (eq. loop),
Simulation Settings / Control plants and Table "Simulation parameters"; docs/MODEL.md §6.

State order is ``(x, x_dot, theta, theta_dot)`` (metres, m/s, rad, rad/s); force in newtons.
Every array carries a leading replication axis ``R`` ("lanes"): states are (R, N, 4), per-subnet
quantities (R, N). Pure numpy / scipy / python-control: no simpy here.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
from pydantic import Field, field_serializer, field_validator

from netsim.core.schema import Section, field_error
from netsim.core.timing import FRAME_S


class ControlParams(Section):
    """Scenario section ``control``: the cart-pole plants, their LQR and the sensors (paper's Table
    "Simulation parameters"; docs/MODEL.md §6). Tuples are (Plant 1, Plant 2)."""

    half_lengths_m: tuple[float, float] = Field(
        (0.05, 0.1), description="pole half-length l of (Plant 1, Plant 2)", json_schema_extra={"unit": "m"}
    )
    sample_periods_frames: tuple[int, int] = Field(
        (1, 3), description="sensor sampling period of (Plant 1, Plant 2)", json_schema_extra={"unit": "frames"}
    )
    plant1_probability: float = Field(0.5, ge=0, le=1, description="probability that a subnetwork's plant is Plant 1")
    q_diag: tuple[float, float, float, float] = Field(
        (1.0, 10.0, 10.0, 100.0),
        description="diagonal of the LQR state weight Q, state (x, x_dot, theta, theta_dot), each in [0, 1e6]",
    )
    r: float = Field(0.1, ge=1e-6, le=1e6, description="LQR input weight R")
    init_range: float = Field(0.2, ge=0, le=100, description="initial state ~ U(-init_range, init_range)^4")
    sensor_noise: float = Field(
        0.05, ge=0, le=100, description="sensor reading = state + U(-sensor_noise, sensor_noise) per component"
    )
    m_cart: float = Field(0.5, gt=0, le=1e4, description="cart mass", json_schema_extra={"unit": "kg"})
    m_pole: float = Field(0.1, gt=0, le=1e4, description="pole mass", json_schema_extra={"unit": "kg"})
    gravity: float = Field(
        9.8, ge=0.01, le=1000, description="gravitational acceleration", json_schema_extra={"unit": "m/s^2"}
    )
    max_force: float = Field(1000.0, gt=0, description="|F| clip of the control force", json_schema_extra={"unit": "N"})
    max_x: float = Field(100.0, gt=0, description="|x| clip of the cart position", json_schema_extra={"unit": "m"})
    fail_angle_deg: float = Field(
        20.0, gt=0, description="failure threshold on |theta| (a metric only)", json_schema_extra={"unit": "deg"}
    )
    fail_x_m: float = Field(
        3.0, gt=0, description="failure threshold on |x| (a metric only)", json_schema_extra={"unit": "m"}
    )
    trigger: Literal["periodic", "event"] = Field(
        "periodic",
        description="sensor traffic: periodic (every sample is sent, the paper's) or event (a sample is sent only "
        "when (y - y_AP)^T Q (y - y_AP) > trigger_threshold, y_AP the last sample the AP received)",
    )
    trigger_threshold: float = Field(
        1.0, ge=0, le=1e12, description="the event trigger's threshold, in units of the cost chi (trigger: event)"
    )
    plants: tuple[str, ...] | tuple[tuple[int, str], ...] = Field(
        ("cartpole",),
        description="the plant of each subnetwork (`netsim list models`, registry plant): a list assigned "
        "cyclically (subnet n gets entry n mod length), or a mapping {subnet: plant} (the others: cartpole); "
        "cartpole = the paper's draw by plant1_probability",
    )

    @field_validator("plants", mode="before")
    @classmethod
    def _plants_form(cls, v):
        if isinstance(v, str):
            return (v,)
        if isinstance(v, dict):  # a mapping is kept as sorted (subnet, plant) pairs: the section stays hashable
            try:
                keys = [int(str(k)) for k in v]
            except ValueError:
                raise ValueError(f"a mapping's keys are subnetwork indices, got {sorted(map(str, v))}") from None
            if len(set(keys)) != len(keys):
                raise ValueError(f"a subnetwork is named twice: {sorted(map(str, v))}")
            return tuple(sorted(zip(keys, v.values()), key=lambda kv: kv[0]))
        return v

    @field_validator("plants")
    @classmethod
    def _known_plants(cls, v):
        from netsim.physics.control_library import PLANTS

        if not v:
            raise ValueError("at least one plant is needed")
        names = v if isinstance(v[0], str) else [p for _, p in v]
        for name in names:
            PLANTS.check(name)
        if not isinstance(v[0], str) and v[0][0] < 0:
            raise ValueError(f"subnetwork indices are >= 0, got {v[0][0]}")
        return v

    @field_serializer("plants")
    def _plants_out(self, v):
        return list(v) if not v or isinstance(v[0], str) else {k: p for k, p in v}

    def check_scenario(self, scenario, where: str) -> None:
        """Cross-section check: a mapping of ``plants`` names subnetworks of the deployment only (with
        M = ``deployment.devices_per_subnet`` > 1 pairs: devices d = n M + m, as the list is assigned)."""
        v = self.plants
        N, M = scenario.deployment.n_subnets, scenario.deployment.devices_per_subnet
        if v and not isinstance(v[0], str) and v[-1][0] >= N * M:
            what = "subnetwork" if M == 1 else "device"
            raise field_error(f"{where}.plants", f"{what} {v[-1][0]} is not in the deployment (0 .. {N * M - 1})")

    @field_validator("sample_periods_frames")
    @classmethod
    def _positive_periods(cls, v: tuple[int, int]) -> tuple[int, int]:
        if min(v) <= 0:
            raise ValueError("sample periods must be positive")
        return v

    @field_validator("half_lengths_m")
    @classmethod
    def _positive_lengths(cls, v: tuple[float, float]) -> tuple[float, float]:
        if min(v) < 1e-3 or max(v) > 100:
            raise ValueError(f"half-lengths must be in [0.001, 100] m, got {list(v)}")
        return v

    @field_validator("q_diag")
    @classmethod
    def _q_range(cls, v: tuple[float, float, float, float]) -> tuple[float, float, float, float]:
        if min(v) < 0 or max(v) > 1e6:
            raise ValueError(f"each weight must be in [0, 1e6], got {list(v)}")
        return v

    @property
    def half_lengths(self) -> tuple[float, float]:
        """``half_lengths_m`` (m), under the name the physics uses."""
        return self.half_lengths_m

    @property
    def sample_periods(self) -> tuple[int, int]:
        """``sample_periods_frames``, under the name the physics uses."""
        return self.sample_periods_frames

    @property
    def frame_s(self) -> float:
        """Integration / frame step tau (s): one frame."""
        return FRAME_S

    @property
    def total_mass(self) -> float:
        return self.m_cart + self.m_pole

    @property
    def Q(self) -> np.ndarray:
        """(4, 4) LQR state weight."""
        return np.diag(np.asarray(self.q_diag, dtype=float))


# --------------------------------------------------------------------------------------------
# Nonlinear dynamics
# --------------------------------------------------------------------------------------------
def dynamics(
    x: np.ndarray, force: np.ndarray, half_length: np.ndarray | float, params: ControlParams = ControlParams()
) -> np.ndarray:
    """Continuous-time derivative of the nonlinear cart-pole (docs/MODEL.md §6.1), no guards.

    x : (..., 4) state; force : (...) newtons; half_length : broadcastable to (...) metres.
    Returns (..., 4) = (x_dot, x_ddot, theta_dot, theta_ddot):
    temp = (F + m_p l theta_dot^2 sin theta) / (m_c + m_p);
    theta_ddot = (g sin theta - cos theta temp) / (l (4/3 - m_p cos^2 theta / (m_c + m_p)));
    x_ddot = temp - m_p l theta_ddot cos theta / (m_c + m_p).
    """
    x = np.asarray(x, dtype=float)
    l = np.asarray(half_length, dtype=float)
    mt = params.total_mass
    mp = params.m_pole
    xd, th, thd = x[..., 1], x[..., 2], x[..., 3]
    s, c = np.sin(th), np.cos(th)
    temp = (force + mp * l * thd * thd * s) / mt
    thdd = (params.gravity * s - c * temp) / (l * (4.0 / 3.0 - mp * c * c / mt))
    xdd = temp - mp * l * thdd * c / mt
    return np.stack([xd, xdd, thd, thdd], axis=-1)


def step(
    x: np.ndarray, force: np.ndarray, half_length: np.ndarray | float, params: ControlParams = ControlParams()
) -> np.ndarray:
    """One frame (tau = frame_s) of the nonlinear cart-pole by explicit Euler, with guards.

    x : (R, N, 4) true state; force : (R, N) applied force in N; half_length : (R, N) metres (or
    broadcastable). Returns the new (R, N, 4) state (a new array).

    Exact order: (1) the force is clipped to |F| <= max_force; (2) the derivative is evaluated at
    the current state with that force; (3) all four components are advanced together,
    x' = x + tau * dynamics(x, F) (i.e. position with the old velocity, angle with the old
    angular rate, as in the classic cart-pole code); (4) the position is clipped to
    |x| <= max_x (velocity untouched); (5) the angle is reset to 0 where |theta| > 2 pi.
    """
    f = np.clip(np.asarray(force, dtype=float), -params.max_force, params.max_force)
    x = np.asarray(x, dtype=float)
    xn = x + params.frame_s * dynamics(x, f, half_length, params)
    np.clip(xn[..., 0], -params.max_x, params.max_x, out=xn[..., 0])
    th = xn[..., 2]
    th[np.abs(th) > 2.0 * math.pi] = 0.0
    return xn


# --------------------------------------------------------------------------------------------
# Linearisation and LQR
# --------------------------------------------------------------------------------------------
def linear_coefficients(half_length: np.ndarray | float, params: ControlParams = ControlParams()):
    """Nonzero entries of the linearisation about the upright equilibrium, vectorised over l.

    Returns (a12, a32, b1, b3) with the shape of ``half_length``: A[1,2] = a12, A[3,2] = a32,
    B[1] = b1, B[3] = b3 (A[0,1] = A[2,3] = 1 implicit). Obtained by differentiating
    :func:`dynamics` at x = 0, F = 0 (sin theta ~ theta, cos theta ~ 1, theta_dot^2 ~ 0):
    den = l (4/3 - m_p / M), a32 = g / den, b3 = -1 / (M den), a12 = -m_p l a32 / M,
    b1 = 1/M - m_p l b3 / M with M = m_c + m_p.
    """
    l = np.asarray(half_length, dtype=float)
    mt = params.total_mass
    mp = params.m_pole
    den = l * (4.0 / 3.0 - mp / mt)
    a32 = params.gravity / den
    b3 = -1.0 / (mt * den)
    a12 = -mp * l * a32 / mt
    b1 = 1.0 / mt - mp * l * b3 / mt
    return a12, a32, b1, b3


def linearise(half_length: float, params: ControlParams = ControlParams()) -> tuple[np.ndarray, np.ndarray]:
    """Continuous linearised model (A (4, 4), B (4, 1)) of the cart-pole with half-length l.

    Paper's table: Plant 1 (l = 0.05) A[1,2] = -1.4, A[3,2] = 168, B = [0, 1.90, 0, -28.57];
    Plant 2 (l = 0.1) A[3,2] = 84, B[3] = -14.29.
    """
    a12, a32, b1, b3 = (float(v) for v in linear_coefficients(float(half_length), params))
    A = np.array([[0.0, 1.0, 0.0, 0.0], [0.0, 0.0, a12, 0.0], [0.0, 0.0, 0.0, 1.0], [0.0, 0.0, a32, 0.0]])
    B = np.array([[0.0], [b1], [0.0], [b3]])
    return A, B


@functools.lru_cache(maxsize=64)
def _lqr_gain_cached(half_length: float, params: ControlParams) -> np.ndarray:
    # python-control's lqr without slycot, its two lines (bit-identical, tests/test_control.py), whose
    # import (scipy.signal, 1-2 s) every process that simulates would pay
    from scipy.linalg import solve_continuous_are

    A, B = linearise(half_length, params)
    R = np.array([[params.r]])
    X = solve_continuous_are(A, B, params.Q, R)
    k = np.asarray(np.linalg.solve(R, B.T @ X), dtype=float).reshape(4)
    k.flags.writeable = False
    return k


def lqr_gain(half_length: float, params: ControlParams = ControlParams()) -> np.ndarray:
    """(4,) continuous-time LQR gain K (python-control's ``lqr``, solved by scipy) for u = -K x. Cached,
    read-only.

    K = [-3.1623, -12.5765, -96.0126, -32.5741] for l = 0.05 m and
    [-3.1623, -12.6073, -97.2166, -33.5452] for l = 0.1 m.
    """
    return _lqr_gain_cached(float(half_length), params)


def gain_table(params: ControlParams = ControlParams()) -> np.ndarray:
    """(2, 4) LQR gains of (Plant 1, Plant 2), indexable by plant type."""
    return np.stack([lqr_gain(l, params) for l in params.half_lengths])


_PAPER_PLANTS = ControlParams.model_fields["plants"].default


# --------------------------------------------------------------------------------------------
# Plants of a batch
# --------------------------------------------------------------------------------------------
@dataclass
class PlantSet:
    """The plants of R lanes x N subnetworks for one episode.

    plant_type : (R, N) int, 0 = Plant 1, 1 = Plant 2.
    half_length : (R, N) float, pole half-length in metres.
    period : (R, N) int, sensor period in frames.
    offset : (R, N) int, first sampling frame, uniform in [0, period).
    gain : (R, N, 4) float, LQR gain per subnetwork (u = -K x).
    x0 : (R, N, 4) float, initial true state ~ U(-init_range, init_range)^4.
    """

    plant_type: np.ndarray
    half_length: np.ndarray
    period: np.ndarray
    offset: np.ndarray
    gain: np.ndarray
    x0: np.ndarray
    # with library plants (control.plants, netsim/physics/control_library.py; None with the paper's cart-poles only):
    # q (R, N, 4) and r (R, N) the weights, box (R, N, 4) the failure box, noise_scale (R, N, 4) the sensor
    # noise in units of the cart-pole's, mix (control_library.Mix) what is the same in every lane
    q: np.ndarray | None = None
    r: np.ndarray | None = None
    box: np.ndarray | None = None
    noise_scale: np.ndarray | None = None
    mix: Any = None

    def advance(self, x: np.ndarray, force: np.ndarray, params: ControlParams) -> np.ndarray:
        """(R, N, 4) true states one frame on under the held forces (R, N): :func:`step` for the cart-poles."""
        if self.mix is None:
            return step(x, force, self.half_length, params)
        return self.mix.advance(x, force, self.half_length, params)

    def cost(self, x: np.ndarray, force: np.ndarray, params: ControlParams) -> np.ndarray:
        """(R, N) χ of each plant with its own weights (:func:`instantaneous_cost` for the cart-poles)."""
        if self.q is None:
            return instantaneous_cost(x, force, params)
        f = np.asarray(force, dtype=float)
        return (x * x * self.q).sum(axis=-1) + self.r * f * f

    def failing(self, x: np.ndarray, params: ControlParams) -> np.ndarray:
        """(R, N) bool: outside its failure box now (:func:`failed` for the cart-poles)."""
        if self.box is None:
            return failed(x, params)
        return (np.abs(x) > self.box).any(axis=-1)

    def model(self, n: int):
        """The library plant of subnetwork n (``control_library.LibraryPlant``), None for a cart-pole."""
        return None if self.mix is None else self.mix.models[n]

    def due(self, frame: int) -> np.ndarray:
        """(R, N) bool: the sensor samples in frame ``frame`` (0-based), i.e. frame >= offset
        and (frame - offset) % period == 0."""
        d = frame - self.offset
        return (d >= 0) & (d % self.period == 0)


def draw_plants(params: ControlParams, n_subnets: int, rngs: Sequence[np.random.Generator]) -> PlantSet:
    """Draw the plants of R = len(rngs) lanes; lane r uses only ``rngs[r]``.

    Per lane, in this order: N uniforms for the type (Plant 1 iff u < plant1_probability),
    N uniforms for the offset (floor(u * period)), then an (N, 4) block of uniforms for x0.
    A lane's arrays are therefore the same whatever the batch it is drawn in. With library plants
    (``control.plants``) the same draws make ``control_library.mixed_plants``.
    """
    R = len(rngs)
    N = int(n_subnets)
    u_type = np.empty((R, N))
    u_off = np.empty((R, N))
    x0 = np.empty((R, N, 4))
    a = params.init_range
    for r, rng in enumerate(rngs):  # once per episode, not a hot path
        u_type[r] = rng.random(N)
        u_off[r] = rng.random(N)
        x0[r] = rng.uniform(-a, a, size=(N, 4))
    plant_type = np.where(u_type < params.plant1_probability, 0, 1).astype(np.int64)
    half_length = np.asarray(params.half_lengths, dtype=float)[plant_type]
    period = np.asarray(params.sample_periods, dtype=np.int64)[plant_type]
    if params.plants != _PAPER_PLANTS:
        from netsim.physics import control_library

        if control_library.uses_library(params.plants):
            return control_library.mixed_plants(params, plant_type, u_off, x0, gain_table(params))
    offset = np.minimum(np.floor(u_off * period).astype(np.int64), period - 1)
    gain = gain_table(params)[plant_type]
    return PlantSet(plant_type=plant_type, half_length=half_length, period=period, offset=offset, gain=gain, x0=x0)


# --------------------------------------------------------------------------------------------
# Controller, estimator, costs
# --------------------------------------------------------------------------------------------
def control_force(
    x_hat: np.ndarray, gain: np.ndarray, params: ControlParams = ControlParams(), limit: float | None = None
) -> np.ndarray:
    """F = K (x_ref - x_hat) = -K x_hat with x_ref = 0, clipped to |F| <= max_force (or ``limit``: a
    library plant's input limit).

    x_hat : (R, N, 4) state estimate; gain : (R, N, 4) (or (4,)). Returns (R, N) newtons.
    """
    lim = params.max_force if limit is None else limit
    f = (np.asarray(x_hat, dtype=float) * np.asarray(gain, dtype=float)).sum(axis=-1)
    np.negative(f, out=f)
    np.maximum(f, -lim, out=f)  # np.clip's values (NaN stays NaN), without its wrappers
    return np.minimum(f, lim, out=f)


def predict(
    x_hat: np.ndarray,
    force: np.ndarray,
    half_length: np.ndarray | float,
    params: ControlParams = ControlParams(),
    coefficients: tuple | None = None,
) -> np.ndarray:
    """One frame of the linearised model by Euler: x + tau (A x + B F).

    x_hat : (R, N, 4); force : (R, N) newtons (used as given, no clipping); half_length : (R, N)
    metres (or broadcastable). Returns (R, N, 4). Used by an AP to propagate its last received
    state with the controls sent since. ``coefficients``: ``linear_coefficients(half_length,
    params)`` when the caller keeps them (they are computed here otherwise).
    """
    x = np.asarray(x_hat, dtype=float)
    f = np.asarray(force, dtype=float)
    a12, a32, b1, b3 = linear_coefficients(half_length, params) if coefficients is None else coefficients
    tau = params.frame_s
    shape = x.shape if x.shape[:-1] == f.shape else np.broadcast_shapes(x.shape, f.shape + (4,))
    out = np.empty(shape)
    x0, x1, x2, x3 = x[..., 0], x[..., 1], x[..., 2], x[..., 3]
    o0, o1, o2, o3 = out[..., 0], out[..., 1], out[..., 2], out[..., 3]
    # the operations of x + tau (A x + B F), in place (a + b = b + a exactly)
    np.multiply(x1, tau, out=o0)
    o0 += x0
    np.multiply(x3, tau, out=o2)
    o2 += x2
    bf = b1 * f
    np.multiply(a12, x2, out=o1)
    o1 += bf
    o1 *= tau
    o1 += x1
    np.multiply(b3, f, out=bf)
    np.multiply(a32, x2, out=o3)
    o3 += bf
    o3 *= tau
    o3 += x3
    return out


def instantaneous_cost(x: np.ndarray, force: np.ndarray, params: ControlParams = ControlParams()) -> np.ndarray:
    """chi = x^T Q x + R F^2 (Paper eq. inst_lqrcost). x : (R, N, 4), force : (R, N) -> (R, N)."""
    x = np.asarray(x, dtype=float)
    q = np.asarray(params.q_diag, dtype=float)
    f = np.asarray(force, dtype=float)
    return (x * x * q).sum(axis=-1) + params.r * f * f  # not @: BLAS sums depend on threads


def failed(x: np.ndarray, params: ControlParams = ControlParams()) -> np.ndarray:
    """(R, N) bool: |theta| > fail_angle_deg or |x| > fail_x_m (a metric; the episode goes on)."""
    x = np.asarray(x)
    return (np.abs(x[..., 2]) > math.radians(params.fail_angle_deg)) | (np.abs(x[..., 0]) > params.fail_x_m)


def sensor_reading(x: np.ndarray, noise_u: np.ndarray) -> np.ndarray:
    """Sensor output = true state + noise. x, noise_u : (R, N, 4); noise_u ~ U(-sensor_noise,
    sensor_noise) supplied by the caller (from the episode's sensor-noise stream)."""
    return np.asarray(x, dtype=float) + noise_u


def draw_sensor_noise(
    rngs: Sequence[np.random.Generator],
    n_subnets: int,
    params: ControlParams = ControlParams(),
    out: np.ndarray | None = None,
) -> np.ndarray:
    """(R, N, 4) draws U(-sensor_noise, sensor_noise); lane r uses only ``rngs[r]``.

    ``2 a u - a`` from ``rng.random`` (the same bits as ``rng.uniform(-a, a)``), written into
    ``out`` (R, N, 4) float64 when given (the world's per-frame buffer) and returned.
    """
    if out is None:
        out = np.empty((len(rngs), int(n_subnets), 4))
    for r, rng in enumerate(rngs):
        rng.random(out=out[r])
    return sensor_noise_from_uniforms(out, params)


def sensor_noise_from_uniforms(u: np.ndarray, params: ControlParams = ControlParams()) -> np.ndarray:
    """U[0, 1) draws ``u`` (any shape) turned in place into U(-sensor_noise, sensor_noise) as ``2 a u - a``
    (:func:`draw_sensor_noise`'s arithmetic, for draws taken elsewhere); returns ``u``."""
    a = params.sensor_noise
    u *= 2 * a
    u -= a
    return u
