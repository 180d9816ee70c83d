"""Several devices per subnetwork (deployment.devices_per_subnet, docs/MODEL.md §2.1): the drop of M
pairs, the mini-slot blocklength and its BLER against the closed form, the sub-band split, bad input."""

from __future__ import annotations

import math
from collections import Counter

import numpy as np
import pytest
from scipy.stats import norm

from netsim.cli import main
from netsim.core.rng import lane_streams
from netsim.engine.message import Kind
from netsim.engine.simulation import Simulation
from netsim.physics import radio
from netsim.physics.deployment import DeploymentParams, drop
from netsim.physics.radio import RadioParams
from netsim.scenario import config
from netsim.studies.runner import results_to_tables


def _drop(M: int, episodes=(0, 1, 2), **kw):
    params = DeploymentParams(n_subnets=6, devices_per_subnet=M, **kw)
    return params, drop(params, lane_streams(7, list(episodes), "deployment"))


@pytest.mark.parametrize("separation", [0.0, 3.0])
def test_pair_zero_and_the_aps_are_those_of_one_device(separation):
    _, one = _drop(1, min_ap_distance_m=separation)
    _, four = _drop(4, min_ap_distance_m=separation)
    assert one.n_devices == 1 and four.n_devices == 4 and one.sensor_offsets is None
    np.testing.assert_array_equal(four.ap0, one.ap0)
    np.testing.assert_array_equal(four.sensor_offset, one.sensor_offset)
    np.testing.assert_array_equal(four.actuator_offset, one.actuator_offset)
    ap = one.ap0
    np.testing.assert_array_equal(one.sensors(ap)[:, :, 0], one.sensor(ap))
    np.testing.assert_array_equal(four.sensors(ap)[:, :, 0], one.sensor(ap))
    np.testing.assert_array_equal(four.actuators(ap)[:, :, 0], one.actuator(ap))


def test_every_pair_lies_in_the_device_range_and_moves_with_its_ap():
    params, dep = _drop(5, episodes=range(40))
    lo, hi = params.device_distance_m
    for where in (dep.sensors, dep.actuators):
        at = where(dep.ap0)
        assert at.shape == (40, 6, 5, 2)
        dist = np.linalg.norm(at - dep.ap0[:, :, None], axis=-1)
        assert dist.min() >= lo - 1e-12 and dist.max() <= hi + 1e-12
        moved = dep.ap0 + np.array([0.7, -1.3])
        np.testing.assert_allclose(where(moved) - at, np.broadcast_to([0.7, -1.3], at.shape), atol=1e-12)
    offsets = dep.sensors(dep.ap0) - dep.ap0[:, :, None]
    assert len(np.unique(offsets[..., 0])) == offsets[..., 0].size  # every pair its own draw


def test_a_lane_drops_the_same_pairs_in_any_batch():
    _, batch = _drop(3, episodes=(4, 9))
    _, alone = _drop(3, episodes=(9,))
    np.testing.assert_array_equal(batch.sensor_offsets[1], alone.sensor_offsets[0])
    np.testing.assert_array_equal(batch.actuator_offsets[1], alone.actuator_offsets[0])


def test_minislots_shorten_the_blocklength_and_the_bler_is_the_closed_form():
    rp = RadioParams()
    assert rp.symbols_per_slot == 44  # 0.1 ms at 480 kHz, 14 symbols per 15 symbol times
    assert rp.minislot_channel_uses(1) == rp.channel_uses == pytest.approx(1152.0)
    gamma = np.array([0.5, 2.0, 8.0, 40.0])
    bits = rp.bits_per_block(rp.ul_bits, 3)
    for M in (1, 2, 4, 8):
        n = rp.minislot_channel_uses(M)
        assert n == pytest.approx(1152.0 / M)
        capacity = 0.5 * np.log2(1 + gamma)
        dispersion = gamma * (gamma + 2) / (2 * (gamma + 1) ** 2) * math.log2(math.e) ** 2
        closed = norm.sf((n * capacity - bits + 0.5 * math.log2(n)) / np.sqrt(n * dispersion))
        np.testing.assert_allclose(radio.bler(gamma, bits, n), closed, rtol=1e-9, atol=1e-300)
    # the same packet over a quarter of the slot needs more SINR
    assert (radio.bler(gamma, bits, rp.minislot_channel_uses(4)) >= radio.bler(gamma, bits, rp.channel_uses)).all()
    assert radio.bler(8.0, bits, rp.minislot_channel_uses(4)) > 10 * radio.bler(8.0, bits, rp.channel_uses)


def test_the_subband_split_is_disjoint_covers_the_grant_and_is_balanced():
    rng = np.random.default_rng(3)
    grant = rng.random((200, 6)) < 0.6
    for M in (1, 2, 3):
        split = radio.split_subbands(grant, M)
        assert split.shape == (200, M, 6)
        assert (split.sum(axis=1) == grant).all()  # disjoint, and the union is the grant
        counts = split.sum(axis=2)
        assert (counts.max(axis=1) - counts.min(axis=1) <= 1).all()
        assert (counts[:, 0] >= counts[:, -1]).all()  # the first devices get the extra sub-bands
    np.testing.assert_array_equal(
        radio.split_subbands(np.array([True, False, True, True]), 2), [[1, 0, 0, 1], [0, 0, 1, 0]]
    )
    np.testing.assert_array_equal(  # the engine's offset (the frame): the devices take turns
        radio.split_subbands(np.array([True, False, True, True]), 2, offset=1), [[0, 0, 1, 0], [1, 0, 0, 1]]
    )


def _write(tmp_path, text: str):
    p = tmp_path / "s.yaml"
    p.write_text("name: devices\ndeployment: {n_subnets: 3}\nframes: 2\n" + text)
    return p


@pytest.mark.parametrize(
    "sets, says",
    [
        (["deployment.devices_per_subnet=0"], "greater than or equal to 1"),
        (["deployment.devices_per_subnet=45"], "45 mini-slots are more than the 44 OFDM symbols of a slot"),
        (["deployment.devices_per_subnet=3", "radio.slot_s=5e-6"], "3 mini-slots are more than the 2 OFDM"),
        (["deployment.devices_per_subnet=4", "radio.device_scheduling=subband"], "cannot split radio.n_subbands"),
        (
            ["deployment.devices_per_subnet=15", "radio.ack=true"],
            "15 mini-slots are more than the 14 OFDM symbols of the ACK",
        ),
    ],
)
def test_bad_device_counts_are_one_line_and_exit_2(sets, says, tmp_path, capsys):
    p = _write(tmp_path, "")
    args = [a for s in sets for a in ("--set", s)]
    for verb in (["validate", str(p)], ["run", str(p), "--out", str(tmp_path / "run"), "--quiet", "--no-figures"]):
        assert main([*verb, *args]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and "deployment.devices_per_subnet" in err[0] and says in err[0], err
    assert not (tmp_path / "run").exists()


# ---- the engine with M pairs per subnetwork, mini-slots ------------------------------------------


def _scenario(M: int, **kw):
    data = {
        "episodes": 2,
        "frames": 80,
        "protocols": ["ideal", "fp", "random"],
        "deployment": {"n_subnets": 4, "devices_per_subnet": M},
        "trace": {"lanes": [0, 1]},
    }
    data.update(kw)
    return config.build(data)


@pytest.fixture(scope="module", params=["minislot", "subband"])
def three_pairs(request):
    sc = _scenario(3, radio={"device_scheduling": request.param})
    sim = Simulation(sc, [0, 1], trace=True)
    return sim, {r.protocol: r for r in sim.run()}


def test_each_pair_closes_its_own_loop_and_the_tables_count_per_device(three_pairs, tmp_path):
    sim, res = three_pairs
    tables = results_to_tables(list(res.values()))
    plants, rows = tables["plants"].to_pydict(), tables["trace"].to_pydict()
    assert len(plants["protocol"]) == 3 * 2 * 4 * 3
    seen = Counter(
        (rows["protocol"][j], rows["lane"][j], rows["kind"][j], rows["event"][j], rows["src"][j], rows["dst"][j])
        for j in range(len(rows["kind"]))
    )

    def count(proto, ep, kind, event, node):
        return sum(v for (p, e, k, ev, src, dst), v in seen.items() if (p, e, k, ev) == (proto, ep, kind, event)
                   and node in (src, dst))  # fmt: skip

    for i in range(len(plants["protocol"])):
        proto, ep, n, m = (plants[k][i] for k in ("protocol", "episode", "subnet", "device"))
        sensor, actuator = f"sensor{n}.{m}", f"act{n}.{m}"
        assert plants["ul_attempts"][i] == count(proto, ep, "UL_DATA", "tx", sensor) == plants["tx_frames"][i]
        assert plants["ul_failures"][i] == count(proto, ep, "UL_DATA", "drop", sensor)
        assert plants["dl_attempts"][i] == count(proto, ep, "DL_CONTROL", "tx", actuator)
        assert plants["dl_failures"][i] == count(proto, ep, "DL_CONTROL", "drop", actuator)
        assert count(proto, ep, "GRANT", "tx", sensor) == 80  # the grant names the device, every frame
    ideal = res["ideal"]
    assert ideal.cost.shape == (2, 12) and not ideal.failed.any()
    assert (ideal.fail[Kind.UL_DATA] == 0).all() and (ideal.count[Kind.UL_DATA] > 0).all()  # every pair sends
    # the pairs' plants are their own: different draws, different costs
    assert len(np.unique(ideal.cost)) == ideal.cost.size
    assert (res["fp"].fail[Kind.UL_DATA].sum() > 0) and (res["fp"].cost >= 0).all()
    trace = tables["plant_trace"].to_pydict()
    assert sorted(set(trace["device"])) == [0, 1, 2]


def test_a_minislot_has_pi_over_m_channel_uses(monkeypatch):
    seen: list[float] = []
    real, real_lost = radio.bler, radio.block_lost

    def spy(sinr, bits, channel_uses=1152.0, *precision):
        seen.append(float(channel_uses))
        return real(sinr, bits, channel_uses, *precision)

    def spy_lost(sinr, bits, channel_uses, u, *precision):  # the per-block draws (block_success.per_block_ok)
        seen.append(float(channel_uses))
        return real_lost(sinr, bits, channel_uses, u, *precision)

    monkeypatch.setattr(radio, "bler", spy)
    monkeypatch.setattr(radio, "block_lost", spy_lost)
    for M in (1, 4):
        seen.clear()
        Simulation(_scenario(M, frames=5, protocols=["fp"]), [0]).run()
        assert seen and set(seen) == {1152.0 / M}, (M, set(seen))


def test_the_interference_of_a_minislot_comes_from_the_same_pair_of_the_other_subnetworks():
    sc = _scenario(3, frames=6, protocols=["fp"], control={"plant1_probability": 1.0, "sample_periods_frames": [1, 1]})
    checked = []

    def observe(sim):
        w, med = sim.world, sim.networks[0].medium
        p_block = 10 ** (sc.radio.p_max_dbm / 10) / 1000 / (w.L * w.K)  # every sensor sends, on every block
        for m in range(3):
            gain_t, own_t, _ = w.pair_ul[m]  # (R, L, K, N_rx, N_tx), zero diagonal
            want = gain_t.sum(axis=4) * p_block + sc.radio.noise_per_block_w
            np.testing.assert_allclose(med.ul_ipn_slots[m], want, rtol=1e-5)  # float32 gains
        assert not np.allclose(med.ul_ipn_slots[0], med.ul_ipn_slots[1], rtol=1e-3, atol=0)
        checked.append(w.frame)

    Simulation(sc, [0, 1], observers=[observe]).run()
    assert checked == list(range(6))


@pytest.mark.parametrize("scheduling", ["minislot", "subband"])
def test_a_lane_gives_the_same_numbers_in_any_batch(scheduling):
    sc = _scenario(2, frames=40, protocols=["fp", "random"], radio={"device_scheduling": scheduling})
    alone = {r.protocol: r for r in Simulation(sc, [1]).run()}
    batch = {r.protocol: r for r in Simulation(sc, [0, 1]).run()}
    for name in alone:
        np.testing.assert_array_equal(batch[name].cost[1], alone[name].cost[0])
        np.testing.assert_array_equal(batch[name].count[Kind.UL_DATA][1], alone[name].count[Kind.UL_DATA][0])


def _split_scenario(**kw):
    return _scenario(
        2,
        frames=6,
        protocols=["fp"],
        radio={"device_scheduling": "subband"},
        control={"plant1_probability": 1.0, "sample_periods_frames": [1, 1]},
        **kw,
    )


def test_split_pairs_send_on_disjoint_shares_of_the_grant_at_the_aps_power_per_block():
    sc = _split_scenario(trace={"lanes": [0]})
    sim = Simulation(sc, [0], trace=True)
    res = sim.run()[0]
    rows = res.rows.to_pydict()
    p_max_dbm = sc.radio.p_max_dbm
    per_frame: dict = {}
    for j in range(len(rows["kind"])):
        if rows["kind"][j] == "UL_DATA" and rows["event"][j] == "tx":
            per_frame.setdefault((rows["frame"][j], rows["subnet"][j]), []).append(
                (rows["subbands"][j], rows["power_dbm"][j])
            )
    assert len(per_frame) == 6 * 4
    for sent in per_frame.values():
        assert len(sent) == 2
        masks = [np.array([c == "1" for c in sub]) for sub, _ in sent]
        assert not (masks[0] & masks[1]).any() and (masks[0] | masks[1]).all()  # FP grants all L = 3
        for mask, (_, power_dbm) in zip(masks, sent):  # each pair: P L_m / L, the AP's power per block
            assert power_dbm == pytest.approx(p_max_dbm + 10 * np.log10(mask.sum() / 3))
    # the pairs take turns at the extra sub-band: pair 0 of subnetwork 0 holds 101, 010, 101, ...
    mine = [rows["subbands"][j] for j in range(len(rows["kind"])) if rows["kind"][j] == "UL_DATA"
            and rows["event"][j] == "tx" and rows["src"][j] == "sensor0.0"]  # fmt: skip
    assert mine == ["101", "010"] * 3


def test_split_interference_comes_from_the_pair_holding_each_subband(monkeypatch):
    sc = _split_scenario()
    seen: list[tuple] = []
    real, real_lost = radio.bler, radio.block_lost

    def spy(sinr, bits, channel_uses=1152.0, *precision):
        seen.append((float(channel_uses), tuple(sorted(set(np.round(np.atleast_1d(bits), 6))))))
        return real(sinr, bits, channel_uses, *precision)

    def spy_lost(sinr, bits, channel_uses, u, *precision):  # the per-block draws (block_success.per_block_ok)
        seen.append((float(channel_uses), tuple(sorted(set(np.round(np.atleast_1d(bits), 6))))))
        return real_lost(sinr, bits, channel_uses, u, *precision)

    monkeypatch.setattr(radio, "bler", spy)
    monkeypatch.setattr(radio, "block_lost", spy_lost)

    def observe(sim):
        w, med = sim.world, sim.networks[0].medium
        R, L, K, N = w.R, w.L, w.K, w.N
        p_block = 10 ** (sc.radio.p_max_dbm / 10) / 1000 / (L * K)
        share = radio.split_subbands(np.ones(L, bool), 2, w.frame)  # (M, L): the same in every subnetwork
        want = np.empty((R, L, K, N))
        for l in range(L):
            m = int(np.flatnonzero(share[:, l])[0])
            want[:, l] = w.pair_ul[m][0][:, l].sum(axis=3) * p_block + sc.radio.noise_per_block_w
        np.testing.assert_allclose(med.ul_ipn_slots[0], want, rtol=1e-5)  # float32 gains

    Simulation(sc, [0, 1], observers=[observe]).run()
    # a pair's packet over its own L_m = 1 or 2 sub-bands (not the grant's 3), at the full slot's Pi:
    # UL 512 bits over 1.5 or 3 blocks' worth, DL 256 bits likewise; one pair's bits per call
    want = {round(bits / (0.5 * lm * 3), 6) for bits in (512, 256) for lm in (1, 2)}
    assert {uses for uses, _ in seen} == {1152.0} and all(len(b) == 1 for _, b in seen)
    assert {b[0] for _, b in seen} == want, seen


# ---- protocols with M > 1 (docs/MODEL.md §2.1) ----------------------------------------------------


@pytest.mark.parametrize("scheduling", ["minislot", "subband"])
def test_cadic_decides_from_the_largest_chi_of_its_pairs_and_senses_the_whole_slot(scheduling, monkeypatch):
    from netsim.protocols.cadic import Cadic

    sc = _scenario(
        3,
        frames=30,
        protocols=["cadic"],
        radio={"device_scheduling": scheduling},
        protocol={"cadic": {"chi": "received"}},
    )
    decided = []
    real = Cadic._chi

    def spy(self, ctx):
        chi = real(self, ctx)
        net = ctx.net
        pairs = [net.pairs[ctx.n * 3 + m].estimated_cost("received") for m in range(3)]
        np.testing.assert_array_equal(chi, np.max(pairs, axis=0))
        decided.append(np.isfinite(chi).all() and not np.allclose(chi, pairs[0]))
        return chi

    monkeypatch.setattr(Cadic, "_chi", spy)
    sensed = []

    def observe(sim):
        med = sim.networks[0].medium
        for n in range(4):
            slots = [ipn[:, :, :, n].sum(axis=2) for ipn in med.ul_ipn_slots]
            np.testing.assert_allclose(med.rssi(n), np.mean(slots, axis=0), rtol=1e-6)
        sensed.append(scheduling == "subband" or not np.allclose(slots[0], slots[1], rtol=1e-3, atol=0))

    res = Simulation(sc, [0, 1], observers=[observe]).run()[0]
    assert len(decided) == 30 * 4 and any(decided)  # the largest is often another pair's than pair 0's
    assert all(sensed) and len(sensed) == 30
    assert (res.count[Kind.RSSI_SENSE].sum(axis=1) == 30 * 4 * 3).all()  # L per AP and frame, whatever M


@pytest.mark.parametrize(
    "sets, says",
    [
        (["protocols=[cadic]", "protocol.cadic.chi=predicted_ack"], "of the ACK part (radio.ack_slot_s): chi"),
    ],
)
def test_what_m_devices_do_not_run_yet_is_one_line(sets, says, tmp_path, capsys):
    p = _write(tmp_path, "")
    M = 15 if "protocol.cadic.chi=predicted_ack" in sets else 2  # predicted_ack runs up to 14 mini-slots
    args = [a for s in [f"deployment.devices_per_subnet={M}", *sets] for a in ("--set", s)]
    assert main(["validate", str(p), *args]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and says in err[0], err


def test_library_plants_event_traffic_and_retransmission_run_per_device(tmp_path, capsys):
    sc = _scenario(
        2,
        frames=60,
        protocols=["fp", "cadic"],
        radio={"retransmission": True},
        control={"plants": ["cartpole", "dc_motor"], "trigger": "event", "trigger_threshold": 0.5},
    )
    world_plants = Simulation(sc, [0], protocols=["fp"]).world.plants
    assert world_plants.mix is not None and world_plants.gain.shape[:2] == (1, 8)
    kind = world_plants.plant_type + 1  # plants.parquet's plant_type: 1, 2 the cart-poles, 3 the DC motor
    assert (kind[:, 1::2] == 3).all() and (kind[:, 0::2] <= 2).all()  # assigned by device d = n M + m
    for res in Simulation(sc, [0, 1]).run():
        assert res.cost.shape == (2, 8) and np.isfinite(res.cost).all()
        assert res.held.shape == (2, 8) and res.held.sum() > 0  # the trigger keeps samples per device
    p = _write(tmp_path, "protocols: [fp]\ncontrol: {plants: {5: dc_motor}}\n")
    assert main(["validate", str(p), "--set", "deployment.devices_per_subnet=2"]) == 0
    assert (
        main(["validate", str(p), "--set", "deployment.devices_per_subnet=2", "--set", "control.plants={6: dc_motor}"])
        == 2
    )
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "control.plants: device 6 is not in the deployment (0 .. 5)" in err[0], err


def test_sensed_links_are_the_mean_over_each_subnetworks_pairs():
    sc = _scenario(2, frames=4, protocols=["sisa"])
    checked = []

    def observe(sim):
        w, med = sim.world, sim.networks[0].medium
        for n in range(w.N):
            pair1 = w.pair_ul[1][0][:, :, :, n, :].transpose(0, 3, 1, 2).copy()  # (R, N_tx, L, K), 0 at n
            pair1[:, n] = w.pair_ul[1][1][:, :, :, n]
            want = (w.gain_ul[:, n].mean(axis=3) + pair1.mean(axis=3)) / 2
            np.testing.assert_allclose(med.link_gains(n), want, rtol=1e-6)
            assert not np.allclose(want, w.gain_ul[:, n].mean(axis=3), rtol=1e-3, atol=0)
        checked.append(w.frame)

    Simulation(sc, [0, 1], observers=[observe]).run()
    assert checked == [0, 1, 2, 3]


@pytest.mark.parametrize("scheduling", ["minislot", "subband"])
def test_the_reporting_and_switching_protocols_run_per_device(scheduling):
    names = ["sisa", "sisa_pc", "cgc", "wmmse", "greedy"]
    sc = _scenario(2, frames=40, protocols=names, radio={"device_scheduling": scheduling})
    L, N, M = 3, 4, 2
    for res in Simulation(sc, [0, 1]).run():
        assert res.cost.shape == (2, N * M) and np.isfinite(res.cost).all(), res.protocol
        assert (res.count[Kind.GRANT] == 40).all() and (res.count[Kind.UL_DATA] > 0).any()
        sensed = res.count[Kind.CHANNEL_SENSE].sum(axis=1)
        if res.protocol != "greedy":  # every other pair's link, L M (N - 1) per sensing AP
            assert (sensed > 0).all() and (sensed % (L * M * (N - 1)) == 0).all(), res.protocol


def test_the_received_power_of_a_subnetwork_is_the_mean_over_its_minislots(monkeypatch):
    from netsim.engine.medium import Medium

    sc = _scenario(2, frames=4, protocols=["fp"], control={"plant1_probability": 1.0, "sample_periods_frames": [1, 1]})
    checked = []
    real = Medium.resolve_pairs

    def after_the_ul_slot(med, pairs, packet_bits, keep_ipn=True):
        out = real(med, pairs, packet_bits, keep_ipn)
        if not keep_ipn:  # the DL slot
            return out
        w = med.host.world
        p_block = 10 ** (sc.radio.p_max_dbm / 10) / 1000 / (w.L * w.K)  # every sensor sends, on every block
        for n in range(w.N):
            pair0 = w.gain_ul[:, n].sum(axis=3)  # (R, N_tx, L)
            pair1 = w.pair_ul[1][0][:, :, :, n, :].sum(axis=2).transpose(0, 2, 1)
            want = (pair0 + pair1) / 2 * p_block
            want[:, n] = 0.0
            np.testing.assert_allclose(med.received_power(n), want, rtol=1e-5)
        checked.append(w.frame)
        return out

    monkeypatch.setattr(Medium, "resolve_pairs", after_the_ul_slot)
    Simulation(sc, [0, 1]).run()
    assert checked == [0, 1, 2, 3]
    monkeypatch.undo()
    for scheduling in ("minislot", "subband"):
        res = Simulation(
            _scenario(2, frames=30, protocols=["nnca"], radio={"device_scheduling": scheduling}), [0]
        ).run()
        assert np.isfinite(res[0].cost).all() and (res[0].count[Kind.CHANNEL_SENSE].sum() % (3 * 2 * 3) == 0)


@pytest.mark.parametrize("scheduling", ["minislot", "subband"])
def test_seq_greedy_runs_with_the_reference_signal_of_pair_zero(scheduling):
    one = {r.protocol: r for r in Simulation(_scenario(1, frames=30, protocols=["seq_greedy"]), [0, 1]).run()}
    sc = _scenario(2, frames=30, protocols=["seq_greedy"], radio={"device_scheduling": scheduling})
    res = Simulation(sc, [0, 1]).run()[0]
    assert res.cost.shape == (2, 8) and np.isfinite(res.cost).all()
    # one reference signal per subnetwork and frame, whatever M (its pair 0's)
    np.testing.assert_array_equal(
        res.count[Kind.REF_SIGNAL].reshape(2, 4, 2).sum(axis=2), one["seq_greedy"].count[Kind.REF_SIGNAL]
    )
    assert (res.count[Kind.REF_SIGNAL].reshape(2, 4, 2)[:, :, 1] == 0).all()
