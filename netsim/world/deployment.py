"""Factory, subnetwork drop and AP mobility (Paper: Deployment Settings; DESIGN §6, §6b).

Every array carries a leading replication axis R ("lanes"). Lane r draws only from its own
generator ``rngs[r]``, so lane r's world is bit-identical whether it runs alone (R = 1) or as one
lane of a larger batch. Positions are 2-D, in metres, with the factory spanning
``[0, factory_size_m]^2``.

A subnetwork is an AP (the controller) with one sensor (UL device) and one actuator (DL device).
Devices move rigidly with their AP: ``position = ap + offset`` with a fixed per-episode offset.
"""
from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from netsim.registry import Registry

__all__ = [
    "DeploymentParams",
    "Deployment",
    "drop",
    "MOBILITY",
    "RestrictedRandomWaypoint",
    "CentreDrift",
]


@dataclass(frozen=True)
class DeploymentParams:
    """Deployment and mobility parameters (paper's Table "Simulation parameters").

    n_subnets: N subnetworks. factory_size_m: side of the square factory (m).
    subnet_radius_m: subnetwork radius (m); devices lie within it.
    device_distance_m: (min, max) AP-device distance (m), drawn uniformly.
    speed_mps: AP speed (m/s). waypoint_range_m: (lo, hi) of the restricted random waypoints and of
    the initial AP positions, per coordinate (m). frame_s: mobility update period (s).
    drift_target_m, drift_clamp_m: the authors'-code centre-drift model (DESIGN §6b): target point
    (m) and per-coordinate clamp interval (m).
    """

    n_subnets: int = 15
    factory_size_m: float = 30.0
    subnet_radius_m: float = 2.0
    device_distance_m: tuple[float, float] = (1.0, 2.0)
    speed_mps: float = 3.0
    waypoint_range_m: tuple[float, float] = (2.0, 28.0)
    frame_s: float = 1e-3
    drift_target_m: tuple[float, float] = (15.0, 15.0)
    drift_clamp_m: tuple[float, float] = (2.0, 26.0)

    def __post_init__(self) -> None:
        dmin, dmax = self.device_distance_m
        lo, hi = self.waypoint_range_m
        if self.n_subnets < 1:
            raise ValueError("n_subnets must be >= 1")
        if not 0.0 <= dmin <= dmax <= self.subnet_radius_m:
            raise ValueError("need 0 <= device_distance_m[0] <= [1] <= subnet_radius_m")
        if not 0.0 <= lo < hi <= self.factory_size_m:
            raise ValueError("waypoint_range_m must be an interval inside the factory")
        if self.drift_clamp_m[0] >= self.drift_clamp_m[1]:
            raise ValueError("drift_clamp_m must be an increasing interval")
        if self.speed_mps < 0 or self.frame_s <= 0:
            raise ValueError("speed_mps must be >= 0 and frame_s > 0")

    @property
    def step_m(self) -> float:
        """Distance an AP travels in one frame (m): 3 m/s x 1 ms = 3 mm."""
        return self.speed_mps * self.frame_s


@dataclass
class Deployment:
    """One drop of N subnetworks in each of R lanes.

    ap0: (R, N, 2) initial AP positions (m).
    sensor_offset, actuator_offset: (R, N, 2) device position relative to its AP (m), fixed for
    the episode (devices move rigidly with the AP).
    """

    ap0: np.ndarray
    sensor_offset: np.ndarray
    actuator_offset: np.ndarray

    @property
    def n_lanes(self) -> int:
        return self.ap0.shape[0]

    @property
    def n_subnets(self) -> int:
        return self.ap0.shape[1]

    def sensor(self, ap: np.ndarray) -> np.ndarray:
        """Sensor positions (R, N, 2) m for AP positions ``ap`` (R, N, 2) m."""
        return ap + self.sensor_offset

    def actuator(self, ap: np.ndarray) -> np.ndarray:
        """Actuator positions (R, N, 2) m for AP positions ``ap`` (R, N, 2) m."""
        return ap + self.actuator_offset


def _uniform_lanes(rngs: Sequence[np.random.Generator], shape: tuple[int, ...]) -> np.ndarray:
    """(R, *shape) float64 U[0, 1) draws; lane r from ``rngs[r]`` only."""
    out = np.empty((len(rngs), *shape))
    for r, g in enumerate(rngs):
        g.random(out=out[r])
    return out


def _polar_offset(angle_u: np.ndarray, dist_u: np.ndarray, dmin: float, dmax: float) -> np.ndarray:
    """Offsets (..., 2) m at angle 2 pi u_a and distance dmin + (dmax - dmin) u_d."""
    angle = 2.0 * np.pi * angle_u
    dist = dmin + (dmax - dmin) * dist_u
    return np.stack([dist * np.cos(angle), dist * np.sin(angle)], axis=-1)


def drop(params: DeploymentParams, rngs: Sequence[np.random.Generator]) -> Deployment:
    """Drop N subnetworks per lane ("deployment" streams, one generator per lane).

    APs: uniform in ``waypoint_range_m^2``. Sensor and actuator: each at a uniform angle and a
    distance uniform in ``device_distance_m`` from its AP (uniform in distance, not in area).
    Per lane the draws are one (N, 6) block of U[0, 1): AP x, AP y, sensor angle, sensor distance,
    actuator angle, actuator distance.
    """
    u = _uniform_lanes(rngs, (params.n_subnets, 6))
    lo, hi = params.waypoint_range_m
    dmin, dmax = params.device_distance_m
    ap0 = lo + (hi - lo) * u[..., 0:2]
    sensor = _polar_offset(u[..., 2], u[..., 3], dmin, dmax)
    actuator = _polar_offset(u[..., 4], u[..., 5], dmin, dmax)
    return Deployment(ap0=ap0, sensor_offset=sensor, actuator_offset=actuator)


MOBILITY = Registry("mobility model")


class _Mobility:
    """Common state of a mobility model: ``ap`` (R, N, 2) current AP positions (m).

    Constructed as ``Model(params, deployment, rngs)`` with the "mobility" streams (one generator
    per lane); ``step()`` advances one frame and returns the new (R, N, 2) positions (a new array
    each frame, so earlier positions handed out stay valid).
    """

    def __init__(
        self, params: DeploymentParams, deployment: Deployment, rngs: Sequence[np.random.Generator]
    ):
        if len(rngs) != deployment.n_lanes:
            raise ValueError(f"{len(rngs)} generators for {deployment.n_lanes} lanes")
        self.params = params
        self.rngs = list(rngs)
        self.ap = np.array(deployment.ap0, dtype=np.float64, copy=True)

    def step(self) -> np.ndarray:  # pragma: no cover - abstract
        raise NotImplementedError


@MOBILITY.register("rrwp")
class RestrictedRandomWaypoint(_Mobility):
    """Restricted random waypoint (paper): each AP moves straight at ``speed_mps`` towards its
    waypoint, drawn uniformly in ``waypoint_range_m^2``, and draws a new one on arrival.

    Arrival: when the remaining distance is at most one frame's travel (``step_m``), the AP stops
    exactly on the waypoint for that frame and the leftover distance (< 3 mm) is dropped; the
    new waypoint is drawn in the same frame and the AP starts towards it in the next frame.
    ``waypoint``: (R, N, 2) current targets (m). Lane r draws its new waypoints from ``rngs[r]``
    in AP order, only when one of its APs arrives.
    """

    def __init__(self, params, deployment, rngs):
        super().__init__(params, deployment, rngs)
        self.waypoint = self._scale(_uniform_lanes(self.rngs, self.ap.shape[1:]))

    def _scale(self, u: np.ndarray) -> np.ndarray:
        lo, hi = self.params.waypoint_range_m
        return lo + (hi - lo) * u

    def step(self) -> np.ndarray:
        """Advance one frame; returns the new AP positions (R, N, 2) m."""
        delta = self.waypoint - self.ap
        dist = np.hypot(delta[..., 0], delta[..., 1])
        step = self.params.step_m
        arrived = dist <= step
        frac = np.divide(step, dist, out=np.ones_like(dist), where=~arrived)
        ap = self.ap + delta * frac[..., None]
        if arrived.any():
            ap[arrived] = self.waypoint[arrived]
            for r in np.flatnonzero(arrived.any(axis=1)):
                idx = np.flatnonzero(arrived[r])
                u = self.rngs[r].random((idx.size, 2))
                self.waypoint[r, idx] = self._scale(u)
        self.ap = ap
        return ap


@MOBILITY.register("centre_drift")
class CentreDrift(_Mobility):
    """The authors'-code mobility (DESIGN §6b): each AP heads in a straight line at ``speed_mps``
    for ``drift_target_m`` (its heading is fixed at the start, so it passes through the target and
    keeps going); whenever a coordinate leaves ``drift_clamp_m`` it is clamped into it and a new
    heading is drawn uniformly in [0, 2 pi) from the lane's generator (in AP order).

    ``velocity``: (R, N, 2) displacement per frame (m). No draws in the constructor (the initial
    heading is deterministic); an AP exactly on the target starts along +x.
    """

    def __init__(self, params, deployment, rngs):
        super().__init__(params, deployment, rngs)
        heading = np.asarray(params.drift_target_m, dtype=np.float64) - self.ap
        norm = np.hypot(heading[..., 0], heading[..., 1])
        unit = np.zeros_like(heading)
        unit[..., 0] = 1.0
        np.divide(heading, norm[..., None], out=unit, where=norm[..., None] > 0)
        self.velocity = params.step_m * unit

    def step(self) -> np.ndarray:
        """Advance one frame; returns the new AP positions (R, N, 2) m."""
        lo, hi = self.params.drift_clamp_m
        ap = self.ap + self.velocity
        out = ((ap < lo) | (ap > hi)).any(axis=-1)
        if out.any():
            np.clip(ap, lo, hi, out=ap)
            for r in np.flatnonzero(out.any(axis=1)):
                idx = np.flatnonzero(out[r])
                theta = 2.0 * np.pi * self.rngs[r].random(idx.size)
                self.velocity[r, idx, 0] = self.params.step_m * np.cos(theta)
                self.velocity[r, idx, 1] = self.params.step_m * np.sin(theta)
        self.ap = ap
        return ap
