"""netsim reproduce: ``--quick`` end to end (what CI runs), resuming, the sizes,
and the helpers of netsim.analysis.paper against hand-computed values."""

from __future__ import annotations

import csv
import dataclasses
import json
import time
from pathlib import Path

import numpy as np
import pytest

from netsim.analysis import paper
from netsim.cli import main
from netsim.core.errors import UserError
from netsim.studies import reproduce

ITEM_FILES = {
    "item1-interarrival": ["interarrival.png", "interarrival.csv", "interarrival.md"],
    "item2-n15": [
        "cost_ccdf_authors.png",
        "cost_ccdf_paper.png",
        "bler_ccdf_authors.png",
        "bler_ccdf_paper.png",
        "n15_control.csv",
        "n15_control.md",
        "n15_paired.csv",
        "n15_paired.md",
    ],
    "item3-cadic": [
        "cadic_policy.png",
        "cadic_trace.png",
        "cadic_trace_frames.csv",
        "cadic_trace_frames.md",
        "cadic_trace_summary.csv",
        "cadic_trace_summary.md",
    ],
    "item4-density": [
        "density_authors.png",
        "density_paper.png",
        "density.csv",
        "density.md",
        "density_paired.csv",
        "density_paired.md",
    ],
    "item5-sensitivity": [
        "sensitivity.png",
        "sensitivity.csv",
        "sensitivity.md",
        "sensitivity_long.csv",
        "sensitivity_long.md",
        "sensitivity_paper.csv",
        "sensitivity_paper.md",
        "params-train-n10.yaml",
        "params-train-n15.yaml",
        "params-train-n20.yaml",
    ],
    "item6-execution-cost": ["execution_cost.png", "execution_cost.csv", "execution_cost.md"],
    "item7-usage": ["usage.png", "subband_usage.csv", "subband_usage.md", "tx_relative.csv", "tx_relative.md"],
    "ablation": ["ablation.csv", "ablation.md", "ablation_ranking.csv"],
    "tune/paper-n15": ["best.yaml", "best_train.yaml", "validation.csv", "trials.csv", "pareto.csv", "pareto.png"],
    "tune/paper-n15-predicted": ["best.yaml", "best_train.yaml", "validation.csv"],
    "tune/paper-n15-predicted-ack": ["best.yaml", "best_train.yaml", "validation.csv"],
    "estimators": ["summary.csv", "summary.md", "failures.png", "cost_ccdf_authors.png", "cost_ccdf_paper.png"],
}


@pytest.fixture(scope="module", params=["tiny", pytest.param("quick", marks=pytest.mark.slow)])
def quick(request, tmp_path_factory, isolated_module):  # the N = 15 runs load the CADIC variants as a plugin
    """One ``netsim reproduce`` shared by the tests below (the slow part of the suite): at the hidden
    ``tiny`` sizes, every step and file of ``--quick`` at the smallest sizes; ``--quick`` itself
    (what CI ran before) with ``-m slow``. Returns (DIR, seconds, sizes, the size flag)."""
    sizes = reproduce.SIZES[request.param]
    flag = "--quick" if sizes is reproduce.QUICK else f"--sizes={sizes.name}"
    out = tmp_path_factory.mktemp("repro") / "out"
    t0 = time.perf_counter()
    rc = main(["reproduce", flag, "--out", str(out), "--workers", "1"])  # the other xdist worker has the other core
    assert rc == 0
    return out, time.perf_counter() - t0, sizes, flag


def test_end_to_end_writes_every_file(quick):
    out, _, sizes, _ = quick
    for d, names in ITEM_FILES.items():
        for name in names:
            f = out / d / name
            assert f.is_file(), f
            assert f.stat().st_size > 0, f
            if name.endswith(".png"):
                assert f.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
            if name.endswith(".csv"):
                rows = list(csv.reader(f.open()))
                assert len(rows) >= 2, f  # header and at least one row
            if name.endswith(".md"):
                assert "|" in f.read_text() or f.name == "ablation.md"
    for step in reproduce.Reproduction(out, sizes).build_steps():
        info = json.loads((out / step.key / reproduce.STEP_FILE).read_text())
        assert info["step"] == step.key and info["seconds"] >= 0
    report = (out / "report.md").read_text()
    for i in range(1, 8):
        assert f"## Item {i}:" in report
    assert "## Ablation" in report and "### Package versions" in report and "numpy" in report
    assert "### Steps and wall time" in report and "### Scenarios, seeds and episodes" in report
    # figures embedded with paths relative to report.md, and they exist
    import re

    links = re.findall(r"!\[[^\]]*\]\(([^)]+)\)", report)
    assert len(links) >= 13
    for link in links:
        assert (out / link).is_file(), link
    # the point runs draw no figures of their own (--no-figures): the report links none of them
    assert not any(link.startswith(("runs/", "item1-interarrival/runs/", "item5-sensitivity/runs/")) for link in links)
    assert not list(out.rglob("figures")), "a point run drew RUN/figures/"
    # the re-tuned CADIC is a protocol label of item 2
    control = list(csv.DictReader((out / "item2-n15" / "n15_control.csv").open()))
    labels = {(r["Profile"], r["Protocol"]) for r in control}
    assert ("paper", "cadic (re-tuned)") in labels and ("authors", "cadic_m") in labels
    assert len({r["Protocol"] for r in control if r["Profile"] == "authors"}) == 8
    assert len({r["Protocol"] for r in control if r["Profile"] == "paper"}) == 9
    assert not any(r["Protocol"].startswith("cadic_") and r["Protocol"] != "cadic_m" for r in control)
    # the re-tuned CADIC of item 2 is the paper run's cadic_rt, and the summary holds every cell
    from netsim.analysis.paper import estimators

    summary = list(csv.DictReader((out / "estimators" / "summary.csv").open()))
    cells = {(c[0], c[3]) for c in estimators.CELLS} | {(p, q) for p in reproduce.PROFILES for q in ("sisa", "ideal")}
    assert {(r["profile"], r["protocol"]) for r in summary} == cells
    (rt,) = [r for r in summary if (r["profile"], r["protocol"]) == ("paper", "cadic_rt")]
    (it2,) = [r for r in control if (r["Profile"], r["Protocol"]) == ("paper", "cadic (re-tuned)")]
    assert int(rt["episodes"]) == int(it2["Episodes"]) == sizes.n15_episodes
    assert float(rt["p99"]) == pytest.approx(float(it2["99%"]), rel=1e-8)
    assert "## Summary: the plant-cost estimate apart from the physics (issue #14)" in report
    # the variants do not leak into items 4 and 6 (they read runs/{profile}-n15 too)
    density = list(csv.DictReader((out / "item4-density" / "density.csv").open()))
    cost = list(csv.DictReader((out / "item6-execution-cost" / "execution_cost.csv").open()))
    assert {r["Protocol"] for r in density} == set(reproduce.paper_protocols())
    assert {r["Protocol"] for r in cost} <= set(reproduce.paper_protocols())
    # every execution-cost count equals the paper's formula
    assert cost and all(r["Counts = paper"] == "yes" for r in cost)
    assert {int(r["N"]) for r in cost} == {10, 15, 20}


def test_rerun_resumes_quickly(quick, capsys):
    out, first, sizes, flag = quick
    markers = {p: p.stat().st_mtime_ns for p in out.rglob(reproduce.STEP_FILE)}
    capsys.readouterr()
    t0 = time.perf_counter()
    assert main(["reproduce", flag, "--out", str(out), "--workers", "1"]) == 0
    seconds = time.perf_counter() - t0
    text = capsys.readouterr().out
    n_steps = len(reproduce.Reproduction(out, sizes).build_steps())
    assert text.count("skipped") == n_steps
    assert "netsim run" not in text  # no command was run again
    assert {p: p.stat().st_mtime_ns for p in out.rglob(reproduce.STEP_FILE)} == markers
    assert seconds < max(10.0, first / 3)
    assert (out / "report.md").is_file()


def test_other_sizes_in_the_same_dir_are_refused(quick, capsys):
    out, _, sizes, _ = quick
    assert main(["reproduce", "--full", "--out", str(out)]) == 2
    assert f"holds a --{sizes.name} reproduction" in capsys.readouterr().err


def test_interrupted_step_resumes(tmp_path, monkeypatch):
    """A failing step leaves no marker; the next invocation runs it again, the finished ones not."""
    out = tmp_path / "r"
    calls = []
    repro = reproduce.Reproduction(out, reproduce.TINY, say=lambda s: None)

    def boom():
        calls.append("boom")
        raise KeyboardInterrupt

    def ok():
        calls.append("ok")

    steps = [reproduce.Step("a", "A", ok), reproduce.Step("b", "B", boom)]
    monkeypatch.setattr(repro, "build_steps", lambda: steps)
    with pytest.raises(KeyboardInterrupt):
        repro.execute()
    assert (out / "a" / reproduce.STEP_FILE).exists() and not (out / "b" / reproduce.STEP_FILE).exists()
    assert json.loads((out / "b" / reproduce.PARTIAL_FILE).read_text())["invocations"] == 1
    steps[1] = reproduce.Step("b", "B", ok)
    statuses = repro.execute()
    assert calls == ["ok", "boom", "ok"]
    assert [s["status"] for s in statuses] == ["done before", "run now"]
    assert statuses[1]["invocations"] == 2


def test_missing_scenarios_are_one_line_and_leave_nothing(tmp_path, capsys):
    out = tmp_path / "new" / "r"
    assert main(["reproduce", "--sizes", "tiny", "--out", str(out), "--scenarios", str(tmp_path / "none")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "scenario not found" in err[0]
    assert not (tmp_path / "new").exists()


def test_a_plan_of_steps_refuses_another_plan(tmp_path):
    """The generic step runner: identity recorded, a different one refused, invocations counted."""

    class Plan(reproduce.StepRunner):
        def __init__(self, out, version):
            super().__init__(out, say=lambda s: None)
            self.version = version

        def identity(self):
            return {"version": self.version}

        def build_steps(self):
            self.steps = [reproduce.Step("only", "the only step", lambda: None)]
            return self.steps

    out = tmp_path / "plan"
    assert [s["status"] for s in Plan(out, 1).execute()] == ["run now"]
    assert [s["status"] for s in Plan(out, 1).execute()] == ["done before"]
    assert json.loads((out / reproduce.STATE_FILE).read_text())["invocations"] == 2
    with pytest.raises(UserError, match="holds another plan"):
        Plan(out, 2).execute()


def test_quick_and_full_differ_only_in_sizes():
    q, f = reproduce.QUICK, reproduce.FULL
    assert (f.n15_episodes, f.tune_trials, f.tune_startup, f.tune_candidates, f.tune_episodes) == (
        9000,
        400,
        100,
        24,
        20,
    )
    assert f.density_episodes >= 2000 and f.sensitivity_episodes >= 2000
    assert f.ablation_episodes == 500 and f.frames is None and f.ablation_frames is None
    assert (q.n15_episodes, q.density_episodes, q.tune_trials, q.tune_episodes, q.tune_startup) == (32, 16, 12, 4, 6)
    assert (q.ablation_episodes, q.ablation_frames) == (8, 200)
    keys = [s.key for s in reproduce.Reproduction(Path("x"), q).build_steps()]
    assert keys == [s.key for s in reproduce.Reproduction(Path("x"), f).build_steps()]
    assert dataclasses.is_dataclass(q) and set(reproduce.SIZES) == {"quick", "full", "tiny"}


def test_help_hides_the_test_sizes(capsys):
    with pytest.raises(SystemExit):
        main(["reproduce", "--help"])
    text = capsys.readouterr().out
    assert "--quick" in text and "--full" in text and "tiny" not in text


def test_batches_cover_the_workers():
    r = reproduce.Reproduction(Path("x"), reproduce.QUICK, workers=2)
    assert r.batch(48) == 24 and r.batch(9000) == reproduce.MAX_BATCH
    assert r.batch(4) == reproduce.MIN_BATCH  # one batch: no worker pool for a few episodes


# ---------------------------------------------------------------------------------------------
# netsim.analysis.paper helpers against hand-computed values
# ---------------------------------------------------------------------------------------------


def _usage(rows):
    proto, ep, sb, tx = zip(*rows)
    return {"protocol": np.array(proto), "episode": np.array(ep), "subband": np.array(sb), "ul_tx": np.array(tx)}


def test_subband_shares_and_spread():
    usage = _usage(
        [
            ("a", 0, 0, 1),
            ("a", 0, 1, 2),
            ("a", 0, 2, 3),
            ("a", 1, 0, 3),
            ("a", 1, 1, 2),
            ("a", 1, 2, 1),
            ("b", 0, 0, 2),
            ("b", 0, 1, 0),
            ("b", 0, 2, 0),
            ("b", 1, 0, 0),
            ("b", 1, 1, 1),
            ("b", 1, 2, 1),
        ]
    )
    shares, mat = paper.subband_shares(usage, "a")
    np.testing.assert_allclose(shares, [1 / 3, 1 / 3, 1 / 3])
    np.testing.assert_array_equal(mat, [[1, 2, 3], [3, 2, 1]])
    shares, mat = paper.subband_shares(usage, "b")
    np.testing.assert_allclose(shares, [0.5, 0.25, 0.25])
    est, lo, hi = paper.share_spread_ci(mat, n_resamples=4000)
    # resamples: both rows (prob 1/2) -> 0.25; row 0 twice (1/4) -> 1.0; row 1 twice (1/4) -> 0.5
    assert est == pytest.approx(0.25)
    assert lo == pytest.approx(0.25) and hi == pytest.approx(1.0)
    est, lo, hi = paper.share_spread_ci(paper.subband_shares(usage, "a")[1], n_resamples=500)
    assert est == pytest.approx(0.0) and lo == pytest.approx(0.0)
    # (1,2,3)x2 -> shares 1/6, 1/3, 1/2: spread 1/3
    assert hi == pytest.approx(1 / 3)


def test_percentile_rows_hand_computed():
    v = np.arange(1.0, 11.0)  # 1..10
    r = paper.percentile_rows(v, np.repeat([0, 1, 2, 3, 4], 2), (50.0, 99.0), n_resamples=200)
    assert r["p50"] == pytest.approx(5.5)  # linear: h = 9 * 0.5 = 4.5 -> between 5 and 6
    assert r["p99"] == pytest.approx(9.91)  # h = 8.91 -> 9 + 0.91
    assert r["p50_lo"] <= r["p50"] <= r["p50_hi"] and r["p99_lo"] <= r["p99"] <= r["p99_hi"]
    r = paper.percentile_rows(np.full(6, 3.0), [0, 0, 1, 1, 2, 2], (99.0,), n_resamples=50)
    assert r["p99"] == r["p99_lo"] == r["p99_hi"] == 3.0
    r = paper.percentile_rows([2.0], [0], (99.0,))
    assert r["p99"] == 2.0 and np.isnan(r["p99_lo"])


def _plants(costs: dict) -> dict:
    """costs: {protocol: (E, N) array}."""
    cols = {k: [] for k in ("protocol", "episode", "subnet", "cost")}
    for p, m in costs.items():
        m = np.asarray(m, float)
        for e in range(m.shape[0]):
            for n in range(m.shape[1]):
                cols["protocol"].append(p)
                cols["episode"].append(e)
                cols["subnet"].append(n)
                cols["cost"].append(m[e, n])
    return {k: np.asarray(v) for k, v in cols.items()}


def test_paired_rows_hand_computed():
    rng = np.random.default_rng(1)
    b = rng.uniform(10, 20, size=(30, 4))
    plants = _plants({"x": b - 1.0, "y": b, "z": b})
    rows = paper.paired_rows(plants, [("x", "y"), ("y", "z"), ("x", "missing")], n_resamples=300)
    assert len(rows) == 2
    r = rows[0]
    assert r["episodes"] == 30
    # a constant shift moves every percentile by the shift, in every resample
    for key in ("p99", "p99.9"):
        assert r[f"diff_{key}"] == pytest.approx(-1.0)
        assert r[f"diff_{key}_lo"] == pytest.approx(-1.0) and r[f"diff_{key}_hi"] == pytest.approx(-1.0)
        assert r[f"verdict_{key}"] == "x lower"
        assert r[f"b_{key}"] == pytest.approx(np.percentile(b, float(key[1:])))
    assert rows[1]["diff_p99"] == 0.0 and rows[1]["verdict_p99"] == "n.s."


def test_merge_plants_relabels_and_keeps_only_named():
    a = _plants({"cadic": np.ones((2, 2)), "sisa": np.zeros((2, 2))})
    b = _plants({"cadic": np.full((2, 2), 5.0), "cadic_m": np.full((2, 2), 6.0)})
    m = paper.merge_plants([(a, None), (b, {"cadic": "cadic (re-tuned)"})])
    assert sorted(set(m["protocol"].tolist())) == ["cadic", "cadic (re-tuned)", "sisa"]
    assert m["cost"][m["protocol"] == "cadic (re-tuned)"].tolist() == [5.0] * 4
    assert m["cost"].size == 12


def _trace(rows):
    keys = ("protocol", "lane", "subnet", "kind", "event", "frame", "power_dbm", "subbands", "ok")
    return {k: np.array([r[i] for r in rows], dtype=object if k in ("ok",) else None) for i, k in enumerate(keys)}


def test_plant_frames_and_pick():
    c = "cadic"
    trace = _trace(
        [
            (c, 0, 0, "UL_DATA", "tx", 0, -10.0, "011", None),
            (c, 0, 0, "UL_DATA", "rx", 0, -10.0, "011", True),
            (c, 0, 0, "UL_DATA", "tx", 1, -3.0, "100", None),
            (c, 0, 0, "UL_DATA", "drop", 1, -3.0, "100", False),
            (c, 0, 0, "DL_CONTROL", "tx", 2, 0.0, "100", None),
            (c, 0, 1, "UL_DATA", "tx", 0, 0.0, "001", None),
            (c, 0, 1, "UL_DATA", "rx", 0, 0.0, "001", True),
            (c, 0, 1, "UL_DATA", "tx", 2, 0.0, "010", None),
            (c, 0, 1, "UL_DATA", "rx", 2, 0.0, "010", True),
            ("sisa", 0, 0, "UL_DATA", "tx", 2, 5.0, "111", None),
        ]
    )
    ptrace = {
        "protocol": np.array([c] * 6),
        "lane": np.zeros(6, int),
        "subnet": np.array([0, 0, 0, 1, 1, 1]),
        "frame": np.array([0, 1, 2, 0, 1, 2]),
        "cost": np.array([1.0, 2.0, 3.0, 4.0, 5.0, 6.0]),
    }
    s = paper.plant_frames(trace, ptrace, 0, 3)
    np.testing.assert_array_equal(s["frame"], [0, 1, 2])
    np.testing.assert_allclose(s["cost"], [1, 2, 3])
    np.testing.assert_allclose(s["power_dbm"], [-10, -3, np.nan])
    np.testing.assert_allclose(s["n_subbands"], [2, 1, np.nan])
    np.testing.assert_allclose(s["ul_ok"], [1, 0, np.nan])
    s1 = paper.plant_frames(trace, ptrace, 1, 3)
    np.testing.assert_allclose(s1["ul_ok"], [1, np.nan, 1])
    # subnet 0 used 1 and 2 sub-bands, subnet 1 only 1
    assert paper.pick_trace_subnet(trace, ptrace, 2, 3) == 0


def test_interarrival_limit():
    rows = [
        {"plant": 1, "interarrival_ms": k, "p99": v, "failed_frac": f}
        for k, v, f in ((1, 30.0, 0), (2, 55.0, 0), (3, 1e5, 0.2), (4, 50.0, 0))
    ]
    assert paper.interarrival_limit(rows, 1) == 2  # 3 ms has failed plants and breaks the run
    assert paper.interarrival_limit(rows, 1, factor=2.0) == 2  # 55 <= 2 * 30
    assert paper.interarrival_limit(rows, 1, factor=1.5) == 1
    rows.append({"plant": 2, "interarrival_ms": 1, "p99": 1.0, "failed_frac": 0.5})
    assert paper.interarrival_limit(rows, 2) == 0


def test_params_min_mean_and_read_params(tmp_path):
    f = tmp_path / "trials.csv"
    f.write_text(
        "number,k0,k1,z1,z2,objective_mean,objective_max,mean_cost,max_cost\n"
        "0,0.5,10,50,150,9,30,9,30\n1,0.25,20,60,160,7,40,7,40\n2,0.9,5,70,170,7,20,7,20\n"
    )
    number, p = paper.params_min_mean(f)
    assert number == 1 and p == {"k0": 0.25, "k1": 20.0, "thresholds": [60.0, 160.0]}
    y = tmp_path / "best.yaml"
    y.write_text("# comment\nprotocol.cadic.k0: 0.49\nprotocol.cadic.k1: 16\nprotocol.cadic.thresholds: [100, 186]\n")
    assert paper.read_params(y) == {"k0": 0.49, "k1": 16.0, "thresholds": [100.0, 186.0]}


def test_display_names():
    assert paper.display("cadic") == "CADIC (Proposed)"
    assert paper.display("cadic (re-tuned)") == "CADIC (Proposed, re-tuned)"
    assert paper.display("sisa_pc") == "SISA+PC" and paper.display("other") == "other"


def test_full_commands_parse_with_the_paper_sizes(tmp_path, monkeypatch):
    """The --full steps' netsim commands (recorded, not run) parse and carry the paper's sizes."""
    from netsim.cli import build_parser

    repro = reproduce.Reproduction(tmp_path / "full", reproduce.FULL, scenarios=reproduce.default_scenarios())
    tuned = {}  # the tunings' best.yaml, which the N = 15 runs' overlays read
    for i, key in enumerate(["tune/authors-n15", *reproduce.PAPER_TUNINGS]):
        tuned[key] = {"k0": 0.1 + i, "k1": 20.0 + i, "thresholds": [150.0 + i, 190.0 + i]}
        f = tmp_path / "full" / key / "best.yaml"
        f.parent.mkdir(parents=True)
        f.write_text("".join(f"protocol.cadic.{k}: {v}\n" for k, v in tuned[key].items()))
    seen = []
    monkeypatch.setattr(repro, "netsim", lambda step, argv, out: seen.append(argv))
    monkeypatch.setattr(paper, "item1_interarrival", lambda *a, **k: None)
    for step in repro.build_steps():
        if step.key.startswith(("runs/", "tune/", "ablation", "item1")):
            step.fn()
    parser = build_parser()
    by_verb = {}
    for argv in seen:
        args = parser.parse_args(argv)
        by_verb.setdefault(argv[0], []).append(args)
    runs = {Path(a.out).relative_to(tmp_path / "full").as_posix(): a for a in by_verb["run"]}
    assert all(a.no_figures for a in by_verb["run"])  # the report links the items' figures, no run's own
    assert runs["runs/authors-n15"].episodes == 9000 and runs["runs/paper-n15"].episodes == 9000
    assert all(runs[f"runs/{p}-n{n}"].episodes >= 2000 for p in ("authors", "paper") for n in (10, 20))
    assert "runs/paper-n15-retuned" not in runs  # its re-tuned CADIC is cadic_rt of runs/paper-n15
    eight = reproduce.paper_protocols()
    assert len(eight) == 8 and "cadic_m" in eight
    for prof, variants in (("authors", ["cadic_rt"]), ("paper", ["cadic_rt", "cadic_pred", "cadic_pred_rt"])):
        a = runs[f"runs/{prof}-n15"]
        assert a.plugin == [str(Path(paper.__file__).parents[2] / "protocols" / "variants" / "cadic_variants.py")]
        assert a.protocols.split(",")[:8] == eight and a.protocols.split(",")[8:][: len(variants)] == variants
        assert a.set_file == [str(tmp_path / "full" / "runs" / f"{prof}-n15.variants.yaml")]
    assert runs["runs/paper-n15"].protocols.endswith(",cadic_ack,cadic_ack_rt")
    # the overlays: each variant's chi, the scenario's section, the tuned values of its tuning
    import yaml

    over = {
        p: yaml.safe_load((tmp_path / "full" / "runs" / f"{p}-n15.variants.yaml").read_text())
        for p in ("authors", "paper")
    }
    for prof, variants in reproduce.VARIANTS.items():
        for name, (chi, tuning) in variants.items():
            assert over[prof][f"protocol.{name}.chi"] == chi and over[prof][f"protocol.{name}.min_power_dbm"] == -25
            want = tuned[tuning] if tuning else {"k0": 0.49, "k1": 16, "thresholds": [100, 186]}
            for k, v in want.items():
                assert over[prof][f"protocol.{name}.{k}"] == v, (prof, name, k)
    assert reproduce.VARIANTS["authors"]["cadic_rt"] == ("true", "tune/authors-n15")
    assert over["paper"]["protocol.cadic_ack_rt.k0"] == tuned["tune/paper-n15-predicted-ack"]["k0"]
    # written once: a second call leaves the file as it is
    before = (tmp_path / "full" / "runs" / "paper-n15.variants.yaml").read_text()
    (tmp_path / "full" / "tune/paper-n15/best.yaml").write_text("protocol.cadic.k0: 0.9\n")
    repro.write_variants("paper")
    assert (tmp_path / "full" / "runs" / "paper-n15.variants.yaml").read_text() == before
    trace = runs["runs/trace-cadic"]
    assert trace.trace and trace.episodes == 1 and "frames=200" in trace.set and "authors-n15" in trace.scenario
    assert all(
        a.set is None or not any(s.startswith("frames=") for s in a.set)
        for k, a in runs.items()
        if k != "runs/trace-cadic"
    )  # full: the paper's 1000 frames
    item1 = [a for k, a in runs.items() if k.startswith("item1")]
    assert len(item1) == 20 and all(a.protocols == "ideal" for a in item1)
    assert {s for a in item1 for s in a.set if "plant1" in s} == {
        "control.plant1_probability=1",
        "control.plant1_probability=0",
    }
    tunes = {Path(a.out).relative_to(tmp_path / "full").as_posix(): a for a in by_verb["tune"]}
    assert sorted(tunes) == sorted(
        ["tune/authors-n10", "tune/authors-n15", "tune/authors-n20", *reproduce.PAPER_TUNINGS]
    )
    for key, t in tunes.items():
        assert (t.trials, t.startup, t.candidates, t.episodes) == (400, 100, 24, 20)
        assert t.validate == (200 if key.startswith("tune/paper") else None), key
        assert ("paper-n15" in t.scenario) == key.startswith("tune/paper")
    assert tunes["tune/paper-n15"].set is None
    assert tunes["tune/paper-n15-predicted"].set == ["protocol.cadic.chi=predicted"]
    assert tunes["tune/paper-n15-predicted-ack"].set == ["protocol.cadic.chi=predicted_ack"]
    # the tunings the N = 15 runs read come before them
    keys = [st.key for st in repro.build_steps()]
    assert max(keys.index(k) for k in ["tune/authors-n15", *reproduce.PAPER_TUNINGS]) < keys.index("runs/authors-n15")
    assert keys.index("item2-n15") < keys.index("estimators") < keys.index("runs/trace-cadic")
    assert keys.count("tune/authors-n15") == 1
    (ab,) = by_verb["ablate"]
    assert ab.episodes == 500 and "authors-n15" in ab.scenario_a and "paper-n15" in ab.scenario_b


def test_lowest_power_closed_form():
    for k0, k1 in ((0.49, 16.0), (0.103, 50.3)):  # P_max / (1 + e^{k0 k1}) at χ = 0
        assert paper.lowest_power_dbm(k0, k1) == pytest.approx(-10 * np.log10(1 + np.exp(k0 * k1)), abs=1e-9)
    assert paper.lowest_power_dbm(0.49, 16.0) == pytest.approx(-34.05, abs=0.01)
    assert paper.lowest_power_dbm(0.49, 16.0, p_max_dbm=10.0) == pytest.approx(-24.05, abs=0.01)
    assert paper.lowest_power_dbm(0.103, 50.3) > -25.0 > paper.lowest_power_dbm(0.49, 16.0)


def test_publish_copies_the_report_not_the_runs(tmp_path):
    from netsim.analysis.paper import publish

    src, dst = tmp_path / "out", tmp_path / "docs"
    for rel in (
        "report.md",
        "item1/a.png",
        "item1/a.csv",
        "tune/p/best.yaml",
        "runs/x/plants.csv",
        "item5/runs/y/summary.md",
        "tune/p/study.journal",
        "item1/reproduce-step.json",
    ):
        (src / rel).parent.mkdir(parents=True, exist_ok=True)
        (src / rel).write_text(rel)
    got = {p.as_posix() for p in publish.publish(src, dst)}
    assert got == {"report.md", "item1/a.png", "item1/a.csv", "tune/p/best.yaml"}
    assert (dst / "item1" / "a.png").read_text() == "item1/a.png"
    with pytest.raises(SystemExit, match="no report.md"):
        publish.publish(dst / "item1", tmp_path / "z")


def test_the_ablation_takes_what_it_holds_already(quick):
    """Where the frames agree (--full, tiny) the ablation's baseline and "all" are episodes 0..E-1 of
    runs/{authors,paper}-n15 (netsim ablate --reuse), not simulated again; a variant that switches
    only protocol sections takes the other protocols' rows from the baseline."""
    import yaml

    out, _, sizes, _ = quick
    runs = [f.parent for f in (out / "ablation").glob("*/run.json")]
    resumed = {d.name: json.loads((d / "run.json").read_text())["episodes_resumed"] for d in runs}
    assert len(resumed) > 2
    components = yaml.safe_load((out / "ablation" / "ablation.yaml").read_text())["components"]
    protocol_only = {c for c, keys in components.items() if all(k.startswith("protocol.") for k in keys)}
    assert protocol_only
    reused = {"baseline", "all"} if sizes.ablation_frames == sizes.frames else set()
    assert {k for k, v in resumed.items() if v} == protocol_only | reused
    assert all(resumed[k] == sizes.ablation_episodes for k in protocol_only | reused)
