"""netsim reproduce computes each world once where the items share it, with the numbers of the
separate runs it replaced: item 5's train N parameters as CADIC variants in one run per execution N."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import yaml

from netsim.cli import main
from netsim.studies import reproduce
from netsim.studies.reproduce.plan import write_overlay

ROOT = Path(__file__).parents[1]
SMALL = ["--episodes", "3", "--batch", "2", "--set", "frames=60", "--set", "deployment.n_subnets=5", "--quiet"]
SMALL += ["--no-figures"]


def rows(run: Path, protocol: str) -> dict[str, list]:
    """Every column of ``protocol``'s plant rows but the protocol's name, in the file's order."""
    table = pq.read_table(run / "plants.parquet").to_pydict()
    keep = [i for i, p in enumerate(table["protocol"]) if p == protocol]
    assert keep, protocol
    return {k: [v[i] for i in keep] for k, v in table.items() if k != "protocol"}


def test_item5_variants_equal_the_separate_cadic_runs(tmp_path, isolated):
    scenario = str(ROOT / "scenarios" / "authors-n10.yaml")
    params = {  # three train N's parameters, as item 5's params-train-nN.yaml
        10: {"k0": 0.97, "k1": 8.75, "thresholds": [49.5, 163.0]},
        15: {"k0": 0.2, "k1": 30.0, "thresholds": [20.0, 40.0]},
        20: {"k0": 0.84, "k1": 4.7, "thresholds": [66.8, 260.0]},
    }
    overlay = write_overlay(tmp_path / "v.yaml", scenario, {f"cadic_t{n}": p for n, p in params.items()}, ["test"])
    one = tmp_path / "test-n10"
    args = ["run", scenario, "--plugin", str(reproduce.variants_file()), "--set-file", str(overlay)]
    assert main([*args, "--protocols", "cadic_t10,cadic_t15,cadic_t20", *SMALL, "--out", str(one)]) == 0
    for n, p in params.items():
        f = tmp_path / f"params-train-n{n}.yaml"
        f.write_text(yaml.safe_dump({f"protocol.cadic.{k}": v for k, v in p.items()}))
        alone = tmp_path / f"train-n{n}-test-n10"  # the cell as the plan ran it before
        assert main(["run", scenario, "--protocols", "cadic", "--set-file", str(f), *SMALL, "--out", str(alone)]) == 0
        assert rows(one, f"cadic_t{n}") == rows(alone, "cadic"), n
    assert rows(one, "cadic_t10") != rows(one, "cadic_t15")  # the parameters do change the result


def test_ablation_takes_the_baseline_and_all_from_the_runs_with_the_same_tables(tmp_path, isolated):
    """netsim ablate --reuse: the baseline (A's model) and "all" (B's) come from longer runs of A and B
    with more protocols; every variant's tables and the ablation's equal those of the ablation that
    simulates them. (tests/test_reproduce.py: reproduce's ablation takes them from its N = 15 runs,
    which carry the CADIC variants' sections.)"""
    a, b = (str(ROOT / "scenarios" / f"{p}-n15.yaml") for p in ("authors", "paper"))
    small = ["--set", "frames=40", "--set", "deployment.n_subnets=5", "--quiet"]
    runs = {}
    for name, scenario in (("a", a), ("b", b)):
        runs[name] = tmp_path / name
        args = ["run", scenario, "--protocols", "ideal,fp,sisa,cadic", "--episodes", "4", "--batch", "2"]
        assert main([*args, *small, "--no-figures", "--out", str(runs[name])]) == 0
    common = ["ablate", a, b, "--episodes", "3", "--protocols", "ideal,sisa,cadic", *small, "--set", "batch=2"]
    assert main([*common, "--out", str(tmp_path / "simulated")]) == 0
    reused = tmp_path / "reused"
    assert main([*common, "--out", str(reused), "--reuse", str(runs["a"]), "--reuse", str(runs["b"])]) == 0
    variants = sorted(p.name for p in (tmp_path / "simulated").iterdir() if (p / "run.json").is_file())
    assert "baseline" in variants and "all" in variants and len(variants) > 3
    for v in variants:
        for table in ("plants", "costs", "usage"):
            left = pq.read_table(tmp_path / "simulated" / v / f"{table}.parquet")
            right = pq.read_table(reused / v / f"{table}.parquet")
            assert left.schema == right.schema and left.num_rows == right.num_rows, (v, table)
            for c in left.column_names:  # NaN where the other's is NaN
                np.testing.assert_array_equal(left.column(c).to_numpy(), right.column(c).to_numpy(), (v, table, c))
    for f in ("ablation.csv", "ablation_ranking.csv", "ablation.md"):
        assert (tmp_path / "simulated" / f).read_text() == (reused / f).read_text(), f
    resumed = {v: json.loads((reused / v / "run.json").read_text())["episodes_resumed"] for v in variants}
    # taken whole: A's model, B's, and the variant that switches only a section none of the protocols
    # reads; in part (ideal and cadic from the baseline, sisa simulated): the variants of SISA's section
    whole = {"baseline", "all", "seq_greedy_interference"}
    assert {v for v, n in resumed.items() if n} == whole | {"sisa_ratio", "sisa_pc_frames", "sisa_pc_noise"}
    assert resumed["baseline"] == 3 and not list(reused.glob(".*.rest"))


def test_ablation_reuse_of_a_missing_run_is_one_line(tmp_path, capsys):
    a, b = (str(ROOT / "scenarios" / f"{p}-n15.yaml") for p in ("authors", "paper"))
    out = tmp_path / "abl"
    assert main(["ablate", a, b, "--episodes", "2", "--out", str(out), "--reuse", str(tmp_path / "none")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--reuse" in err[0] and not out.exists()


def test_control_rows_are_computed_once_per_input(monkeypatch):
    """netsim.analysis.tables.control_table memoises each protocol's row by its plants' columns and the
    arguments (items 2 and 4 read the same N = 15 runs): a repeat returns the same row without a
    bootstrap, other inputs compute theirs."""
    from netsim.analysis import stats, tables

    rng = np.random.default_rng(1)
    n = 40 * 5
    plants = {
        "protocol": np.array(["a"] * n + ["b"] * n),
        "episode": np.tile(np.repeat(np.arange(40), 5), 2),
        "cost": rng.lognormal(2.7, 0.3, 2 * n),
        "failed": rng.random(2 * n) < 0.02,
        "tx_frames": rng.integers(0, 1000, 2 * n),
        **{k: rng.integers(0, 100, 2 * n) for k in ("ul_failures", "dl_failures")},
        **{k: np.full(2 * n, 1000) for k in ("ul_attempts", "dl_attempts")},
    }
    monkeypatch.setattr(tables, "_ROWS", {})
    first = tables.control_table(plants, 1000, ci=True, n_resamples=200)
    calls = []
    real = stats.percentile_ci
    monkeypatch.setattr(stats, "percentile_ci", lambda *a, **k: calls.append(1) or real(*a, **k))
    again = tables.control_table(plants, 1000, ci=True, n_resamples=200, protocol=["a", "b"])
    assert again == first and not calls
    other = tables.control_table(plants, 1000, ci=True, n_resamples=100)
    assert calls and other != first
    monkeypatch.setattr(tables, "_ROWS", {})  # computed afresh: the same numbers
    assert tables.control_table(plants, 1000, ci=True, n_resamples=200) == first


def test_paired_intervals_are_computed_once_per_input(monkeypatch):
    """netsim.analysis.paper.paired_rows memoises each paired interval by both protocols' cost matrices and
    the arguments (items 2 and 4 compare the same pairs on the N = 15 runs)."""
    from netsim.analysis import stats
    from netsim.analysis.paper import common

    rng = np.random.default_rng(2)
    n = 30 * 4
    plants = {
        "protocol": np.array(["a"] * n + ["b"] * n + ["c"] * n),
        "episode": np.tile(np.repeat(np.arange(30), 4), 3),
        "subnet": np.tile(np.arange(4), 90),
        "cost": rng.lognormal(2.7, 0.3, 3 * n),
    }
    monkeypatch.setattr(common, "_PAIRED", {})
    first = common.paired_rows(plants, [("a", "b"), ("a", "c")], 200, profile="x")
    calls = []
    real = stats.paired_difference_ci
    monkeypatch.setattr(stats, "paired_difference_ci", lambda *a, **k: calls.append(1) or real(*a, **k))
    assert common.paired_rows(plants, [("a", "b")], 200, profile="x") == first[:1] and not calls
    assert common.paired_rows(plants, [("b", "c")], 200, profile="x") and calls  # another pair: computed
    monkeypatch.setattr(common, "_PAIRED", {})
    assert common.paired_rows(plants, [("a", "b"), ("a", "c")], 200, profile="x") == first
