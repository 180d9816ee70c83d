"""The plant library beyond the paper's cart-poles (issue #26 item 3; docs/MODEL.md §6.5).

A library plant is linear time-invariant with a saturated input: continuous (A, B) with n <= 4
states, discretised exactly (zero-order hold) at the 1 ms frame and given its continuous LQR gain,
both by python-control (``control.c2d``, ``control.lqr``; imported only when a library plant is
built). Its weights are Bryson's (Q_i = c / box_i², R = c / u_limit²) with the scale c that gives it
the paper's Plant 1's expected cost under a perfect channel (:func:`perfect_channel_cost`), so that
costs of different plants compare. States are padded with zeros to the cart-pole's 4, so every array
of the engine keeps its (R, N, 4) shape; the plant of a subnetwork is the same in every lane.

``control.plants`` names them (:func:`assignment`); registry :data:`PLANTS` (``netsim list models``).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg as sl

from netsim.core.errors import UserError
from netsim.core.registry import Registry
from netsim.core.timing import FRAME_S
from netsim.physics.control import ControlParams, PlantSet, gain_table, linearise, step

PLANTS = Registry("plant")
CARTPOLE = "cartpole"  # the paper's mix: Plant 1 with probability control.plant1_probability, per lane
CARTPOLES = {"cartpole1": 0, "cartpole2": 1}  # one of the paper's two, fixed
REFERENCE_FRAMES = 1000  # the horizon of the cost normalisation (the paper's episode)
# the paper's initial range and sensor noise: a library plant's init_box and noise_box are at these
_INIT_UNIT = ControlParams.model_fields["init_range"].default
_NOISE_UNIT = ControlParams.model_fields["sensor_noise"].default


@dataclass(frozen=True)
class PlantSpec:
    """A library plant as written down: continuous x' = A x + B u, |u| <= u_limit.

    states : n labels with units; A : (n, n); B : (n,); box : (n,) failure box (failed when some
    |x_i| > box_i; also Bryson's scale of x_i); u_limit : the input clip (Bryson's scale of u);
    period : sensor period in frames; init_box : (n,) x0 ~ U(-init_box, init_box) at the paper's
    init_range; noise : (n,) sensor noise ~ U(-noise, noise) at the paper's sensor_noise (a quarter
    of init_box, the paper's ratio 0.05 / 0.2, unless given); type_id : 0-based plant_type
    (plants.parquet shows type_id + 1; the cart-poles are 0 and 1).
    """

    name: str
    type_id: int
    states: tuple[str, ...]
    A: tuple[tuple[float, ...], ...]
    B: tuple[float, ...]
    box: tuple[float, ...]
    u_limit: float
    period: int
    init_box: tuple[float, ...]
    noise: tuple[float, ...] | None = None

    @property
    def n(self) -> int:
        return len(self.states)


def _register(builder):
    PLANTS.register(builder.__name__)(builder)
    return builder


@PLANTS.register(CARTPOLE)
def _cartpole() -> None:
    """the paper's cart-poles (plant_type 1, 2): Plant 1 with probability plant1_probability, per lane"""


@PLANTS.register("cartpole1")
def _cartpole1() -> None:
    """the paper's Plant 1 (plant_type 1), in every lane"""


@PLANTS.register("cartpole2")
def _cartpole2() -> None:
    """the paper's Plant 2 (plant_type 2), in every lane"""


@_register
def dc_motor() -> PlantSpec:
    """DC-motor position loop (plant_type 3): (theta, omega), voltage input, every 2 ms

    Reduced (mechanical) model omega' = (-omega + K_m V) / T_m, T_m = 50 ms, K_m = 20 rad/s/V, |V| <= 24 V;
    failed beyond |theta| > 0.5 rad or |omega| > 30 rad/s.
    """
    tm, km = 0.05, 20.0
    return PlantSpec(
        name="dc_motor",
        type_id=2,
        states=("theta [rad]", "omega [rad/s]"),
        A=((0.0, 1.0), (0.0, -1.0 / tm)),
        B=(0.0, km / tm),
        box=(0.5, 30.0),
        u_limit=24.0,
        period=2,
        init_box=(0.1, 0.5),
    )


@_register
def agv() -> PlantSpec:
    """AGV on a rail, a double integrator (plant_type 4): (p, v), force input, every 5 ms

    p'' = F / m, m = 100 kg, |F| <= 500 N; failed beyond |p| > 0.5 m or |v| > 2 m/s.
    """
    mass = 100.0
    return PlantSpec(
        name="agv",
        type_id=3,
        states=("p [m]", "v [m/s]"),
        A=((0.0, 1.0), (0.0, 0.0)),
        B=(0.0, 1.0 / mass),
        box=(0.5, 2.0),
        u_limit=500.0,
        period=5,
        init_box=(0.1, 0.2),
    )


@_register
def quadrotor() -> PlantSpec:
    """quadrotor attitude axis, linearised (plant_type 5): (phi, phi_dot, torque), every 2 ms

    phi'' = tau / I, tau' = (u - tau) / T_mot (motor lag), I = 0.01 kg m², T_mot = 20 ms, |u| <= 0.5 N m;
    failed beyond |phi| > 30°, |phi_dot| > 8 rad/s or |tau| > 0.5 N m.
    """
    inertia, lag = 0.01, 0.02
    return PlantSpec(
        name="quadrotor",
        type_id=4,
        states=("phi [rad]", "phi_dot [rad/s]", "torque [N m]"),
        A=((0.0, 1.0, 0.0), (0.0, 0.0, 1.0 / inertia), (0.0, 0.0, -1.0 / lag)),
        B=(0.0, 0.0, 1.0 / lag),
        box=(math.radians(30.0), 8.0, 0.5),
        u_limit=0.5,
        period=2,
        init_box=(0.1, 0.5, 0.02),
    )


def spec(name: str) -> PlantSpec | None:
    """The spec of a library plant; None for the cart-poles (``control.py``'s physics)."""
    return PLANTS.get(name)()


def library_names() -> list[str]:
    """The registered plants that are not the paper's cart-poles."""
    return [p for p in PLANTS if p != CARTPOLE and p not in CARTPOLES]


# --------------------------------------------------------------------------------------------
# Closed forms
# --------------------------------------------------------------------------------------------
def perfect_channel_cost(
    Ad: np.ndarray, Bd: np.ndarray, K: np.ndarray, q: np.ndarray, r: float, period: int, offset: int, frames: int
) -> np.ndarray:
    """(n, n) matrix P with Σ_t χ_t = x0ᵀ P x0 for the loop under a perfect channel, no noise.

    Ad (n, n), Bd (n,): one frame of the plant; K (n,): u = -K x; q (n,) diagonal of Q; r: R. The
    engine's convention: no force before the first sample at frame ``offset``; then every ``period``
    frames the sensor's state gives u = -K x in the same frame, held until the next sample; χ_t =
    x_{t+1}ᵀ Q x_{t+1} + R u_t² after frame t's step, t = 0 .. frames-1. Over one period the state at
    a sample z maps to M_j z after j frames (M_j = Ad M_{j-1} - Bd K, M_0 = I), costing
    W = Σ_j M_jᵀ Q M_j + R KᵀK; the periods' sum is P = M_pᵀ P M_p + W (solve_discrete_lyapunov),
    truncated after the episode's whole periods, plus the remainder's partial W.
    """
    n = len(Ad)
    Q = np.diag(np.asarray(q, float))
    K = np.asarray(K, float).reshape(1, n)
    Bd = np.asarray(Bd, float).reshape(n, 1)
    total = np.zeros((n, n))
    phi = np.eye(n)
    for _ in range(min(offset, frames)):  # open loop
        phi = Ad @ phi
        total += phi.T @ Q @ phi
    left = frames - offset
    if left <= 0:
        return total
    M, W = np.eye(n), np.zeros((n, n))
    partial = [W]
    for _ in range(period):
        M = Ad @ M - Bd @ K
        W = W + M.T @ Q @ M + r * K.T @ K
        partial.append(W)
    whole, rest = divmod(left, period)
    P = sl.solve_discrete_lyapunov(M.T, W)
    Mn = np.linalg.matrix_power(M, whole)
    return total + phi.T @ (P - Mn.T @ P @ Mn + Mn.T @ partial[rest] @ Mn) @ phi


def expected_cost(P: np.ndarray, init_box, frames: int) -> float:
    """E[x0ᵀ P x0] / frames for x0 ~ U(-init_box, init_box) per component (init_box (n,)): trace(P Σ0) / frames."""
    return float(np.trace(P @ np.diag(np.asarray(init_box, float) ** 2 / 3.0))) / frames


def reference_cost(params: ControlParams) -> float:
    """The paper's Plant 1's expected per-frame cost under a perfect channel, sampled every frame from
    frame 0, over the paper's episode, from U(-0.2, 0.2)^4 (its linearised Euler step): the unit of
    every plant's cost."""
    A, B = linearise(params.half_lengths[0], params)
    K = gain_table(params)[0]
    Ad = np.eye(4) + params.frame_s * A
    Bd = params.frame_s * B[:, 0]
    P = perfect_channel_cost(Ad, Bd, K, np.asarray(params.q_diag), params.r, 1, 0, REFERENCE_FRAMES)
    return expected_cost(P, np.full(4, _INIT_UNIT), REFERENCE_FRAMES)


# --------------------------------------------------------------------------------------------
# Built plants
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class LibraryPlant:
    """A library plant ready to run. Ad (n, n), Bd (n,): the exact ZOH step of one frame; K (n,):
    the LQR gain (u = -K x); q (n,), r: the normalised weights (scale ``scale`` times Bryson's)."""

    spec: PlantSpec
    Ad: np.ndarray
    Bd: np.ndarray
    K: np.ndarray
    q: np.ndarray
    r: float
    scale: float

    @property
    def n(self) -> int:
        return self.spec.n

    def advance(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """(..., n) states one frame on with the force u (...) clipped to ±u_limit (the actuator)."""
        lim = self.spec.u_limit
        u = np.minimum(np.maximum(u, -lim), lim)
        return (x[..., None, :] * self.Ad).sum(axis=-1) + u[..., None] * self.Bd  # not @: BLAS sums vary

    def predict(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """The AP's one-frame prediction of padded states x (R, 4) under u (R,): the exact linear step."""
        out = np.zeros(np.broadcast_shapes(x.shape, u.shape + (4,)))
        n = self.n
        out[..., :n] = (x[..., None, :n] * self.Ad).sum(axis=-1) + np.asarray(u)[..., None] * self.Bd
        return out

    def cost_matrix(self, offset: int, frames: int) -> np.ndarray:
        """(n, n) P of :func:`perfect_channel_cost` for this plant."""
        return perfect_channel_cost(self.Ad, self.Bd, self.K, self.q, self.r, self.spec.period, offset, frames)


@functools.lru_cache(maxsize=32)
def build(name: str, params: ControlParams) -> LibraryPlant:
    """The library plant ``name``: python-control's ZOH step and LQR, its normalised weights."""
    import control as ct  # python-control: only when a library plant is built (its import costs 1-2 s)

    s = spec(name)
    if s is None:
        raise ValueError(f"{name!r} is a cart-pole, not a library plant")
    n = s.n
    A = np.asarray(s.A, float)
    B = np.asarray(s.B, float).reshape(n, 1)
    q_b = 1.0 / np.asarray(s.box, float) ** 2  # Bryson's rule
    r_b = 1.0 / s.u_limit**2
    sys = ct.ss(A, B, np.eye(n), np.zeros((n, 1)))
    K, _, _ = ct.lqr(sys, np.diag(q_b), np.array([[r_b]]))  # invariant to the scale of (Q, R)
    K = np.asarray(K, float).reshape(n)
    d = ct.c2d(sys, FRAME_S, "zoh")
    Ad, Bd = np.asarray(d.A, float), np.asarray(d.B, float).reshape(n)
    M = np.eye(n)
    for _ in range(s.period):  # the loop over one sampling period: it must settle
        M = Ad @ M - Bd[:, None] @ K[None, :]
    if np.max(np.abs(np.linalg.eigvals(M))) >= 1:
        raise ValueError(f"plant {name!r}: its LQR loop is unstable at its sampling period")
    raw = LibraryPlant(s, Ad, Bd, K, q_b, r_b, 1.0)
    own = expected_cost(raw.cost_matrix(0, REFERENCE_FRAMES), s.init_box, REFERENCE_FRAMES)
    c = reference_cost(params) / own
    if not (math.isfinite(c) and c >= 0):
        raise UserError(
            f"control.plants: {name}'s cost scale is {c} (the cart-pole Plant 1's reference cost is not finite)"
        )
    for a in (Ad, Bd, K):
        a.flags.writeable = False
    q = q_b * c
    q.flags.writeable = False
    return LibraryPlant(s, Ad, Bd, K, q, r_b * c, c)


# --------------------------------------------------------------------------------------------
# Assignment and the mixed plant set
# --------------------------------------------------------------------------------------------
def assignment(plants, n_subnets: int) -> list[str]:
    """The plant name of each subnetwork from ``control.plants``: a list is assigned cyclically
    (subnet n gets entry n mod its length); a mapping (pairs (subnet, plant)) names some subnets, the
    others get the paper's cart-poles. With several devices per subnetwork (``deployment.devices_per_subnet``)
    the same rules run over the devices d = n M + m (``n_subnets`` is then N M)."""
    if plants and isinstance(plants[0], str):
        return [plants[n % len(plants)] for n in range(n_subnets)]
    named = dict(plants)
    return [named.get(n, CARTPOLE) for n in range(n_subnets)]


def uses_library(plants) -> bool:
    """Whether ``control.plants`` names anything but the paper's draw (then :func:`mixed_plants`)."""
    names = plants if plants and isinstance(plants[0], str) else [p for _, p in plants]
    return any(p != CARTPOLE for p in names)


@dataclass(frozen=True)
class Mix:
    """What a mixed plant set knows besides its (R, N[, 4]) arrays (the same in every lane):
    ``names`` (N,) the plant of each subnetwork; ``cart`` the columns of the cart-poles;
    ``groups`` (plant, columns) per library plant used; ``models`` (N,) the LibraryPlant or None."""

    names: tuple[str, ...]
    cart: np.ndarray
    groups: tuple[tuple[LibraryPlant, np.ndarray], ...]
    models: tuple[LibraryPlant | None, ...]

    def advance(self, x: np.ndarray, force: np.ndarray, half_length: np.ndarray, params: ControlParams) -> np.ndarray:
        """(R, N, 4) states one frame on: the cart-poles by ``control.step``, the others exactly."""
        out = np.zeros_like(x)
        c = self.cart
        if len(c):
            out[:, c] = step(x[:, c], force[:, c], half_length[:, c], params)
        for plant, cols in self.groups:
            out[:, cols, : plant.n] = plant.advance(x[:, cols, : plant.n], force[:, cols])
        return out


def mixed_plants(
    params: ControlParams, plant_type: np.ndarray, u_off: np.ndarray, x0: np.ndarray, cart_gains: np.ndarray
) -> PlantSet:
    """The PlantSet of a run with library plants, from the draws of ``control.draw_plants``
    (plant_type (R, N) by plant1_probability, u_off (R, N) uniforms, x0 (R, N, 4) ~ U(-init_range,
    init_range)): a cart-pole subnetwork gets exactly what it would in a run of cart-poles only."""
    R, N = plant_type.shape
    names = assignment(params.plants, N)
    ptype = plant_type.copy()
    half = np.full((R, N), np.nan)
    period = np.empty((R, N), np.int64)
    gain = np.zeros((R, N, 4))
    x_init = np.zeros((R, N, 4))
    q = np.zeros((R, N, 4))
    r = np.empty((R, N))
    box = np.full((R, N, 4), np.inf)
    noise = np.zeros((R, N, 4))
    models: list[LibraryPlant | None] = []
    cart: list[int] = []
    cols_of: dict[str, tuple[LibraryPlant, list[int]]] = {}
    for n, name in enumerate(names):
        if name == CARTPOLE or name in CARTPOLES:
            if name in CARTPOLES:
                ptype[:, n] = CARTPOLES[name]
            t = ptype[:, n]
            half[:, n] = np.asarray(params.half_lengths)[t]
            period[:, n] = np.asarray(params.sample_periods)[t]
            gain[:, n] = cart_gains[t]
            x_init[:, n] = x0[:, n]
            q[:, n] = params.q_diag
            r[:, n] = params.r
            box[:, n, 0] = params.fail_x_m
            box[:, n, 2] = math.radians(params.fail_angle_deg)
            noise[:, n] = 1.0
            cart.append(n)
            models.append(None)
            continue
        p = build(name, params)
        k, s = p.n, p.spec
        ptype[:, n] = s.type_id
        period[:, n] = s.period
        gain[:, n, :k] = p.K
        x_init[:, n, :k] = x0[:, n, :k] * (np.asarray(s.init_box) / _INIT_UNIT)
        q[:, n, :k] = p.q
        r[:, n] = p.r
        box[:, n, :k] = s.box
        noise[:, n, :k] = np.asarray(s.noise if s.noise is not None else np.asarray(s.init_box) / 4) / _NOISE_UNIT
        models.append(p)
        cols_of.setdefault(name, (p, []))[1].append(n)
    offset = np.minimum(np.floor(u_off * period).astype(np.int64), period - 1)
    mix = Mix(
        names=tuple(names),
        cart=np.asarray(cart, np.int64),
        groups=tuple((p, np.asarray(c, np.int64)) for p, c in cols_of.values()),
        models=tuple(models),
    )
    return PlantSet(
        plant_type=ptype,
        half_length=half,
        period=period,
        offset=offset,
        gain=gain,
        x0=x_init,
        q=q,
        r=r,
        box=box,
        noise_scale=noise,
        mix=mix,
    )
