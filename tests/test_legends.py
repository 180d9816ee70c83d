"""No legend covers the data a reader needs (issue #17 item 5).

Each figure is built from small synthetic inputs through the real plotting function; ``plots.save`` is
replaced to draw (``fig.canvas.draw()``) and keep the figure. Every legend's bounding box (display
coordinates) must lie inside the figure and must not overlap: for a CCDF, the curve's points (step
vertices, and points along each step) with CCDF between 1e-1 and 1e-3 (the 90-99.9% band); for bars,
the bar rectangles; for the Pareto plot, the front's points and the chosen trial; for item 6, every
measured and formula point; for the sweep and density figures, every point and error bar. No legend
covers a title, and every title lies inside the figure (issue #27 item 6)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from matplotlib.cbook import STEP_LOOKUP_MAP
from matplotlib.figure import Figure
from matplotlib.transforms import Bbox

from netsim.analysis.figures import plots

PROTOCOLS = ("ideal", "fp", "random", "seq_greedy", "sisa", "sisa_pc", "cadic", "cadic_m")


@pytest.fixture
def captured(monkeypatch) -> list[Figure]:
    """The figures the plotting functions save (plots.save replaced: drawn, so that the layout is final,
    and kept; an empty file is written in its place)."""
    figs: list[Figure] = []

    def keep(fig, path):
        fig.canvas.draw()
        figs.append(fig)
        Path(path).parent.mkdir(parents=True, exist_ok=True)
        Path(path).touch()  # an empty file where the PNG would be (callers may rename it)
        return Path(path)

    monkeypatch.setattr(plots, "save", keep)
    return figs


def legend_boxes(fig: Figure) -> list[Bbox]:
    """Display boxes of every legend of ``fig`` (axes and figure legends; ``fig`` drawn)."""
    legends = [ax.get_legend() for ax in fig.axes] + list(fig.legends)
    return [leg.get_window_extent() for leg in legends if leg is not None]


def data_line(ax, line) -> bool:
    """Whether ``line`` is drawn in the data coordinates of ``ax`` (possibly offset by a fixed
    translation, as sweep.png's lines), not a reference rule in axes coordinates."""
    tr = line.get_transform()
    return tr is ax.transData or getattr(tr, "_a", None) is ax.transData


def line_points(ax, labels=None, dense: int = 12) -> np.ndarray:
    """(P, 2) display coordinates of the data lines of ``ax`` (not the reference rules drawn in axes
    coordinates): their vertices as drawn (steps expanded) and ``dense`` points along each segment."""
    out = []
    for line in ax.get_lines():
        if not data_line(ax, line):
            continue
        if labels is not None and line.get_label() not in labels:
            continue
        x, y = (np.asarray(v, float) for v in line.get_data())
        ok = np.isfinite(x) & np.isfinite(y)
        x, y = x[ok], y[ok]
        if x.size == 0:
            continue
        style = line.get_drawstyle()
        if style in STEP_LOOKUP_MAP and style != "default":
            x, y = STEP_LOOKUP_MAP[style](x, y)
        xy = line.get_transform().transform(np.column_stack([x, y]))
        if len(xy) > 1 and line.get_linestyle() not in ("None", "none", ""):
            t = np.linspace(0, 1, dense)[:, None, None]
            xy = (xy[:-1] + t * (xy[1:] - xy[:-1])).reshape(-1, 2)
        out.append(xy)
    return np.concatenate(out) if out else np.zeros((0, 2))


def ccdf_band_points(ax, hi: float = 1e-1, lo: float = 1e-3) -> np.ndarray:
    """The curve points of a CCDF axes with P(X >= x) in [lo, hi] (the 90-99.9% band)."""
    pts = line_points(ax)
    y_hi = ax.transData.transform((1.0, hi))[1]
    y_lo = ax.transData.transform((1.0, lo))[1]
    keep = (pts[:, 1] >= y_lo - 0.5) & (pts[:, 1] <= y_hi + 0.5)
    return pts[keep]


def bar_boxes(ax) -> list[Bbox]:
    """Display boxes of the bars (non-empty rectangles) of ``ax``."""
    boxes = []
    for container in ax.containers:
        for patch in getattr(container, "patches", []):
            box = patch.get_window_extent()
            if box.width > 0.5 and box.height > 0.5:
                boxes.append(box)
    return boxes


def title_boxes(fig: Figure) -> list[Bbox]:
    """Display boxes of the titles of ``fig`` (its suptitle and the titles of its visible axes; drawn)."""
    texts = [fig._suptitle] if fig._suptitle is not None else []
    for ax in fig.axes:
        if ax.get_visible():
            texts += [t for t in (ax.title, ax._left_title, ax._right_title) if t.get_text()]
    return [t.get_window_extent() for t in texts if t.get_text()]


def assert_clear(fig: Figure, points: np.ndarray | None = None, boxes: list[Bbox] | None = None) -> None:
    """Every legend of ``fig`` inside the figure, covering none of ``points``, no box of ``boxes`` and
    no title; every title inside the figure."""
    legends = legend_boxes(fig)
    assert legends, "the figure has no legend"
    frame = fig.bbox
    titles = title_boxes(fig)
    for t in titles:
        assert t.x0 >= frame.x0 - 1 and t.x1 <= frame.x1 + 1, f"a title {t} leaves the figure {frame}"
        assert t.y0 >= frame.y0 - 1 and t.y1 <= frame.y1 + 1, f"a title {t} leaves the figure {frame}"
    for leg in legends:
        for t in titles:
            assert not leg.overlaps(t), f"the legend {leg} covers the title {t}"
        assert leg.x0 >= frame.x0 - 1 and leg.x1 <= frame.x1 + 1, f"legend {leg} leaves the figure {frame}"
        assert leg.y0 >= frame.y0 - 1 and leg.y1 <= frame.y1 + 1, f"legend {leg} leaves the figure {frame}"
        if points is not None and len(points):
            inside = (
                (points[:, 0] >= leg.x0)
                & (points[:, 0] <= leg.x1)
                & (points[:, 1] >= leg.y0)
                & (points[:, 1] <= leg.y1)
            )
            assert not inside.any(), (
                f"the legend {leg} covers {int(inside.sum())} data points, e.g. {points[inside][0]}"
            )
        for box in boxes or []:
            assert not leg.overlaps(box), f"the legend {leg} covers the bar {box}"


def n15_costs(seed: int = 3) -> dict[str, np.ndarray]:
    """Synthetic N = 15 costs of 100 episodes per protocol, shaped as item 2's: Ideal and CADIC tight,
    SISA heavier, Seq Greedy breaking down (names as item 2 labels them)."""
    from netsim.analysis.paper.common import display

    rng = np.random.default_rng(seed)
    scale = {"ideal": 0.1, "fp": 1.2, "random": 1.5, "seq_greedy": 3.0, "sisa": 0.8}
    scale |= {"sisa_pc": 0.9, "cadic": 0.2, "cadic_m": 0.3}
    return {display(p): np.exp(2.6 + scale[p] * np.abs(rng.standard_normal(1500))) for p in PROTOCOLS}


def test_item2_cost_ccdf_legend_leaves_the_tail_band_free(captured, tmp_path: Path):
    plots.plot_cost_ccdf(n15_costs(), tmp_path / "cost_ccdf_paper.png", title="CCDF, N = 15, paper profile")
    (fig,) = captured
    ax = fig.axes[0]
    band = ccdf_band_points(ax)
    assert len(band) > 100  # the band is there to be covered
    assert_clear(fig, points=band)


def test_item2_bler_ccdf_legend_is_outside_both_panels(captured, tmp_path: Path):
    rng = np.random.default_rng(4)
    ul = {p: rng.beta(1, 10 + 10 * i, 600) for i, p in enumerate(PROTOCOLS)}
    dl = {p: rng.beta(1, 20 + 10 * i, 600) for i, p in enumerate(PROTOCOLS)}
    plots.plot_bler_ccdf(ul, dl, tmp_path / "bler.png")
    (fig,) = captured
    assert_clear(fig, points=np.concatenate([ccdf_band_points(ax) for ax in fig.axes]))


def test_item7_usage_legends_leave_every_bar_free(captured, tmp_path: Path):
    from netsim.analysis.paper.item7_usage import usage_figure

    rng = np.random.default_rng(5)
    shares = {}
    for prof in ("authors", "paper"):
        for p in ("random", "seq_greedy", "sisa", "sisa_pc", "cadic", "cadic_m"):
            s = 1 / 3 + rng.uniform(-0.02, 0.02, 3)
            shares[(prof, p)] = s / s.sum()
    tx = [
        {"profile": prof, "n_subnets": n, "protocol": p, "tx_rel": rel + n / 100}
        for prof in ("authors", "paper")
        for p, rel in (("sisa", 1.0), ("cadic", 1.1), ("cadic_m", 0.6))
        for n in (10, 15, 20)
    ]
    usage_figure(shares, tx, tmp_path / "usage.png", "20")
    (fig,) = captured
    bars, lines = fig.axes[0], fig.axes[1]
    assert len(bar_boxes(bars)) == 3 * len(shares)
    assert_clear(fig, points=line_points(lines), boxes=bar_boxes(bars))


def test_item6_formula_lines_are_drawn_above_the_counts_and_the_legend_covers_none(captured, tmp_path: Path):
    from netsim.analysis.paper.item6_execution_cost import execution_cost_figure

    rows = []
    L = 3
    for prof in ("authors", "paper"):
        for n in (10, 15, 20):
            for p, sens, sig in (("seq_greedy", L, n), ("sisa", L * (n - 1), L * n * n + n), ("cadic", L, 0)):
                row = {"profile": prof, "n_subnets": n, "protocol": p}
                row |= {"sensing_total": sens * n, "paper_sensing_total": sens * n}
                rows.append(row | {"signalling_total": sig, "paper_signalling_total": sig})
    execution_cost_figure(rows, tmp_path / "execution_cost.png")
    (fig,) = captured
    for ax in fig.axes:
        lines = [ln for ln in ax.get_lines() if ln.get_transform() is ax.transData]
        formula = [ln for ln in lines if ln.get_linestyle() == ":"]
        measured = [ln for ln in lines if ln.get_linestyle() != ":"]
        assert len(formula) == 3 and len(measured) == 6
        # equal counts: the formula's dotted line lies on the measured points, so it must be drawn above them
        assert min(ln.get_zorder() for ln in formula) > max(ln.get_zorder() for ln in measured)
    assert_clear(fig, points=np.concatenate([line_points(ax) for ax in fig.axes]))


@pytest.mark.parametrize("far", [False, True])
def test_pareto_star_is_hollow_and_the_legend_leaves_the_front_free(captured, tmp_path: Path, far):
    from netsim.studies.tune.pareto import pareto_mask

    rng = np.random.default_rng(6)
    m = rng.uniform(10, 30, 80)
    mx = 1000 / m + rng.uniform(0, 40, 80)
    if far:  # most trials diverge, far from a small front: a second panel zooms in on it
        m[10:] *= 10 ** rng.uniform(2, 5, 70)
        mx[10:] *= 10 ** rng.uniform(3, 6, 70)
    mask = pareto_mask(np.column_stack([m, mx]))
    chosen = int(np.flatnonzero(mask)[0])
    plots.plot_pareto(m, mx, mask, chosen, tmp_path / "pareto.png")
    (fig,) = captured
    assert len(fig.axes) == (2 if far else 1)
    for ax in fig.axes:
        (star,) = [ln for ln in ax.get_lines() if ln.get_marker() == "*"]
        assert star.get_markerfacecolor() == "none"
    front = [line_points(ax, labels={"Pareto front", star.get_label()}) for ax in fig.axes]
    assert_clear(fig, points=np.concatenate(front))
    if far:  # the zoom shows every front point
        zoom = fig.axes[1]
        (x0, x1), (y0, y1) = zoom.get_xlim(), zoom.get_ylim()
        assert np.all((m[mask] > x0) & (m[mask] < x1) & (mx[mask] > y0) & (mx[mask] < y1))


PUBLISHED = Path(__file__).parents[1] / "docs" / "reproduction"


def test_published_figures_redraw_from_their_committed_tables_with_clear_legends(captured, tmp_path: Path):
    import importlib
    import shutil

    from netsim.studies.tune.outputs import redraw_pareto

    item6 = importlib.import_module("netsim.analysis.paper.item6_execution_cost")
    item7 = importlib.import_module("netsim.analysis.paper.item7_usage")
    for name in ("item6-execution-cost", "item7-usage", "tune/paper-n15"):
        shutil.copytree(PUBLISHED / name, tmp_path / name, ignore=shutil.ignore_patterns("*.png"))
    item6.redraw(tmp_path / "item6-execution-cost")
    item7.redraw(tmp_path / "item7-usage")
    redraw_pareto(tmp_path / "tune/paper-n15", log=pytest.fail)
    cost, usage, pareto = captured
    assert_clear(cost, points=np.concatenate([line_points(ax) for ax in cost.axes]))
    assert_clear(usage, points=line_points(usage.axes[1]), boxes=bar_boxes(usage.axes[0]))
    assert len(bar_boxes(usage.axes[0])) == 3 * 12  # three sub-bands of six protocols on two profiles
    assert_clear(pareto, points=np.concatenate([line_points(ax, {"Pareto front"}) for ax in pareto.axes]))


def synthetic_run(label: str, seed: int, episodes: int = 10, n: int = 10, transport: str = "ideal"):
    """A run of the eight protocols made of columns (no simulation): lognormal costs, failures,
    attempts, and a costs table with every counted kind."""
    from netsim.analysis.figures.run_figures import Run
    from netsim.analysis.tables import SENSING_KINDS, SIGNALLING_KINDS

    rng = np.random.default_rng(seed)
    plants: dict[str, list] = {k: [] for k in ("protocol", "episode", "subnet", "cost", "failed")}
    plants |= {k: [] for k in ("ul_attempts", "ul_failures", "dl_attempts", "dl_failures", "tx_frames")}
    costs: dict[str, list] = {k: [] for k in ("protocol", "episode", "kind", "count", "bits", "delivered", "lost")}
    costs |= {"delay_us_mean": [], "delay_us_max": [], "airtime_us": []}
    for i, p in enumerate(PROTOCOLS):
        for e in range(episodes):
            for s in range(n):
                att = 1000
                fail = 0 if p == "ideal" else int(rng.integers(0, 100 * (i + 1)))
                row = {"protocol": p, "episode": e, "subnet": s, "cost": float(np.exp(2.6 + 0.3 * i * rng.random()))}
                row |= {"failed": bool(rng.random() < 0.02 * i), "ul_attempts": att, "ul_failures": fail}
                row |= {"dl_attempts": att, "dl_failures": fail // 3, "tx_frames": att}
                for k, v in row.items():
                    plants[k].append(v)
            for kind in SENSING_KINDS + SIGNALLING_KINDS:
                c = int(rng.integers(0, 10**i)) if i else 0
                row = {"protocol": p, "episode": e, "kind": kind, "count": c, "bits": 32 * c, "delivered": c}
                row |= {"lost": c // 10, "delay_us_mean": 900.0, "delay_us_max": 1800.0, "airtime_us": 5.0 * c}
                for k, v in row.items():
                    costs[k].append(v)
    info = {"scenario": label, "episodes": episodes, "frames": 1000, "n_subnets": n, "protocols": list(PROTOCOLS)}
    scenario = {"signalling": {"transport": transport}}
    cols = {k: np.asarray(v) for k, v in plants.items()}
    return Run(label, Path(label), info, scenario, cols, {k: np.asarray(v) for k, v in costs.items()}, list(PROTOCOLS))


def test_run_cost_ccdf_legend_leaves_the_tail_band_free(captured, tmp_path: Path):
    from netsim.analysis.figures import run_figures

    run_figures.cost_ccdf([synthetic_run("a", 1)], tmp_path / "cost_ccdf.png")
    run_figures.cost_ccdf([synthetic_run("a", 1), synthetic_run("b", 2)], tmp_path / "overlay.png")
    one, overlay = captured
    assert_clear(one, points=ccdf_band_points(one.axes[0]))
    panels = [ax for ax in overlay.axes if ax.get_visible()]
    assert len(panels) == len(PROTOCOLS) - 1  # one per protocol, Ideal drawn in each as the reference
    assert_clear(overlay, points=np.concatenate([ccdf_band_points(ax) for ax in panels]))


def without(run, protocol: str):
    """``run`` without the plants and costs of ``protocol``."""
    for table in (run.plants, run.costs):
        keep = np.asarray(table["protocol"]) != protocol
        for k in table:
            table[k] = table[k][keep]
    run.protocols = [p for p in run.protocols if p != protocol]
    run.info["protocols"] = list(run.protocols)
    return run


SWEEP_LABELS = ("deployment.n_subnets=4", "deployment.n_subnets=6")  # as netsim plot SWEEP labels points


def legend_texts(fig: Figure) -> list[str]:
    legends = [ax.get_legend() for ax in fig.axes] + list(fig.legends)
    return [t.get_text() for leg in legends if leg is not None for t in leg.get_texts()]


@pytest.mark.parametrize("few", [False, True])
@pytest.mark.parametrize("ideal", [True, False])
def test_sweep_overlay_cost_ccdf_legend_is_off_the_title_and_lists_only_what_is_drawn(captured, tmp_path, ideal, few):
    from netsim.analysis.figures import run_figures

    runs = [synthetic_run(label, seed) for seed, label in enumerate(SWEEP_LABELS, 1)]
    for p in ("fp", "random", "seq_greedy", "sisa_pc", "cadic_m") if few else ():  # two panels: a narrow figure
        runs = [without(r, p) for r in runs]
    if not ideal:
        runs = [without(r, "ideal") for r in runs]
    run_figures.cost_ccdf(runs, tmp_path / "overlay.png")
    (fig,) = captured
    panels = [ax for ax in fig.axes if ax.get_visible()]
    assert_clear(fig, points=np.concatenate([ccdf_band_points(ax) for ax in panels]))
    data = [ln for ax in panels for ln in ax.get_lines() if ln.get_transform() is ax.transData]
    dashed = [ln for ln in data if ln.get_linestyle() == "--" and len(ln.get_xdata())]
    texts = legend_texts(fig)
    assert list(SWEEP_LABELS) == texts[: len(SWEEP_LABELS)]
    assert any("Ideal" in t for t in texts) == ideal == bool(dashed), texts


@pytest.mark.parametrize("labels", [("a", "b"), SWEEP_LABELS])
@pytest.mark.parametrize("name", ["failures", "per", "overhead"])
def test_run_bar_figures_legend_covers_no_bar(captured, tmp_path: Path, name, labels):
    from netsim.analysis.figures import run_figures

    runs = [synthetic_run(labels[0], 1, transport="backhaul"), synthetic_run(labels[1], 2)]
    getattr(run_figures, name)(runs, tmp_path / f"{name}.png")
    (fig,) = captured
    boxes = [b for ax in fig.axes if ax.get_visible() for b in bar_boxes(ax)]
    assert boxes
    assert_clear(fig, boxes=boxes)


def _published_density(profile: str) -> list[dict]:
    """The committed item 4 table (docs/reproduction/item4-density/density.csv) of one profile, as the
    rows :func:`netsim.analysis.figures.plots.plot_percentiles_by_density` reads."""
    import csv

    from netsim.analysis.paper.common import display

    names = {"Protocol": "protocol", "N": "n_subnets", "99%": "p99", "99% lo": "p99_lo", "99% hi": "p99_hi"}
    names |= {"99.9%": "p99.9", "99.9% lo": "p99.9_lo", "99.9% hi": "p99.9_hi"}
    with open(PUBLISHED / "item4-density" / "density.csv", newline="") as fh:
        rows = [r for r in csv.DictReader(fh) if r["Profile"] == profile]
    out = [{names[k]: v for k, v in r.items() if k in names} for r in rows]
    return [dict(r, protocol=display(r["protocol"]), n_subnets=int(r["n_subnets"])) for r in out]


@pytest.mark.parametrize("profile", ["paper", "authors"])
def test_density_figure_legend_covers_no_point(captured, tmp_path: Path, profile):
    rows = _published_density(profile)
    assert len(rows) == 3 * len(PROTOCOLS)
    plots.plot_percentiles_by_density(rows, tmp_path / "density.png", title=f"density, {profile} profile")
    (fig,) = captured
    assert_clear(fig, points=np.concatenate([line_points(ax) for ax in fig.axes]))  # points, lines, caps


def _sweep_rows(numeric: bool) -> tuple[list[dict], dict]:
    """Rows of a two-key sweep where most protocols have the same values (no failure, equal 99% cost)."""
    rng = np.random.default_rng(7)
    grid = {"deployment.n_subnets": [4, 6, 10] if numeric else ["a", "b", "c"], "radio.n_subbands": [2, 3]}
    rows = []
    for x in grid["deployment.n_subnets"]:
        for sb in grid["radio.n_subbands"]:
            for p in PROTOCOLS:
                bad = p in ("fp", "random")
                f = float(rng.uniform(0.01, 0.1)) if bad else 0.0
                c = float(rng.uniform(1e3, 1e5)) if bad else 30.0
                row = {"protocol": p, "deployment.n_subnets": x, "radio.n_subbands": sb}
                row |= {"failed_frac": f, "failed_frac_lo": 0.0, "failed_frac_hi": f + 0.1}
                rows.append(row | {"p99": c, "p99_lo": 0.8 * c, "p99_hi": 1.2 * c})
    return rows, grid


@pytest.mark.parametrize("numeric", [True, False])
def test_sweep_png_legend_is_off_the_data_and_equal_lines_are_told_apart(captured, tmp_path: Path, numeric):
    from netsim.analysis.verbs import sweep

    rows, grid = _sweep_rows(numeric)
    sweep.plot(rows, grid, tmp_path / "sweep.png", title="Sweep of quickstart")
    (fig,) = captured
    assert_clear(fig, points=np.concatenate([line_points(ax) for ax in fig.axes]))
    for ax in fig.axes:
        bars = ax.containers  # one ErrorbarContainer per line, labelled, its data line first
        assert len(bars) == len(PROTOCOLS) * 2
        drawn = [c.lines[0].get_transform().transform(np.column_stack(c.lines[0].get_data())) for c in bars]
        for a in range(len(drawn)):
            for b in range(a):  # every point of a line at least 3 px from the same point of any other line
                gap = np.hypot(*(drawn[a] - drawn[b]).T)
                assert gap.min() > 3, (bars[a].get_label(), bars[b].get_label(), gap.min())
