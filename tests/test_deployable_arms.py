"""The deployable CADIC arms of issue #22 item 3: cadic_dchi (the sensor decides its UL from its plant's
true χ and sends χ in its packet) and pair_guard (an AP keeps off a sub-band on which it senses a close
neighbour): their decisions against the trace, their counted costs, and tuning them per lane."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from netsim.engine.message import BITS, Kind
from netsim.engine.simulation import Simulation
from netsim.protocols.cadic import power_policy
from netsim.protocols.cadic_dchi import rank_bits
from netsim.protocols.pair_guard import guarded_bands
from netsim.scenario import config
from netsim.studies import tune

ROOT = Path(__file__).parents[1]
N, FRAMES, EPISODES = 5, 60, [0, 1, 2]


def _scenario(**over):
    return config.load(
        ROOT / "scenarios/paper-n15.yaml", {"deployment.n_subnets": N, "frames": FRAMES, "trace.lanes": [0], **over}
    )


def _w(dbm) -> np.ndarray:
    return 10 ** (np.asarray(dbm, float) / 10) / 1000


# ---- cadic_dchi --------------------------------------------------------------------------------
def test_device_sets_its_ul_power_from_the_true_chi_and_the_ap_its_dl_from_the_last_received():
    sc = _scenario()
    (res,) = Simulation(sc, EPISODES, protocols=["cadic_dchi"], trace=True).run()
    rows = res.rows.to_pydict()
    plant = res.plant_rows.to_pydict()
    prm = sc.protocol.cadic_dchi
    p_max = _w(sc.radio.p_max_dbm)
    # chi[f, n]: the plant's cost at the start of frame f (the plant rows hold it after frame f - 1)
    chi = np.full((FRAMES, N), np.nan)
    for f, n, c in zip(plant["frame"], plant["subnet"], plant["cost"]):
        if f + 1 < FRAMES:
            chi[f + 1, n] = c
    ul = dl = 0
    last = np.full(N, np.inf)  # the last χ each AP received (float16 in the packet)
    events = sorted(zip(rows["frame"], rows["tick"], rows["kind"], rows["event"], rows["subnet"], rows["power_dbm"]))
    for f, _, kind, event, n, pdbm in events:
        if f == 0:
            if kind == "UL_DATA" and event == "rx":
                last[n] = np.nan  # frame 0's χ is not in the plant rows: unknown to the test
            continue
        if kind == "UL_DATA" and event == "tx":  # the device: g_p of its plant's true χ
            want = power_policy(chi[f, n : n + 1], p_max, prm.k0, prm.k1)[0]
            assert 10 ** ((pdbm - 30) / 10) == pytest.approx(want, rel=1e-9)
            ul += 1
        elif kind == "UL_DATA" and event == "rx":
            last[n] = float(np.float16(chi[f, n]))
        elif kind == "DL_CONTROL" and event == "tx" and not np.isnan(last[n]):  # the AP: the last χ received
            want = power_policy(np.array([last[n]]), p_max, prm.k0, prm.k1)[0]
            assert 10 ** ((pdbm - 30) / 10) == pytest.approx(want, rel=1e-9)
            dl += 1
    assert ul > 100 and dl > 100


def test_device_chi_costs_are_counted():
    sc = _scenario()
    (res,) = Simulation(sc, EPISODES, protocols=["cadic_dchi"]).run()
    L = sc.radio.n_subbands
    assert (res.count[Kind.RSSI_SENSE] == L * FRAMES).all()
    assert (res.count[Kind.CHANNEL_SENSE] == 0).all() and (res.count[Kind.REF_SIGNAL] == 0).all()
    assert (res.count[Kind.PARAMS] == 1).all()
    ul_bits = 8 * (sc.radio.ul_bytes + sc.protocol.cadic_dchi.chi_bytes)  # the χ field is in every UL packet
    assert (res.bits[Kind.UL_DATA] == ul_bits * res.count[Kind.UL_DATA]).all()
    # the GRANT carries the ranking every frame and the parameters once (the frame the PARAMS arrive)
    grant = FRAMES * (BITS[Kind.GRANT] + rank_bits(L)) + BITS[Kind.PARAMS]
    assert (res.bits[Kind.GRANT] == grant).all() and rank_bits(3) == 3


# ---- pair_guard ----------------------------------------------------------------------------------
def test_guard_rule_on_made_up_measurements():
    pos = np.array([[0, 1, 2], [0, 1, 2], [2, 0, 1], [0, 1, 2]])  # CADIC's rank positions
    n_bands = np.array([1, 2, 3, 1])
    last = _w([[-40, -80, -80], [-80, -40, -80], [-40, -40, -40], [-40, -80, -80]])  # (R, L) sensed
    current = np.array([[1, 0, 0], [0, 0, 1], [0, 0, 1], [1, 0, 0]], bool)
    leave = np.array([True, True, True, False])
    got = guarded_bands(pos, n_bands, last, _w(-60), current, leave)
    assert got[0].tolist() == [False, True, False]  # leaves its loud sub-band for the next in CADIC's order
    assert got[1].tolist() == [True, False, True]  # two wanted, the loud one skipped
    assert got[2].tolist() == [False, True, False]  # all loud: one sub-band, CADIC's first
    assert got[3].tolist() == [True, False, False]  # a stayer keeps its own loud sub-band
    # the per-lane threshold: above every value nothing is guarded and CADIC's choice stands
    high = guarded_bands(pos, n_bands, last, _w([0, -60, 0, 0]), current, leave)
    assert high[0].tolist() == [True, False, False] and high[1].tolist() == [True, False, True]


#: M = 1 (the paper), and two pairs per subnetwork in each scheduling mode (docs/MODEL.md §2.1)
DEVICES = [{}, {"deployment.devices_per_subnet": 2}]
DEVICES += [{"deployment.devices_per_subnet": 2, "radio.device_scheduling": "subband"}]


@pytest.mark.parametrize("devices", DEVICES, ids=["M1", "M2-minislot", "M2-subband"])
def test_pair_guard_with_an_unreachable_threshold_is_cadic(devices):
    sc = _scenario(**{"protocol.pair_guard.guard_dbm": 100.0, "protocol.cadic.chi": "predicted", **devices})
    cadic, guard = Simulation(sc, EPISODES, protocols=["cadic", "pair_guard"]).run()
    np.testing.assert_array_equal(cadic.cost, guard.cost)
    for k in Kind:
        np.testing.assert_array_equal(cadic.count[k], guard.count[k])


@pytest.mark.parametrize("devices", DEVICES, ids=["M1", "M2-minislot", "M2-subband"])
def test_pair_guard_costs_are_cadics_and_the_guard_acts(devices):
    sc = _scenario(**{"protocol.pair_guard.guard_dbm": -75.0, "protocol.cadic.chi": "predicted", **devices})
    cadic, guard = Simulation(sc, EPISODES, protocols=["cadic", "pair_guard"]).run()
    L, M = sc.radio.n_subbands, sc.deployment.devices_per_subnet

    def per_ap(k):  # (R, N): the counts are per device d = n M + m, an AP's own on its pair 0
        return guard.count[k].reshape(len(EPISODES), N, M).sum(axis=2)

    assert (per_ap(Kind.RSSI_SENSE) == L * FRAMES).all()  # L per AP and frame, whatever M
    for k in (Kind.CHANNEL_SENSE, Kind.REF_SIGNAL, Kind.CHANNEL_REPORT, Kind.ALLOCATION):
        assert (per_ap(k) == 0).all()
    assert (per_ap(Kind.PARAMS) == 1).all()
    assert not np.array_equal(cadic.subband_tx, guard.subband_tx)  # the guard moved some APs


# ---- tuning them ---------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "protocol, extra",
    [("cadic_dchi", {}), ("pair_guard", {"guard_dbm": -70.0, "leave_probability": 0.3})],
)
def test_new_arms_tune_per_lane_as_one_network_per_trial(protocol, extra):
    sc = _scenario()
    data = sc.model_dump(mode="json")
    params = [
        {"k0": 0.49, "k1": 16.0, "thresholds": [100.0, 186.0], **extra},
        {"k0": 0.1, "k1": 50.0, "thresholds": [60.0, 270.0], **{k: v / 2 for k, v in extra.items()}},
    ]
    space = tune.protocol_space(protocol, sc)
    assert {d.field for d in space} == set(params[0])
    _, c_lanes, f_lanes = tune.evaluate_chunk(data, protocol, [0, 1], params, "lanes")
    _, c_var, f_var = tune.evaluate_chunk(data, protocol, [0, 1], params, "variants")
    np.testing.assert_array_equal(c_lanes, c_var)
    np.testing.assert_array_equal(f_lanes, f_var)
    assert not np.array_equal(c_lanes[0], c_lanes[1])


def test_the_arms_take_cadics_thresholds_unless_given():
    sc = config.build({"radio": {"n_subbands": 4}, "protocol": {"cadic": {"thresholds": [1, 2, 3]}}})
    from netsim.protocols import PROTOCOLS

    for name in ("cadic_dchi", "pair_guard"):
        assert PROTOCOLS.get(name)(sc).payload["thresholds"] == (1.0, 2.0, 3.0)
    sc = config.build({"protocol": {"pair_guard": {"thresholds": [5, 6]}}})
    assert PROTOCOLS.get("pair_guard")(sc).payload["thresholds"] == (5.0, 6.0)
    assert PROTOCOLS.get("cadic_dchi")(sc).payload["thresholds"] == (100.0, 186.0)
    with pytest.raises(Exception, match="protocol.cadic_dchi.thresholds"):
        config.build({"protocols": ["cadic_dchi"], "protocol": {"cadic_dchi": {"thresholds": [5]}}})
