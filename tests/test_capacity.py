"""``netsim capacity``: targets and the upper-bound rule, the grid-then-bisection search on a synthetic
monotone model (a fake point evaluator: no simulation), the tables, one tiny real search end to end,
resume, refusals and bad input."""

from __future__ import annotations

import csv
import io
import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from netsim.analysis import tables, tails
from netsim.analysis.verbs import capacity as cap
from netsim.cli import main
from netsim.core.errors import UserError
from netsim.scenario import config
from netsim.studies import capacity

NAMES = ["a", "b", "c", "r"]
EPISODES = 40
GRID = capacity.parse_range("10:40:5")


def _plants(n: int, costs: dict[str, np.ndarray], failed: dict[str, np.ndarray] | None = None) -> dict:
    """plants.parquet columns: EPISODES episodes x n plants per protocol, ``costs[p]`` (EPISODES, n)."""
    out: dict[str, list] = {"protocol": [], "episode": [], "cost": [], "failed": []}
    for p, c in costs.items():
        out["protocol"] += [p] * c.size
        out["episode"] += list(np.repeat(np.arange(c.shape[0]), c.shape[1]))
        out["cost"] += list(c.ravel())
        f = np.zeros(c.shape, bool) if failed is None or p not in failed else failed[p]
        out["failed"] += list(f.ravel())
    return {k: np.asarray(v) for k, v in out.items()}


class Model:
    """A synthetic monotone model: protocol p's cost at N is 100 + (N - capacity[p]) - 0.5 plus noise in
    [0, 0.01), so ``p99<=100`` holds exactly up to N = capacity[p]; every call is recorded."""

    def __init__(self, capacities: dict[str, int], passes_again: dict[str, set[int]] | None = None):
        self.capacities, self.passes_again = capacities, passes_again or {}
        self.calls: list[tuple[int, list[str]]] = []

    def __call__(self, n: int, protocols):
        self.calls.append((n, list(protocols)))
        rng = np.random.default_rng(n)
        costs = {}
        for p in protocols:
            excess = -1 if n in self.passes_again.get(p, ()) else n - self.capacities.get(p, 1000)
            costs[p] = 99.5 + excess + 0.01 * rng.random((EPISODES, n))
        return f"fake-{n}", _plants(n, costs)


def _search(model, protocols, targets=("p99<=100",), grid=GRID):
    ts = [cap.parse_target(t, NAMES) for t in targets]
    return capacity.search(grid, protocols, ts, model, n_resamples=200)


# ---------------------------------------------------------------------------------------------
# Targets, range, the upper-bound rule
# ---------------------------------------------------------------------------------------------


def test_targets_parse_to_metric_operator_and_bound():
    t = cap.parse_target("failed<=0.001", NAMES)
    assert (t.metric, t.op, t.value, t.ref, t.text) == ("failed", "<=", 0.001, None, "failed<=0.001")
    t = cap.parse_target(" p999 < 2 * r ", NAMES)
    assert (t.metric, t.op, t.factor, t.ref, t.text, t.column) == ("p999", "<", 2.0, "r", "p999<2*r", "p99.9")
    assert cap.parse_target("mean<=r", NAMES).text == "mean<=r"
    assert cap.parse_target("median<=1e3", NAMES).value == 1000.0
    assert cap.Target("p99", "<=", 5.0).meets(5.0, 5.0) and not cap.Target("p99", "<", 5.0).meets(5.0, 5.0)
    assert not cap.Target("p99", "<=", 5.0).meets(math.nan, 5.0)  # an interval that cannot be computed fails


@pytest.mark.parametrize(
    "text, words",
    [
        ("failed", "cannot be parsed"),
        ("failed>=0.1", "cannot be parsed"),
        ("p95<=3", "unknown metric 'p95'"),
        ("p99<=2*nosuch", "unknown protocol 'nosuch'"),
        ("p99<=2*", "neither a number nor K*PROTO"),
        ("p99<=-1", "finite number >= 0"),
        ("p99<=0*r", "factor must be positive"),
    ],
)
def test_bad_targets_are_one_line_naming_the_target(text, words):
    with pytest.raises(UserError, match="--target") as exc:
        cap.parse_target(text, NAMES)
    assert words in str(exc.value) and "\n" not in str(exc.value)


def test_the_n_range_includes_hi_on_the_step_and_refuses_empty_or_decreasing_ranges():
    assert capacity.parse_range("10:40:5") == [10, 15, 20, 25, 30, 35, 40]
    assert capacity.parse_range("2:4") == [2, 3, 4] and capacity.parse_range("7") == [7]
    assert capacity.parse_range("10:20:7") == [10, 17]
    for bad, words in (("20:10:5", "empty or decreasing"), ("10:40:0", "STEP"), ("0:4:2", "at least 1"), ("a:b", "")):
        with pytest.raises(UserError, match=f"--n {bad}.*{words}"):
            capacity.parse_range(bad)


def test_a_point_whose_estimate_passes_but_whose_upper_bound_fails_does_not_count():
    rng = np.random.default_rng(0)
    failed = np.zeros((EPISODES, 10), bool)
    failed[3, 0] = failed[17, 4] = True  # 2 of 400 plants: 0.5%
    plants = _plants(10, {"a": rng.random((EPISODES, 10))}, {"a": failed})
    m = cap.point_metrics(plants, ["a"], ["failed", "p99"], n_resamples=500)
    ff = tails.failure_fraction(failed.ravel(), np.repeat(np.arange(EPISODES), 10), n_resamples=500)
    assert (m["a"]["failed_frac"], m["a"]["failed_frac_hi"]) == (ff.frac, ff.hi)  # tails' own interval
    t = cap.parse_target("failed<=0.01", NAMES)
    assert m["a"]["failed_frac"] <= 0.01 < m["a"]["failed_frac_hi"]
    assert cap.verdict(m, "a", [t]) == [{"bound": 0.01, "upper": ff.hi, "pass": False}]
    t = cap.Target("p99", "<=", float(np.percentile(plants["cost"], 99)) + 1e-9)  # the estimate passes
    assert cap.verdict(m, "a", [t])[0]["pass"] is False  # its cluster-bootstrap upper end does not
    assert cap.verdict(m, "a", [cap.Target("p99", "<=", m["a"]["p99_hi"])])[0]["pass"] is True


def test_the_zero_failure_bound_is_the_clopper_pearson_bound_on_failing_episodes():
    # 0 of E episodes failed: 1 - (alpha/2)^(1/E) (closed form of the Beta quantile)
    assert cap.zero_failure_bound(500, 15) == pytest.approx((1 - 0.025 ** (1 / 500)) / 15)


# ---------------------------------------------------------------------------------------------
# The search on a synthetic monotone model
# ---------------------------------------------------------------------------------------------


def test_the_search_finds_the_known_capacities_by_grid_then_bisection():
    model = Model({"a": 23, "b": 12, "c": 21})
    res = _search(model, ["a", "b", "c"])
    caps = {r["protocol"]: r for r in cap.capacity_rows(res)}
    assert {p: caps[p]["capacity"] for p in "abc"} == {"a": 23, "b": 12, "c": 21}
    assert {p: (caps[p]["last_pass"], caps[p]["first_fail"]) for p in "abc"} == {
        "a": (23, 24),
        "b": (12, 13),
        "c": (21, 22),
    }
    grid_calls = [(n, ["a", "b", "c"]) for n in GRID]
    # step 1: b bisects 10..15 at 12; a and c share 20..25 at 22 (one run for both); step 2: b 12..15 at
    # 13, c 20..22 at 21, a 22..25 at 23; step 3: a 23..25 at 24
    bisection = [(12, ["b"]), (22, ["a", "c"]), (13, ["b"]), (21, ["c"]), (23, ["a"]), (24, ["a"])]
    assert model.calls == grid_calls + bisection == res.calls
    assert caps["a"]["points"] == "10 15 20 25 30 35 40 22 23 24"
    assert all(r["status"] == "bracketed" for r in caps.values()) and not res.warnings


def test_references_run_at_every_point_and_the_bound_is_k_times_their_estimate():
    model = Model({"a": 17, "r": 10})  # cost_a - cost_r = (N - 17) - (N - 10) = -7 at every N
    res = _search(model, ["a"], targets=("p99<=100", "mean<=1.05*r"))
    assert [ps for _, ps in res.calls] == [["a", "r"]] * len(GRID) + [["a", "r"]] * 2
    assert res.references == ["r"] and cap.capacity_rows(res)[0]["capacity"] == 17
    rows = cap.points_rows(res)
    ref = [r for r in rows if r["protocol"] == "r"]
    assert len(ref) == len(res.metrics) and all(r["role"] == "reference" and "pass" not in r for r in ref)
    for r in (r for r in rows if r["protocol"] == "a"):
        assert r["mean<=1.05*r bound"] == pytest.approx(1.05 * res.metrics[r["n"]]["r"]["mean"])
        assert r["pass"] == (r["p99<=100 pass"] and r["mean<=1.05*r pass"])


def test_a_protocol_passing_again_above_its_first_failure_is_warned_about_and_ignored():
    model = Model({"a": 22}, passes_again={"a": {30, 40}})
    res = _search(model, ["a"])
    row = cap.capacity_rows(res)[0]
    assert (row["capacity"], row["first_fail"], row["non_monotone"]) == (22, 23, "30 40")
    assert len(res.warnings) == 1 and "passes at N=30,40 after failing at N=25" in res.warnings[0]


def test_stop_at_failure_drops_a_protocol_from_the_grid_above_its_first_failure():
    model = Model({"a": 17, "b": 27}, passes_again={"a": {30}})
    ts = [cap.parse_target("p99<=100", NAMES)]
    res = capacity.search(GRID, ["a", "b"], ts, model, n_resamples=200, stop_at_failure=True)
    grid = [(10, ["a", "b"]), (15, ["a", "b"]), (20, ["a", "b"]), (25, ["b"]), (30, ["b"])]  # 35, 40: none left
    assert model.calls == grid + [(17, ["a"]), (27, ["b"]), (18, ["a"]), (28, ["b"])]
    assert [r["capacity"] for r in cap.capacity_rows(res)] == [17, 27] and not res.warnings  # 30 was not run


def test_passing_everywhere_is_at_least_the_top_failing_everywhere_is_below_the_grid_and_the_ratio():
    res = _search(Model({"a": 99, "b": 5, "c": 30}), ["a", "b", "c"])
    rows = cap.capacity_rows(res)
    by = {r["protocol"]: r for r in rows}
    assert (by["a"]["capacity"], by["a"]["status"], by["a"]["first_fail"]) == (40, "at least", None)
    assert (by["b"]["capacity"], by["b"]["status"], by["b"]["first_fail"]) == (None, "below grid", 10)
    assert res.calls[len(GRID) :] == [(32, ["c"]), (31, ["c"])]  # a bisection needs both bounds: only c
    assert cap.ratio(rows, "c", "c") == (1.0, 30 / 31, 31 / 30)
    assert cap.ratio(rows, "a", "c") == (40 / 30, 40 / 31, math.inf)
    est, lo, hi = cap.ratio(rows, "c", "b")
    assert math.isnan(est) and (lo, hi) == (30 / 10, math.inf)  # b fails at 10: the ratio is at least 3


# ---------------------------------------------------------------------------------------------
# A tiny real search
# ---------------------------------------------------------------------------------------------

TINY = """\
name: tiny
seed: 3
episodes: 3
frames: 20
batch: 3
protocols: [sisa, cadic]
deployment: {n_subnets: 3}
"""
TARGETS = ["--target", "failed<=0.9", "--target", "p99<=3*ideal"]


def _cli(scenario: Path, out: Path, *extra: str) -> int:
    return main(["capacity", str(scenario), "--n", "2:4:2", *TARGETS, "--out", str(out), "--workers", "1", *extra])


def _csv(path: Path) -> list[dict]:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


@pytest.fixture(scope="module")
def done(tmp_path_factory):
    d = tmp_path_factory.mktemp("capacity")
    sc = d / "tiny.yaml"
    sc.write_text(TINY)
    out = d / "out"
    assert _cli(sc, out, "--quiet", "--ratio", "cadic/sisa", "--resamples", "200") == 0
    return sc, out


def test_a_real_search_writes_its_tables_from_the_point_runs(done):
    _, out = done
    for name in ("capacity.csv", "capacity.md", "points.csv", "capacity.png", "capacity.yaml"):
        assert (out / name).stat().st_size > 0, name
    doc = yaml.safe_load((out / "capacity.yaml").read_text())
    assert doc["search"]["targets"] == ["failed<=0.9", "p99<=3*ideal"] and doc["search"]["grid"] == [2, 4]
    assert doc["points"] == [{"n": n, "dir": f"n={n}", "protocols": ["sisa", "cadic", "ideal"]} for n in (2, 4)]
    points = _csv(out / "points.csv")
    assert [(r["n"], r["protocol"], r["role"]) for r in points] == [
        (n, p, "reference" if p == "ideal" else "searched") for n in ("2", "4") for p in ("sisa", "cadic", "ideal")
    ]
    for r in points:  # against the point's own plants
        plants = tables.read_columns(out / r["dir"] / "plants.parquet")
        m = plants["protocol"] == r["protocol"]
        assert float(r["failed_frac"]) == pytest.approx(plants["failed"][m].mean())
        assert float(r["p99"]) == pytest.approx(np.percentile(plants["cost"][m], 99))
        assert np.unique(plants["episode"][m]).size == 3 and m.sum() == 3 * int(r["n"])
    caps = _csv(out / "capacity.csv")
    assert [r["protocol"] for r in caps] == ["sisa", "cadic"]
    assert list(caps[0])[:5] == ["protocol", "capacity", "status", "last_pass", "first_fail"]
    for r in caps:
        passed = [p["n"] for p in points if p["protocol"] == r["protocol"] and p["pass"] == "true"]
        if r["status"] == "at least":
            assert passed == ["2", "4"] and r["capacity"] == "4"
        else:
            assert r["capacity"] == (passed[0] if passed == ["2"] else "")
    assert "capacity cadic/sisa" in (out / "capacity.md").read_text()


def test_a_protocol_run_alone_at_n_sees_the_same_episodes_as_beside_the_others(done, tmp_path):
    sc, out = done
    data = config.load_mapping(sc)
    pr = capacity.PointRunner(data, "tiny", tmp_path / "alone", workers=1, progress=False)
    assert pr(2, ["cadic"])[0] == "n=2" and pr(2, ["ideal"])[0] == "n=2-2"  # a second run at one N
    alone = tables.read_columns(tmp_path / "alone" / "n=2" / "plants.parquet")
    together = tables.read_columns(out / "n=2" / "plants.parquet")
    m = together["protocol"] == "cadic"
    np.testing.assert_array_equal(alone["cost"], together["cost"][m])
    np.testing.assert_array_equal(alone["episode"], together["episode"][m])


def test_rerunning_reuses_finished_points_and_resumes_a_partial_one(done, tmp_path):
    import shutil

    sc, out = done
    copy = tmp_path / "out"
    shutil.copytree(out, copy)
    (copy / "n=4" / "run.json").unlink()  # n=4 interrupted after its last batch was committed
    before = (copy / "capacity.csv").read_text()
    base = config.build(config.load_mapping(sc), str(sc))
    ts = [cap.parse_target(t, config.registered_protocols()) for t in TARGETS[1::2]]
    log = io.StringIO()
    capacity.run(base, [2, 4], ts, copy, workers=1, progress=True, n_resamples=200, log=log)
    text = log.getvalue()
    assert "N=2 (n=2: sisa,cadic,ideal): finished, reused" in text
    assert "N=4 (n=4: sisa,cadic,ideal): 0 episodes run, 3 resumed" in text
    assert (copy / "capacity.csv").read_text() == before


def test_a_failed_target_below_the_resolution_of_small_points_is_warned(done, tmp_path):
    """3 episodes without a failure bound the fraction by 0.71/N: failed<=0.3 is out of reach at N = 2
    (0.35), within reach at N = 4 (0.18); the warning names the points that cannot pass."""
    sc, _ = done
    base = config.build(config.load_mapping(sc), str(sc))
    log = io.StringIO()
    target = [cap.parse_target("failed<=0.3", config.registered_protocols())]
    capacity.run(base, [2, 4], target, tmp_path / "out", workers=1, progress=True, n_resamples=50, log=log)
    warned = [line for line in log.getvalue().splitlines() if line.startswith("warning: --target failed<=0.3")]
    assert len(warned) == 1 and "at N <= 2 " in warned[0], log.getvalue()


def _err(capsys) -> str:
    err = capsys.readouterr().err.strip()
    assert "Traceback" not in err and len(err.splitlines()) == 1, err
    return err


def test_another_search_in_the_same_directory_is_refused_in_one_line(done, tmp_path, capsys):
    sc, out = done
    capsys.readouterr()
    assert _cli(sc, out, "--quiet", "--episodes", "4") == 2
    assert "holds another capacity search (its capacity.yaml differs in episodes)" in _err(capsys)
    assert main(["capacity", str(sc), "--n", "2:4:2", "--target", "failed<=0.5", "--out", str(out), "--quiet"]) == 2
    assert "differs in targets" in _err(capsys)


@pytest.mark.parametrize(
    "extra, words",
    [
        (["--n", "2:4:2", "--target", "failed<="], "--target 'failed<=': cannot be parsed"),
        (["--n", "2:4:2", "--target", "p42<=1"], "unknown metric 'p42'"),
        (["--n", "2:4:2", "--target", "p99<=2*nosuch"], "unknown protocol 'nosuch'"),
        (["--n", "2:4:2", "--target", "p99<=2", "--protocols", "sisa,nosuch"], "nosuch"),
        (["--n", "4:2:1", "--target", "p99<=2"], "--n 4:2:1: the range is empty or decreasing"),
        (["--n", "2:4:2"], "--target: give at least one"),
        (["--n", "2:4:2", "--target", "p99<=2", "--episodes", "1"], "--episodes: the intervals need at least 2"),
        (["--n", "2:4:2", "--target", "p99<=2", "--ratio", "cadic/ideal"], "--ratio cadic/ideal: ideal is not"),
    ],
)
def test_bad_input_is_one_line_exit_2_and_leaves_nothing(tmp_path, capsys, extra, words):
    sc = tmp_path / "tiny.yaml"
    sc.write_text(TINY)
    out = tmp_path / "out"
    assert main(["capacity", str(sc), *extra, "--out", str(out), "--quiet"]) == 2
    assert words in _err(capsys)
    assert not out.exists()
