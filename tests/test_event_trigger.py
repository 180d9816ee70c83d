"""Event-triggered traffic (``control.trigger: event``, issue #26 item 4): a due sample is sent only
when it moved more than the threshold (Q-weighted) from the last sample the AP received; the held
samples are counted (trace ``held``, plants.parquet ``held_samples``); the AP's predictions restart
from x_recv on a silent grant."""

from __future__ import annotations

import numpy as np
import pytest

from netsim.cli import main
from netsim.engine.message import Kind
from netsim.engine.simulation import Simulation
from netsim.protocols import PROTOCOLS
from netsim.scenario import config

MIXED = ["cartpole", "dc_motor", "agv", "quadrotor", "cartpole"]


def scenario(trigger="event", threshold=1.0, plants=None, **top) -> config.Scenario:
    control = {"trigger": trigger, "trigger_threshold": threshold}
    if plants:
        control["plants"] = plants
    data = {"episodes": 2, "frames": 120, "deployment": {"n_subnets": 5}, "control": control}
    data.update(top)
    return config.build(data)


def _samples(world, frames: int) -> np.ndarray:
    f = np.arange(frames)[None, None, :]
    p = world.plants
    return ((f - p.offset[..., None]) % p.period[..., None] == 0).sum(axis=2)


def test_threshold_zero_is_periodic_to_the_bit():
    """With a threshold of 0 every noisy sample moved: the same numbers as periodic traffic."""
    protocols = ["ideal", "cadic", "sisa"]
    ev = Simulation(scenario(threshold=0.0, protocols=protocols), [0, 1]).run()
    per = Simulation(scenario("periodic", protocols=protocols), [0, 1]).run()
    for a, b in zip(ev, per):
        assert a.cost.tobytes() == b.cost.tobytes()
        np.testing.assert_array_equal(a.count[Kind.UL_DATA], b.count[Kind.UL_DATA])
        assert not a.held.any() and not b.held.any()


@pytest.mark.parametrize("plants", [None, MIXED])
def test_sent_plus_held_is_every_sample_under_ideal(plants):
    sim = Simulation(scenario(threshold=2.0, plants=plants, protocols=["ideal", "fp"]), [0, 1])
    res = sim.run()
    samples = _samples(sim.world, 120)
    for r in res:
        sent = r.count[Kind.UL_DATA]
        assert r.held.sum() > 0.2 * samples.sum()  # the trigger keeps a good share
        if r.protocol == "ideal":  # every grant is active and every UL delivered
            np.testing.assert_array_equal(sent + r.held, samples)
        assert (sent + r.held <= samples).all()


def test_a_higher_threshold_sends_less():
    sent = []
    for th in (0.5, 2.0, 8.0):
        (r,) = Simulation(scenario(threshold=th, protocols=["ideal"]), [0, 1]).run()
        sent.append(int(r.count[Kind.UL_DATA].sum()))
    assert sent[0] > sent[1] > sent[2]


def test_silence_restarts_the_predictions_from_the_last_received_state():
    """At the end of every frame, in every lane where the sensor was due and granted but kept its
    sample, the AP's predicted states are its x_recv; and (where it sent nothing) the sensor's copy of
    what the AP holds is it."""
    sc = scenario(threshold=2.0, protocols=["cadic"], radio={"ack": True})
    sc = config.build(config.apply_overrides(sc.model_dump(mode="json"), {"protocol.cadic.chi": "predicted_ack"}))
    seen = []

    def check(sim):
        net = sim.networks[0]
        sens = net.sensors
        for n, ap in enumerate(net.aps):
            silent = sim.world.due[:, n] & ap.ctx.active & ~sens._in_flight[:, n] & ap.known
            quiet = sens.ap_has[:, n] & ~sens._in_flight[:, n]  # the sensor learns of this frame's UL next frame
            np.testing.assert_array_equal(sens.at_ap[quiet, n], ap.x_recv[quiet])
            if silent.any():
                np.testing.assert_array_equal(ap.x_pred[silent], ap.x_recv[silent])
                np.testing.assert_array_equal(ap.x_ack[silent], ap.x_recv[silent])
                seen.append(int(silent.sum()))

    Simulation(sc, [0, 1], observers=[check]).run()
    assert sum(seen) > 50


@pytest.mark.parametrize("plants", [None, MIXED])
def test_every_protocol_runs_event_triggered(plants):
    sc = scenario(threshold=1.0, plants=plants, frames=40, protocols=PROTOCOLS.names())
    for r in Simulation(sc, [0, 1]).run():
        assert np.isfinite(r.cost).all() and (r.cost > 0).all(), r.protocol
        assert r.count[Kind.UL_DATA].sum() > 0 and r.held.sum() > 0, r.protocol


def test_periodic_holds_nothing_and_the_column_is_written(tmp_path):
    from netsim.core.results import PLANTS_SCHEMA
    from netsim.studies import runner

    assert "held_samples" in PLANTS_SCHEMA.names
    sc = scenario(threshold=2.0, protocols=["ideal"], frames=30)
    tables = runner.results_to_tables(Simulation(sc, [0, 1]).run())
    held = np.asarray(tables["plants"]["held_samples"])
    assert held.sum() > 0
    (r,) = Simulation(scenario("periodic", protocols=["ideal"], frames=30), [0, 1]).run()
    assert not r.held.any()


@pytest.mark.parametrize("value", ["-0.1", "-1e-9"])
def test_a_negative_threshold_is_one_line_and_exit_2(value, tmp_path, capsys):
    sc = tmp_path / "s.yaml"
    sc.write_text("name: p\ndeployment: {n_subnets: 3}\n")
    code = main(["validate", str(sc), "--set", f"control.trigger_threshold={value}"])
    err = capsys.readouterr().err.strip()
    assert code == 2 and "\n" not in err and "control.trigger_threshold" in err, err
