"""Factory, subnetwork drop and AP mobility (Paper: Deployment Settings; docs/MODEL.md §2, §3, §11).

Every array carries a leading replication axis R ("lanes"). Lane r draws only from its own
generator ``rngs[r]``, so lane r's world is bit-identical whether it runs alone (R = 1) or as one
lane of a larger batch. Positions are 2-D, in metres, with the factory spanning
``[0, factory_size_m]^2``.

A subnetwork is an AP (the controller) with M = ``devices_per_subnet`` sensor-actuator pairs (the
paper: M = 1). Devices move rigidly with their AP: ``position = ap + offset`` with a fixed per-episode
offset.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Annotated

import numpy as np
from pydantic import Field, field_validator, model_validator

from netsim.core.registry import Registry
from netsim.core.schema import Section, field_error, increasing
from netsim.core.timing import FRAME_S

MOBILITY = Registry("mobility model", builtins=("netsim.physics.deployment",))  # rrwp, centre_drift (below)

__all__ = [
    "DeploymentParams",
    "Deployment",
    "drop",
    "MOBILITY",
    "RestrictedRandomWaypoint",
    "CentreDrift",
]


class DeploymentParams(Section):
    """Scenario section ``deployment``: the drop and the AP mobility (paper's Table "Simulation
    parameters"; docs/MODEL.md §2, §3). ``mobility`` names a model in ``MOBILITY``."""

    n_subnets: int = Field(15, gt=0, description="number of subnetworks N")
    devices_per_subnet: int = Field(
        1, ge=1, le=64, description="sensor-actuator pairs M per subnetwork, each closing its own plant's loop"
    )
    factory_size_m: float = Field(
        30.0, gt=0, le=10_000, description="side of the square factory hall", json_schema_extra={"unit": "m"}
    )
    subnet_radius_m: float = Field(
        2.0, gt=0, le=1000, description="subnetwork radius; devices lie within it", json_schema_extra={"unit": "m"}
    )
    device_distance_m: tuple[float, float] = Field(
        (1.0, 2.0), description="(min, max) AP-device distance, drawn uniformly", json_schema_extra={"unit": "m"}
    )
    speed_mps: float = Field(3.0, ge=0, le=1e6, description="AP speed", json_schema_extra={"unit": "m/s"})
    waypoint_range_m: tuple[float, float] = Field(
        (2.0, 28.0),
        description="(lo, hi) per coordinate of the waypoints and initial AP positions",
        json_schema_extra={"unit": "m"},
    )
    mobility: Annotated[str, MOBILITY.known] = Field("rrwp", description="mobility model (a name in MOBILITY)")
    drift_target_m: tuple[float, float] = Field(
        (15.0, 15.0), description="centre-drift mobility: the point the APs head for", json_schema_extra={"unit": "m"}
    )
    drift_clamp_m: tuple[float, float] = Field(
        (2.0, 26.0),
        description="centre-drift mobility: per-coordinate clamp interval (checked against the hall only with "
        "mobility centre_drift)",
        json_schema_extra={"unit": "m"},
    )
    min_ap_distance_m: float = Field(
        0.0,
        ge=0,
        le=10_000,
        description="minimum distance between any two APs, kept by the drop and by mobility (0: none, as in the paper)",
        json_schema_extra={"unit": "m"},
    )

    @field_validator("drift_target_m")
    @classmethod
    def _target_bounded(cls, v: tuple[float, float]) -> tuple[float, float]:
        if max(abs(c) for c in v) > 10_000:
            raise ValueError(f"each coordinate must be within ±10000 m, got {list(v)}")
        return v

    @field_validator("drift_clamp_m")
    @classmethod
    def _clamp_increasing(cls, v: tuple[float, float]) -> tuple[float, float]:
        if v[0] < 0:
            raise ValueError(f"[{v[0]}, {v[1]}] reaches below 0 (coordinates in the hall are >= 0)")
        return increasing(v, "drift_clamp_m")

    @field_validator("device_distance_m")
    @classmethod
    def _distance_interval(cls, v: tuple[float, float]) -> tuple[float, float]:
        if not 0.0 <= v[0] <= v[1]:
            raise ValueError(f"need 0 <= min <= max, got {list(v)}")
        return v

    @field_validator("waypoint_range_m")
    @classmethod
    def _waypoint_interval(cls, v: tuple[float, float]) -> tuple[float, float]:
        if not 0.0 <= v[0] < v[1]:
            raise ValueError(f"need 0 <= lo < hi, got {list(v)}")
        return v

    @model_validator(mode="after")
    def _inside(self) -> DeploymentParams:
        if self.device_distance_m[1] > self.subnet_radius_m:
            raise field_error(
                "device_distance_m",
                f"max {self.device_distance_m[1]} is beyond subnet_radius_m = {self.subnet_radius_m}",
            )
        if self.waypoint_range_m[1] > self.factory_size_m:
            raise field_error(
                "waypoint_range_m",
                f"hi {self.waypoint_range_m[1]} is outside the hall (factory_size_m = {self.factory_size_m})",
            )
        lo, hi = self.drift_clamp_m
        if getattr(MOBILITY.get(self.mobility), "uses_drift_clamp", False) and hi > self.factory_size_m:
            raise field_error("drift_clamp_m", f"[{lo}, {hi}] is not inside the hall [0, {self.factory_size_m}]")
        cover = self.separation_cover()
        if cover > MAX_SEPARATION_COVER:
            raise field_error(
                "min_ap_distance_m",
                f"{self.min_ap_distance_m} m cannot be kept between {self.n_subnets} APs in the drop area "
                f"(discs of that diameter would cover {cover:.0%} of it; at most {MAX_SEPARATION_COVER:.0%})",
            )
        return self

    def separation_cover(self) -> float:
        """Fraction of the drop area (the waypoint square grown by d/2 on each side) that N discs of
        diameter d = ``min_ap_distance_m`` cover: N pi d^2 / 4 / (s + d)^2, s the waypoint range."""
        d = self.min_ap_distance_m
        side = self.waypoint_range_m[1] - self.waypoint_range_m[0]
        return self.n_subnets * np.pi * d * d / 4.0 / (side + d) ** 2

    @property
    def frame_s(self) -> float:
        """Mobility update period (s): one frame."""
        return FRAME_S

    @property
    def step_m(self) -> float:
        """Distance an AP travels in one frame (m): 3 m/s x 1 ms = 3 mm."""
        return self.speed_mps * self.frame_s


@dataclass
class Deployment:
    """One drop of N subnetworks in each of R lanes.

    ap0: (R, N, 2) initial AP positions (m).
    sensor_offset, actuator_offset: (R, N, 2) device position relative to its AP (m), fixed for
    the episode (devices move rigidly with the AP): the first pair of each subnetwork.
    sensor_offsets, actuator_offsets: (R, N, M, 2) m every pair's offsets (pair 0 is the one above);
    None means M = 1.
    """

    ap0: np.ndarray
    sensor_offset: np.ndarray
    actuator_offset: np.ndarray
    sensor_offsets: np.ndarray | None = None
    actuator_offsets: np.ndarray | None = None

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

    @property
    def n_devices(self) -> int:
        """M, the sensor-actuator pairs per subnetwork."""
        return 1 if self.sensor_offsets is None else self.sensor_offsets.shape[2]

    def sensors(self, ap: np.ndarray) -> np.ndarray:
        """Positions (R, N, M, 2) m of every subnetwork's M sensors for AP positions ``ap`` (R, N, 2) m."""
        off = self.sensor_offset[:, :, None] if self.sensor_offsets is None else self.sensor_offsets
        return ap[:, :, None] + off

    def actuators(self, ap: np.ndarray) -> np.ndarray:
        """Positions (R, N, M, 2) m of every subnetwork's M actuators for AP positions ``ap`` (R, N, 2) m."""
        off = self.actuator_offset[:, :, None] if self.actuator_offsets is None else self.actuator_offsets
        return ap[:, :, None] + off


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
    actuator angle, actuator distance. With ``min_ap_distance_m`` = d > 0, AP i (in order) is then
    redrawn from the lane's generator while it lies closer than d to an AP before it. With M =
    ``devices_per_subnet`` > 1 pairs, pairs 1 .. M-1 come after that from one (N, M - 1, 4) block per
    lane (sensor angle, sensor distance, actuator angle, actuator distance), so pair 0 and every draw
    before it are those of M = 1.
    """
    u = _uniform_lanes(rngs, (params.n_subnets, 6))
    lo, hi = params.waypoint_range_m
    dmin, dmax = params.device_distance_m
    ap0 = lo + (hi - lo) * u[..., 0:2]
    if params.min_ap_distance_m > 0:
        _separate(ap0, params, rngs)
    sensor = _polar_offset(u[..., 2], u[..., 3], dmin, dmax)
    actuator = _polar_offset(u[..., 4], u[..., 5], dmin, dmax)
    M = params.devices_per_subnet
    if M == 1:
        return Deployment(ap0=ap0, sensor_offset=sensor, actuator_offset=actuator)
    v = _uniform_lanes(rngs, (params.n_subnets, M - 1, 4))
    sensors = np.concatenate([sensor[:, :, None], _polar_offset(v[..., 0], v[..., 1], dmin, dmax)], axis=2)
    actuators = np.concatenate([actuator[:, :, None], _polar_offset(v[..., 2], v[..., 3], dmin, dmax)], axis=2)
    return Deployment(ap0, sensor, actuator, sensors, actuators)


# A separation is refused when its discs would cover more than this share of the drop area: random
# sequential drawing jams near 54.7% (random sequential adsorption of discs), so 40% keeps the
# redraws of ``drop`` few and the blocked steps of mobility rare.
MAX_SEPARATION_COVER = 0.40
MAX_REDRAWS = 100_000


def _too_close(points: np.ndarray, others: np.ndarray, d: float, same_aps: bool = True) -> np.ndarray:
    """(..., M) bool: point m of ``points`` (..., M, 2) is closer than ``d`` to a point of ``others``
    (..., K, 2); with ``same_aps`` (K = M, index m is the same AP in both) AP m's own point is ignored."""
    gap = np.linalg.norm(points[..., :, None, :] - others[..., None, :, :], axis=-1)
    if same_aps:
        idx = np.arange(gap.shape[-1])
        gap[..., idx, idx] = np.inf
    return (gap < d).any(axis=-1)


def _separate(ap0: np.ndarray, params: DeploymentParams, rngs: Sequence[np.random.Generator]) -> None:
    """Redraw APs in place until every pair is ``min_ap_distance_m`` apart: AP i (in order) is redrawn
    uniformly in the waypoint square from lane r's generator while it is too close to an AP j < i."""
    d = params.min_ap_distance_m
    lo, hi = params.waypoint_range_m
    for r, g in enumerate(rngs):
        for i in range(1, ap0.shape[1]):
            for _ in range(MAX_REDRAWS):
                if not _too_close(ap0[r, i : i + 1], ap0[r, :i], d, same_aps=False).any():
                    break
                ap0[r, i] = lo + (hi - lo) * g.random(2)
            else:  # pragma: no cover - the cover check keeps this out of reach
                raise ValueError(f"could not keep APs {d} m apart after {MAX_REDRAWS} redraws")


class _Mobility:
    """Common state of a mobility model: ``ap`` (R, N, 2) current AP positions (m).

    Constructed as ``Model(params, deployment, rngs)`` with the "mobility" streams (one generator
    per lane); ``step()`` advances one frame and returns the new (R, N, 2) positions (a new array
    each frame, so earlier positions handed out stay valid).
    """

    def __init__(self, params: DeploymentParams, deployment: Deployment, rngs: Sequence[np.random.Generator]):
        if len(rngs) != deployment.n_lanes:
            raise ValueError(f"{len(rngs)} generators for {deployment.n_lanes} lanes")
        self.params = params
        self.rngs = list(rngs)
        self.ap = np.array(deployment.ap0, dtype=np.float64, copy=True)

    def step(self) -> np.ndarray:  # pragma: no cover - abstract
        raise NotImplementedError

    def _blocked(self, proposed: np.ndarray) -> np.ndarray | None:
        """(R, N) bool: the APs whose step to ``proposed`` (R, N, 2) would come closer than
        ``min_ap_distance_m`` to another AP's current or proposed position (None without a separation).
        Blocked APs stay where they are, so every pair stays apart: two APs that both move were checked
        against each other's new positions, a mover against a blocked AP's current one."""
        d = self.params.min_ap_distance_m
        if d <= 0:
            return None
        return _too_close(proposed, proposed, d) | _too_close(proposed, self.ap, d)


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
        blocked = self._blocked(ap)
        if blocked is not None and blocked.any():
            ap[blocked] = self.ap[blocked]
            for r in np.flatnonzero(blocked.any(axis=1)):  # a blocked AP waits and turns to a new waypoint
                idx = np.flatnonzero(blocked[r])
                self.waypoint[r, idx] = self._scale(self.rngs[r].random((idx.size, 2)))
        self.ap = ap
        return ap


@MOBILITY.register("centre_drift")
class CentreDrift(_Mobility):
    """The authors'-code mobility (docs/MODEL.md §11): each AP heads in a straight line at ``speed_mps``
    for ``drift_target_m`` (its heading is fixed at the start, so it passes through the target and
    keeps going); whenever a coordinate leaves ``drift_clamp_m`` it is clamped into it and a new
    heading is drawn uniformly in [0, 2 pi) from the lane's generator (in AP order).

    ``velocity``: (R, N, 2) displacement per frame (m). No draws in the constructor (the initial
    heading is deterministic); an AP exactly on the target starts along +x.
    """

    uses_drift_clamp = True  # ``drift_clamp_m`` is checked against the hall only for this model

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
        blocked = self._blocked(ap)
        if blocked is not None and blocked.any():
            ap[blocked] = self.ap[blocked]
            for r in np.flatnonzero(blocked.any(axis=1)):  # a blocked AP waits and turns to a new heading
                idx = np.flatnonzero(blocked[r])
                theta = 2.0 * np.pi * self.rngs[r].random(idx.size)
                self.velocity[r, idx, 0] = self.params.step_m * np.cos(theta)
                self.velocity[r, idx, 1] = self.params.step_m * np.sin(theta)
        self.ap = ap
        return ap
