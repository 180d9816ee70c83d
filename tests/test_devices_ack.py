"""The actuators' ACKs with M > 1 pairs per subnetwork (docs/MODEL.md §2.1, §8.2): one ACK per device and
delivered DL, on its pair's resources (its mini-slot of the ACK part, or its share of the grant), resolved
against the same pair of the other subnetworks or the pair holding each sub-band; χ̂ ``predicted_ack`` of
the AP the largest of its pairs'."""

from __future__ import annotations

import numpy as np
import pytest

from netsim.engine.message import Kind
from netsim.engine.simulation import Simulation
from netsim.physics import radio
from netsim.scenario import config
from test_ack import worst_block_sinr_db

SCHEDULING = ["minislot", "subband"]


def _scenario(scheduling: str, **kw):
    data = {
        "episodes": 2,
        "frames": 30,
        "protocols": ["cadic"],
        "deployment": {"n_subnets": 4, "devices_per_subnet": 2},
        "radio": {"device_scheduling": scheduling},
        "protocol": {"cadic": {"chi": "predicted_ack"}},
        "trace": {"lanes": [0]},
    }
    data.update(kw)
    return config.build(data)


def _cols(table) -> dict[str, np.ndarray]:
    return {k: np.asarray(v, dtype=object if isinstance(v[0], str) else None) for k, v in table.to_pydict().items()}


def _bands(bitmap: str) -> np.ndarray:
    return np.array([c == "1" for c in bitmap])


def _device(node: str) -> tuple[int, int]:
    """("act3.1") -> (3, 1)."""
    n, m = node[3:].split(".")
    return int(n), int(m)


@pytest.mark.parametrize("scheduling", SCHEDULING)
def test_each_device_acknowledges_its_delivered_dls_on_its_pairs_resources(scheduling):
    """ACKs per device = its DLs delivered in frames 0 .. T - 2 whose next frame gives its pair ACK resources
    (the AP's grant in its mini-slot; with the split its share of the grant in the last frame's turn),
    counted and traced per device."""
    sc = _scenario(scheduling)
    sim = Simulation(sc, [0, 1], trace=True)
    net = sim.networks[0]
    dl, granted = [], []

    def observe(s):
        t = net.trace
        dl.append((t.count[Kind.DL_CONTROL] - t.fail[Kind.DL_CONTROL]).copy())  # cumulative, (R, D)
        granted.append(net.actuators.ack_granted.copy())

    sim.observers.append(observe)
    res = sim.run()[0]
    delivered = np.diff(np.concatenate([np.zeros_like(dl[0])[None], dl]), axis=0)  # (T, R, D) this frame's
    want = (delivered[:-1] * np.array(granted[1:])).sum(axis=0)
    acks = res.count[Kind.ACK]  # (R, D)
    np.testing.assert_array_equal(acks, want)
    assert (acks[:, 1::2] > 0).all()  # pairs m >= 1 acknowledge too
    rows = _cols(res.rows)
    tx = (rows["kind"] == "ACK") & (rows["event"] == "tx")
    per_device = np.zeros(net.D, int)
    for src, dst in zip(rows["src"][tx], rows["dst"][tx]):
        n, m = _device(src)
        assert dst == f"ap{n}"
        per_device[n * 2 + m] += 1
    np.testing.assert_array_equal(per_device, acks[0])
    # each pair's controller keeps its own ACK state: pairs m >= 1 learn their actuators' forces
    assert all(net.pairs[d].u_held.any() for d in range(1, net.D, 2))


@pytest.mark.parametrize("scheduling", SCHEDULING)
def test_an_ack_is_resolved_against_the_right_interferers(scheduling, monkeypatch):
    """Closed form of each traced ACK's SINR: pair m's actuator -> AP n over its DL link reversed, against the
    other subnetworks' ACKs of the same mini-slot (pair m) or, with the split, of the pair holding each
    sub-band; Pi_ack / M channel uses per block in a mini-slot, Pi_ack with the split."""
    uses: set[float] = set()
    real = radio.block_lost

    def spy(sinr, bits, channel_uses, u, *precision):
        uses.add(float(channel_uses))
        return real(sinr, bits, channel_uses, u, *precision)

    monkeypatch.setattr(radio, "block_lost", spy)
    sc = _scenario(
        scheduling, episodes=1, frames=20, protocols=["fp"], radio={"device_scheduling": scheduling, "ack": True}
    )
    sim = Simulation(sc, [0], trace=True)
    gains = []
    sim.observers.append(lambda s: gains.append([(g[0].copy(), own[0].copy()) for g, own, _ in s.world.pair_dl]))
    res = sim.run()[0]
    rows = _cols(res.rows)
    ack = np.flatnonzero(rows["kind"] == "ACK")
    checked = 0
    for i in ack:
        if rows["event"][i] == "tx":
            continue
        frame, (n, m) = rows["frame"][i], _device(rows["src"][i])
        sent = [j for j in ack if rows["frame"][j] == frame and rows["event"][j] == "tx"]
        others = [  # the gain (L, K) from pair jm's actuator of subnetwork jn to AP n
            (rows["power_dbm"][j], _bands(rows["subbands"][j]), gains[frame][jm][0][:, :, jn, n])
            for j in sent
            for jn, jm in [_device(rows["src"][j])]
            if jn != n and (scheduling == "subband" or jm == m)
        ]
        own = gains[frame][m][1][:, :, n]  # (L, K): pair m's own link of subnetwork n
        want = worst_block_sinr_db(
            rows["power_dbm"][i], _bands(rows["subbands"][i]), own, others, sc.radio.noise_per_block_w
        )
        assert rows["sinr_db"][i] == pytest.approx(want, abs=1e-4)  # float32 gains
        checked += 1
    assert checked > 40
    ack_uses = sc.radio.ack_channel_uses / (2 if scheduling == "minislot" else 1)
    assert ack_uses in uses


@pytest.mark.parametrize("scheduling", SCHEDULING)
def test_predicted_ack_decides_on_the_largest_of_its_pairs(scheduling, monkeypatch):
    from netsim.protocols.cadic import Cadic

    sc = _scenario(scheduling, frames=40, episodes=3, deployment={"n_subnets": 8, "devices_per_subnet": 2})
    decided, apart = [], []
    real = Cadic._chi

    def spy(self, ctx):
        chi = real(self, ctx)
        pairs = [ctx.net.pairs[ctx.n * 2 + m] for m in range(2)]
        est = [c.estimated_cost("predicted_ack") for c in pairs]
        np.testing.assert_array_equal(chi, np.max(est, axis=0))
        decided.append(np.isfinite(chi).all() and not np.array_equal(chi, est[0]))
        apart.append([not np.array_equal(e, c.estimated_cost("predicted")) for e, c in zip(est, pairs)])
        return chi

    monkeypatch.setattr(Cadic, "_chi", spy)
    Simulation(sc, [0, 1, 2]).run()
    assert len(decided) == 40 * 8 and any(decided)  # the largest is often pair 1's
    assert np.any(apart, axis=0).all()  # each pair's predicted_ack is its own (its ACKs), not its predicted


@pytest.mark.parametrize("scheduling", SCHEDULING)
def test_the_context_gives_every_pairs_ack_and_held_force(scheduling, monkeypatch):
    from netsim.protocols.cadic import Cadic

    sc = _scenario(scheduling, frames=30, episodes=3)
    seen, differ = [], []
    real = Cadic.after_ul

    def spy(self, ctx):
        real(self, ctx)
        pairs = ctx.net.pairs_of(ctx.n)
        acks, held = ctx.last_acks(), ctx.held_forces()
        assert acks.shape == held.shape == (ctx.R, 2)
        for m, c in enumerate(pairs):
            np.testing.assert_array_equal(acks[:, m], c.ack_rx)
            np.testing.assert_array_equal(held[:, m], c.u_held)
        np.testing.assert_array_equal(acks[:, 0], ctx.last_ack())
        np.testing.assert_array_equal(held[:, 0], ctx.held_force())  # the one-pair calls are pair 0's
        seen.append(acks.any())
        differ.append(not np.array_equal(held[:, 0], held[:, 1]))

    monkeypatch.setattr(Cadic, "after_ul", spy)
    Simulation(sc, [0, 1, 2]).run()
    assert any(seen) and any(differ)  # ACKs arrive, and the two pairs' actuators hold different forces


@pytest.mark.parametrize("scheduling", SCHEDULING)
def test_acks_change_nothing_else_with_several_devices(scheduling):
    """The ACK part is the ACKs' own: with radio.ack on, every cost, UL and DL is as without."""
    kw = {"protocols": ["fp", "random"], "protocol": {}}
    off = Simulation(_scenario(scheduling, **kw), [0, 1]).run()
    on = Simulation(_scenario(scheduling, **kw, radio={"device_scheduling": scheduling, "ack": True}), [0, 1]).run()
    for a, b in zip(off, on):
        assert b.count[Kind.ACK].sum() > 0 and a.count[Kind.ACK].sum() == 0
        np.testing.assert_array_equal(a.cost, b.cost)
        for kind in (Kind.UL_DATA, Kind.DL_CONTROL):
            np.testing.assert_array_equal(a.count[kind], b.count[kind])
            np.testing.assert_array_equal(a.fail[kind], b.fail[kind])


@pytest.mark.parametrize("scheduling", SCHEDULING)
def test_a_lane_gives_the_same_acks_in_any_batch(scheduling):
    sc = _scenario(scheduling)
    alone, batch = Simulation(sc, [1]).run()[0], Simulation(sc, [0, 1]).run()[0]
    np.testing.assert_array_equal(batch.cost[1], alone.cost[0])
    for kind in (Kind.ACK, Kind.DL_CONTROL):
        np.testing.assert_array_equal(batch.count[kind][1], alone.count[kind][0])
        np.testing.assert_array_equal(batch.fail[kind][1], alone.fail[kind][0])
