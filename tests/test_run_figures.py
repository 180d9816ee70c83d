"""``netsim run`` draws RUN/figures/ (unless --no-figures) and ``netsim plot`` redraws or overlays
finished runs (netsim/analysis/figures/run_figures.py, netsim/analysis/verbs/plot.py; issue #17 item 1)."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest
import yaml

from netsim.analysis import stats
from netsim.analysis.figures import plots, run_figures
from netsim.cli import main

PNG = b"\x89PNG\r\n\x1a\n"
TINY = ["--episodes", "2", "--batch", "2", "--workers", "1", "--quiet", "--set", "frames=20"]
TINY += ["--set", "deployment.n_subnets=3"]


def _is_png(path: Path) -> bool:
    data = path.read_bytes()
    return len(data) > 1000 and data[:8] == PNG


@pytest.fixture(scope="module")
def runs(tmp_path_factory) -> tuple[Path, Path]:
    """Two finished two-episode runs of quickstart (N = 3, 20 frames): ``a`` with its figures, ``b``
    (another seed) run with --no-figures."""
    root = tmp_path_factory.mktemp("runs")
    a, b = root / "a", root / "b"
    assert main(["run", "scenarios/quickstart.yaml", "--out", str(a), *TINY]) == 0
    assert main(["run", "scenarios/quickstart.yaml", "--out", str(b), "--seed", "7", "--no-figures", *TINY]) == 0
    return a, b


def test_a_run_writes_its_four_figures_and_no_figures_writes_none(runs):
    a, b = runs
    assert sorted(p.name for p in (a / "figures").iterdir()) == sorted(run_figures.FIGURES)
    assert all(_is_png(a / "figures" / name) for name in run_figures.FIGURES)
    assert not (b / "figures").exists()


def test_plot_redraws_one_run_into_its_figures(runs, capsys):
    _, b = runs
    try:
        assert main(["plot", str(b)]) == 0
        assert all(_is_png(b / "figures" / name) for name in run_figures.FIGURES)
        assert "4 figures" in capsys.readouterr().out
    finally:
        shutil.rmtree(b / "figures", ignore_errors=True)


def test_plot_overlays_two_runs(runs, tmp_path, monkeypatch):
    figs = []
    real = plots.save
    monkeypatch.setattr(plots, "save", lambda fig, path: (figs.append(fig), real(fig, path))[1])
    out = tmp_path / "cmp"
    assert main(["plot", *map(str, runs), "--out", str(out)]) == 0
    assert all(_is_png(out / name) for name in run_figures.FIGURES)
    ccdf = figs[0]
    panels = [ax for ax in ccdf.axes if ax.get_visible()]
    assert len(panels) == 7  # quickstart's eight protocols but Ideal, the reference in every panel
    for ax in panels:
        solid = [ln for ln in ax.get_lines() if ln.get_linestyle() == "-" and ln.get_transform() is ax.transData]
        dashed = [ln for ln in ax.get_lines() if ln.get_linestyle() == "--" and ln.get_transform() is ax.transData]
        assert len(solid) == 2 and len(dashed) == 2  # one curve per run, and each run's Ideal
    labels = [t.get_text() for leg in ccdf.legends for t in leg.get_texts()]
    assert labels[:2] == ["a", "b"]


def test_plot_a_sweep_directory_overlays_its_points(runs, tmp_path, monkeypatch):
    sweep = tmp_path / "sweep"
    points = []
    for i, run in enumerate(runs):
        label = f"deployment.n_subnets={i + 3}"
        shutil.copytree(run, sweep / label, ignore=shutil.ignore_patterns("figures"))
        points.append({"index": i + 1, "values": {"deployment.n_subnets": i + 3}, "dir": label})
    (sweep / "sweep.yaml").write_text(yaml.safe_dump({"scenario": "quickstart", "points": points}))
    drawn = []
    monkeypatch.setattr(run_figures, "write_figures", lambda runs, out, warn, **kw: drawn.append((runs, out)) or [])
    assert main(["plot", str(sweep)]) == 0
    ((got, out),) = drawn
    assert out == sweep / "figures"  # one sweep: its own figures/
    assert [r.label for r in got] == [p["dir"] for p in points]
    assert [r.directory for r in got] == [sweep / p["dir"] for p in points]
    (sweep / points[1]["dir"] / "plants.parquet").unlink()
    assert main(["plot", str(sweep)]) == 2  # a point that is not finished


def test_a_figure_that_fails_is_a_warning_line(runs, tmp_path, monkeypatch, capsys):
    def broken(runs, path):
        raise RuntimeError("no\ncanvas")

    for name in ("cost_ccdf.png", "per.png", "overhead.png"):
        monkeypatch.setitem(run_figures.DRAW, name, broken)
    out = tmp_path / "f"
    assert main(["plot", str(runs[0]), "--out", str(out)]) == 0
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 3 and all("warning" in e and "no canvas" in e for e in err)
    assert "per.png" in err[1]
    assert [p.name for p in out.iterdir()] == ["failures.png"]


def test_bad_input_is_one_line_and_exit_2(runs, tmp_path, capsys):
    half = tmp_path / "half"
    (half / "parts").mkdir(parents=True)
    blocker = tmp_path / "file"
    blocker.write_text("x")
    cases = [
        (["plot", str(tmp_path / "nothing")], "no such run directory"),
        (["plot", str(half)], "not a finished run directory"),
        (["plot", str(runs[0]), str(half)], "not a finished run directory"),
        (["plot", str(runs[0]), "--out", str(blocker)], "--out"),
        (["plot", str(runs[0]), "--out", str(blocker / "sub")], "--out"),
    ]
    for argv, text in cases:
        assert main(argv) == 2, argv
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and text in err[0], (argv, err)
    assert not (half / "figures").exists()


@pytest.mark.parametrize("p_fail", [0.3, 0.0])
def test_failure_intervals_are_the_tables_and_drawn_also_when_nothing_failed(runs, tmp_path, monkeypatch, p_fail):
    from netsim.analysis import tables

    run = run_figures.load(runs[0])
    rng = np.random.default_rng(0)
    episodes = np.repeat(np.arange(12), 3)
    run.plants = {
        "protocol": np.array(["ideal"] * 36),
        "episode": episodes,
        "failed": rng.random(36) < p_fail,
        "cost": rng.random(36),
        **{k: np.ones(36, int) for k in ("ul_failures", "ul_attempts", "dl_failures", "dl_attempts", "tx_frames")},
    }
    run.protocols = ["ideal"]
    (row,) = run_figures.failure_rows(run, n_resamples=500)
    (table,) = tables.control_table(run.plants, n_resamples=500)  # what report, summary.md and view show
    failed = run.plants["failed"].astype(float)
    assert row["failed_frac"] == pytest.approx(failed.mean()) == pytest.approx(table["failed_frac"])
    assert (row["lo"], row["hi"]) == pytest.approx((table["failed_lo"], table["failed_hi"]))
    assert row["lo"] <= row["failed_frac"] < row["hi"]
    if p_fail:  # the tables' interval is the cluster bootstrap widened, never narrower
        _, lo, hi = stats.bootstrap_ci(failed, np.mean, n_resamples=500, groups=episodes)
        assert row["lo"] <= lo < hi <= row["hi"]
    figs = []
    monkeypatch.setattr(plots, "save", lambda fig, path: (figs.append(fig), Path(path))[1])
    run_figures.failures([run], tmp_path / "f.png", n_resamples=500)
    (bars,) = [c for c in figs[0].axes[0].containers if hasattr(c, "lines") and c.lines[2]]
    (segments,) = bars.lines[2]
    (top,) = segments.get_segments()[0][:, 1].max(keepdims=True)
    assert top == pytest.approx(100 * row["hi"])  # the whisker reaches the upper bound, also above a 0


def test_overhead_shows_the_transports_columns_only_when_one_ran(runs, tmp_path, monkeypatch):
    figs = []
    monkeypatch.setattr(plots, "save", lambda fig, path: (figs.append(fig), Path(path))[1])
    run = run_figures.load(runs[0])
    run_figures.overhead([run], tmp_path / "o.png")
    run.scenario = {**run.scenario, "signalling": {"transport": "ideal", "kinds": {"ALLOCATION": "backhaul"}}}
    run_figures.overhead([run], tmp_path / "o2.png")
    titles = [[ax.get_title() for ax in f.axes if ax.get_visible()] for f in figs]
    assert len(titles[0]) == 3 and len(titles[1]) == 7
    assert "Mean signalling delay (µs)" in titles[1] and "Mean signalling delay (µs)" not in titles[0]


def test_figures_that_cannot_be_drawn_after_a_run_are_one_warning(runs, monkeypatch, capsys):
    from netsim.analysis.verbs import plot

    def broken(directory, label=None):
        raise OSError("disk\nfull")

    monkeypatch.setattr(run_figures, "load", broken)
    plot.after_run(runs[1])  # returns: the run has succeeded whatever happens here
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "warning: figures not written" in err[0] and "disk full" in err[0]
    assert not (runs[1] / "figures").exists()


def test_writing_the_figures_shows_a_bar_when_asked(runs, tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(plots, "save", lambda fig, path: Path(path))
    run = run_figures.load(runs[0])
    capsys.readouterr()
    assert len(run_figures.write_figures([run], tmp_path / "a", pytest.fail, progress=True)) == 4
    err = capsys.readouterr().err
    assert "figures of 1 run(s)" in err and "4/4" in err, err
    for progress in (False, None):  # None: a terminal only (capsys is none)
        run_figures.write_figures([run], tmp_path / "b", pytest.fail, progress=progress)
        assert capsys.readouterr().err == ""
