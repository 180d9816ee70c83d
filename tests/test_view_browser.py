"""``netsim view RUN`` writes one self-contained page (RUN/report.html), checked as a file and in
headless Chromium (the distribution's /usr/bin/chromium, driven by Playwright, started here): no
console error, every figure visible, a screenshot kept in tests/artifacts/.

Without chromium (or the playwright package) the browser test is skipped, except under CI (env
``CI`` set), where it fails: ``.ci/run`` installs chromium."""

from __future__ import annotations

import os
import re
import shutil
import tempfile
from pathlib import Path

import pytest

from netsim.analysis.tables import format_value
from netsim.analysis.verbs.report import report_rows
from netsim.cli import main

CHROMIUM = Path("/usr/bin/chromium")
ARTIFACTS = Path(__file__).parent / "artifacts"
FLAGS = [
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]
SCENARIO = """name: view
seed: 2
episodes: 2
frames: 4
batch: 2
protocols: [sisa, fp]
deployment:
  n_subnets: 2
"""


def _draw_png(path: Path) -> None:
    """A figure of the run's own (as netsim plot would leave one in figures/)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(3, 2))
    FigureCanvasAgg(fig)
    fig.add_subplot().plot([0, 1, 2], [1, 0, 1])
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, format="png")


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    d = tmp_path_factory.mktemp("view")
    (d / "s.yaml").write_text(SCENARIO)
    assert main(["run", str(d / "s.yaml"), "--out", str(d / "traced"), "--quiet", "--workers", "1", "--trace"]) == 0
    if not any((d / "traced" / "figures").glob("*.png")):
        _draw_png(d / "traced" / "figures" / "extra.png")
    shutil.copytree(d / "traced", d / "plain")  # the same run without its trace
    (d / "plain" / "trace.parquet").unlink()
    for name in ("traced", "plain"):
        assert main(["view", str(d / name)]) == 0
    return d


def test_the_page_is_self_contained_and_holds_the_run(runs):
    run = runs / "traced"
    page = (run / "report.html").read_text()
    refs = re.findall(r'(?:src|href)="([^"]*)"', page)
    assert refs and all(r.startswith("data:") or r.endswith(".parquet") for r in refs), refs
    links = [r for r in refs if r.endswith(".parquet")]
    assert sorted(links) == sorted(p.name for p in run.glob("*.parquet")) and "trace.parquet" in links
    assert "<script" not in page and "http://" not in page and "https://" not in page
    figures = sorted((run / "figures").rglob("*.png"))
    assert figures and page.count('data-kind="run"') == len(figures)
    assert page.count('data-kind="msc"') == 1 and page.count('data-kind="map"') == 1
    assert "n_subnets: 2" in page and "pq.read_table(" in page
    rows = report_rows(run)
    for table in ("control", "overhead"):
        for row in rows[table]:
            assert f"<td>{row['protocol']}</td>" in page
    assert f"<td>{format_value(rows['control'][0]['mean'])}</td>" in page
    assert "<th>Failed [95% CI]</th>" in page  # the human table, failure fraction first


def test_a_run_without_trace_says_so(runs):
    page = (runs / "plain" / "report.html").read_text()
    assert 'id="no-trace"' in page and 'data-kind="msc"' not in page


def test_view_bad_input(runs, tmp_path, capsys):
    capsys.readouterr()
    for argv, needle in (
        ([str(tmp_path / "none")], "no such run directory"),
        ([str(tmp_path)], "not a finished run directory"),
        ([str(runs / "plain"), "--out", str(tmp_path / "no" / "r.html")], "--out"),
        ([str(runs / "plain"), "--out", str(tmp_path / "r.txt")], "--out"),
        ([str(runs / "plain"), "--out", "/proc/r.html"], "--out /proc/r.html"),
    ):
        assert main(["view", *argv]) == 2
        err = capsys.readouterr().err.strip()
        assert "\n" not in err and needle in err, err


def test_the_page_shows_a_bar_over_its_parts_on_a_terminal(runs, tmp_path, capsys, monkeypatch):
    from netsim.analysis.verbs import view

    capsys.readouterr()
    assert main(["view", str(runs / "traced"), "--out", str(tmp_path / "quiet.html")]) == 0
    assert capsys.readouterr().err == ""  # not a terminal: no bar
    monkeypatch.setattr(view, "PROGRESS", True)
    assert main(["view", str(runs / "traced"), "--out", str(tmp_path / "p.html")]) == 0
    err = capsys.readouterr().err
    assert "p.html: chart and map" in err and "3/3" in err, err


def _browser_or_skip():
    missing = [
        what for what, ok in (("/usr/bin/chromium", CHROMIUM.exists()), ("playwright", _has_playwright())) if not ok
    ]
    if missing:
        if os.environ.get("CI"):
            pytest.fail(
                f"CI: {', '.join(missing)} missing (.ci/run installs chromium; playwright is in the test extra)"
            )
        pytest.skip(f"{', '.join(missing)} not installed (apt-get install chromium; pip install -e '.[test]')")


def _has_playwright() -> bool:
    try:
        import playwright.sync_api  # noqa: F401
    except ImportError:
        return False
    return True


def test_the_pages_render_in_headless_chromium(runs):
    _browser_or_skip()
    from playwright.sync_api import sync_playwright

    ARTIFACTS.mkdir(exist_ok=True)
    with tempfile.TemporaryDirectory() as profile, sync_playwright() as pw:
        ctx = pw.chromium.launch_persistent_context(
            profile, executable_path=str(CHROMIUM), headless=True, args=FLAGS, offline=True
        )
        try:
            for name in ("traced", "plain"):
                _check_page(ctx, runs / name / "report.html", ARTIFACTS / f"report-{name}.png")
        finally:
            ctx.close()


def _check_page(ctx, page_path: Path, shot: Path) -> None:
    """No console error or failed request, every figure loaded and laid out, no horizontal overflow of
    the page at 1 280 px (a wide table scrolls inside its own box), a full-page screenshot."""
    page = ctx.new_page()
    page.set_viewport_size({"width": 1280, "height": 900})
    errors: list[str] = []
    page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
    page.on("pageerror", lambda e: errors.append(str(e)))
    page.on("requestfailed", lambda r: errors.append(f"request failed: {r.url}"))
    page.goto(page_path.as_uri(), wait_until="load")
    images = page.eval_on_selector_all(
        "figure img, svg",
        "els => els.map(e => { const b = e.getBoundingClientRect();"
        " return {w: e.naturalWidth ?? b.width, bw: b.width, bh: b.height, done: e.complete ?? true}; })",
    )
    widths = page.evaluate(
        "() => ({page: document.documentElement.scrollWidth, view: window.innerWidth,"
        " tables: [...document.querySelectorAll('table')].map(t => t.scrollWidth)})"
    )
    page.screenshot(path=str(shot), full_page=True)
    page.close()
    print(f"screenshot: {shot}")
    text = page_path.read_text()
    assert len(images) == text.count('<figure class="fig"') >= 1 + 2 * ('data-kind="msc"' in text)
    for im in images:
        assert im["done"] and im["w"] > 0 and im["bw"] > 0 and im["bh"] > 0, im
    assert errors == []
    assert widths["view"] == 1280 and widths["page"] <= 1280, widths
    assert max(widths["tables"]) > 1280, widths  # the overhead table is wider than the page: in its box
    assert shot.stat().st_size > 10_000
