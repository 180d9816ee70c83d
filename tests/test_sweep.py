"""``netsim sweep``: the grid, the point runs, the combined table against the plants, pairing, resume,
refusals and bad input, the plot."""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from netsim.analysis import stats, tables, tails
from netsim.analysis.verbs import sweep as sweep_tables
from netsim.cli import main
from netsim.core.errors import UserError
from netsim.studies import runner, sweep

TINY = """\
name: tiny
seed: 3
episodes: 2
frames: 20
batch: 1
protocols: [sisa, cadic]
deployment: {n_subnets: 3}
"""
GRID = ["--grid", "protocol.sisa.period_frames=5,10", "--grid", "radio.retransmission=false,true"]
LABELS = [
    "protocol.sisa.period_frames=5,radio.retransmission=false",
    "protocol.sisa.period_frames=5,radio.retransmission=true",
    "protocol.sisa.period_frames=10,radio.retransmission=false",
    "protocol.sisa.period_frames=10,radio.retransmission=true",
]
PROTOCOLS = ["sisa", "cadic"]


def _scenario(directory: Path) -> Path:
    p = directory / "tiny.yaml"
    p.write_text(TINY)
    return p


def _sweep(scenario: Path, out: Path, *extra: str) -> int:
    return main(["sweep", str(scenario), *GRID, "--out", str(out), "--workers", "1", "--quiet", *extra])


def _csv(path: Path) -> list[dict]:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


@pytest.fixture(scope="module")
def done(tmp_path_factory) -> tuple[Path, Path]:
    """(scenario file, sweep directory) of one finished 2 x 2 sweep, shared by the read-only tests."""
    d = tmp_path_factory.mktemp("sweep")
    sc = _scenario(d)
    out = d / "out"
    assert _sweep(sc, out) == 0
    return sc, out


# ---------------------------------------------------------------------------------------------
# The grid
# ---------------------------------------------------------------------------------------------


def test_grid_values_are_yaml_and_commas_inside_brackets_do_not_split():
    grid = sweep.parse_grid(["a.b=5,10", "c=true,off,x", "d=[1, 2],[3,4]", "e={u: 1, v: 2},'p,q'"])
    assert grid == {
        "a.b": [5, 10],
        "c": [True, False, "x"],
        "d": [[1, 2], [3, 4]],
        "e": [{"u": 1, "v": 2}, "p,q"],
    }


def test_points_are_the_product_first_key_outermost_and_keep_the_seed(tmp_path):
    base = yaml.safe_load(TINY)
    pts = sweep.points(base, sweep.parse_grid(GRID[1::2]), "tiny")
    assert [p.label for p in pts] == LABELS
    assert [p.scenario.protocol.sisa.period_frames for p in pts] == [5, 5, 10, 10]
    assert [p.scenario.radio.retransmission for p in pts] == [False, True, False, True]
    assert {p.scenario.seed for p in pts} == {3}
    assert pts[0].scenario.name == f"tiny-{LABELS[0]}"


def test_labels_are_safe_directory_names_and_long_ones_are_cut_uniquely():
    assert sweep.label({"a": "x/y z", "b": [1, 2]}) == "a=x_y_z,b=_1,2_"
    long_a = sweep.label({"k" * 200: 1})
    long_b = sweep.label({"k" * 200: 2})
    assert len(long_a) == sweep.MAX_LABEL and long_a != long_b


# ---------------------------------------------------------------------------------------------
# End to end
# ---------------------------------------------------------------------------------------------


def test_every_point_is_an_ordinary_run_directory_with_its_values(done):
    _, out = done
    doc = yaml.safe_load((out / "sweep.yaml").read_text())
    assert doc["scenario"] == "tiny"
    assert doc["grid"] == {"protocol.sisa.period_frames": [5, 10], "radio.retransmission": [False, True]}
    assert [p["dir"] for p in doc["points"]] == LABELS
    assert sorted(p.name for p in out.iterdir() if p.is_dir()) == sorted(LABELS)
    for p in doc["points"]:
        d = out / p["dir"]
        for name in ("scenario.yaml", "run.json", "plants.parquet", "costs.parquet"):
            assert (d / name).exists(), (d, name)
        sc = yaml.safe_load((d / "scenario.yaml").read_text())
        assert sc["protocol"]["sisa"]["period_frames"] == p["values"]["protocol.sisa.period_frames"]
        assert sc["radio"]["retransmission"] == p["values"]["radio.retransmission"]
        assert sc["seed"] == 3 and sc["episodes"] == 2 and sc["deployment"]["n_subnets"] == 3


def _expected(plants: dict, protocol: str) -> dict[str, float]:
    m = plants["protocol"] == protocol
    cost = plants["cost"][m].astype(float)
    failed = plants["failed"][m].astype(float)
    ep = plants["episode"][m]
    out = {
        "episodes": float(np.unique(ep).size),
        "plants": float(m.sum()),
        "failed_frac": float(failed.mean()),
        "median": float(np.median(cost)),
        "p99": float(np.percentile(cost, 99)),
        "p99.9": float(np.percentile(cost, 99.9)),
        "ul_per": float(plants["ul_failures"][m].sum() / plants["ul_attempts"][m].sum()),
    }
    ff = tails.failure_fraction(failed.astype(bool), ep, seed=0)
    out["failed_frac_lo"], out["failed_frac_hi"] = ff.lo, ff.hi
    _, lo, hi = stats.percentile_ci(cost, [50, 99, 99.9], seed=0, groups=ep)
    for j, key in enumerate(("median", "p99", "p99.9")):
        out[f"{key}_lo"], out[f"{key}_hi"] = float(lo[j]), float(hi[j])
    return out


def test_the_table_equals_the_statistics_of_each_points_plants(done):
    _, out = done
    rows = _csv(out / "sweep.csv")
    assert len(rows) == 4 * 2
    assert [(r["point"], r["protocol"]) for r in rows] == [(lab, p) for lab in LABELS for p in PROTOCOLS]
    for r in rows:
        plants = tables.read_columns(out / r["point"] / "plants.parquet")
        want = _expected(plants, r["protocol"])
        for key, value in want.items():
            assert float(r[key]) == value, (r["point"], r["protocol"], key)  # full precision in the CSV
        for key in ("failed_frac", "median", "p99", "p99.9"):
            assert float(r[f"{key}_lo"]) <= float(r[f"{key}_hi"])
        values = dict(pair.split("=") for pair in r["point"].split(","))
        assert r["protocol.sisa.period_frames"] == values["protocol.sisa.period_frames"]
        assert r["radio.retransmission"] == values["radio.retransmission"]
    # the retransmission switch is felt: the table is not the same number eight times
    assert len({r["ul_per"] for r in rows}) > 1


def test_the_episodes_are_paired_across_points(done):
    _, out = done
    worlds = []
    for lab in LABELS:
        t = tables.read_columns(out / lab / "plants.parquet")
        order = np.lexsort((t["subnet"], t["episode"], t["protocol"]))
        worlds.append(np.stack([t["episode"][order], t["subnet"][order], t["plant_type"][order]]))
    for w in worlds[1:]:
        np.testing.assert_array_equal(w, worlds[0])
    # SISA's period does not touch CADIC's world: its plants are identical at equal retransmission
    a = tables.read_columns(out / LABELS[0] / "plants.parquet")
    b = tables.read_columns(out / LABELS[2] / "plants.parquet")
    m = a["protocol"] == "cadic"
    np.testing.assert_array_equal(a["cost"][m], b["cost"][b["protocol"] == "cadic"])


def test_the_markdown_and_the_plot_are_written(done):
    _, out = done
    md = (out / "sweep.md").read_text()
    assert "# Sweep of tiny" in md and "| protocol.sisa.period_frames |" in md
    assert md.count("\n| 10 |") + md.count("\n| 5 |") == 8
    png = (out / "sweep.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 10_000
    assert not list(out.glob("*.tmp*"))


def test_rerunning_skips_finished_points_and_gives_the_same_table(done, capsys, monkeypatch):
    sc, out = done
    before = (out / "sweep.csv").read_text()

    def never(*a, **k):
        raise AssertionError("a finished point was run again")

    monkeypatch.setattr(runner, "run", never)
    assert main(["sweep", str(sc), *GRID, "--out", str(out), "--workers", "1"]) == 0
    err = capsys.readouterr().err
    assert err.count(": finished, skipped") == 4
    assert "point 3/4 protocol.sisa.period_frames=10 radio.retransmission=false: finished, skipped" in err
    assert (out / "sweep.csv").read_text() == before


def test_a_sweep_made_before_a_field_was_added_still_resumes(done, tmp_path, capsys, monkeypatch):
    """sweep.yaml's scenario is read through today's schema (netsim.studies.identity.recorded): a
    field it lacks takes its default, as the points' scenario.yaml do; a value that differs still
    refuses."""
    import shutil

    sc, full = done
    out = tmp_path / "old"
    shutil.copytree(full, out)
    doc = yaml.safe_load((out / "sweep.yaml").read_text())
    del doc["base"]["signalling"]["ref_missed"]  # as a sweep made before the field was
    (out / "sweep.yaml").write_text(yaml.safe_dump(doc, sort_keys=False))
    monkeypatch.setattr(runner, "run", lambda *a, **k: pytest.fail("a finished point was run again"))
    assert main(["sweep", str(sc), *GRID, "--out", str(out), "--workers", "1"]) == 0
    assert capsys.readouterr().err.count(": finished, skipped") == 4
    doc["base"]["signalling"]["ref_missed"] = "sensed"
    (out / "sweep.yaml").write_text(yaml.safe_dump(doc, sort_keys=False))
    assert main(["sweep", str(sc), *GRID, "--out", str(out), "--workers", "1"]) == 2
    assert "another scenario" in capsys.readouterr().err


def test_resume_after_an_interruption_gives_identical_results(done, tmp_path, monkeypatch, capsys):
    sc, full = done
    out = tmp_path / "out"
    real = runner.run_batch
    calls = []

    def interrupted(*args):
        calls.append(args[1])
        if len(calls) == 4:  # point 2's second batch (batch = 1 episode)
            raise KeyboardInterrupt
        return real(*args)

    monkeypatch.setattr(runner, "run_batch", interrupted)
    assert _sweep(sc, out) == 130
    assert not (out / "sweep.csv").exists()
    assert (out / LABELS[0] / "run.json").exists() and not (out / LABELS[1] / "run.json").exists()
    monkeypatch.setattr(runner, "run_batch", real)
    capsys.readouterr()
    assert main(["sweep", str(sc), *GRID, "--out", str(out), "--workers", "1"]) == 0
    err = capsys.readouterr().err
    assert "point 1/4" in err and ": finished, skipped" in err
    assert "1 episodes run, 1 resumed" in err
    assert (out / "sweep.csv").read_text() == (full / "sweep.csv").read_text()
    for lab in LABELS:
        a = tables.read_columns(out / lab / "plants.parquet")
        b = tables.read_columns(full / lab / "plants.parquet")
        for k in a:
            np.testing.assert_array_equal(a[k], b[k])


# ---------------------------------------------------------------------------------------------
# Refusals and bad input
# ---------------------------------------------------------------------------------------------


def test_another_grid_or_scenario_in_the_same_directory_is_refused(done, capsys):
    sc, out = done
    before = sorted(p.name for p in out.iterdir())
    assert main(["sweep", str(sc), "--grid", "protocol.sisa.period_frames=5,20", "--out", str(out)]) == 2
    assert "another grid" in capsys.readouterr().err
    assert main(["sweep", str(sc), *GRID, "--out", str(out), "--set", "frames=30"]) == 2
    err = capsys.readouterr().err
    assert "another scenario" in err and len(err.strip().splitlines()) == 1
    assert sorted(p.name for p in out.iterdir()) == before


def test_a_point_directory_holding_another_run_is_refused(tmp_path, capsys):
    sc = _scenario(tmp_path)
    out = tmp_path / "out"
    other = yaml.safe_load(TINY)
    other["frames"] = 30
    assert (
        main(["run", str(_write(tmp_path / "o.yaml", other)), "--out", str(out / LABELS[0]), "--quiet", "--no-figures"])
        == 0
    )
    capsys.readouterr()
    assert _sweep(sc, out) == 2
    assert f"{LABELS[0]} holds a different run" in capsys.readouterr().err
    assert not (out / LABELS[1]).exists()


def _write(path: Path, data: dict) -> Path:
    path.write_text(yaml.safe_dump(data))
    return path


BAD = [
    (["--grid", "protocol.sisa.period_frames"], "--grid protocol.sisa.period_frames: expected dotted.key=V1,V2"),
    (["--grid", "protocol.sisa.period_frames="], "--grid protocol.sisa.period_frames: no value"),
    (["--grid", "protocol.sisa.period_frames=5,,10"], "an empty value"),
    (["--grid", "=5,10"], "no key before '='"),
    ([], "--grid: give at least one"),
    (["--grid", "protocol.sisa.no_such_key=1,2"], "point 1/2 protocol.sisa.no_such_key=1: protocol.sisa.no_such_key:"),
    (["--grid", "frames.x=1,2"], "--grid frames.x: frames is not a section"),
    (["--grid", "deployment.n_subnets=3,many"], "point 2/2 deployment.n_subnets=many: deployment.n_subnets:"),
    (["--grid", "deployment.n_subnets=3,-2"], "point 2/2 deployment.n_subnets=-2: deployment.n_subnets:"),
    (["--grid", "channel.fading=db_ar1,nope"], "point 2/2 channel.fading=nope: channel.fading:"),
    (["--grid", "frames=10,20", "--grid", "frames=30"], "--grid frames: the key is given twice"),
    (["--grid", "frames=10,10"], "--grid frames: a value is listed twice"),
    (["--grid", "seed=1,2"], "--grid seed: name, seed, episodes, protocols cannot be swept"),
    (["--grid", "channel.fading=[1,2"], "--grid channel.fading: a value is not valid YAML"),
]


@pytest.mark.parametrize("args,message", BAD, ids=[m for _, m in BAD])
def test_bad_input_is_one_line_exit_2_and_leaves_nothing(tmp_path, capsys, args, message):
    sc = _scenario(tmp_path)
    out = tmp_path / "new" / "out"
    assert main(["sweep", str(sc), *args, "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("netsim: error: ") and message in err, err
    assert len(err.strip().splitlines()) == 1
    assert not (tmp_path / "new").exists()


def test_parse_grid_raises_user_error():
    with pytest.raises(UserError, match="expected dotted.key"):
        sweep.parse_grid(["a"])


# ---------------------------------------------------------------------------------------------
# The plot on its own
# ---------------------------------------------------------------------------------------------


def _row(values: dict, protocol: str, y: float) -> dict:
    r = {"point": "p", **values, "protocol": protocol, "episodes": 2, "plants": 6, "ul_per": 0.1}
    for key, _ in sweep_tables.STATS:
        r[key], r[f"{key}_lo"], r[f"{key}_hi"] = y, y - 0.01, y + 0.01
    r["failed_frac_lo"] = math.nan  # an interval that could not be computed is drawn without a bar
    return r


def test_plot_with_a_categorical_first_key_and_three_keys(tmp_path):
    grid = {"signalling.transport": ["ideal", "backhaul"], "b": [1, 2], "c": [True]}
    rows = [
        _row({"signalling.transport": t, "b": b, "c": True}, p, 0.1 * i)
        for i, (t, b, p) in enumerate(
            (t, b, p) for t in grid["signalling.transport"] for b in (1, 2) for p in ("sisa", "cadic")
        )
    ]
    path = sweep_tables.plot(rows, grid, tmp_path / "p.png")
    assert path.read_bytes()[:4] == b"\x89PNG"
