"""The actuators' ACK (docs/MODEL.md §8.2) and CADIC's χ̂ ``predicted_ack``: off by default, counted as
intra-subnetwork radio traffic, one per delivered DL, resolved over the reversed DL link, and the
estimator's force the one the actuator holds."""

from __future__ import annotations

import numpy as np
import pytest

from netsim.cli import main
from netsim.engine.message import BITS, SIGNALLING, Kind
from netsim.engine.simulation import Simulation
from netsim.physics import control, radio
from netsim.protocols.cadic import Cadic
from netsim.scenario import config
from netsim.studies import runner


def _scenario(**over):
    """A 4-subnetwork, 2-episode, 40-frame CADIC scenario with dotted-key overrides."""
    base = {"episodes": 2, "frames": 40, "protocols": ["cadic"], "deployment": {"n_subnets": 4}}
    return config.build(config.apply_overrides(base, over))


class _PerfectCadic(Cadic):
    """CADIC on a perfect channel (every transmission delivered, as for Ideal; test only)."""

    perfect_channel = True


def _cols(table) -> dict[str, np.ndarray]:
    """An Arrow table's columns as numpy arrays."""
    return {k: np.asarray(v, dtype=object if isinstance(v[0], str) else None) for k, v in table.to_pydict().items()}


def _bands(bitmap: str) -> np.ndarray:
    return np.array([c == "1" for c in bitmap])


# ----------------------------------------------------------------------------------- the switch
def test_acks_are_off_by_default_and_on_for_predicted_ack():
    sc = _scenario(frames=5)
    net = Simulation(sc, [0]).networks[0]
    assert not net.medium.ack and not net.aps[0].acks_on
    with pytest.raises(RuntimeError, match="radio.ack"):
        net.aps[0].ctx.last_ack()
    with pytest.raises(RuntimeError, match="predicted_ack"):
        net.aps[0].estimated_cost("predicted_ack")
    res = Simulation(sc, [0]).run()[0]
    assert res.count[Kind.ACK].sum() == 0 and res.bits[Kind.ACK].sum() == 0
    assert Simulation(_scenario(**{"protocol.cadic.chi": "predicted_ack"}), [0]).networks[0].medium.ack
    assert Simulation(_scenario(**{"radio.ack": True}), [0]).networks[0].medium.ack


def test_acks_change_nothing_else():
    """ACKs have their own part of the UL slot: with them on, every plant, UL and DL is as without."""
    over = {"episodes": 3, "frames": 60, "deployment.n_subnets": 6}
    off = Simulation(_scenario(**over), [0, 1, 2]).run()[0]
    on = Simulation(_scenario(**over, **{"radio.ack": True}), [0, 1, 2]).run()[0]
    assert on.count[Kind.ACK].sum() > 0
    np.testing.assert_array_equal(on.cost, off.cost)
    for k in (Kind.UL_DATA, Kind.DL_CONTROL, Kind.GRANT, Kind.RSSI_SENSE):
        np.testing.assert_array_equal(on.count[k], off.count[k])
        np.testing.assert_array_equal(on.fail[k], off.fail[k])


# ------------------------------------------------------------------------------------- counting
def test_one_ack_per_delivered_dl_counted_as_intra_subnetwork_radio():
    sc = _scenario(**{"episodes": 4, "frames": 60, "deployment.n_subnets": 6, "protocol.cadic.chi": "predicted_ack"})
    sim = Simulation(sc, [0, 1, 2, 3], trace=True)
    net = sim.networks[0]
    before_last: dict = {}

    def observe(s):  # the DLs delivered up to frame T - 2: the last frame's DLs get no next UL slot
        if s.clock.frame == sc.frames - 2:
            t = net.trace
            before_last["dl"] = (t.count[Kind.DL_CONTROL] - t.fail[Kind.DL_CONTROL]).sum(axis=1)

    sim.observers.append(observe)
    res = sim.run()[0]
    acks = res.count[Kind.ACK].sum(axis=1)  # (R,)
    np.testing.assert_array_equal(acks, before_last["dl"])  # CADIC always transmits: every one is sent
    assert (acks > 0).all() and res.bits[Kind.ACK].sum() == BITS[Kind.ACK] * acks.sum()
    assert Kind.ACK not in SIGNALLING  # like GRANT: not inter-subnetwork coordination overhead
    # costs.parquet: delivered = count - failures, as for the other radio kinds
    costs = _cols(runner.results_to_tables([res])["costs"])
    row = costs["kind"] == "ACK"
    order = np.argsort(costs["episode"][row])
    assert costs["count"][row][order].tolist() == acks.tolist()
    assert costs["lost"][row][order].tolist() == res.fail[Kind.ACK].sum(axis=1).tolist()
    assert (costs["delivered"][row] + costs["lost"][row])[order].tolist() == acks.tolist()
    # traced: a tx row in the UL slot, then an rx or a drop row at its end, per ACK of the traced lane
    rows = _cols(res.rows)
    ack = rows["kind"] == "ACK"
    tx, lane = ack & (rows["event"] == "tx"), sc.trace.lanes[0]
    assert tx.sum() == acks[lane]
    assert set(rows["tick"][tx] % 1000) == {50} and set(rows["tick"][ack & ~tx] % 1000) == {150}
    assert (ack & (rows["event"] == "drop")).sum() == res.fail[Kind.ACK].sum(axis=1)[lane]
    assert all(s.startswith("act") for s in rows["src"][ack]) and all(d.startswith("ap") for d in rows["dst"][ack])


def worst_block_sinr_db(power_dbm, subbands, own_gain, others, noise_w: float) -> float:
    """Closed form of a received message's SINR (dB): the worst over its blocks of its power per block
    (split evenly over the blocks of ``subbands`` (L,) bool) times ``own_gain`` (L, K) over noise plus
    each of ``others`` = [(power_dbm, subbands (L,), gain (L, K) to this receiver)] sending on that sub-band."""
    K = own_gain.shape[1]
    worst = np.inf
    for band in np.flatnonzero(subbands):
        for k in range(K):
            ipn = noise_w + sum(radio.dbm_to_w(p) / (sub.sum() * K) * g[band, k] for p, sub, g in others if sub[band])
            worst = min(worst, radio.dbm_to_w(power_dbm) / (subbands.sum() * K) * own_gain[band, k] / ipn)
    return float(10 * np.log10(worst))


def test_ack_sinr_is_the_reversed_dl_link_against_the_other_acks():
    """Closed form: actuator n -> AP n over gain_dl[n, n] (reciprocity), interference from the other
    actuators' ACKs of the frame on the same blocks over gain_dl[m, n], power split over the blocks."""
    sc = _scenario(**{"episodes": 1, "frames": 30, "deployment.n_subnets": 3, "protocol.cadic.chi": "predicted_ack"})
    sim = Simulation(sc, [0], trace=True)
    gains = []
    sim.observers.append(lambda s: gains.append(s.world.gain_dl[0].copy()))
    res = sim.run()[0]
    rows = _cols(res.rows)
    checked = 0
    ack = np.flatnonzero(rows["kind"] == "ACK")
    for i in ack:
        if rows["event"][i] == "tx":
            continue
        frame, n = rows["frame"][i], rows["subnet"][i]
        g = gains[frame]  # (N, N, L, K): AP j -> actuator i
        others = [
            (rows["power_dbm"][j], _bands(rows["subbands"][j]), g[rows["subnet"][j], n])
            for j in ack
            if rows["frame"][j] == frame and rows["event"][j] == "tx" and rows["subnet"][j] != n
        ]
        want = worst_block_sinr_db(
            rows["power_dbm"][i], _bands(rows["subbands"][i]), g[n, n], others, sc.radio.noise_per_block_w
        )
        assert rows["sinr_db"][i] == pytest.approx(want, abs=1e-4)  # float32 gains
        checked += 1
    assert checked > 20


# ------------------------------------------------------------------------------- predicted_ack
def _pair(over, frames):
    """CADIC on a perfect channel with χ̂ predicted and predicted_ack on the same worlds; per frame
    (at its start) each network's χ̂ of every AP, (T, N, R)."""
    base = {"frames": frames, "control.plant1_probability": 0.3, **over}
    sc_p = _scenario(**base)
    sc_a = _scenario(**base, **{"protocol.cadic.chi": "predicted_ack"})
    sim = Simulation(
        sc_p, [0, 1, 2], variants=[("pred", _PerfectCadic(sc_p), sc_p), ("ack", _PerfectCadic(sc_a), sc_a)]
    )
    chi: dict[str, list] = {"pred": [], "ack": []}

    def observe(s):
        p, a = s.networks
        chi["pred"].append([ap.estimated_cost("predicted") for ap in p.aps])
        chi["ack"].append([ap.estimated_cost("predicted_ack") for ap in a.aps])

    sim.observers.append(observe)
    return sim, sim.run(), {k: np.array(v) for k, v in chi.items()}


def test_predicted_ack_equals_predicted_when_every_dl_is_delivered():
    sim, (pred, ack), chi = _pair({"deployment.n_subnets": 5}, 60)
    assert pred.fail[Kind.DL_CONTROL].sum() == 0 and ack.fail[Kind.ACK].sum() == 0
    assert ack.count[Kind.ACK].sum() > 0 and pred.count[Kind.ACK].sum() == 0
    assert np.isfinite(chi["ack"][5:]).all()
    np.testing.assert_array_equal(chi["ack"], chi["pred"])  # bit for bit
    np.testing.assert_array_equal(ack.cost, pred.cost)
    for ap in sim.networks[1].aps:
        np.testing.assert_array_equal(ap.x_ack, ap.x_pred)


class _MutedCadic(_PerfectCadic):
    """As _PerfectCadic, but subnetwork 0 gets no resources in the frames ``mute[r]`` (R,) (test only)."""

    mute = np.array([-1])

    def decide(self, ctx):
        super().decide(ctx)
        if ctx.n == 0:
            off = self.mute == ctx.frame
            ctx.allocate(np.where(off, 0.0, ctx.power_w), ctx.subbands)


def _lost_dl_run(drop_ack: bool = False, mute_next: bool = False, nack: bool = False):
    """Plant 2 everywhere (a sample every third frame), a perfect channel; subnetwork 0's DL of its
    second sampling frame f0 is lost (or, with ``drop_ack``, delivered but its ACK lost). Returns the
    network, f0 (R,) and per frame end (x_ack, x_pred, x_recv, u_sent, force held, χ̂ predicted_ack,
    last_ack) of AP 0."""
    sc = _scenario(
        **{
            "frames": 14,
            "episodes": 2,
            "deployment.n_subnets": 2,
            "control.plant1_probability": 0.0,
            "protocol.cadic.chi": "predicted_ack",
            "radio.ack_nack": nack,
        }
    )
    proto = _MutedCadic(sc)
    sim = Simulation(sc, [0, 1], variants=[("cadic", proto, sc)])
    net = sim.networks[0]
    f0 = net.world.plants.offset[:, 0] + 3  # (R,)
    if mute_next:  # no resources in the frame after f0: its ACK cannot be sent
        proto.mute = f0 + 1
    deliver = net.deliver

    def lossy(msg):
        if msg.kind is Kind.DL_CONTROL and msg.subnet == 0 and not drop_ack:
            msg.delivered = msg.delivered & (f0 != net.clock.frame)
        deliver(msg)

    net.deliver = lossy
    resolve = net.medium.resolve_acks

    def lossy_acks():
        acks = resolve()
        m = acks[0]
        if drop_ack and m is not None:
            m.delivered = m.delivered & (f0 + 1 != net.clock.frame)
        return acks

    net.medium.resolve_acks = lossy_acks
    log = []

    def observe(s):
        ap = net.aps[0]
        log.append(
            (
                ap.x_ack.copy(),
                ap.x_pred.copy(),
                ap.x_recv.copy(),
                ap.u_sent.copy(),
                net.force[:, 0].copy(),
                ap.estimated_cost("predicted_ack"),
                ap.ctx.last_ack(),
            )
        )

    sim.observers.append(observe)
    sim.run()
    return net, f0, log


@pytest.mark.parametrize("nack", [False, True])
def test_after_a_lost_dl_predicted_ack_predicts_with_the_force_held(nack):
    net, f0, log = _lost_dl_run(nack=nack)
    p, half = net.world.control_params, net.aps[0].half_length
    for r in range(net.world.R):
        f = int(f0[r])
        assert log[f - 2][6][r] and not log[f + 1][6][r]  # the DL before was acknowledged, this one not
        x_ack, x_pred, x_recv, u_sent, held, chi, _ = (v[r] for v in log[f + 2])  # end of frame f + 2
        assert held != u_sent[()]  # the actuator still holds the control of the sample before
        x = x_recv.copy()
        for _ in range(2):  # frames f + 1, f + 2 without a sample, under the force held
            x = control.predict(x[None, None], np.array([[held]]), half[r], p)[0, 0]
        np.testing.assert_array_equal(x_ack, x)
        assert not np.allclose(x_pred, x)  # predicted assumes the control sent
        q = np.asarray(p.q_diag)
        assert chi == pytest.approx((x * x * q).sum() + p.r * held**2, rel=1e-12)


def test_a_lost_ack_is_taken_as_a_lost_dl():
    """The documented ambiguity: without the ACK the AP takes its DL as lost, so with a delivered DL
    and a lost ACK it predicts with the force held before (and the next ACK corrects it)."""
    net, f0, log = _lost_dl_run(drop_ack=True)
    for r in range(net.world.R):
        f = int(f0[r])
        x_ack, x_pred, x_recv, u_sent, held, _, acked = (v[r] for v in log[f + 1])
        assert not acked
        assert held == u_sent[()]  # the DL was delivered
        assert not np.allclose(x_ack, x_pred)  # but the AP believes the old force


def test_without_resources_for_the_ack_the_dl_is_taken_as_delivered():
    """No ACK could be sent (the allocation left subnetwork 0 no power): no news, so the AP falls back
    to ``predicted``'s assumption, here wrongly (its DL was lost)."""
    net, f0, log = _lost_dl_run(mute_next=True)
    for r in range(net.world.R):
        f = int(f0[r])
        x_ack, x_pred, x_recv, u_sent, held, _, acked = (v[r] for v in log[f + 1])
        assert held != u_sent[()] and not acked
        np.testing.assert_array_equal(x_ack, x_pred)


def test_with_nacks_a_lost_answer_is_no_news():
    """radio.ack_nack: the DL is answered even undecoded, so a lost answer means nothing about the DL:
    the AP takes it as delivered (here rightly)."""
    net, f0, log = _lost_dl_run(drop_ack=True, nack=True)
    for r in range(net.world.R):
        x_ack, x_pred, x_recv, u_sent, held, _, acked = (v[r] for v in log[int(f0[r]) + 1])
        assert held == u_sent[()] and not acked
        np.testing.assert_array_equal(x_ack, x_pred)


def test_with_nacks_every_dl_on_the_air_is_answered():
    over = {"episodes": 3, "frames": 60, "deployment.n_subnets": 6, "protocol.cadic.chi": "predicted_ack"}
    sc = _scenario(**over, **{"radio.ack_nack": True})
    sim = Simulation(sc, [0, 1, 2])
    net, sent = sim.networks[0], {}
    sim.observers.append(
        lambda s: (
            sent.setdefault("dl", net.trace.count[Kind.DL_CONTROL].sum(axis=1))
            if s.clock.frame == sc.frames - 2
            else None
        )
    )
    res = sim.run()[0]
    acks = res.count[Kind.ACK].sum(axis=1)
    np.testing.assert_array_equal(acks, sent["dl"])
    lost_dl = res.fail[Kind.DL_CONTROL].sum()
    assert lost_dl > 0 and acks.sum() > Simulation(_scenario(**over), [0, 1, 2]).run()[0].count[Kind.ACK].sum()


# ------------------------------------------------------------------------------------ bad input
@pytest.mark.parametrize(
    ("text", "needle"),
    [
        ("protocol: {cadic: {chi: predicted_acks}}\n", "protocol.cadic.chi"),
        ("radio: {ack_slot_s: 0}\n", "radio.ack_slot_s"),
        ("radio: {ack: maybe}\n", "radio.ack"),
        ("radio: {ack_nack: 3}\n", "radio.ack_nack"),
    ],
)
def test_bad_ack_settings_give_one_line(text, needle, tmp_path, capsys):
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    assert main(["validate", str(path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and needle in err[0], err
