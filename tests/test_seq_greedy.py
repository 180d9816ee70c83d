"""Seq Greedy: the sequential least-interfered choice, the held allocation, and the execution costs
against the paper's complexity section."""

from __future__ import annotations

import numpy as np
import pytest

from netsim.engine.message import SENSING, SIGNALLING, Kind
from netsim.engine.simulation import Simulation
from netsim.scenario import config


def _scenario(N=6, frames=25, episodes=3, interference="per_subband", **extra):
    return config.build(
        {
            "episodes": episodes,
            "frames": frames,
            "protocols": ["seq_greedy"],
            "deployment": {"n_subnets": N},
            "protocol": {"seq_greedy": {"interference": interference}},
            **extra,
        }
    )


class _Watch:
    """Observer: each AP's allocation and the frame's UL gains, at every frame end."""

    def __init__(self, sim):
        self.net = sim.networks[0]
        self.power, self.bands, self.gain = [], [], []

    def __call__(self, sim):
        aps = self.net.aps
        self.power.append(np.stack([ap.ctx.power_w for ap in aps], axis=1))  # (R, N)
        self.bands.append(np.stack([ap.ctx.subbands for ap in aps], axis=1))  # (R, N, L)
        self.gain.append(sim.world.gain_ul.copy())  # (R, N_rx, N_tx, L, K)


def _run(sc, episodes):
    sim = Simulation(sc, episodes)
    watch = _Watch(sim)
    sim.observers.append(watch)
    res = sim.run()[0]
    return sim, watch, res


@pytest.mark.parametrize("interference", ["per_subband", "wideband"])
def test_sequential_least_interfered_choice(interference):
    N, L, period = 7, 3, 10
    sc = _scenario(N=N, frames=25, interference=interference)
    sim, w, _ = _run(sc, [0, 1, 2])
    net = sim.networks[0]
    p_max, K, noise = net.p_max_w, net.world.K, net.medium.noise_w
    R = net.world.R
    for f in range(sc.frames):
        bands = w.bands[f]
        assert np.all(bands.sum(axis=2) == 1)  # one sub-band ...
        assert np.all(w.power[f] == p_max)  # ... at P_max
        if f % period:
            np.testing.assert_array_equal(bands, w.bands[f - 1])  # held between periods
            continue
        pick = bands.argmax(axis=2)  # (R, N)
        assert np.all(pick[:, :L] == np.arange(L))  # the first L take sub-bands 1..L, distinct
        g = w.gain[f]
        for i in range(N):  # subnetwork i's view of the reference signals of 0..i-1
            heard = np.zeros((R, L))
            for m in range(i):
                on = bands[:, m]  # (R, L)
                if interference == "wideband":
                    heard += on * g[:, i, m].sum(axis=(1, 2))[:, None]
                else:
                    heard += on * (p_max / K) * g[:, i, m].sum(axis=2)
            if interference == "per_subband":
                heard += noise * K
            best = heard.min(axis=1, keepdims=True)
            first_best = np.argmax(heard <= best, axis=1)
            np.testing.assert_array_equal(pick[:, i], first_best, err_msg=f"frame {f} subnet {i}")


def test_ul_transmissions_use_the_chosen_subband():
    sc = _scenario(N=5, frames=12, episodes=2, trace={"lanes": [0, 1]})
    sim = Simulation(sc, [0, 1], trace=True)
    w = _Watch(sim)
    sim.observers.append(w)
    res = sim.run()[0]
    t = res.rows.to_pydict()
    n_ul = 0
    for i, kind in enumerate(t["kind"]):
        if kind == "UL_DATA" and t["event"][i] == "tx":
            f, r, n = t["frame"][i], t["lane"][i], t["subnet"][i]
            want = "".join("1" if b else "0" for b in w.bands[f][r, n])
            assert t["subbands"][i] == want
            assert t["power_dbm"][i] == pytest.approx(0.0)
            n_ul += 1
    assert n_ul > 20


@pytest.mark.parametrize("N", [10, 15])
def test_costs_match_the_complexity_section(N):
    """Per period: N REF_SIGNAL messages (one per subnetwork, on the air until the last one has
    decided) and N L sensing operations (each subnetwork senses the L sub-bands once, at its turn).
    The per-period total grows linearly with N (and subnetwork i must wait for the i before it);
    nothing else is signalled or sensed."""
    L, T, period, R = 3, 25, 10, 2
    periods = -(-T // period)  # frames 0, 10, 20
    sc = _scenario(N=N, frames=T, episodes=R)
    res = Simulation(sc, list(range(R))).run()[0]
    ref, sense = res.count[Kind.REF_SIGNAL], res.count[Kind.RSSI_SENSE]
    assert np.all(ref == periods) and np.all(sense == L * periods)
    assert np.all(ref.sum(axis=1) == N * periods)
    assert np.all(sense.sum(axis=1) == N * L * periods)
    assert res.fail[Kind.REF_SIGNAL].sum() == 0
    for kind in (*SENSING, *SIGNALLING):
        if kind not in (Kind.RSSI_SENSE, Kind.REF_SIGNAL):
            assert res.count[kind].sum() == 0, kind


def test_period_is_configurable():
    sc = config.build(
        {
            "episodes": 1,
            "frames": 9,
            "protocols": ["seq_greedy"],
            "deployment": {"n_subnets": 4},
            "protocol": {"seq_greedy": {"period_frames": 4}},
        }
    )
    res = Simulation(sc, [0]).run()[0]
    assert np.all(res.count[Kind.REF_SIGNAL] == 3)  # frames 0, 4, 8
