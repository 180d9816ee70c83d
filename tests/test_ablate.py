"""``netsim ablate``: component grouping, variants, end-to-end tables, resume, bad input."""

from __future__ import annotations

import csv
from pathlib import Path

import pytest
import yaml

from netsim.analysis.verbs import ablate as ablation
from netsim.cli import main
from netsim.scenario import config
from netsim.studies import ablate

A = """\
name: small-a
seed: 5
episodes: 50
frames: 40
batch: 4
protocols: [fp, sisa, cadic]
deployment: {n_subnets: 4}
"""
# three differing components (fading; retransmission; chi) plus keys that must be ignored
B = """\
name: small-b
seed: 99
episodes: 7
frames: 40
batch: 2
protocols: [ideal]
deployment: {n_subnets: 4}
channel: {fading: db_ar1}
radio: {retransmission: true}
protocol:
  cadic: {chi: "true"}
trace: {lanes: [1]}
"""
PROTOCOLS = ["fp", "sisa", "cadic"]
VARIANTS = ["baseline", "fading", "retransmission", "chi", "all"]


@pytest.fixture
def pair(tmp_path: Path) -> tuple[Path, Path]:
    a, b = tmp_path / "a.yaml", tmp_path / "b.yaml"
    a.write_text(A)
    b.write_text(B)
    return a, b


def _csv(path: Path) -> list[dict]:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def test_components_group_the_differing_keys():
    paper, authors = config.load("scenarios/paper-n15.yaml"), config.load("scenarios/authors-n15.yaml")
    comps = {c.name: c for c in ablate.components(paper, authors)}
    assert list(comps) == [
        "los",
        "shadowing",
        "fading",
        "mobility",
        "success",
        "retransmission",
        "dl_interference",
        "sisa_ratio",
        "sisa_pc_frames",
        "sisa_pc_noise",
        "seq_greedy_interference",
    ]
    assert set(comps["los"].changes) == {"channel.los", "channel.clutter_density", "channel.pl_floor_los_1m"}
    assert "chi" not in comps  # both profiles run the paper's algorithm: the estimator is its own axis
    predicted = config.load("scenarios/paper-n15.yaml", {"protocol.cadic.chi": "predicted"})
    with_chi = {c.name: c for c in ablate.components(predicted, authors)}
    assert with_chi["chi"].changes == {"protocol.cadic.chi": ("predicted", "true")}
    # run settings are ignored; an unlisted modelled key is a component of its own
    other = config.build(
        dict(
            paper.model_dump(mode="json"),
            seed=1,
            episodes=3,
            batch=2,
            name="x",
            protocols=["fp"],
            trace={"lanes": [2]},
            control={"sensor_noise": 0.01},
        )
    )
    assert [c.name for c in ablate.components(paper, other)] == ["control.sensor_noise"]
    vs = ablate.variants(paper, authors, episodes=10, protocols=["fp", "cadic"])
    assert [v.name for v in vs] == ["baseline", *comps, "all"]
    base, los, allv = vs[0].scenario, vs[1].scenario, vs[-1].scenario
    assert base.model_dump(exclude={"name", "episodes", "protocols"}) == paper.model_dump(
        exclude={"name", "episodes", "protocols"}
    )
    assert (los.channel.los, los.channel.clutter_density, los.channel.fading) == ("median", 0.2, "rayleigh_ar1")
    assert ablate.diff(allv, authors) == {}  # all at once is B's model
    assert all(
        v.scenario.episodes == 10 and v.scenario.seed == paper.seed and list(v.scenario.protocols) == ["fp", "cadic"]
        for v in vs
    )


def test_ablate_end_to_end_and_resume(pair, tmp_path, capsys):
    a, b = pair
    out = tmp_path / "abl"
    argv = ["ablate", str(a), str(b), "--episodes", "4", "--out", str(out), "--workers", "1", "--resamples", "200"]
    assert main(argv) == 0
    captured = capsys.readouterr()
    for word in ("fading", "retransmission", "chi", "99.9%", "UL PER", "cadic vs sisa"):
        assert word in captured.out
    assert "[1/5] baseline" in captured.err and "[5/5] all" in captured.err  # progress per variant
    for name in ("ablation.csv", "ablation_ranking.csv", "ablation.md", "ablation.yaml"):
        assert (out / name).is_file(), name
    for v in VARIANTS:
        assert (out / v / "plants.parquet").is_file()
    rows = _csv(out / "ablation.csv")
    assert [(r["variant"], r["protocol"]) for r in rows] == [(v, p) for v in VARIANTS for p in PROTOCOLS]
    for r in rows:
        assert r["episodes"] == "4"
        for key in ("median", "p99", "p99.9"):
            assert float(r[f"{key}_lo"]) <= float(r[f"{key}_hi"])
        assert float(r["median"]) <= float(r["p99"]) <= float(r["p99.9"])
        assert 0.0 <= float(r["ul_per"]) <= 1.0
    # common random numbers: switching CADIC's chi leaves the other protocols' results unchanged
    by = {(r["variant"], r["protocol"]): r for r in rows}
    for p in ("fp", "sisa"):
        assert by[("chi", p)]["mean"] == by[("baseline", p)]["mean"]
    assert by[("fading", "fp")]["mean"] != by[("baseline", "fp")]["mean"]
    rank = _csv(out / "ablation_ranking.csv")
    assert [r["variant"] for r in rank] == VARIANTS and {r["pair"] for r in rank} == {"cadic vs sisa"}
    assert rank[0]["change_p99"] == "(baseline)"
    assert all(
        r["change_p99"]
        in (
            "no",
            "no (now significant)",
            "no (no longer significant)",
            "reversed",
            "changed (now significant)",
            "changed (n.s.)",
        )
        for r in rank[1:]
    )
    md = (out / "ablation.md").read_text()
    assert "`radio.retransmission` false → true" in md and "| all | cadic |" in md
    # re-running resumes every variant (nothing left to simulate) and gives the same table
    before = (out / "ablation.csv").read_text()
    assert main(argv + ["--format", "csv"]) == 0
    captured = capsys.readouterr()
    assert captured.err.count("0 episodes run, 4 resumed") == 5
    assert (out / "ablation.csv").read_text() == before
    assert captured.out.startswith("variant,switched,protocol")


def test_bad_input_is_one_line_exit_2(pair, tmp_path, capsys):
    a, _ = pair
    assert main(["ablate", str(a), str(tmp_path / "missing.yaml"), "--out", str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "missing.yaml" in err[0] and "no such file" in err[0]
    # the same model twice: nothing to ablate
    assert main(["ablate", str(a), str(a), "--out", str(tmp_path / "y"), "--quiet"]) == 2
    assert len(capsys.readouterr().err.strip().splitlines()) == 1
    # an unknown protocol
    assert main(["ablate", str(a), str(pair[1]), "--protocols", "nope", "--out", str(tmp_path / "z")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "nope" in err[0]
    # argparse errors (a missing positional) exit 2 with one line too
    with pytest.raises(SystemExit) as exc:
        main(["ablate", str(a)])
    assert exc.value.code == 2
    assert len(capsys.readouterr().err.strip().splitlines()) == 1


def test_change_labels():
    def row(d, sig):
        return {"diff_p99": d, "sig_p99": sig, "order_p99": ablation._order("cadic", "sisa", d)}

    base_sig, base_ns = row(-2.0, True), row(-2.0, False)
    assert ablation._change(base_sig, row(-1.0, True), "p99") == "no"
    assert ablation._change(base_sig, row(-1.0, False), "p99") == "no (no longer significant)"
    assert ablation._change(base_ns, row(-1.0, True), "p99") == "no (now significant)"
    assert ablation._change(base_sig, row(3.0, True), "p99") == "reversed"
    assert ablation._change(base_ns, row(3.0, True), "p99") == "changed (now significant)"
    assert ablation._change(base_sig, row(3.0, False), "p99") == "changed (n.s.)"
    assert ablation._change(base_sig, row(0.0, False), "p99") == "changed (n.s.)"  # a tie
    assert ablation._change(None, row(1.0, True), "p99") == "n/a"


def test_bad_input_after_the_directory_was_made_leaves_nothing(pair, tmp_path, capsys):
    a, b = pair
    out = tmp_path / "new" / "ablation"
    assert main(["ablate", str(a), str(b), "--out", str(out), "--episodes", "2", "--quiet", "--executor", "bogus"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--executor bogus" in err[0]
    assert not (tmp_path / "new").exists()  # the directories it made are gone, tmp_path is kept
    assert tmp_path.is_dir()


def test_values_and_orders_as_the_tables_show_them():
    assert ablation.fmt_value(True) == "true" and ablation.fmt_value([1, False, "x"]) == "[1, false, x]"
    assert ablation._order("cadic", "sisa", -0.5) == "cadic < sisa"
    assert ablation._order("cadic", "sisa", 2.0) == "sisa < cadic"
    assert ablation._order("cadic", "sisa", 0.0) == "cadic = sisa"
    assert ablation._order("cadic", "sisa", float("nan")) == "n/a"


def test_a_directory_holding_another_ablation_is_refused_in_one_line(pair, tmp_path, capsys):
    """ablation.yaml is not overwritten by another ablation: refused before anything runs."""
    a, b = pair
    out = tmp_path / "abl"
    out.mkdir()
    (out / ".netsim-verb").write_text("ablate\n")
    other = {"a": "small-a", "b": "small-b", "seed": 5, "components": {"fading": {}}, "variants": ["baseline"]}
    (out / "ablation.yaml").write_text(yaml.safe_dump(other))
    assert main(["ablate", str(a), str(b), "--episodes", "2", "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "holds another ablation (its ablation.yaml differs in components)" in err[0]
    assert yaml.safe_load((out / "ablation.yaml").read_text()) == other
    assert sorted(p.name for p in out.iterdir()) == [".netsim-lock", ".netsim-verb", "ablation.yaml"]
