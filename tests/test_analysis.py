"""Tests for netsim/analysis/: statistics, tables and plots on small synthetic result sets."""

from __future__ import annotations

import csv
import io
import json

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from netsim.analysis import stats, tables
from netsim.analysis.figures import plots
from netsim.protocols import cadic

# ---------------------------------------------------------------------------------------------
# stats: CCDF and percentiles
# ---------------------------------------------------------------------------------------------


def test_ccdf_hand_computed_with_ties():
    x, p = stats.ccdf([3.0, 1.0, 2.0, 2.0, 5.0])
    np.testing.assert_array_equal(x, [1, 2, 2, 3, 5])
    # P(X > 1) = 4/5, P(X > 2) = 2/5 (both ties), P(X > 3) = 1/5, P(X > 5) = 0
    np.testing.assert_allclose(p, [0.8, 0.4, 0.4, 0.2, 0.0])
    x, p = stats.ccdf([3.0, 1.0, 2.0, 2.0, 5.0], inclusive=True)
    np.testing.assert_allclose(p, [1.0, 0.8, 0.8, 0.4, 0.2])


def test_ccdf_drops_nan_and_handles_empty():
    x, p = stats.ccdf([np.nan, 4.0, 4.0])
    np.testing.assert_array_equal(x, [4, 4])
    np.testing.assert_allclose(p, [0.0, 0.0])
    x, p = stats.ccdf([])
    assert x.size == 0 and p.size == 0


def test_percentile_hand_computed():
    # linear interpolation: h = (n - 1) q / 100 on the sorted sample
    v = [3.0, 1.0, 2.0, 2.0, 5.0]  # sorted 1 2 2 3 5
    assert stats.percentile(v, 50) == pytest.approx(2.0)
    assert stats.percentile(v, 10) == pytest.approx(1.4)  # h = 0.4
    assert stats.percentile(v, 90) == pytest.approx(4.2)  # h = 3.6: 3 + 0.6 * 2
    assert stats.percentile(v + [np.nan], 90) == pytest.approx(4.2)
    np.testing.assert_allclose(stats.percentile(v, [0, 100]), [1.0, 5.0])


def test_inplace_fast_percentile_matches_numpy():
    rng = np.random.default_rng(3)
    a = rng.normal(size=(7, 1001))
    qs = np.array([0.0, 12.5, 99.0, 99.9, 100.0])
    expected = np.percentile(a, qs, axis=-1)
    got = stats._linear_percentile_inplace(a.copy(), qs)
    np.testing.assert_allclose(got, expected)
    got1 = stats._linear_percentile_inplace(a.copy(), np.asarray(99.9))
    np.testing.assert_allclose(got1, np.percentile(a, 99.9, axis=-1))


# ---------------------------------------------------------------------------------------------
# stats: bootstrap
# ---------------------------------------------------------------------------------------------


def _coverage(reps, n, resamples, seed):
    rng = np.random.default_rng(seed)
    true_q99 = np.log(100.0)  # exponential(1): P(X > x) = e^-x
    hits = 0
    for r in range(reps):
        x = rng.exponential(size=n)
        est, lo, hi = stats.percentile_ci(x, 99, n_resamples=resamples, seed=r)
        assert lo <= est <= hi
        hits += lo <= true_q99 <= hi
    return hits / reps


def test_percentile_ci_coverage_fast():
    cover = _coverage(reps=100, n=2000, resamples=300, seed=11)
    assert 0.80 <= cover <= 0.99, cover


@pytest.mark.slow
def test_percentile_ci_coverage_slow():
    cover = _coverage(reps=400, n=2000, resamples=2000, seed=12)
    assert 0.88 <= cover <= 0.98, cover


def test_percentile_ci_reproducible_and_non_mutating():
    rng = np.random.default_rng(5)
    x = rng.exponential(size=5000)
    x0 = x.copy()
    a = stats.percentile_ci(x, 99.9, n_resamples=200, seed=7)
    b = stats.percentile_ci(x, 99.9, n_resamples=200, seed=7)
    c = stats.percentile_ci(x, 99.9, n_resamples=200, seed=8)
    assert a == b
    assert a[1:] != c[1:]
    np.testing.assert_array_equal(x, x0)
    est, lo, hi = stats.percentile_ci(x, [99.0, 99.9], n_resamples=200, seed=7)
    assert est.shape == lo.shape == hi.shape == (2,)
    assert lo[1] == pytest.approx(a[1]) and hi[1] == pytest.approx(a[2])


def test_percentile_ci_large_sample_is_fast():
    import time

    x = np.random.default_rng(0).exponential(size=100_000)
    t0 = time.perf_counter()
    est, lo, hi = stats.percentile_ci(x, 99.9, n_resamples=300, seed=0)
    assert time.perf_counter() - t0 < 5.0
    assert lo < -np.log(1e-3) < hi


def test_cluster_bootstrap_wider_for_correlated_groups():
    # 200 episodes x 10 plants; a shared episode effect makes plants within an episode
    # correlated, so resampling episodes must give a wider interval than i.i.d. plants.
    rng = np.random.default_rng(2)
    episode_effect = rng.normal(size=(200, 1)) * 3.0
    v = (episode_effect + rng.normal(size=(200, 10))).ravel()
    groups = np.repeat(np.arange(200), 10)
    _, lo_g, hi_g = stats.bootstrap_ci(v, np.mean, n_resamples=500, groups=groups)
    _, lo_i, hi_i = stats.bootstrap_ci(v, np.mean, n_resamples=500)
    assert (hi_g - lo_g) > 2.0 * (hi_i - lo_i)
    with pytest.raises(ValueError):
        stats.bootstrap_ci(v[:-1], np.mean, groups=groups[:-1])  # ragged groups


def test_paired_difference_identical_contains_zero_shift_excludes():
    rng = np.random.default_rng(4)
    a = rng.lognormal(size=(100, 15))
    est, lo, hi = stats.paired_difference_ci(a, a.copy(), np.mean, n_resamples=300)
    assert lo <= 0.0 <= hi and est == 0.0
    b = a + 0.5 + 0.05 * rng.normal(size=a.shape)
    est, lo, hi = stats.paired_difference_ci(b, a, np.mean, n_resamples=300)
    assert lo > 0.0 and lo <= est <= hi
    assert est == pytest.approx(0.5, abs=0.02)
    est, lo, hi = stats.paired_difference_ci(b, a, "p99", n_resamples=300)
    assert lo > 0.0


def test_paired_difference_uses_pairing():
    # Large common episode variation, small consistent improvement: only a paired bootstrap
    # resolves it (an unpaired one would straddle 0).
    rng = np.random.default_rng(6)
    world = rng.normal(size=400) * 10.0
    a = world + rng.normal(size=400) * 0.1
    b = a - 0.3
    _, lo, hi = stats.paired_difference_ci(a, b, np.mean, n_resamples=400)
    assert lo > 0.2 and hi < 0.4
    # 1-D with groups == 2-D rows
    a2 = rng.normal(size=(50, 4))
    b2 = a2 + rng.normal(size=(50, 4))
    r2d = stats.paired_difference_ci(a2, b2, 90.0, n_resamples=200, seed=3)
    r1d = stats.paired_difference_ci(
        a2.ravel(), b2.ravel(), 90.0, n_resamples=200, seed=3, groups=np.repeat(np.arange(50), 4)
    )
    np.testing.assert_allclose(r2d, r1d)
    with pytest.raises(ValueError):
        stats.paired_difference_ci(a2, b2[:-1])


def test_packet_error_rate():
    assert stats.packet_error_rate([1, 2, 0], [10, 5, 5]) == pytest.approx(3 / 20)
    r = stats.packet_error_rate([1, 0, 0], [4, 0, 2], pooled=False)
    np.testing.assert_allclose(r, [0.25, np.nan, 0.0])
    assert np.isnan(stats.packet_error_rate([0], [0]))
    np.testing.assert_allclose(stats.packet_error_rate([[1, 1], [0, 2]], [[2, 2], [4, 4]], axis=1), [0.5, 0.25])
    with pytest.raises(ValueError):
        stats.packet_error_rate([3], [2])


def test_as_statistic():
    x = np.arange(101.0)
    assert stats.as_statistic("p99")(x) == pytest.approx(99.0)
    assert stats.as_statistic("p99.9")(x) == pytest.approx(99.9)
    assert stats.as_statistic(50)(x) == pytest.approx(50.0)
    assert stats.as_statistic("mean")(x) == pytest.approx(50.0)
    with pytest.raises(ValueError):
        stats.as_statistic("bogus")


# ---------------------------------------------------------------------------------------------
# tables
# ---------------------------------------------------------------------------------------------

FRAMES = 10
N_SUB = 3


def _plants():
    """2 protocols x 2 episodes x 3 subnets, hand-made."""
    rows = []
    # (protocol, episode, subnet, type, cost, ul_att, ul_fail, dl_att, dl_fail, failed, tx)
    rows += [
        ("SISA", 0, 0, 1, 1.0, 10, 1, 9, 0, False, 10),
        ("SISA", 0, 1, 2, 2.0, 4, 0, 4, 1, False, 4),
        ("SISA", 0, 2, 1, 3.0, 10, 2, 8, 0, False, 10),
        ("SISA", 1, 0, 2, 4.0, 4, 1, 3, 0, True, 4),
        ("SISA", 1, 1, 1, 5.0, 10, 0, 10, 0, False, 10),
        ("SISA", 1, 2, 2, 6.0, 4, 0, 4, 0, False, 4),
    ]
    rows += [
        ("CADIC", 0, 0, 1, 2.0, 6, 3, 3, 0, False, 6),
        ("CADIC", 0, 1, 2, 2.5, 2, 0, 2, 0, False, 2),
        ("CADIC", 0, 2, 1, 3.5, 8, 4, 4, 1, False, 8),
        ("CADIC", 1, 0, 2, 4.5, 0, 0, 0, 0, False, 0),
        ("CADIC", 1, 1, 1, 5.5, 4, 1, 3, 0, False, 4),
        ("CADIC", 1, 2, 2, 6.5, 0, 0, 0, 0, False, 0),
    ]
    cols = list(zip(*rows))
    return {
        "protocol": np.array(cols[0], dtype=str),
        "episode": np.array(cols[1], np.int64),
        "subnet": np.array(cols[2], np.int32),
        "plant_type": np.array(cols[3], np.int8),
        "cost": np.array(cols[4], float),
        "ul_attempts": np.array(cols[5], np.int64),
        "ul_failures": np.array(cols[6], np.int64),
        "dl_attempts": np.array(cols[7], np.int64),
        "dl_failures": np.array(cols[8], np.int64),
        "failed": np.array(cols[9], bool),
        "tx_frames": np.array(cols[10], np.int64),
    }


def _costs():
    rows = []
    for ep in (0, 1):
        rows += [
            ("SISA", ep, "UL_DATA", 42, 42 * 512),
            ("SISA", ep, "DL_CONTROL", 38, 38 * 256),
            ("SISA", ep, "CHANNEL_SENSE", 6, 0),
            ("SISA", ep, "CHANNEL_REPORT", 9, 9 * 16),
            ("SISA", ep, "ALLOCATION", 3, 3 * 8),
            ("SISA", ep, "GRANT", 30, 30 * 8),
        ]
        rows += [
            ("CADIC", ep, "UL_DATA", 20, 20 * 512),
            ("CADIC", ep, "RSSI_SENSE", 90, 0),
            ("CADIC", ep, "PARAMS", 3 * (1 - ep), 3 * (1 - ep) * 128),
        ]
    cols = list(zip(*rows))
    return {
        "protocol": np.array(cols[0], dtype=str),
        "episode": np.array(cols[1], np.int64),
        "kind": np.array(cols[2], dtype=str),
        "count": np.array(cols[3], np.int64),
        "bits": np.array(cols[4], np.int64),
    }


def test_control_table_hand_checked():
    rows = tables.control_table(_plants(), frames=FRAMES)
    by = {r["protocol"]: r for r in rows}
    assert [r["protocol"] for r in rows] == ["SISA", "CADIC"]  # first appearance
    s = by["SISA"]
    assert s["episodes"] == 2 and s["plants"] == 6
    assert s["mean"] == pytest.approx(3.5) and s["median"] == pytest.approx(3.5)
    assert s["p99"] == pytest.approx(1 + 0.99 * 5)  # linear: h = 5 * 0.99
    assert s["p99.9"] == pytest.approx(1 + 0.999 * 5)
    assert s["failed_frac"] == pytest.approx(1 / 6)
    assert s["ul_per"] == pytest.approx(4 / 42)
    assert s["dl_per"] == pytest.approx(1 / 38)
    assert s["tx_frac"] == pytest.approx(42 / 60)
    c = by["CADIC"]
    assert c["ul_per"] == pytest.approx(8 / 20)
    assert c["dl_per"] == pytest.approx(1 / 12)
    assert c["tx_frac"] == pytest.approx(20 / 60)
    assert c["failed_frac"] == 0.0
    rows = tables.control_table(_plants(), frames=FRAMES, reference="SISA", plant_type=1)
    by = {r["protocol"]: r for r in rows}
    assert by["SISA"]["plants"] == 3 and by["SISA"]["ul_per"] == pytest.approx(3 / 30)
    assert by["CADIC"]["tx_rel"] == pytest.approx((18 / 30) / (30 / 30))


def test_control_table_ci_columns():
    rng = np.random.default_rng(0)
    n_ep, n = 40, 5
    plants = {
        "protocol": np.array(["FP"] * (n_ep * n)),
        "episode": np.repeat(np.arange(n_ep), n),
        "subnet": np.tile(np.arange(n), n_ep),
        "plant_type": np.ones(n_ep * n, np.int8),
        "cost": rng.exponential(size=n_ep * n) + 1,
        "ul_attempts": np.full(n_ep * n, 10),
        "ul_failures": np.ones(n_ep * n, int),
        "dl_attempts": np.full(n_ep * n, 9),
        "dl_failures": np.zeros(n_ep * n, int),
        "failed": np.zeros(n_ep * n, bool),
        "tx_frames": np.full(n_ep * n, 10),
    }
    (row,) = tables.control_table(plants, frames=10, ci=True, n_resamples=200)
    assert row["ci_unit"] == "episode"
    assert row["mean_lo"] < row["mean"] < row["mean_hi"]
    assert row["p99_lo"] <= row["p99"] <= row["p99_hi"]
    assert row["p99.9_lo"] <= row["p99.9"] <= row["p99.9_hi"]
    assert row["tx_frac"] == 1.0 and row["ul_per"] == pytest.approx(0.1)


def test_overhead_table_hand_checked():
    rows = tables.overhead_table(
        _costs(),
        n_subnets=N_SUB,
        frames=FRAMES,
        period_frames={"SISA": 10, "CADIC": 1},
        protocols=["FP", "SISA", "CADIC"],
        episodes=None,
        by_kind=True,
    )
    by = {r["protocol"]: r for r in rows}
    s = by["SISA"]
    assert s["episodes"] == 2
    assert s["sensing_per_episode"] == pytest.approx(6)
    assert s["sensing_per_subnet_frame"] == pytest.approx(6 / (N_SUB * FRAMES))
    # signalling: CHANNEL_REPORT 9 + ALLOCATION 3 (GRANT, UL_DATA, DL_CONTROL excluded)
    assert s["signalling_per_episode"] == pytest.approx(12)
    assert s["signalling_per_subnet_frame"] == pytest.approx(12 / 30)
    assert s["signalling_bits_per_episode"] == pytest.approx(9 * 16 + 3 * 8)
    assert s["signalling_per_period"] == pytest.approx(12 / 30 * 10 * N_SUB)
    assert s["sensing_per_subnet_period"] == pytest.approx(6 / 30 * 10)
    assert s["CHANNEL_REPORT_per_episode"] == pytest.approx(9)
    c = by["CADIC"]
    assert c["sensing_per_subnet_frame"] == pytest.approx(90 / 30)  # = L = 3
    assert c["sensing_per_subnet_period"] == pytest.approx(3.0)
    assert c["signalling_per_episode"] == pytest.approx(1.5)  # PARAMS 3 in ep 0 only
    assert c["signalling_bits_per_episode"] == pytest.approx(3 * 128 / 2)
    f = by["FP"]  # absent from costs: zero overhead, no episodes known
    assert f["episodes"] == 0 and np.isnan(f["sensing_per_episode"])
    rows = tables.overhead_table(_costs(), N_SUB, FRAMES, protocols=["FP"], episodes=2)
    assert rows[0]["sensing_per_episode"] == 0 and rows[0]["signalling_per_subnet_frame"] == 0


def test_paired_matrix_alignment():
    p = _plants()
    # drop one CADIC row: episode 1 is then incomplete for CADIC and excluded for both
    keep = ~((p["protocol"] == "CADIC") & (p["episode"] == 1) & (p["subnet"] == 2))
    p = {k: v[keep] for k, v in p.items()}
    eps, (ms, mc) = tables.paired_matrix(p, ["SISA", "CADIC"])
    np.testing.assert_array_equal(eps, [0])
    np.testing.assert_allclose(ms, [[1.0, 2.0, 3.0]])
    np.testing.assert_allclose(mc, [[2.0, 2.5, 3.5]])


def _write_run(tmp_path):
    d = tmp_path / "run"
    d.mkdir()
    pq.write_table(pa.table(_plants()), d / "plants.parquet", row_group_size=4)  # 3 chunks
    pq.write_table(pa.table(_costs()), d / "costs.parquet")
    (d / "run.json").write_text(
        json.dumps({"n_subnets": N_SUB, "frames": FRAMES, "episodes": 2, "protocols": ["CADIC", "SISA"]})
    )
    return d


def test_load_run_roundtrip(tmp_path):
    run = tables.load_run(_write_run(tmp_path))
    assert run["run"]["frames"] == FRAMES and run["trace_path"] is None
    p = run["plants"]
    assert p["protocol"].dtype.kind == "U" and p["cost"].dtype == np.float64
    np.testing.assert_array_equal(p["ul_failures"], _plants()["ul_failures"])
    assert p["failed"].dtype == bool
    rows = tables.control_table(run)  # frames and protocol order from run.json
    assert [r["protocol"] for r in rows] == ["CADIC", "SISA"]
    assert tables.protocols_in(p, ["SISA", "Ideal"]) == ["SISA", "CADIC"]
    assert rows[1]["tx_frac"] == pytest.approx(42 / 60)
    orows = tables.overhead_table(run)
    assert [r["protocol"] for r in orows] == ["CADIC", "SISA"]
    assert orows[1]["signalling_per_subnet_frame"] == pytest.approx(12 / 30)
    orows = tables.overhead_table(run, protocols=["FP"])  # absent: run.json's episodes
    assert [r["protocol"] for r in orows] == ["FP", "SISA", "CADIC"]
    assert orows[0]["episodes"] == 2 and orows[0]["sensing_per_episode"] == 0
    ser = tables.series(run["plants"], "cost", ["SISA"])
    np.testing.assert_allclose(ser["SISA"], [1, 2, 3, 4, 5, 6])
    bl = tables.bler_series(run["plants"], "ul")
    assert bl["CADIC"].size == 4  # two plants with no attempt dropped
    with pytest.raises(FileNotFoundError):
        tables.load_run(tmp_path / "nope")


def test_format_value():
    f = tables.format_value
    assert f(17.6404) == "17.64"
    assert f(0.0351234) == "0.03512"
    assert f(135000.0) == "135000"
    assert f(1.23456e-5) == "1.235e-05"
    assert f(9.99996) == "10.00"
    assert f(7) == "7" and f(np.int64(3)) == "3"
    assert f(float("nan")) == "nan" and f(None) == "" and f(True) == "yes"
    assert f(0.0) == "0"


def test_render_three_formats():
    rows = tables.headline_cells(tables.control_table(_plants(), frames=FRAMES))
    cols = tables.CONTROL_COLUMNS
    text = tables.render(rows, cols, "table")
    lines = text.splitlines()
    assert lines[0].startswith("Protocol") and "UL PER" in lines[0]
    assert set(lines[1]) <= {"-", " "}
    assert len(lines) == 2 + len(rows)
    # numeric columns right-aligned: the 'Episodes' values end where the header ends
    end = lines[0].index("Episodes") + len("Episodes")
    assert lines[2][end - 1] == "2"
    assert "0.09524" in text  # SISA UL PER 4/42
    c = tables.render(rows, cols, "csv")
    parsed = list(csv.reader(io.StringIO(c)))
    assert parsed[0] == [h for _, h in cols]
    ul = [h for _, h in cols].index("UL PER")
    assert parsed[1][0] == "SISA" and float(parsed[1][ul]) == pytest.approx(4 / 42, rel=1e-3)
    md = tables.render(rows, cols, "markdown")
    mlines = md.splitlines()
    assert mlines[0].startswith("| Protocol |")
    assert mlines[1].startswith("|:---|---:|")
    assert all(line.count("|") == len(cols) + 1 for line in mlines)
    # default columns: every key
    assert "p99.9" in tables.render(rows, None, "csv").splitlines()[0]
    with pytest.raises(ValueError):
        tables.render(rows, cols, "html")


def test_sensitivity_table():
    vals = {(10, 10): 17.0, (10, 15): 17.6, (15, 10): 17.04, (15, 15): 17.64}
    rows = tables.sensitivity_table(vals, {10: (0.4, 20, 96, 146), 15: (0.49, 16, 100, 186)})
    assert rows[0]["train N"] == 10 and rows[1]["test N=15"] == 17.64
    assert rows[1]["params"] == "0.49, 16, 100, 186"
    assert "17.64" in tables.render(rows, None, "markdown")


# ---------------------------------------------------------------------------------------------
# plots
# ---------------------------------------------------------------------------------------------

PNG = b"\x89PNG\r\n\x1a\n"


def _is_png(path):
    data = path.read_bytes()
    return len(data) > 1000 and data[:8] == PNG


def test_plots_write_png(tmp_path):
    rng = np.random.default_rng(1)
    costs = {
        "Ideal": rng.lognormal(1, 0.2, 3000),
        "FP": rng.lognormal(1.5, 1.0, 3000),
        "CADIC": rng.lognormal(1.1, 0.4, 3000),
    }
    assert _is_png(plots.plot_cost_ccdf(costs, tmp_path / "cost.png", "N = 15"))
    ul = {"Ideal": np.zeros(500), "FP": rng.beta(1, 20, 500), "SISA": rng.beta(1, 60, 500)}
    dl = {"Ideal": np.zeros(500), "FP": rng.beta(1, 30, 500), "SISA": rng.beta(1, 90, 500)}
    assert _is_png(plots.plot_bler_ccdf(ul, dl, tmp_path / "bler.png"))
    density = {
        n: [
            {"protocol": "Ideal", "p99": 15.0 + n / 10, "p99.9": 17.0 + n / 10},
            {
                "protocol": "SISA",
                "p99": 16.0 + n,
                "p99.9": 20.0 + 3 * n,
                "p99_lo": 15.0 + n,
                "p99_hi": 17.0 + n,
                "p99.9_lo": 18.0 + 3 * n,
                "p99.9_hi": 25.0 + 3 * n,
            },
        ]
        for n in (10, 15, 20)
    }
    assert _is_png(plots.plot_percentiles_by_density(density, tmp_path / "sub" / "dens.png"))
    flat = [dict(r, n_subnets=n) for n, rs in density.items() for r in rs]
    assert _is_png(plots.plot_percentiles_by_density(flat, tmp_path / "dens2.png"))
    assert _is_png(plots.plot_policy(0.49, 16, [100, 186], 0.0, tmp_path / "policy.png", off_threshold_dbm=-25))
    t = np.arange(200)
    chi = 5 + 50 * np.exp(-(((t - 80) / 15.0) ** 2))
    pw = 0.0 - 10 * np.log10(1 + np.exp(-0.49 * (chi - 16)))
    pw[:10] = -np.inf
    sb = 1 + (chi >= 100) + (chi >= 186)
    ok = (rng.random(200) > 0.2).astype(float)
    ok[::3] = np.nan
    assert _is_png(plots.plot_plant_trace(t, chi, pw, sb, ok, tmp_path / "trace.png", "plant 3"))
    m = rng.uniform(10, 30, 60)
    mx = 1000 / m + rng.uniform(0, 20, 60)
    mask = np.zeros(60, bool)
    mask[[3, 7, 11]] = True
    assert _is_png(plots.plot_pareto(m, mx, mask, 7, tmp_path / "pareto.png"))


def test_policy_curve_values():
    # the power policy plot_policy draws (CADIC's own): at chi = k1 the power is P_max - 3.01 dB
    k0, k1 = 0.49, 16.0
    chi = np.array([k1])
    p = 10.0 * np.log10(cadic.power_policy(chi, 1e-3, k0, k1)) + 30.0  # P_max = 0 dBm
    assert p[0] == pytest.approx(-10 * np.log10(2))
    assert plots.protocol_color("CADIC") != plots.protocol_color("SISA")


def test_identical_curves_are_dashed_and_named():
    a = np.array([3.0, 1.0, 2.0])
    styles = plots._curve_styles({"CADIC": a, "CADIC (M)": a[::-1].copy(), "SISA": a + 1})
    assert styles["CADIC"] == ("CADIC", "-") and styles["SISA"] == ("SISA", "-")
    label, ls = styles["CADIC (M)"]
    assert label == "CADIC (M) (= CADIC)" and ls != "-"


def test_select_takes_a_set_as_membership():
    t = {"protocol": np.array(["a", "b", "c"]), "cost": np.array([1.0, 2.0, 3.0])}
    assert tables.select(t, protocol={"a", "c"})["cost"].tolist() == [1.0, 3.0]
    assert tables.select(t, protocol=["b"])["cost"].tolist() == [2.0]
