"""The baselines outside the paper, cgc, greedy, nnca and wmmse (docs/MODEL.md §7.6-§7.9): counted
sensing and signalling against their formulas, CGC's colouring on constructed gains, the greedy and
NNCA rules, the sensing they use, lossy transports, and the command line."""

from __future__ import annotations

import networkx as nx
import numpy as np
import pytest

from netsim.cli import main
from netsim.engine.message import Kind
from netsim.engine.simulation import Simulation
from netsim.protocols import info
from netsim.protocols.cgc import STRATEGIES, colour_subbands, interference_graph, merge_classes
from netsim.protocols.greedy import Greedy
from netsim.protocols.nnca import nnca_choice
from netsim.scenario import config
from test_lossy_protocols import TestTransport, lanes

NEW = ["cgc", "greedy", "nnca", "wmmse"]


def _scenario(protocols, N=5, frames=20, episodes=2, protocol=None, extra=None):
    data = {
        "episodes": episodes,
        "frames": frames,
        "protocols": list(protocols),
        "deployment": {"n_subnets": N},
        "protocol": protocol or {},
    }
    data.update(extra or {})
    return config.build(data)


def _run(sc, observers=()):
    sim = Simulation(sc, list(range(sc.episodes)), observers=list(observers))
    return sim, sim.run()


# ---- declared facts and counted costs -----------------------------------------------------------
def test_declarations():
    sc = _scenario(NEW, protocol={name: {"period_frames": p} for name, p in zip(NEW, (4, 2, 3, 5))})
    for name, period in zip(NEW, (4, 2, 3, 5)):
        cls = info(name)
        assert not cls.in_paper and cls.section == name and cls.period_frames(sc) == period
        assert cls.display_name and cls.short_name and cls.colour
    assert "cgc" not in config.build({}).protocols  # the default run is the paper's eight


def test_counted_sensing_and_signalling_equal_the_formulas():
    N, L, T = 5, 3, 20
    periods = {"cgc": 4, "greedy": 2, "nnca": 3, "wmmse": 5}
    sc = _scenario(NEW, N=N, frames=T, protocol={k: {"period_frames": p} for k, p in periods.items()})
    _, results = _run(sc)
    for res in results:
        P = periods[res.protocol]
        n_periods = -(-T // P)
        sensing_per_period, messages_per_period = info(res.protocol).paper_cost(N, L)
        sense = res.count[Kind.CHANNEL_SENSE] + res.count[Kind.RSSI_SENSE]  # (R, N)
        signalling = sum(res.count[k] for k in (Kind.CHANNEL_REPORT, Kind.ALLOCATION, Kind.PARAMS, Kind.REF_SIGNAL))
        assert (sense == n_periods * sensing_per_period).all(), res.protocol
        assert (signalling.sum(axis=1) == n_periods * messages_per_period).all(), res.protocol
        if res.protocol in ("cgc", "wmmse"):  # L (N - 1) link sensings, L N reports, one allocation each
            assert (res.count[Kind.CHANNEL_SENSE] == n_periods * L * (N - 1)).all()
            assert (res.count[Kind.CHANNEL_REPORT] == n_periods * L * N).all()
            assert (res.count[Kind.ALLOCATION] == n_periods).all()
        assert np.isfinite(res.cost).all()
    assert info("greedy").paper_cost(N, L) == (L, 0) and info("nnca").paper_cost(N, L) == (L * (N - 1), 0)
    assert info("cgc").paper_cost(N, L) == info("wmmse").paper_cost(N, L) == (L * (N - 1), L * N * N + N)


# ---- CGC ----------------------------------------------------------------------------------------
def _gains_of_graph(graph: nx.Graph, N: int, L: int, rng) -> np.ndarray:
    """(1, N, N, L) gains: own -50 dB, -60 dB across an edge of ``graph`` (mutual ISR -7 dB), -100 dB
    otherwise (mutual ISR -47 dB), with +-1 dB of per-sub-band variation."""
    db = np.full((N, N, L), -100.0)
    for a, b in graph.edges:
        db[a, b] = db[b, a] = -60.0
    db[np.arange(N), np.arange(N)] = -50.0
    return 10 ** ((db + rng.uniform(-1, 1, db.shape)) / 10)[None]


def _proper(graph: nx.Graph, band: np.ndarray) -> bool:
    return all(band[a] != band[b] for a, b in graph.edges)


@pytest.mark.parametrize("strategy", ["largest_first", "DSATUR", "smallest_last", "connected_sequential_bfs"])
def test_cgc_colouring_is_proper_when_l_colours_suffice(strategy):
    rng = np.random.default_rng(0)
    graphs = [nx.cycle_graph(7), nx.petersen_graph(), nx.complete_bipartite_graph(3, 4), nx.wheel_graph(7)]
    graphs += [nx.gnp_random_graph(12, 0.3, seed=s) for s in range(6)]
    for graph in graphs:
        N = graph.number_of_nodes()
        G = _gains_of_graph(graph, N, 4, rng)
        built, _ = interference_graph(G[0], "threshold", -20.0, 2)
        assert set(map(frozenset, built.edges)) == set(map(frozenset, graph.edges))
        need = max(nx.greedy_color(graph, strategy=STRATEGIES[strategy]).values()) + 1
        for L in range(need, need + 2):
            band = colour_subbands(G[..., :L], "threshold", -20.0, 2, strategy)[0]
            assert _proper(graph, band), (graph, L)
            assert band.max() < L


def test_cgc_merges_the_weakest_conflict_when_colours_exceed_l():
    """K4 needs 4 colours; with L = 3 the pair of least mutual ISR (0-3 here) shares a sub-band, and
    every other pair is apart."""
    N, L = 4, 3
    s_db = {(0, 1): -10, (0, 2): -12, (0, 3): -30, (1, 2): -11, (1, 3): -13, (2, 3): -14}
    G = np.full((1, N, N, L), 1.0)
    for (a, b), d in s_db.items():  # w[a, b] = w[b, a] = s / 2 with own gains 1
        G[0, a, b] = G[0, b, a] = 10 ** (d / 10) / 2
    band = colour_subbands(G, "threshold", -40.0, 2, "largest_first")[0]
    assert band[0] == band[3] and len({band[0], band[1], band[2]}) == 3
    # the rule by hand: classes {0}, {1}, {2}, {3} -> merge the least total ratio
    s = np.zeros((N, N))
    for (a, b), d in s_db.items():
        s[a, b] = s[b, a] = 10 ** (d / 10)
    assert merge_classes(np.arange(N), s, L).tolist() == [0, 1, 2, 0]
    assert merge_classes(np.arange(N), s, 2).tolist() == [0, 1, 1, 0]  # then {1} + {2} (-11 dB + ...)


def test_cgc_knn_graph_keeps_each_aps_k_strongest_interferers():
    rng = np.random.default_rng(4)
    N, L, k = 8, 3, 2
    G = 10 ** (rng.uniform(-100, -60, (N, N, L)) / 10)
    G[np.arange(N), np.arange(N)] = 1e-5
    graph, _ = interference_graph(G, "knn", 0.0, k)
    w = G.mean(axis=2) / 1e-5
    np.fill_diagonal(w, -1)
    want = {frozenset((n, int(m))) for n in range(N) for m in np.argsort(-w[n])[:k]}
    assert set(map(frozenset, graph.edges)) == want
    assert all(graph.degree[n] >= k for n in range(N))


def test_cgc_sub_bands_follow_the_per_subband_gains():
    """Two subnetworks that must share (N = 3 all in conflict, L = 2 after the merge) get the sub-band
    where their mutual gain is lowest."""
    N, L = 3, 2
    G = np.full((1, N, N, L), 1e-3)
    G[0, np.arange(N), np.arange(N)] = 1.0
    G[0, 0, 2] = G[0, 2, 0] = [1e-4, 1e-6]  # 0-2 the weakest pair, weaker still on sub-band 1
    band = colour_subbands(G, "threshold", -40.0, 2, "largest_first")[0]
    assert band[0] == band[2] == 1 and band[1] == 0


# ---- greedy and NNCA ------------------------------------------------------------------------------
class _Ctx:
    """The few APContext members the switching protocols read (one AP, R lanes)."""

    def __init__(self, R, L, draws, frame=0):
        self.R, self.L, self.n, self.frame, self.p_max_w = R, L, 0, frame, 1e-3
        self.state: dict = {}
        self._draws = draws
        self.power_w = self.subbands = None

    def draws(self, key):
        return self._draws[key]

    def allocate(self, power_w, subbands):
        self.power_w, self.subbands = power_w, subbands


def test_greedy_moves_to_the_least_interfered_subband_with_the_switch_probability():
    R, L = 4000, 3
    sc = _scenario(["greedy"], protocol={"greedy": {"period_frames": 1, "switch_probability": 0.3}})
    proto = Greedy(sc)
    rng = np.random.default_rng(5)
    draws = {"init_subband": np.zeros((R, 1), np.intp), "switch_u": rng.random((R, 2, 1))}
    ctx = _Ctx(R, L, draws)
    proto.decide(ctx)  # frame 0: the initial sub-band 0
    ctx.state["rssi"] = np.tile([3.0, 2.0, 1.0], (R, 1))
    ctx.state["rssi"][: R // 2, 0] = 0.5  # half the lanes: already on the quietest
    ctx.frame = 1
    proto.decide(ctx)
    band = ctx.subbands.argmax(axis=1)
    assert (band[: R // 2] == 0).all()  # no better sub-band: stay
    moved = band[R // 2 :] == 2
    assert set(band[R // 2 :]) <= {0, 2}
    np.testing.assert_array_equal(moved, draws["switch_u"][R // 2 :, 0, 0] < 0.3)
    assert abs(moved.mean() - 0.3) < 0.03  # geometric delay: p per period


def test_nnca_avoids_its_k_nearest_neighbours_subbands():
    # AP 0 hears neighbours 1 (strong, sub-band 0), 2 (middle, sub-band 1), 3 (weak, sub-band 2)
    rx = np.zeros((3, 4, 3))
    rx[:, 1, 0], rx[:, 2, 1], rx[:, 3, 2] = 1e-6, 1e-8, 1e-10
    band = np.array([0, 2, 1])
    target, move = nnca_choice(rx, band, k=2)
    # the 2 nearest use sub-bands 0 and 1: sub-band 2 is free of them
    assert target.tolist() == [2, 2, 2] and move.tolist() == [True, False, True]
    target, move = nnca_choice(rx, band, k=3)  # every sub-band conflicts: the weakest conflict, 2
    assert target.tolist() == [2, 2, 2] and move.tolist() == [True, False, True]
    silent = rx.copy()
    silent[:, 1] = 0.0  # a silent neighbour is no neighbour: sub-band 0 is free, and quieter than 2
    target, move = nnca_choice(silent, band, k=2)
    assert target.tolist() == [0, 0, 0] and move.tolist() == [False, True, True]


def test_sense_received_is_gain_times_per_block_power():
    """FP: every device on all L sub-bands at P_max, so a transmitting device m puts P_max / (L K) on
    every block: AP n receives sum_k g[n, m, l, k] P_max / (L K) per sub-band; silent devices 0."""
    seen = []

    class Probe(info("fp")):  # type: ignore[misc, valid-type]
        def after_ul(self, ctx):
            seen.append((ctx.n, ctx.sense_received(), ctx.net.world.gain_ul[:, ctx.n].copy()))

    sc = _scenario(["fp"], N=4, frames=3)
    sim = Simulation(sc, [0, 1], protocols=[], variants=[("fp", Probe(sc), sc)])
    res = sim.run()[0]
    R, N, L, K = 2, 4, sc.radio.n_subbands, sc.radio.blocks_per_subband
    assert (res.count[Kind.CHANNEL_SENSE] == 3 * L * (N - 1)).all()
    some = 0
    for n, rx, g in seen:
        want = g.sum(axis=3) * sc.radio.p_max_w / (L * K)
        assert rx.shape == (R, N, L) and (rx[:, n] == 0).all()
        on = rx > 0
        some += on.sum()
        np.testing.assert_allclose(rx[on], want[on], rtol=1e-6)
        assert (on == on[:, :, :1]).all()  # a device is heard on all its sub-bands or none
    assert some > 0


# ---- lossy transports ---------------------------------------------------------------------------
@pytest.mark.parametrize("protocol", ["cgc", "wmmse"])
def test_lost_allocation_keeps_the_last_one(protocol):
    """AP 2's ALLOCATION of period 1 is lost in lane 1: there AP 2 keeps period 0's allocation until
    period 2's arrives; elsewhere and in the other lanes everything is as with every message."""
    R, N, P, T = 3, 5, 5, 16

    def rule(msg, frame):
        if msg.kind == Kind.ALLOCATION and msg.subnet == 2 and msg.payload[0][1] == 1:
            return [(frame + 1, lanes(0, 2))]
        return [(frame + 1, np.ones(R, bool))]

    def watch(store):
        def obs(sim):
            aps = sim.networks[0].aps
            store.append((np.stack([a.ctx.subbands for a in aps], 1), np.stack([a.ctx.power_w for a in aps], 1)))

        return obs

    sc = _scenario([protocol], N=N, frames=T, episodes=R, protocol={protocol: {"period_frames": P}})
    ref: list = []
    _run(sc, [watch(ref)])
    lossy: list = []
    sim = Simulation(sc, list(range(R)), observers=[])
    TestTransport.install(sim, rule)
    sim.observers.append(watch(lossy))
    res = sim.run()[0]
    bands, power = (np.array(a) for a in zip(*lossy))  # (T, R, N, L), (T, R, N)
    bands0, power0 = (np.array(a) for a in zip(*ref))
    assert res.fail[Kind.ALLOCATION][1, 2] == 1 and res.fail[Kind.ALLOCATION].sum() == 1
    held = (bands0[6, 1, 2], power0[6, 1, 2])  # period 0's allocation, applied at frame 2
    assert (bands0[7, 1, 2] != held[0]).any() or power0[7, 1, 2] != held[1]  # period 1's differs
    assert (bands[7:12, 1, 2] == held[0]).all() and (power[7:12, 1, 2] == held[1]).all()
    np.testing.assert_array_equal(power[12:], power0[12:])
    # allocations are applied at frames 2, 7, 12: frames 7..11 hold period 1's, lost for AP 2 in lane 1
    np.testing.assert_array_equal(bands[:, [0, 2]], bands0[:, [0, 2]])
    np.testing.assert_array_equal(np.delete(bands, 2, axis=2), np.delete(bands0, 2, axis=2))
    np.testing.assert_array_equal(bands[12:], bands0[12:])
    assert np.isfinite(res.cost).all()


# the paper's report cycle (ideal's default; off ideal the deployed one is, docs/MODEL.md §7.3)
PAPER_CYCLE = {"reports": "per_gain", "allocate": "on_reports"}


@pytest.mark.parametrize("protocol", ["cgc", "wmmse"])
def test_lossy_backhaul_runs_and_counts_its_losses(protocol):
    sc = _scenario(
        [protocol],
        N=4,
        frames=20,
        protocol={protocol: {"period_frames": 4, **PAPER_CYCLE}},
        extra={"signalling": {"transport": "backhaul", "backhaul": {"loss": 0.05, "latency_us": 500}}},
    )
    _, (res,) = _run(sc)
    assert res.fail[Kind.CHANNEL_REPORT].sum() > 0 and np.isfinite(res.cost).all()
    assert (res.count[Kind.CHANNEL_REPORT] == 5 * 3 * 4).all()  # sent: 5 periods x L N, lost or not
    # one allocation per period at most in a lane; none before the lane has held every gain once
    assert res.count[Kind.ALLOCATION].sum() > 0 and (res.count[Kind.ALLOCATION] <= 5).all()


@pytest.mark.parametrize("protocol", ["cgc", "wmmse"])
def test_air_transport_runs(protocol):
    sc = _scenario([protocol], N=4, frames=12, protocol={protocol: {"period_frames": 4, **PAPER_CYCLE}})
    sc = config.build({**sc.model_dump(mode="json"), "signalling": {"transport": "air"}})
    _, (res,) = _run(sc)
    assert (res.count[Kind.CHANNEL_REPORT] == 3 * 3 * 4).all() and np.isfinite(res.cost).all()
    assert res.count[Kind.ALLOCATION].sum() > 0
    assert res.transport[Kind.CHANNEL_REPORT]["airtime_us"].sum() > 0  # carried over the parent cell


def test_a_lanes_numbers_do_not_depend_on_its_batch():
    sc = _scenario(
        NEW, N=5, frames=12, episodes=3, protocol={"cgc": {"period_frames": 4}, "wmmse": {"period_frames": 4}}
    )
    _, whole = _run(sc)
    for e in range(3):
        single = Simulation(sc, [e]).run()
        for a, b in zip(whole, single):
            np.testing.assert_array_equal(a.cost[e], b.cost[0])
            for kind in (Kind.CHANNEL_SENSE, Kind.RSSI_SENSE, Kind.ALLOCATION):
                np.testing.assert_array_equal(a.count[kind][e], b.count[kind][0])


# ---- the command line ---------------------------------------------------------------------------
TINY = "name: tiny\nepisodes: 2\nframes: 12\nbatch: 2\ndeployment: {n_subnets: 4}\n"


def test_netsim_run_the_four(tmp_path, capsys):
    import pyarrow.parquet as pq

    p = tmp_path / "tiny.yaml"
    p.write_text(TINY)
    out = tmp_path / "run"
    argv = ["run", str(p), "--protocols", ",".join(NEW), "--out", str(out), "--workers", "1", "--quiet", "--no-figures"]
    assert main(argv) == 0
    plants = pq.read_table(out / "plants.parquet").to_pylist()
    assert {r["protocol"] for r in plants} == set(NEW)
    assert all(np.isfinite(r["cost"]) for r in plants)


@pytest.mark.parametrize(
    "text, needle",
    [
        ("protocol: {cgc: {strategy: random}}\n", "protocol.cgc.strategy"),
        ("protocol: {greedy: {switch_probability: 0}}\n", "protocol.greedy.switch_probability"),
        ("protocol: {wmmse: {subbands: some}}\n", "protocol.wmmse.subbands"),
        ("protocol: {nnca: {k: 0}}\n", "protocol.nnca.k"),
    ],
)
def test_bad_parameters_one_line_exit_2(text, needle, tmp_path, capsys):
    p = tmp_path / "bad.yaml"
    p.write_text(TINY + text)
    assert main(["validate", str(p)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and needle in err[0], err
