"""The SimPy engine: messages, medium, trace counters, end to end for every protocol."""

from __future__ import annotations

import numpy as np
import pytest

from netsim.engine.message import Kind
from netsim.engine.simulation import Simulation
from netsim.protocols import PROTOCOLS
from netsim.scenario import config

EPISODES = [0, 1, 2]


def small(**kw) -> config.Scenario:
    data = {"episodes": 3, "frames": 60, "deployment": {"n_subnets": 5}, "trace": {"lanes": [0, 1, 2]}}
    data.update(kw)
    return config.build(data)


@pytest.fixture(scope="module")
def traced():
    """Every registered protocol on the same three small worlds, fully traced."""
    sc = small(protocols=PROTOCOLS.names())
    sim = Simulation(sc, EPISODES, trace=True)
    return sim, {r.protocol: r for r in sim.run()}


def test_every_protocol_runs_end_to_end(traced):
    sim, res = traced
    assert set(res) == set(PROTOCOLS.names())
    for r in res.values():
        assert r.cost.shape == (3, 5)
        assert np.isfinite(r.cost).all() and (r.cost > 0).all()
        assert r.count[Kind.UL_DATA].sum() > 0


def test_ideal_never_fails(traced):
    r = traced[1]["ideal"]
    assert r.fail[Kind.UL_DATA].sum() == 0 and r.fail[Kind.DL_CONTROL].sum() == 0
    assert r.count[Kind.DL_CONTROL].sum() == r.count[Kind.UL_DATA].sum()


def _samples(world, frames: int) -> np.ndarray:
    """(R, N) number of sensor samples in ``frames`` frames."""
    f = np.arange(frames)[None, None, :]
    p = world.plants
    return ((f - p.offset[..., None]) % p.period[..., None] == 0).sum(axis=2)


def test_ul_data_count_equals_sensor_samples(traced):
    sim, res = traced
    samples = _samples(sim.world, sim.scenario.frames)
    types = sim.world.plants.plant_type
    # Plant 1 samples every frame, Plant 2 every third frame
    assert (samples[types == 0] == 60).all() and (samples[types == 1] == 20).all()
    for name in ("ideal", "fp", "random"):
        np.testing.assert_array_equal(res[name].count[Kind.UL_DATA], samples)


def test_fp_uses_every_block_at_full_power(traced):
    rows = traced[1]["fp"].rows.to_pylist()
    ul = [r for r in rows if r["kind"] == "UL_DATA" and r["event"] == "tx"]
    assert ul and all(r["subbands"] == "111" and abs(r["power_dbm"]) < 1e-9 for r in ul)


def test_downlink_only_follows_a_delivered_uplink(traced):
    for name, r in traced[1].items():
        rows = r.rows.to_pylist()
        ok_ul = {(x["lane"], x["subnet"], x["frame"]) for x in rows if x["kind"] == "UL_DATA" and x["event"] == "rx"}
        dl = [(x["lane"], x["subnet"], x["frame"]) for x in rows if x["kind"] == "DL_CONTROL" and x["event"] == "tx"]
        assert set(dl) <= ok_ul, name
        assert len(dl) == len(ok_ul), name
        np.testing.assert_array_equal(r.count[Kind.DL_CONTROL], r.count[Kind.UL_DATA] - r.fail[Kind.UL_DATA])


def test_trace_rows_match_counters(traced):
    r = traced[1]["random"]
    rows = r.rows.to_pylist()
    for kind in (Kind.UL_DATA, Kind.DL_CONTROL, Kind.GRANT):
        n_tx = sum(1 for x in rows if x["kind"] == kind.value and x["event"] == "tx")
        assert n_tx == r.count[kind].sum()
    drops = sum(1 for x in rows if x["kind"] == "UL_DATA" and x["event"] == "drop")
    assert drops == r.fail[Kind.UL_DATA].sum()
    ticks = [x["tick"] % 1000 for x in rows if x["kind"] == "UL_DATA" and x["event"] == "tx"]
    assert set(ticks) == {50}  # sent at the start of the UL slot


def test_lanes_are_independent_of_batch_composition():
    sc = small(protocols=["fp", "random"])
    alone = Simulation(sc, [2]).run()
    batch = Simulation(sc, [0, 1, 2]).run()
    for a, b in zip(alone, batch):
        np.testing.assert_array_equal(a.cost[0], b.cost[2])
        np.testing.assert_array_equal(a.fail[Kind.UL_DATA][0], b.fail[Kind.UL_DATA][2])


def test_protocols_share_the_world():
    """Common random numbers: one world per batch, whatever protocols run on it."""
    sc = small(protocols=["fp", "random"])
    both = {r.protocol: r for r in Simulation(sc, EPISODES).run()}
    only = Simulation(sc, EPISODES, protocols=["random"]).run()[0]
    np.testing.assert_array_equal(both["random"].cost, only.cost)


@pytest.mark.parametrize("budget", [1, 3 * 8 * 8 * 5, 1 << 20])
def test_lane_uniforms_are_the_per_call_draws(budget):
    from netsim.core.rng import LaneUniforms, lane_streams

    draws = LaneUniforms(lane_streams(7, [0, 5, 9], "block_draws"), (4, 2), budget_bytes=budget)
    assert draws.ahead == {1: 1, 960: 5, 1 << 20: 16}[budget]
    ref = lane_streams(7, [0, 5, 9], "block_draws")
    for _ in range(23):  # across several refills
        want = np.stack([g.random((4, 2)) for g in ref])
        np.testing.assert_array_equal(draws.next(), want)
