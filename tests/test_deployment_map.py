"""The deployment map (netsim/analysis/figures/deployment_map.py, ``netsim map``): on constructed gains, one node per
subnetwork and exactly the edges the ISR threshold implies (in the graph and drawn); sub-bands by
colour; a traced episode's world rebuilt from the run's scenario and seed; the animation."""

from __future__ import annotations

import math

import numpy as np
import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import Wedge

from netsim.analysis.figures import deployment_map as dm
from netsim.analysis.verbs import charts
from netsim.cli import main
from netsim.physics.world import World
from netsim.scenario import config

SCENARIO = """name: map
seed: 5
episodes: 2
frames: 4
batch: 2
protocols: [cadic, random]
deployment:
  n_subnets: 3
trace:
  lanes: [0, 1]
"""

# own gains on the diagonal differ, so ISR[i, j] = g[i, j] / g[i, i] must divide by the receiver's own
G = np.array(
    [
        [1.0, 0.5, 0.02, 1e-6],  # ISR[0,1] = -3 dB, ISR[0,2] = -17 dB
        [1e-4, 0.1, 1e-7, 1e-7],  # ISR[1,0] = -30 dB
        [1e-6, 1e-6, 2.0, 0.1],  # ISR[2,3] = -13 dB
        [1e-6, 1e-7, 0.2, 1.0],  # ISR[3,2] = -7 dB
    ]
)
AP = np.array([[5.0, 5.0], [10.0, 5.0], [5.0, 20.0], [20.0, 20.0]])


def frame(sub=None):
    sub = np.eye(4, 3, dtype=bool) if sub is None else sub
    return dm.MapFrame(AP, AP + 1, AP - 1, G, sub, frame=7)


def axes():
    fig = Figure()
    FigureCanvasAgg(fig)
    return fig.add_subplot()


def drawn(ax, gid):
    return next((c for c in ax.collections if c.get_gid() == gid), None)


def test_isr_closed_form():
    isr = dm.isr_db(G)
    assert isr[0, 1] == pytest.approx(10 * math.log10(0.5))
    assert isr[1, 0] == pytest.approx(-30.0)
    assert isr[3, 2] == pytest.approx(10 * math.log10(0.2))
    assert np.all(np.isneginf(np.diagonal(isr)))


@pytest.mark.parametrize(
    "threshold, edges",
    [
        (-10.0, {(0, 1), (2, 3)}),
        (-20.0, {(0, 1), (0, 2), (2, 3)}),
        (-5.0, {(0, 1)}),
        (0.0, set()),
        (-40.0, {(0, 1), (0, 2), (2, 3)}),
        (-61.0, {(0, 1), (0, 2), (0, 3), (1, 2), (1, 3), (2, 3)}),
    ],
)
def test_one_node_per_subnetwork_and_the_edges_the_threshold_implies(threshold, edges):
    ax = axes()
    g = dm.draw_map(ax, frame(), threshold_db=threshold, hall_m=30.0)
    assert g.number_of_nodes() == 4 and len(drawn(ax, "map-nodes").get_offsets()) == 4
    assert {tuple(sorted(e)) for e in g.edges} == edges
    lines = drawn(ax, "map-edges")
    assert (0 if lines is None else len(lines.get_segments())) == len(edges)
    if len(edges) > 1:  # wider for a stronger interferer
        widths = dict(zip([tuple(sorted(e)) for e in g.edges], lines.get_linewidths()))
        strength = {e: g.edges[e]["isr_db"] for e in g.edges}
        strongest = max(strength, key=strength.get)
        assert widths[tuple(sorted(strongest))] == max(widths.values())


def test_threshold_is_strict():
    g = dm.interference_graph(G, threshold_db=10 * math.log10(0.5))
    assert (0, 1) not in g.edges


def test_subbands_by_colour():
    sub = np.array([[1, 0, 0], [0, 1, 1], [0, 0, 0], [1, 1, 1]], bool)
    ax = axes()
    dm.draw_map(ax, frame(sub))
    wedges = [p for p in ax.patches if isinstance(p, Wedge)]
    assert len(wedges) == sub.sum()
    assert len({w.get_facecolor() for w in wedges}) == 3


@pytest.mark.parametrize("M", [1, 3])
def test_every_device_pair_is_drawn_and_joined_to_its_ap(M):
    offsets = np.arange(1, M + 1, dtype=float)[None, :, None]  # (1, M, 1): pair m at distance m + 1
    sensors, actuators = AP[:, None] + offsets, AP[:, None] - offsets  # (N, M, 2)
    ax = axes()
    dm.draw_map(
        ax,
        dm.MapFrame(
            AP,
            sensors if M > 1 else sensors[:, 0],
            actuators if M > 1 else actuators[:, 0],
            G,
            np.eye(4, 3, dtype=bool),
        ),
    )
    for marker, devices in (("^", sensors), ("s", actuators)):
        points = [line for line in ax.lines if line.get_marker() == marker]
        assert len(points) == len(AP)  # one marker line per AP, holding its M devices
        for n, line in enumerate(points):
            np.testing.assert_array_equal(np.column_stack(line.get_data()), devices[n])
    joins = [line for line in ax.lines if line.get_marker() in ("None", "") and len(line.get_xdata()) == 2]
    assert len(joins) == 2 * M * len(AP)


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    d = tmp_path_factory.mktemp("map")
    (d / "s.yaml").write_text(SCENARIO)
    assert (
        main(
            ["run", str(d / "s.yaml"), "--out", str(d / "run"), "--trace", "--quiet", "--workers", "1", "--no-figures"]
        )
        == 0
    )
    return d / "run"


def test_rebuilt_world_is_the_episodes_world_and_subbands_come_from_the_trace(run):
    table = charts.read_trace(run)
    maps = charts.map_frames(run, table, "random", 1, [0, 2])
    sc = config.load(run / "scenario.yaml")
    batch = World(sc, [0, 1])
    for f in range(3):
        batch.advance()
        if f in (0, 2):
            m = maps[0 if f == 0 else 1]
            assert m.frame == f
            np.testing.assert_array_equal(m.ap, batch.ap[1])
            np.testing.assert_array_equal(m.gain, batch.gain_ul[1].mean(axis=(2, 3)))
    rows = [r for r in table.to_pylist() if r["protocol"] == "random" and r["lane"] == 1 and r["frame"] == 2]
    for r in rows:
        if r["event"] == "tx" and r["kind"] == "UL_DATA":
            assert "".join("1" if b else "0" for b in maps[1].subbands[r["subnet"]]) == r["subbands"]


def test_map_verb_and_animation(run, tmp_path, capsys):
    from PIL import Image

    assert main(["map", str(run), "--frame", "1", "--out", str(tmp_path / "m.svg"), "--lane", "1"]) == 0
    assert 'id="map-nodes"' in (tmp_path / "m.svg").read_text()
    assert main(["map", str(run), "--frames", "0:3", "--out", str(tmp_path / "m.gif")]) == 0
    assert Image.open(tmp_path / "m.gif").n_frames == 3
    assert main(["map", str(run), "--frames", "0:2", "--out", str(tmp_path / "m.html")]) == 0
    assert "<script" in (tmp_path / "m.html").read_text()
    capsys.readouterr()
    for argv, needle in (
        (["--frame", "9"], "--frames 9:10: outside the trace"),
        (["--frame", "1", "--frames", "0:2"], "give one of them"),
        (["--out", str(tmp_path / "m.txt")], "--out"),
        (["--frames", "0:2", "--out", str(tmp_path / "m.svg")], "--out"),
        (["--lane", "5"], "--lane 5"),
    ):
        assert main(["map", str(run), *argv]) == 2
        err = capsys.readouterr().err.strip()
        assert "\n" not in err and needle in err, err


def test_the_map_names_its_protocol_and_an_animation_shows_progress_unless_quiet(run, tmp_path, capsys):
    capsys.readouterr()
    assert main(["map", str(run), "--protocol", "random", "--out", str(tmp_path / "m.svg")]) == 0
    assert "Sub-bands of Random, frame 0" in (tmp_path / "m.svg").read_text()
    assert main(["map", str(run), "--out", str(tmp_path / "c.svg")]) == 0  # the default: a centralised one
    assert "Sub-bands of CADIC (Proposed), frame 0" in (tmp_path / "c.svg").read_text()
    capsys.readouterr()
    assert main(["map", str(run), "--frames", "0:3", "--out", str(tmp_path / "m.gif")]) == 0
    err = capsys.readouterr().err
    assert "rebuilding the world" in err and "drawing m.gif" in err and "3/3" in err, err
    assert main(["map", str(run), "--frames", "0:3", "--out", str(tmp_path / "q.gif"), "--quiet"]) == 0
    assert capsys.readouterr().err == ""
