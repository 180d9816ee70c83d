"""The message sequence chart (netsim/analysis/figures/msc.py, ``netsim trace RUN --chart``): one arrow per message the
trace holds for the chosen frames and subnetworks (counted in the SVG), crosses on the lost ones,
marks for the sensing operations, and one-line errors for bad choices."""

from __future__ import annotations

import re

import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.parquet as pq
import pytest

from netsim.analysis.figures import msc
from netsim.cli import main

SCENARIO = """name: msc
seed: 3
episodes: 2
frames: 6
batch: 2
protocols: [sisa, cadic]
deployment:
  n_subnets: 2
"""


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    d = tmp_path_factory.mktemp("msc")
    (d / "s.yaml").write_text(SCENARIO)
    assert (
        main(
            ["run", str(d / "s.yaml"), "--out", str(d / "run"), "--trace", "--quiet", "--workers", "1", "--no-figures"]
        )
        == 0
    )
    return d / "run"


def trace_rows(run, protocol, frames, subnets, events=("tx", "rx", "drop")):
    t = pq.read_table(run / "trace.parquet")
    mask = pc.and_(pc.equal(t["protocol"], protocol), pc.is_in(t["event"], value_set=pa.array(events)))
    t = t.filter(mask)
    return [r for r in t.to_pylist() if frames[0] <= r["frame"] < frames[1] and r["subnet"] in subnets]


def svg_ids(path, prefix):
    return sorted(int(m) for m in re.findall(rf'id="{prefix}-(\d+)"', path.read_text()))


@pytest.mark.parametrize("protocol, frame", [("sisa", 0), ("sisa", 1), ("cadic", 0), ("cadic", 1)])
def test_one_frame_at_n2_has_exactly_the_arrows_of_the_trace(run, tmp_path, protocol, frame, capsys):
    out = tmp_path / "msc.svg"
    assert (
        main(["trace", str(run), "--chart", str(out), "--frames", f"{frame}:{frame + 1}", "--protocol", protocol]) == 0
    )
    assert capsys.readouterr().out.strip() == str(out)
    rows = trace_rows(run, protocol, (frame, frame + 1), (0, 1))
    expected = sorted({r["msg_id"] for r in rows})
    assert expected and svg_ids(out, "msg") == expected
    assert svg_ids(out, "lost") == sorted({r["msg_id"] for r in rows if r["event"] == "drop"})
    senses = trace_rows(run, protocol, (frame, frame + 1), (0, 1), events=("sense",))
    assert len(svg_ids(out, "sense")) == len(senses)


def test_one_subnetwork_only_and_its_lifelines(run, tmp_path):
    out = tmp_path / "one.svg"
    assert main(["trace", str(run), "--chart", str(out), "--frames", "0:2", "--subnet", "1", "--protocol", "sisa"]) == 0
    rows = trace_rows(run, "sisa", (0, 2), (1,))
    assert svg_ids(out, "msg") == sorted({r["msg_id"] for r in rows})
    fig = msc.draw_chart(rows, [1], (0, 2), parent=True)
    assert [t.get_text() for t in fig.axes[0].get_xticklabels()] == ["sensor1", "ap1", "act1", "parent"]
    # CADIC is not centralised: frame 1 names no parent, so the chart has no parent lifeline
    cadic = trace_rows(run, "cadic", (1, 2), (0, 1))
    labels = [t.get_text() for t in msc.draw_chart(cadic, [0, 1], (1, 2)).axes[0].get_xticklabels()]
    assert labels == ["sensor0", "ap0", "act0", "sensor1", "ap1", "act1"]


def _row(event, msg_id, tick, kind="UL_DATA", src="sensor0", dst="ap0", link=None):
    return {"event": event, "msg_id": msg_id, "tick": tick, "frame": tick // 1000, "kind": kind, "src": src, "dst": dst,
            "link": link, "subnet": 0}  # fmt: skip


def test_arrows_from_rows():
    rows = [
        _row("tx", 1, 50),
        _row("rx", 1, 150),
        _row("tx", 2, 50),
        _row("drop", 2, 150),
        _row("tx", 3, 0, "GRANT", "ap0", "sensor0"),
        _row("tx", 4, 1000, "ALLOCATION", "parent", "ap0"),
        _row("tx", 5, 150, "CHANNEL_REPORT", "ap0", "parent"),
        _row("drop", 5, 700, "CHANNEL_REPORT", "ap0", "parent", link="ap0-parent"),
        _row("rx", 6, 1000, "CHANNEL_REPORT", "ap0", "parent"),  # sent before the rows: no arrow
    ]
    got = {a.msg_id: (a.t0, a.t1, a.outcome, a.link) for a in msc.arrows(rows)}
    assert got == {
        1: (50, 150, "delivered", ""),
        2: (50, 150, "lost", ""),
        3: (0, 0, "instant", ""),
        4: (1000, 1000, "pending", ""),
        5: (150, 700, "lost", "ap0-parent"),
    }
    assert msc.lifelines([0], ["ap0", "*", "sw1", "parent"]) == ["sensor0", "ap0", "act0", "parent", "sw1"]


def _fails(argv, capsys, needle):
    try:
        code = main(argv)
    except SystemExit as exc:  # argparse's own errors
        code = exc.code
    assert code == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and needle in err, err


def test_bad_input_is_one_line_and_exit_2(run, tmp_path, capsys):
    svg = str(tmp_path / "c.svg")
    _fails(
        ["trace", str(run), "--chart", svg, "--frames", "4:9"], capsys, "--frames 4:9: outside the trace (frames 0..5)"
    )
    _fails(["trace", str(run), "--chart", svg, "--frames", "3:2"], capsys, "--frames 3:2")
    _fails(["trace", str(run), "--chart", svg, "--subnet", "0,5"], capsys, "--subnet 5: no such subnetwork")
    _fails(["trace", str(run), "--chart", svg, "--subnet", "x"], capsys, "--subnet")
    _fails(["trace", str(run), "--chart", svg, "--protocol", "fp"], capsys, "--protocol fp: not in the trace")
    _fails(["trace", str(run), "--chart", svg, "--lane", "1"], capsys, "--lane 1: not a traced lane")
    _fails(["trace", str(run), "--chart", str(tmp_path / "no" / "c.svg")], capsys, "--chart")
    _fails(["trace", str(run), "--chart", str(tmp_path)], capsys, "--chart")
    _fails(["trace", str(run), "--chart", str(tmp_path / "c.txt")], capsys, "--chart")
    _fails(["trace", str(run), "--chart", "/proc/msc.svg"], capsys, "--chart /proc/msc.svg")  # unwritable, even as root
    bare = tmp_path / "bare"
    bare.mkdir()
    for name in ("run.json", "scenario.yaml", "plants.parquet"):
        (bare / name).write_bytes((run / name).read_bytes())
    _fails(["trace", str(bare), "--chart", svg], capsys, "no trace.parquet")
    _fails(["trace", str(tmp_path / "nothing"), "--chart", svg], capsys, "no such run directory")
    assert not (tmp_path / "c.svg").exists()


def test_printing_several_subnetworks(run, capsys):
    assert main(["trace", str(run), "--subnet", "0,1", "--frames", "0:1", "--format", "csv"]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    n = len(trace_rows(run, "sisa", (0, 1), (0, 1), ("tx", "rx", "drop", "sense")))
    n += len(trace_rows(run, "cadic", (0, 1), (0, 1), ("tx", "rx", "drop", "sense")))
    assert len(lines) - 1 == n


def test_arrow_geometry_and_time_axis():
    import numpy as np

    rows = [_row("tx", 1, 1050), _row("drop", 1, 1150), _row("sense", -1, 1150, "RSSI_SENSE", "ap0", "")]
    ax = msc.draw_chart(rows, [0], (1, 2)).axes[0]
    (arrow,) = [p for p in ax.patches if p.get_gid() == "msg-1"]
    assert arrow._posA_posB == [(0, 1050.0), (1, 1150.0)]  # sensor0 at tx -> ap0 at the loss
    (cross,) = [ln for ln in ax.lines if ln.get_gid() == "lost-1"]
    assert list(cross.get_xdata()) == [1] and list(cross.get_ydata()) == [1150.0]
    assert [ln.get_gid() for ln in ax.lines].count("sense-0") == 1
    link = [_row("tx", 2, 150, "CHANNEL_REPORT", "ap0", "parent"), _row("drop", 2, 500, "CHANNEL_REPORT", "ap0",
            "parent", link="sw0-parent")]  # fmt: skip
    ax = msc.draw_chart(link, [0], (0, 1), parent=True).axes[0]  # lifelines sensor0 ap0 act0 parent
    (cross,) = [ln for ln in ax.lines if ln.get_gid() == "lost-2"]
    assert list(cross.get_xdata()) == [2.5] and list(cross.get_ydata()) == [500.0]
    t = np.array([0, 25, 50, 149, 150, 851, 999, 1000, 2500])
    np.testing.assert_allclose(msc._time(msc._drawn(t)), t)
    assert np.all(np.diff(msc._drawn(np.arange(0, 3001))) > 0)  # time keeps running downward
