"""A batch whose every network has a perfect channel (Ideal) does not step the channel, and gives
Ideal the numbers it has beside a protocol that reads the channel (item 1 of netsim reproduce)."""

from __future__ import annotations

import numpy as np
import pytest

from netsim.engine.simulation import Simulation
from netsim.scenario import config


def _scenario(name: str):
    sc = config.load(f"scenarios/{name}.yaml")
    return config.build(config.apply_overrides(sc.model_dump(mode="json"), {"frames": 120}))


@pytest.mark.parametrize("name", ["paper-n15", "authors-n15"])
def test_ideal_alone_skips_the_channel_and_keeps_its_numbers(name):
    sc = _scenario(name)
    episodes = [0, 3, 7]
    alone = Simulation(sc, episodes, protocols=["ideal"])
    beside = Simulation(sc, episodes, protocols=["ideal", "fp"])
    assert not alone.world.steps_channel and beside.world.steps_channel
    (a,) = alone.run()
    b = beside.run()[0]
    assert a.protocol == b.protocol == "ideal"
    for field in ("plant_type", "cost", "failed", "tx_frames", "held", "subband_tx"):
        np.testing.assert_array_equal(getattr(a, field), getattr(b, field), err_msg=field)
    assert {k: v.tolist() for k, v in a.count.items()} == {k: v.tolist() for k, v in b.count.items()}
    assert {k: v.tolist() for k, v in a.bits.items()} == {k: v.tolist() for k, v in b.bits.items()}
    assert not np.all(a.cost == a.cost[0, 0])  # the plants did run


def test_a_traced_ideal_batch_steps_the_channel():
    sc = _scenario("paper-n15")
    assert Simulation(sc, [0], protocols=["ideal"], trace=True).world.steps_channel
