"""netsim.physics.tiled.TiledWorld: B copies of a world's lanes give B copies of its numbers."""

from __future__ import annotations

import numpy as np
import pytest

from netsim.engine.simulation import Simulation
from netsim.physics.tiled import TiledWorld, tile_lanes
from netsim.physics.world import World
from netsim.scenario import config

EPISODES = [3, 5]
PER_FRAME = (
    "ap",
    "sensor",
    "actuator",
    "gain_ul",
    "gain_dl",
    "gain_ul_t",
    "gain_dl_t",
    "own_ul_t",
    "own_dl_t",
    "u_ul",
    "u_dl",
    "noise_u",
    "due",
)


def small(**kw) -> config.Scenario:
    data = {"episodes": 6, "frames": 40, "deployment": {"n_subnets": 4}}
    data.update(kw)
    return config.build(data)


def test_tiled_arrays_are_copies_of_the_inner_world():
    sc = small()
    tiled, ref = TiledWorld(World(sc, EPISODES), 3), World(sc, EPISODES)
    assert tiled.R == 6 and tiled.episodes == EPISODES * 3
    assert (tiled.N, tiled.L, tiled.K) == (ref.N, ref.L, ref.K)
    np.testing.assert_array_equal(tiled.plants.x0, np.tile(ref.plants.x0, (3, 1, 1)))
    np.testing.assert_array_equal(tiled.plants.period, np.tile(ref.plants.period, (3, 1)))
    for _ in range(3):
        tiled.advance()
        ref.advance()
        assert tiled.frame == ref.frame
        for name in PER_FRAME:
            got, want = getattr(tiled, name), getattr(ref, name)
            assert got.shape == (6,) + want.shape[1:], name
            for b in range(3):
                np.testing.assert_array_equal(got[tiled.copy_lanes(b)], want, err_msg=name)
    # the per-frame arrays follow the inner world (the noise and draw buffers are reused in place)
    before = tiled.noise_u.copy()
    tiled.advance()
    assert not np.array_equal(tiled.noise_u, before)


def test_tile_lanes_leaves_other_values_alone():
    a = np.arange(6).reshape(2, 3)
    np.testing.assert_array_equal(tile_lanes(a, 2, 2), np.vstack([a, a]))
    b = np.arange(3)
    assert tile_lanes(b, 2, 2) is b  # no lane axis
    assert tile_lanes(7, 2, 2) == 7
    with pytest.raises(ValueError, match="copies"):
        TiledWorld(World(small(), EPISODES), 0)


@pytest.mark.parametrize("protocol", ["fp", "cadic"])
def test_simulation_over_a_tiled_world_repeats_each_episode(protocol):
    sc = small(protocols=[protocol])
    ref = Simulation(sc, EPISODES).run()[0]
    world = TiledWorld(World(sc, EPISODES), 3)
    got = Simulation(sc, world.episodes, world=world).run()[0]
    assert got.episodes == EPISODES * 3
    for b in range(3):
        lanes = world.copy_lanes(b)
        np.testing.assert_array_equal(got.cost[lanes], ref.cost)
        np.testing.assert_array_equal(got.failed[lanes], ref.failed)
        np.testing.assert_array_equal(got.tx_frames[lanes], ref.tx_frames)


@pytest.mark.parametrize("scheduling", ["minislot", "subband"])
def test_a_world_of_several_pairs_tiles_every_pair(scheduling):
    """M = 2: the devices' arrays and every pair's slot layouts are tiled; CADIC over the tiled world
    repeats each episode's per-device costs of the plain run."""
    sc = small(protocols=["cadic"], deployment={"n_subnets": 4, "devices_per_subnet": 2})
    sc = config.build({**sc.model_dump(mode="json"), "radio": {"device_scheduling": scheduling}})
    tiled, ref = TiledWorld(World(sc, EPISODES), 2), World(sc, EPISODES)
    assert (tiled.M, tiled.D) == (2, 8)
    for _ in range(2):
        tiled.advance()
        ref.advance()
        for name in ("u_ul", "noise_u", "due"):
            assert getattr(tiled, name).shape == (4,) + getattr(ref, name).shape[1:] and ref.noise_u.shape[1] == 8
        for got, want in zip(tiled.pair_ul + tiled.pair_dl, ref.pair_ul + ref.pair_dl, strict=True):
            for g, w in zip(got, want, strict=True):
                for b in range(2):
                    np.testing.assert_array_equal(g[tiled.copy_lanes(b)], w)
    plain = Simulation(sc, EPISODES).run()[0]
    world = TiledWorld(World(sc, EPISODES), 2)
    got = Simulation(sc, world.episodes, world=world).run()[0]
    assert got.cost.shape == (4, 8)
    for b in range(2):
        np.testing.assert_array_equal(got.cost[world.copy_lanes(b)], plain.cost)
        np.testing.assert_array_equal(got.failed[world.copy_lanes(b)], plain.failed)


def test_simulation_rejects_episodes_that_are_not_the_worlds():
    sc = small()
    world = TiledWorld(World(sc, EPISODES), 2)
    with pytest.raises(ValueError, match="episodes"):
        Simulation(sc, EPISODES, world=world)
