"""Deployment drop and mobility: geometry, speeds, bounds, determinism across batch sizes."""

from __future__ import annotations

import numpy as np
import pytest

from netsim.core.rng import lane_streams
from netsim.physics.deployment import (
    MOBILITY,
    CentreDrift,
    DeploymentParams,
    RestrictedRandomWaypoint,
    drop,
)


def world(seed, episodes, mobility="rrwp", **params):
    p = DeploymentParams(**params)
    dep = drop(p, lane_streams(seed, episodes, "deployment"))
    mob = MOBILITY.get(mobility)(p, dep, lane_streams(seed, episodes, "mobility"))
    return p, dep, mob


def test_registry_names():
    assert MOBILITY.get("rrwp") is RestrictedRandomWaypoint
    assert MOBILITY.get("centre_drift") is CentreDrift


def test_drop_geometry():
    p, dep, _ = world(1, range(200))
    assert dep.ap0.shape == dep.sensor_offset.shape == dep.actuator_offset.shape == (200, 15, 2)
    assert dep.ap0.min() >= 2.0 and dep.ap0.max() <= 28.0
    # APs uniform in [2, 28]^2: mean 15, variance 26^2 / 12
    assert dep.ap0.mean() == pytest.approx(15.0, abs=0.2)
    assert dep.ap0.var() == pytest.approx(26.0**2 / 12, rel=0.03)
    for off in (dep.sensor_offset, dep.actuator_offset):
        dist = np.linalg.norm(off, axis=-1)
        assert dist.min() >= 1.0 and dist.max() <= 2.0
        assert dist.mean() == pytest.approx(1.5, abs=0.01)  # uniform in distance
        angle = np.arctan2(off[..., 1], off[..., 0])
        assert np.abs(np.mean(np.exp(1j * angle))) < 0.03  # uniform angle
    # sensor and actuator are placed independently
    assert not np.allclose(dep.sensor_offset, dep.actuator_offset)
    ap = dep.ap0 + 1.0
    np.testing.assert_allclose(dep.sensor(ap) - ap, dep.sensor_offset)
    np.testing.assert_allclose(dep.actuator(ap) - ap, dep.actuator_offset)


def test_params_validation():
    with pytest.raises(ValueError):
        DeploymentParams(device_distance_m=(1.0, 3.0))  # beyond the 2 m radius
    with pytest.raises(ValueError):
        DeploymentParams(waypoint_range_m=(2.0, 31.0))
    assert DeploymentParams().step_m == pytest.approx(3e-3)


def test_rrwp_speed_until_waypoint():
    p, dep, mob = world(2, range(4))
    np.testing.assert_array_equal(mob.ap, dep.ap0)
    wp0 = mob.waypoint.copy()
    assert wp0.min() >= 2.0 and wp0.max() <= 28.0
    prev = mob.ap
    for _ in range(200):
        ap = mob.step()
        step = np.linalg.norm(ap - prev, axis=-1)
        moving = np.all(mob.waypoint == wp0, axis=-1)  # no arrival yet
        np.testing.assert_allclose(step[moving], 3e-3, rtol=1e-9)
        # straight towards the waypoint
        cos = np.sum((ap - prev) * (wp0 - prev), axis=-1) / (step * np.linalg.norm(wp0 - prev, axis=-1))
        np.testing.assert_allclose(cos[moving], 1.0, atol=1e-9)
        prev = ap


def test_rrwp_constant_speed_across_waypoints():
    # 3 cm per frame: several waypoint legs per AP in 2000 frames
    p, dep, mob = world(7, range(4), speed_mps=30.0)
    prev, arrivals = mob.ap, 0
    for _ in range(2000):
        wp = mob.waypoint.copy()
        ap = mob.step()
        step = np.linalg.norm(ap - prev, axis=-1)
        arrived = np.any(mob.waypoint != wp, axis=-1)
        np.testing.assert_allclose(step[~arrived], 0.03, rtol=1e-9)
        assert np.all(step[arrived] <= 0.03 + 1e-12)  # arrives only when within one frame
        np.testing.assert_array_equal(ap[arrived], wp[arrived])
        arrivals += arrived.sum()
        prev = ap
    assert arrivals > 4 * 15 * 3


def test_rrwp_arrivals_stay_inside_and_redraw():
    # 30 m per frame: an AP crosses the factory in one frame, so it arrives every frame or two
    p, dep, mob = world(3, range(6), speed_mps=30e3)
    arrivals, seen = 0, []
    for _ in range(300):
        wp = mob.waypoint.copy()
        ap = mob.step()
        assert ap.min() >= 2.0 and ap.max() <= 28.0
        arrived = np.any(mob.waypoint != wp, axis=-1)
        np.testing.assert_array_equal(ap[arrived], wp[arrived])  # stops on the waypoint
        arrivals += arrived.sum()
        seen.append(mob.waypoint[arrived])
    assert arrivals > 6 * 15 * 100
    wps = np.concatenate(seen)
    assert wps.min() >= 2.0 and wps.max() <= 28.0
    assert wps.mean() == pytest.approx(15.0, abs=0.3)


def test_rrwp_stays_inside_at_paper_speed():
    _, dep, mob = world(4, range(8))
    wp0 = mob.waypoint.copy()
    lo, hi = dep.ap0.min(), dep.ap0.max()
    for _ in range(3000):
        ap = mob.step()
        lo, hi = min(lo, ap.min()), max(hi, ap.max())
    assert lo >= 2.0 and hi <= 28.0
    assert np.any(mob.waypoint != wp0)  # some APs reached their first waypoint in 3 s


def test_centre_drift_heads_for_centre_then_clamps():
    p, dep, mob = world(5, range(8), mobility="centre_drift")
    to_centre = np.array([15.0, 15.0]) - dep.ap0
    unit = to_centre / np.linalg.norm(to_centre, axis=-1, keepdims=True)
    np.testing.assert_allclose(mob.velocity, 3e-3 * unit)
    ap = mob.step()
    inside = np.all((dep.ap0 + mob.velocity >= 2.0) & (dep.ap0 + mob.velocity <= 26.0), axis=-1)
    np.testing.assert_allclose((ap - dep.ap0)[inside], 3e-3 * unit[inside])


def test_centre_drift_clamped_within_bounds():
    # fast enough to hit the walls often
    p, dep, mob = world(6, range(8), mobility="centre_drift", speed_mps=3e3)
    turned = 0
    for _ in range(300):
        vel = mob.velocity.copy()
        ap = mob.step()
        assert ap.min() >= 2.0 and ap.max() <= 26.0
        changed = np.any(mob.velocity != vel, axis=-1)
        turned += changed.sum()
        # clamped APs sit on the boundary; new headings keep the speed
        assert np.all(np.any((ap[changed] == 2.0) | (ap[changed] == 26.0), axis=-1))
        np.testing.assert_allclose(np.linalg.norm(mob.velocity, axis=-1), 3.0)
    assert turned > 100


@pytest.mark.parametrize("mobility", ["rrwp", "centre_drift"])
def test_determinism_across_batch_sizes(mobility):
    seed, lane = 12, 6
    speed = 300.0  # many waypoint arrivals / clamps within the run
    _, dep8, mob8 = world(seed, range(8), mobility, speed_mps=speed)
    _, dep1, mob1 = world(seed, [lane], mobility, speed_mps=speed)
    np.testing.assert_array_equal(dep1.ap0[0], dep8.ap0[lane])
    np.testing.assert_array_equal(dep1.sensor_offset[0], dep8.sensor_offset[lane])
    np.testing.assert_array_equal(dep1.actuator_offset[0], dep8.actuator_offset[lane])
    for _ in range(200):
        np.testing.assert_array_equal(mob1.step()[0], mob8.step()[lane])


def test_wrong_number_of_generators():
    p = DeploymentParams()
    dep = drop(p, lane_streams(0, range(3), "deployment"))
    with pytest.raises(ValueError):
        RestrictedRandomWaypoint(p, dep, lane_streams(0, range(2), "mobility"))


# --------------------------------------------------------------------------- minimum AP separation
def _closest_pair(ap: np.ndarray) -> np.ndarray:
    """(R,) the smallest distance between two APs of each lane, for positions (R, N, 2)."""
    gap = np.linalg.norm(ap[:, :, None] - ap[:, None], axis=-1)
    idx = np.arange(ap.shape[1])
    gap[:, idx, idx] = np.inf
    return gap.min(axis=(1, 2))


@pytest.mark.parametrize("mobility", ["rrwp", "centre_drift"])
def test_minimum_separation_holds_in_every_frame(mobility):
    d = 4.0  # twice the subnetwork radius
    _, dep, mob = world(3, range(6), mobility, min_ap_distance_m=d, speed_mps=30.0)
    assert _closest_pair(dep.ap0).min() >= d
    ap, moved = dep.ap0, 0
    for _ in range(1500):  # 30 m/s: each AP crosses the hall a few times, meeting the others
        new = mob.step()
        assert _closest_pair(new).min() >= d
        moved += int((new != ap).any(axis=-1).sum())
        ap = new
    assert moved > 0.8 * 1500 * ap.shape[0] * ap.shape[1]  # blocking is rare: the APs keep moving


def test_without_separation_aps_come_close_and_streams_are_unchanged():
    _, dep, _ = world(3, range(200), "rrwp")
    assert (_closest_pair(dep.ap0) < 2.0).mean() > 0.5  # the paper's drop: close pairs are common
    _, dep0, mob0 = world(3, range(4), "rrwp", min_ap_distance_m=0.0)
    _, dep1, mob1 = world(3, range(4), "rrwp")
    np.testing.assert_array_equal(dep0.ap0, dep1.ap0)
    for _ in range(50):
        np.testing.assert_array_equal(mob0.step(), mob1.step())


def test_separation_is_per_lane_deterministic():
    _, dep8, mob8 = world(5, range(8), "rrwp", min_ap_distance_m=4.0, speed_mps=30.0)
    _, dep1, mob1 = world(5, [6], "rrwp", min_ap_distance_m=4.0, speed_mps=30.0)
    np.testing.assert_array_equal(dep1.ap0[0], dep8.ap0[6])
    for _ in range(300):
        np.testing.assert_array_equal(mob1.step()[0], mob8.step()[6])


def test_a_separation_that_cannot_fit_is_refused():
    assert DeploymentParams(min_ap_distance_m=4.0).separation_cover() < 0.4
    with pytest.raises(ValueError, match="min_ap_distance_m"):
        DeploymentParams(min_ap_distance_m=9.0)  # 15 discs of 9 m in a 26 m square: 55% of its area
