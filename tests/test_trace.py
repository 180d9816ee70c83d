"""netsim.engine.trace.Trace: counters of all-lane and per-lane messages, bits, failures and sensing
operations, and rows recorded only for the traced lanes and kinds."""

from __future__ import annotations

import numpy as np
import pytest

from netsim.engine.clock import FRAME_US
from netsim.engine.message import Kind, Message
from netsim.engine.trace import PLANT_SCHEMA, ROW_SCHEMA, Trace, plant_table

R, N, L = 3, 2, 3
EPISODES = [10, 11, 12]


def make(row_lanes=(), row_kinds=None) -> Trace:
    all_lanes = np.ones(R, bool)
    t = Trace("p", R, N, EPISODES, row_lanes, row_kinds, all_lanes)
    t.all_lanes = all_lanes
    return t


def radio_msg(t: Trace, n: int, lanes=None, kind=Kind.UL_DATA, bits=512) -> Message:
    lanes = t.all_lanes if lanes is None else lanes
    sub = np.zeros((R, L), bool)
    sub[:, n % L] = True
    return Message(kind, f"sensor{n}", f"ap{n}", n, lanes, bits=bits, subbands=sub, power_w=np.full(R, 1e-3))


def test_all_lane_and_per_lane_counts_and_bits():
    t = make()
    for _ in range(3):
        t.sent(radio_msg(t, 0))  # all lanes: counted as ints
    some = np.array([True, False, True])
    t.sent(radio_msg(t, 1, lanes=some))
    t.sent(radio_msg(t, 1, lanes=np.array([False, False, True]), kind=Kind.DL_CONTROL, bits=256))
    c, b = t.count, t.bits
    assert c[Kind.UL_DATA].shape == (R, N) and c[Kind.UL_DATA].dtype == np.int64
    assert c[Kind.UL_DATA].tolist() == [[3, 1], [3, 0], [3, 1]]
    assert b[Kind.UL_DATA].tolist() == [[1536, 512], [1536, 0], [1536, 512]]
    assert c[Kind.DL_CONTROL].tolist() == [[0, 0], [0, 0], [0, 1]]
    assert b[Kind.DL_CONTROL].tolist() == [[0, 0], [0, 0], [0, 256]]
    assert all(c[k].sum() == 0 for k in Kind if k not in (Kind.UL_DATA, Kind.DL_CONTROL))


def test_message_ids_in_send_order():
    t = make()
    msgs = [radio_msg(t, n % N) for n in range(4)]
    for m in msgs:
        t.sent(m)
    assert [m.msg_id for m in msgs] == [0, 1, 2, 3]


def test_failures_count_the_lanes_not_delivered():
    t = make()
    m = radio_msg(t, 1, lanes=np.array([True, True, False]))
    t.sent(m)
    m.delivered = np.array([False, True, False])
    t.received(m)
    ok = radio_msg(t, 0)
    t.sent(ok)
    ok.delivered = ok.lanes  # reliable delivery: the same mask object, nothing failed
    t.received(ok)
    assert t.fail[Kind.UL_DATA].tolist() == [[0, 1], [0, 0], [0, 0]]


def test_sensing_operations():
    t = make()
    t.sensed(Kind.RSSI_SENSE, 0, L)  # every lane
    t.sensed(Kind.CHANNEL_SENSE, 1, L * (N - 1), lanes=np.array([True, False, False]))
    t.sensed(Kind.CHANNEL_SENSE, 1, L * (N - 1))
    assert t.count[Kind.RSSI_SENSE].tolist() == [[3, 0]] * 3
    assert t.count[Kind.CHANNEL_SENSE].tolist() == [[0, 6], [0, 3], [0, 3]]
    assert t.bits[Kind.RSSI_SENSE].sum() == 0


def test_no_rows_unless_lanes_are_traced():
    t = make()
    assert not t.recording
    m = radio_msg(t, 0)
    t.sent(m)
    m.delivered = np.array([True, False, True])
    t.received(m)
    t.sensed(Kind.RSSI_SENSE, 0, L)
    assert t.rows == [] and t.row_table().num_rows == 0
    assert t.row_table().schema == ROW_SCHEMA


def test_rows_only_for_traced_lanes_and_kinds():
    # episodes 12 and 11 traced (lanes 2 and 1), episode 99 is not in this batch; only UL_DATA and RSSI
    t = make(row_lanes=(12, 99, 11), row_kinds=["UL_DATA", "RSSI_SENSE"])
    t.now = lambda: 3 * FRAME_US + 250
    assert t.recording and t.row_lanes == [(2, 12), (1, 11)]
    m = radio_msg(t, 1)
    t.sent(m)
    m.delivered = np.array([True, True, False])
    m.sinr_db = np.array([5.0, 6.0, -7.0])
    t.received(m)
    dl = radio_msg(t, 0, kind=Kind.DL_CONTROL)
    t.sent(dl)  # kind not traced
    t.sensed(Kind.RSSI_SENSE, 0, L, lanes=np.array([False, True, False]))
    t.sensed(Kind.CHANNEL_SENSE, 0, L)  # kind not traced
    rows = t.row_table().to_pylist()
    assert {(r["lane"], r["event"], r["kind"]) for r in rows} == {
        (12, "tx", "UL_DATA"),
        (11, "tx", "UL_DATA"),
        (12, "drop", "UL_DATA"),
        (11, "rx", "UL_DATA"),
        (11, "sense", "RSSI_SENSE"),
    }
    assert len(rows) == 5
    for r in rows:
        assert r["frame"] == 3 and r["tick"] == 3 * FRAME_US + 250 and r["protocol"] == "p"
    rx = next(r for r in rows if r["event"] == "rx")
    assert rx["ok"] is True and rx["sinr_db"] == 6.0 and rx["subbands"] == "010" and rx["bits"] == 512
    assert rx["power_dbm"] == pytest.approx(0.0)
    tx = next(r for r in rows if r["event"] == "tx" and r["lane"] == 12)
    assert tx["ok"] is None and tx["sinr_db"] is None
    drop = next(r for r in rows if r["event"] == "drop")
    assert drop["ok"] is False and drop["sinr_db"] == -7.0
    # the counters are unaffected by the row filter
    assert t.count[Kind.DL_CONTROL].tolist() == [[1, 0]] * 3


def test_plant_table_schema():
    rows = [("p", 10, 0, 1, 0.5, -0.1, 0.01, 0.02, 1e-12, 1e-3, 4.0, 5.0, 0)]  # last: the device (pair)
    tab = plant_table(rows)
    assert tab.schema == PLANT_SCHEMA and tab.to_pylist()[0]["theta"] == 0.02
    assert tab.to_pylist()[0]["interference_w"] == 1e-12 and tab.to_pylist()[0]["ap_y"] == 5.0
    assert tab.to_pylist()[0]["device"] == 0
    assert plant_table([]).num_rows == 0
