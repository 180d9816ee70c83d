"""The protocols as a deployed system runs them (docs/MODEL.md §7.2, §7.3, §7.5): packed and quantised
reports, a parent on a timer with the age of its gains, PARAMS resent until acknowledged, and reference
signals whose energy a listener senses whether or not it detects them."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

from netsim.analysis import tables
from netsim.engine.air import resource_blocks_needed
from netsim.engine.message import Kind
from netsim.engine.simulation import Simulation
from netsim.protocols.report_cycle import fill_missing, quantise_db
from netsim.scenario import config
from netsim.studies import runner

ROOT = Path(__file__).parents[1]
SMALL = {"deployment": {"n_subnets": 4}, "frames": 40, "episodes": 3, "batch": 3, "protocols": ["sisa"]}


def _build(base: dict, extra: dict):
    return config.build(config.apply_overrides(base, extra))


def _costs(tmp_path, name, sc) -> dict:
    runner.run(sc, tmp_path / name, workers=1, progress=False)
    return pq.read_table(tmp_path / name / "costs.parquet").to_pydict()


def _rows(costs: dict, protocol: str, kind: str) -> list[dict]:
    cols = list(costs)
    return [
        {c: costs[c][i] for c in cols}
        for i in range(len(costs["kind"]))
        if costs["kind"][i] == kind and costs["protocol"][i] == protocol
    ]


# ---- packed reports -----------------------------------------------------------------------------
@pytest.mark.parametrize("protocol", ["sisa", "cgc", "wmmse"])
def test_packed_report_bits_are_n_l_gain_bits_per_period(tmp_path, protocol):
    N, L, b, P, frames = 4, 3, 8, 10, 40
    section = protocol  # each reads its own section (SISA+PC reads sisa's)
    sc = _build(
        SMALL,
        {
            "protocols": [protocol],
            "signalling.transport": "backhaul",  # deployed: packed reports, 8-bit gains, by default
            f"protocol.{section}.period_frames": P,
        },
    )
    periods = frames // P
    for row in _rows(_costs(tmp_path, protocol, sc), protocol, "CHANNEL_REPORT"):
        assert row["count"] == N * periods  # one report per AP and period
        assert row["bits"] == N * periods * (N * L * b)  # each N L gain_bits
        assert row["values"] == periods * L * N * N  # the paper's count, L N^2 per period
        assert row["delivered"] == row["count"]
    # the overhead table keeps the paper's count (L N^2 + N per period) beside the messages (2 N)
    (row,) = tables.overhead_table(tables.load_run(tmp_path / protocol), period_frames=P)
    assert row["signalling_values_per_episode"] == periods * (L * N * N + N)
    assert row["signalling_per_period"] == 2 * N


def test_per_gain_reports_keep_the_papers_messages(tmp_path):
    sc = _build(SMALL, {})  # ideal: today's one 32-bit message per gain
    for row in _rows(_costs(tmp_path, "ideal", sc), "sisa", "CHANNEL_REPORT"):
        assert row["count"] == row["values"] == 4 * 3 * 16 and row["bits"] == 32 * row["count"]


def test_quantised_gains_are_what_the_parent_sees():
    lo, hi, b = -140.0, -20.0, 4
    step = (hi - lo) / (2**b - 1)
    g = 10 ** (np.linspace(-150, -10, 1001) / 10)
    q = 10 * np.log10(quantise_db(g, b, lo, hi))
    levels = (q - lo) / step
    np.testing.assert_allclose(levels, np.round(levels), atol=1e-9)  # on the grid
    inside = (10 * np.log10(g) >= lo) & (10 * np.log10(g) <= hi)
    assert np.abs(q - 10 * np.log10(g))[inside].max() <= step / 2 + 1e-9
    # through the engine: the payloads of the reports are the quantised sensed gains
    got = {}
    for bits in ("full", b):
        extra = {"episodes": 1, "frames": 12, "protocol.sisa.reports": "packed", "protocol.sisa.gain_bits": bits}
        sim = Simulation(_build(SMALL, extra), [0])
        net = sim.networks[0]
        seen = got.setdefault(bits, [])
        post, size = net.medium.post, 4 * 3 * (32 if bits == "full" else b)

        def spy(msg, post=post, seen=seen, size=size):
            if msg.kind is Kind.CHANNEL_REPORT:
                seen.append(np.array(msg.payload[1]))
                assert msg.bits == size
            post(msg)

        net.medium.post = spy
        sim.run()
    for full, quant in zip(got["full"], got[b], strict=True):
        np.testing.assert_allclose(quant, quantise_db(full, b, lo, hi), rtol=1e-12)


@pytest.mark.parametrize(("n", "gain_bits"), [(10, 8), (15, 8), (20, 8), (20, "full")])
def test_air_pool_share_of_packed_reports_is_its_closed_form(n, gain_bits):
    """Share = N ceil(N L b / (R_c Pi)) / (P x pool): N reports of N L b bits per period of P frames."""
    sc = config.load(
        ROOT / "scenarios/signalling-air-authors-n15.yaml",
        {
            "deployment.n_subnets": n,
            "frames": 30,
            "episodes": 2,
            "protocols": ["sisa"],
            "protocol.sisa.gain_bits": gain_bits,
        },
    )
    res = Simulation(sc, [0, 1]).run()[0]
    air, L, P = sc.signalling.air, sc.radio.n_subbands, sc.protocol.sisa.period_frames
    b = 32 if gain_bits == "full" else gain_bits
    rbs = resource_blocks_needed(n * L * b, sc.radio.code_rate, air.channel_uses)
    share = n * rbs / (P * air.resource_blocks)
    measured = res.transport[Kind.CHANNEL_REPORT]["airtime_us"] / (sc.frames * air.resource_blocks * air.slot_us)
    np.testing.assert_allclose(measured, share, rtol=1e-12)
    assert res.transport[Kind.CHANNEL_REPORT]["lost"].sum() == 0
    if gain_bits == "full" and n == 20:
        assert rbs == 4  # 1 920 bits in 4 blocks of 576 bits (R_c Pi)


# ---- a parent on a timer ------------------------------------------------------------------------
@pytest.mark.parametrize("protocol", ["sisa", "sisa_pc", "cgc", "wmmse"])
def test_lossy_backhaul_parent_allocates_every_period(tmp_path, protocol):
    N, periods = 4, 4
    lossy = {"signalling.transport": "backhaul", "signalling.backhaul.loss": 0.1, "episodes": 6, "batch": 6}
    costs = _costs(tmp_path, "lossy", _build(SMALL, {**lossy, "protocols": [protocol]}))
    reports = _rows(costs, protocol, "CHANNEL_REPORT")
    assert sum(r["lost"] for r in reports) > 0  # some periods lack reports
    # (a lane that has received no report at all, here 0.1^4 a lane, would have nothing to allocate from)
    for row in _rows(costs, protocol, "ALLOCATION"):
        assert row["count"] == N * periods  # the parent allocates in every period
        assert row["delivered"] == N * periods - row["lost"]
        assert row["gain_age_frames_max"] >= row["gain_age_frames_mean"] >= 1


@pytest.mark.parametrize(("latency_us", "offset", "age"), [(0, 1, 1), (2600, 1, 11), (2600, 3, 3)])
def test_the_age_of_the_gains_the_parent_used(tmp_path, latency_us, offset, age):
    """Reports sensed at 150 µs of frame 10k reach the parent at frame 10k + ceil((150 + d) / 1 ms); the
    timer allocates period k at frame 10k + offset from the newest gains it holds."""
    sc = _build(
        SMALL,
        {
            "signalling.transport": "backhaul",
            "signalling.backhaul.latency_us": latency_us,
            "protocol.sisa.timer_offset_frames": offset,
        },
    )
    costs = _costs(tmp_path, f"age{latency_us}-{offset}", sc)
    for row in _rows(costs, "sisa", "ALLOCATION"):
        assert row["gain_age_frames_mean"] == row["gain_age_frames_max"] == age
        # a timer before the first reports arrive finds nothing to allocate from in period 0
        assert row["count"] == 4 * (4 if age == offset else 3)


def test_ideal_records_one_frame_of_age(tmp_path):
    for row in _rows(_costs(tmp_path, "ideal", _build(SMALL, {})), "sisa", "ALLOCATION"):
        assert row["gain_age_frames_mean"] == row["gain_age_frames_max"] == 1
    for row in _rows(_costs(tmp_path, "ideal", _build(SMALL, {})), "sisa", "CHANNEL_REPORT"):
        assert math.isnan(row["gain_age_frames_mean"])


def test_missing_gains_count_nothing():
    G = np.full((1, 3, 3, 2), 2.0)
    G[0, 1] = np.nan  # receiver 1's row never came
    G[0, 0, 2, 1] = np.nan  # one interfering gain never came
    F = fill_missing(G)
    assert F[0, 1, 1, 0] == 1.0 and F[0, 1, 0, 0] == 0.0 and F[0, 1, 2, 1] == 0.0
    assert F[0, 0, 2, 1] == 0.0 and F[0, 0, 2, 0] == 2.0 and F[0, 2, 1, 1] == 2.0
    assert fill_missing(F) is F


# ---- reliable configuration -------------------------------------------------------------------------
CADIC = {
    "deployment": {"n_subnets": 4},
    "frames": 12,
    "episodes": 2,
    "protocols": ["cadic"],
    "signalling": {"transport": "backhaul"},
}


def _lose_first_params(net, ap: int, lane: int | list[int]):
    """Drop the first PARAMS to ``ap`` in ``lane`` (a constructed loss), counted as lost."""
    tr = net.medium.transport_of[Kind.PARAMS]
    post, done = tr.post, []

    def lossy(msg, now_us):
        if msg.kind is Kind.PARAMS and msg.subnet == ap and not done:
            done.append(True)
            gone = np.zeros_like(np.asarray(msg.lanes, bool))
            gone[lane] = True
            net.trace.lost(msg, gone & msg.lanes, "loss")
            msg.lanes = np.asarray(msg.lanes, bool) & ~gone
        post(msg, now_us)

    tr.post = lossy


def _held_params(net, ap: int) -> list[np.ndarray]:
    """Record, per frame, the lanes where AP ``ap`` holds its PARAMS (after its decision)."""
    proto, log = net.protocol, []
    decide = proto.decide

    def probe(ctx):
        out = decide(ctx)
        if ctx.n == ap:
            st = ctx.state
            have = st.get("have")
            log.append(np.zeros(ctx.R, bool) if "params" not in st else np.ones(ctx.R, bool) if have is None else have)
        return out

    proto.decide = probe
    return log


@pytest.mark.parametrize("retry", [2, 4])
def test_a_lost_params_costs_the_frames_until_its_resend_arrives(retry):
    sc = config.build(config.apply_overrides(CADIC, {"protocol.cadic.params_retry_frames": retry}))
    sim = Simulation(sc, [0, 1])
    net = sim.networks[0]
    _lose_first_params(net, ap=1, lane=0)
    held = _held_params(net, ap=1)
    res = sim.run()[0]
    held_arr = np.array(held)  # (frames, R)
    # PARAMS sent at t = 0 (frame -1) arrive at frame 0; the resend, sent at frame -1 + retry, at retry
    assert held_arr[:, 1].all() and not held_arr[:retry, 0].any() and held_arr[retry:, 0].all()
    assert res.count[Kind.PARAMS].tolist() == [[1, 2, 1, 1], [1, 1, 1, 1]]
    assert res.transport[Kind.PARAMS]["lost"].tolist() == [1, 0]
    assert res.count[Kind.PARAMS_ACK].tolist() == [[1, 1, 1, 1], [1, 1, 1, 1]]  # counted on the transport
    assert res.transport[Kind.PARAMS_ACK]["delivered"].tolist() == [4, 4]


@pytest.mark.parametrize("protocol", ["cadic_dchi", "pair_guard"])
@pytest.mark.parametrize("lanes", [[0], [0, 1]])
def test_a_deployable_arm_that_lost_its_params_runs_until_the_resend_arrives(protocol, lanes):
    """CADIC's deployable arms read CADIC's PARAMS cycle: a constructed loss in some or all lanes costs
    the frames until the resend arrives (2), and the AP runs meanwhile (pair_guard: CADIC's, unguarded)."""
    sc = config.build(config.apply_overrides(CADIC, {"protocols": [protocol]}))
    sim = Simulation(sc, [0, 1])
    net = sim.networks[0]
    _lose_first_params(net, ap=1, lane=lanes)
    log = _held_params(net, ap=1)
    res = sim.run()[0]
    held = np.array(log)  # (frames, R)
    lost = np.isin([0, 1], lanes)
    assert held[2:].all() and not held[:2, lost].any() and held[:, ~lost].all()
    assert res.count[Kind.PARAMS][:, 1].tolist() == [1 + int(x) for x in lost]
    assert res.transport[Kind.PARAMS]["lost"].tolist() == lost.astype(int).tolist()


def test_without_params_an_ap_runs_the_cadic_policy_with_the_papers_parameters():
    """With the scenario's parameters equal to the paper's, a lost PARAMS costs nothing at all: the AP
    ran the same policy while it waited (and P_max on every sub-band does not)."""
    paper = {
        "protocol.cadic.k0": 0.49,
        "protocol.cadic.k1": 16.0,
        "protocol.cadic.thresholds": [100.0, 186.0],
        "protocol.cadic.chi": "true",  # a finite χ from frame 0 (an estimate is +inf until a state arrives)
    }
    out = {}
    for name, extra in {
        "kept": {},
        "lost": {},
        "lost_full_power": {"protocol.cadic.without_params": "full_power"},
    }.items():
        sim = Simulation(config.build(config.apply_overrides(CADIC, {**paper, **extra})), [0, 1], trace=True)
        if name != "kept":
            _lose_first_params(sim.networks[0], ap=1, lane=0)
        out[name] = sim.run()[0]
    np.testing.assert_array_equal(out["lost"].cost, out["kept"].cost)
    np.testing.assert_array_equal(out["lost"].tx_frames, out["kept"].tx_frames)

    def ul(res, frame):  # AP 1's UL in episode 0: (sub-bands, power dBm)
        r = res.rows.to_pydict()
        rows = zip(r["event"], r["kind"], r["lane"], r["subnet"], r["frame"], r["subbands"], r["power_dbm"])
        return [(b, p) for e, k, lane, n, f, b, p in rows if (e, k, lane, n, f) == ("tx", "UL_DATA", 0, 1, frame)]

    for f in (0, 1):  # before the resend arrives (frame 2)
        assert ul(out["lost"], f) == ul(out["kept"], f)  # the same policy as with the PARAMS
        assert ul(out["lost_full_power"], f) == [("111", pytest.approx(0.0, abs=1e-9))]  # P_max on every sub-band
        assert ul(out["kept"], f) != [("111", pytest.approx(0.0, abs=1e-9))]


def test_ideal_keeps_params_sent_once():
    res = Simulation(config.build(config.apply_overrides(CADIC, {"signalling.transport": "ideal"})), [0, 1]).run()[0]
    assert res.count[Kind.PARAMS].sum() == 8 and res.count[Kind.PARAMS_ACK].sum() == 0


# ---- physical reference signals ---------------------------------------------------------------------
def test_a_reference_signal_below_the_threshold_changes_the_sensed_energy_by_nothing():
    base = {"deployment": {"n_subnets": 6}, "frames": 21, "episodes": 2, "protocols": ["seq_greedy"]}
    runs, sensed = {}, {}
    for name, sig in {
        "heard": {"ref_detection_db": float("-inf")},
        "missed": {"ref_detection_db": float("inf"), "ref_missed": "sensed"},
        "missed_auto": {"ref_detection_db": float("inf"), "transport": "backhaul"},
        "removed": {"ref_detection_db": float("inf"), "ref_missed": "removed"},
    }.items():
        sim = Simulation(config.build({**base, "signalling": sig}), [0, 1])
        med = sim.networks[0].medium
        log = sensed.setdefault(name, [])
        power = med.reference_power

        def spy(n, wideband=False, power=power, log=log):
            out = power(n, wideband)
            log.append(out.copy())
            return out

        med.reference_power = spy
        runs[name] = sim.run()[0]
    for name in ("missed", "missed_auto"):
        for a, b in zip(sensed["heard"], sensed[name], strict=True):
            np.testing.assert_array_equal(a, b)  # the same energy, every sensing
        np.testing.assert_array_equal(runs[name].cost, runs["heard"].cost)
        assert runs[name].fail[Kind.REF_SIGNAL].sum() > 0  # yet the signals were not detected
    assert runs["heard"].fail[Kind.REF_SIGNAL].sum() == 0
    assert any(not np.array_equal(a, b) for a, b in zip(sensed["heard"], sensed["removed"]))


@pytest.mark.parametrize(
    ("key", "value", "text"),
    [
        ("protocol.sisa.gain_bits", 0, "protocol.sisa.gain_bits"),
        ("protocol.sisa.gain_bits", "half", "protocol.sisa.gain_bits"),
        ("protocol.cgc.gain_range_db", [-20.0, -140.0], "protocol.cgc.gain_range_db"),
        ("protocol.sisa.allocate", "never", "protocol.sisa.allocate"),
        ("protocol.cadic.params_retry_frames", 0, "protocol.cadic.params_retry_frames"),
        ("signalling.ref_missed", "vanish", "signalling.ref_missed"),
    ],
)
def test_bad_keys_are_refused_naming_the_field(key, value, text):
    from netsim.core.errors import UserError

    with pytest.raises(UserError) as err:
        config.build(config.apply_overrides(SMALL, {key: value}))
    assert text in str(err.value) and "\n" not in str(err.value).strip()
