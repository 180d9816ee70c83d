"""cadic_dchi with M > 1 devices per subnetwork (issue #26 item 2, docs/MODEL.md §2.1): each device sets its
UL from its own χ within its part of the grant and sends that χ; the AP's part reads the largest of its
devices' last received χ; the trace counts per device; bad input is one line."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from netsim.cli import main
from netsim.engine.context import APContext, DeviceContext
from netsim.engine.message import BITS, Kind
from netsim.engine.simulation import Simulation
from netsim.protocols.base import PROTOCOLS
from netsim.protocols.cadic import n_subbands_policy, power_policy, subband_policy
from netsim.protocols.cadic_dchi import CadicDchi, rank_bits
from netsim.scenario import config
from netsim.studies.runner import results_to_tables

ROOT = Path(__file__).parents[1]
N, M, FRAMES = 4, 2, 24


def _chi(n: int, m: int, frame: int) -> float:
    """The constructed χ of device n M + m: one device low, the other high, which one by n and frame."""
    return 1000.0 if (n + m + frame // 5) % 2 else 15.0


def _run(scheduling: str, monkeypatch):
    sc = config.load(
        ROOT / "scenarios/paper-n15.yaml",
        {
            "deployment.n_subnets": N,
            "deployment.devices_per_subnet": M,
            "radio.device_scheduling": scheduling,
            "frames": FRAMES,
            "trace.lanes": [0],
        },
    )
    monkeypatch.setattr(DeviceContext, "own_cost", lambda self: np.full(self.R, _chi(self.n, self.m, self.frame)))
    dev_calls, ap_calls = [], []
    decide, after_ul = CadicDchi.device_decide, CadicDchi.after_ul

    def device_decide(self, dctx: DeviceContext) -> None:
        share = np.array(dctx.subbands, bool)  # its part of the grant, before it decides
        decide(self, dctx)
        grant = np.asarray(dctx.grant()[1], bool).copy()
        power, bands = np.array(dctx.power_w, float), np.array(dctx.subbands, bool)
        dev_calls.append((dctx.frame, dctx.n, dctx.m, dctx.note(), share, grant, power, bands, dctx.extra))

    def after(self, ctx: APContext) -> None:
        after_ul(self, ctx)
        chi_rx = ctx.state.get("chi_rx")
        got, _ = ctx.uplinks()
        ap_calls.append((ctx.frame, ctx.n, None if chi_rx is None else chi_rx.copy(), got, ctx.power_w.copy()))

    monkeypatch.setattr(CadicDchi, "device_decide", device_decide)
    monkeypatch.setattr(CadicDchi, "after_ul", after)
    (res,) = Simulation(sc, [0, 1], protocols=["cadic_dchi"], trace=True).run()
    return sc, res, dev_calls, ap_calls


@pytest.mark.parametrize("scheduling", ["minislot", "subband"])
def test_each_device_decides_from_its_own_chi_and_the_ap_from_the_largest(scheduling, monkeypatch):
    sc, res, dev_calls, ap_calls = _run(scheduling, monkeypatch)
    prm = sc.protocol.cadic_dchi
    p_max = 10 ** (sc.radio.p_max_dbm / 10) / 1000
    L = sc.radio.n_subbands
    assert len(dev_calls) == FRAMES * N * M
    decided = 0
    ul_power = {}  # (frame, "sensor<n>.<m>") -> the power the device chose in lane 0
    for frame, n, m, note, share, grant, power, bands, extra in dev_calls:
        chi = _chi(n, m, frame)
        np.testing.assert_array_equal(extra, np.full(2, np.float16(chi)))  # its own χ in its packet
        ul_power[frame, f"sensor{n}.{m}"] = power[0]
        pos, params, have = (None, None, None) if note is None else note
        if params is None:
            continue
        assert have is None  # ideal PARAMS: every lane holds them
        want_p = power_policy(np.full(2, chi), p_max, params["k0"], params["k1"])
        want_b = subband_policy(pos, n_subbands_policy(np.full(2, chi), params["thresholds"]))
        if scheduling == "subband":  # of its share, the g_L̄(χ) best ranked; g_p(χ) L_m / L of the grant
            for r in range(2):
                ranked = sorted(np.flatnonzero(share[r]), key=lambda j: pos[r, j])
                want_b[r] = np.isin(
                    np.arange(L), ranked[: int(n_subbands_policy(np.array([chi]), params["thresholds"])[0])]
                )
            want_p = want_p * share.sum(axis=1) / grant.sum(axis=1)
            assert (bands <= share).all()
        np.testing.assert_allclose(power, want_p, rtol=1e-12)
        np.testing.assert_array_equal(bands, want_b)
        decided += 1
    assert decided > FRAMES * N  # every device decides on its own in most frames
    low = [c[6][0] for c in dev_calls if c[3] is not None and c[3][1] is not None and _chi(c[1], c[2], c[0]) == 15.0]
    high = [c[6][0] for c in dev_calls if c[3] is not None and c[3][1] is not None and _chi(c[1], c[2], c[0]) > 15.0]
    assert low and high and max(low) < min(high)

    # the AP: the last χ received from each device, and its DL from the largest
    seen = np.zeros((2, N, M), bool)
    used_max = 0
    for frame, n, chi_rx, got, dl_power in ap_calls:
        sent = np.array([[_chi(n, m, frame)] * 2 for m in range(M)], np.float16).T  # (R, M)
        seen[:, n] |= got
        if chi_rx is None:
            assert not got.any()
            continue
        np.testing.assert_array_equal(chi_rx[got], sent.astype(float)[got])
        assert np.isinf(chi_rx[~seen[:, n]]).all()  # +inf until a device's first χ
        note = next(c[3] for c in dev_calls if c[:3] == (frame, n, 0))
        if note[1] is not None:
            want = power_policy(chi_rx.max(axis=1), p_max, note[1]["k0"], note[1]["k1"])
            np.testing.assert_allclose(dl_power, want, rtol=1e-12)
            used_max += int(((chi_rx[:, 0] != chi_rx[:, 1]) & seen[:, n].all(axis=1)).sum())
    assert used_max > 10 and seen[:, :, 1].sum() >= N  # pairs m >= 1 reach their AP too

    # the trace: the UL of device n.m at the power it chose, the counts per device
    rows = res.rows.to_pydict()
    checked = 0
    for f, kind, event, src, pdbm in zip(rows["frame"], rows["kind"], rows["event"], rows["src"], rows["power_dbm"]):
        if kind == "UL_DATA" and event == "tx":
            assert 10 ** ((pdbm - 30) / 10) == pytest.approx(ul_power[f, src], rel=1e-9)
            checked += 1
    assert checked > FRAMES
    plants = results_to_tables([res])["plants"].to_pydict()
    for i in range(len(plants["protocol"])):
        sensor = f"sensor{plants['subnet'][i]}.{plants['device'][i]}"
        if plants["episode"][i] == 0:  # the traced lane
            tx = sum(
                1 for k, e, s in zip(rows["kind"], rows["event"], rows["src"]) if (k, e, s) == ("UL_DATA", "tx", sensor)
            )
            grants = sum(
                1 for k, e, d in zip(rows["kind"], rows["event"], rows["dst"]) if (k, e, d) == ("GRANT", "tx", sensor)
            )
            assert plants["ul_attempts"][i] == tx == plants["tx_frames"][i] and grants == FRAMES
    assert res.count[Kind.GRANT].shape == (2, N * M) and (res.count[Kind.GRANT] == FRAMES).all()  # per device
    # each device's GRANT names it (1 bit at M = 2) and carries the ranking; the parameters once
    grant_bits = FRAMES * (BITS[Kind.GRANT] + 1 + rank_bits(L)) + BITS[Kind.PARAMS]
    assert (res.bits[Kind.GRANT] == grant_bits).all()
    assert (res.bits[Kind.UL_DATA] == 8 * (sc.radio.ul_bytes + prm.chi_bytes) * res.count[Kind.UL_DATA]).all()
    assert (res.count[Kind.UL_DATA] > 0).all()
    sensed = res.count[Kind.RSSI_SENSE].reshape(2, N, M)  # CADIC's L per AP and frame, on its pair 0
    assert (sensed[:, :, 0] == L * FRAMES).all() and (sensed[:, :, 1:] == 0).all()


def test_the_device_reads_its_own_plant():
    sc = config.load(
        ROOT / "scenarios/paper-n15.yaml",
        {"deployment.n_subnets": N, "deployment.devices_per_subnet": M, "frames": 12},
    )
    got = []
    decide = CadicDchi.device_decide

    def device_decide(self, dctx: DeviceContext) -> None:
        decide(self, dctx)
        got.append((dctx.d, dctx.name, dctx.own_cost().copy(), dctx.net.true_cost.copy()))

    mp = pytest.MonkeyPatch()
    mp.setattr(CadicDchi, "device_decide", device_decide)
    try:
        Simulation(sc, [0, 1], protocols=["cadic_dchi"]).run()
    finally:
        mp.undo()
    assert {name for _, name, _, _ in got} == {f"sensor{n}.{m}" for n in range(N) for m in range(M)}
    for d, _, own, true in got:
        assert true.shape == (2, N * M)
        np.testing.assert_array_equal(own, true[:, d])
    assert any(not np.array_equal(got[i][2], got[i + 1][2]) for i in range(0, len(got), 2))  # pairs differ


def _write(tmp_path, text: str = ""):
    p = tmp_path / "s.yaml"
    p.write_text(
        "name: dchi\ndeployment: {n_subnets: 3, devices_per_subnet: 2}\nframes: 2\nprotocols: [cadic_dchi]\n" + text
    )
    return p


@pytest.mark.parametrize(
    "sets, says",
    [
        (["protocol.cadic_dchi.chi_bytes=3"], "protocol.cadic_dchi.chi_bytes"),
        (["protocol.cadic_dchi.chi=received"], "protocol.cadic_dchi.chi"),
        (["radio.device_scheduling=subband", "radio.n_subbands=1"], "deployment.devices_per_subnet"),
    ],
)
def test_bad_input_with_several_devices_is_one_line(sets, says, tmp_path, capsys):
    p = _write(tmp_path)
    args = [a for s in sets for a in ("--set", s)]
    for verb in (["validate", str(p)], ["run", str(p), "--out", str(tmp_path / "run"), "--quiet", "--no-figures"]):
        assert main([*verb, *args]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and says in err[0], err
    assert not (tmp_path / "run").exists()


def test_a_protocol_with_fewer_devices_than_m_is_still_refused_in_one_line(tmp_path, capsys, monkeypatch):
    assert PROTOCOLS.get("cadic_dchi").max_devices >= M
    monkeypatch.setattr(PROTOCOLS.get("cadic_dchi"), "max_devices", 1)
    p = _write(tmp_path)
    assert main(["validate", str(p)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "deployment.devices_per_subnet" in err[0] and "'cadic_dchi' runs at most 1" in err[0], err


@pytest.mark.parametrize("scheduling", ["minislot", "subband"])
def test_same_numbers_however_the_episodes_are_split(scheduling):
    sc = config.load(
        ROOT / "scenarios/paper-n15.yaml",
        {
            "deployment.n_subnets": N,
            "deployment.devices_per_subnet": M,
            "radio.device_scheduling": scheduling,
            "frames": 20,
        },
    )
    (both,) = Simulation(sc, [0, 1], protocols=["cadic_dchi"]).run()
    apart = [Simulation(sc, [e], protocols=["cadic_dchi"]).run()[0] for e in (0, 1)]
    np.testing.assert_array_equal(both.cost, np.concatenate([r.cost for r in apart]))
    np.testing.assert_array_equal(both.count[Kind.UL_DATA], np.concatenate([r.count[Kind.UL_DATA] for r in apart]))


@pytest.mark.parametrize("scheduling", ["minislot", "subband"])
def test_the_ap_reads_its_pairs_packets_in_either_order_of_the_processes(scheduling, monkeypatch):
    """With the AP's decision waiting a moment (a zero timeout), pairs m >= 1's controllers take their
    UL packets before the AP's ``after_ul``; ``uplinks`` still reads them, so every number is the same."""
    _, plain, _, plain_calls = _run(scheduling, monkeypatch)
    monkeypatch.undo()  # the first run's spies, before the second run's
    decide = CadicDchi.decide

    def waiting(self, ctx):
        yield ctx.net.env.timeout(0)
        decide(self, ctx)

    monkeypatch.setattr(CadicDchi, "decide", waiting)
    _, late, _, late_calls = _run(scheduling, monkeypatch)
    assert len(late_calls) == len(plain_calls) == FRAMES * N
    for a, b in zip(plain_calls, late_calls, strict=True):
        assert a[:2] == b[:2]
        np.testing.assert_array_equal(a[3], b[3])  # the packets got from each pair
    assert any(c[3][:, 1:].any() for c in late_calls)  # pairs m >= 1's packets reach the AP
    np.testing.assert_array_equal(late.cost, plain.cost)
