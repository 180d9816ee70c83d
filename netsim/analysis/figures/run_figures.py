"""The figures of one run, and the overlay of several (``netsim run`` and ``netsim plot``).

Read only from run directories (their run.json, scenario.yaml, plants and costs; netsim/core/results.py),
so any finished run can be redrawn. Four PNG files, named by :data:`FIGURES`:

- ``cost_ccdf.png``: CCDF P(X >= x) of the finite-horizon cost per protocol on log axes, Ideal as the
  reference (black, dashed). Several runs: one panel per protocol, one curve per run, with the Ideal
  of each run dashed in its colour.
- ``failures.png``: the share of plants that failed, per protocol, with the 95% interval of the
  tables (:func:`failure_rows`; an upper bound above 0 when nothing failed).
- ``per.png``: the pooled UL and DL packet error rates per protocol (failures / attempts).
- ``overhead.png``: signalling messages, signalling bits and sensing operations per episode, and,
  when a run used a non-ideal signalling transport (docs/MODEL.md §8.1), the delivered and lost
  signalling messages per episode, their mean delay (µs) and the airtime (µs per episode).

Bars are grouped by protocol: one bar per run, coloured by protocol for one run and by run for
several (then with a legend of the runs, outside the axes). A zero is written as "0" at the foot of
its bar (it has no height on a log axis), a value that does not exist (no attempt) as "n/a".
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from matplotlib import colormaps

from netsim.analysis import protocol_info, stats, tables, tails
from netsim.analysis.figures import plots
from netsim.analysis.overhead import overhead_rows
from netsim.core import results

FIGURES = ("cost_ccdf.png", "failures.png", "per.png", "overhead.png")
FAILURE_RESAMPLES = 2000  # as the tables' intervals (stats.DEFAULT_RESAMPLES)


@dataclass
class Run:
    """One finished run: its ``label`` in the figures, ``directory``, ``info`` (run.json),
    ``scenario`` (scenario.yaml as a mapping), ``plants`` and ``costs`` (column tables) and its
    ``protocols`` in run order."""

    label: str
    directory: Path
    info: dict
    scenario: dict
    plants: dict[str, np.ndarray]
    costs: dict[str, np.ndarray]
    protocols: list[str]

    @property
    def loaded(self) -> dict:
        """The :func:`netsim.analysis.tables.load_run` form, for the table functions."""
        return {"dir": self.directory, "run": self.info, "plants": self.plants, "costs": self.costs}


def load(directory, label: str | None = None) -> Run:
    """Read the run in ``directory`` (a finished run: :data:`netsim.core.results.REQUIRED`). ``label``
    defaults to the directory's name."""
    d = Path(directory)
    info = results.read_info(d)
    scenario = results.read_scenario(d)
    plants = tables.read_columns(d / results.PLANTS)
    costs = tables.read_columns(d / results.COSTS)
    order = list(info.get("protocols") or tables.protocols_in(plants))
    return Run(label or d.name, d, info, scenario, plants, costs, tables.protocols_in(plants, order))


def labels_for(directories: Sequence[Path], scenario_names: Sequence[str]) -> list[str]:
    """Labels of several runs: their directory names if these differ, else their scenario names if
    those differ, else the paths as given."""
    for names in ([Path(d).name for d in directories], list(scenario_names)):
        if len(set(names)) == len(names):
            return names
    return [str(d) for d in directories]


def non_ideal_transport(scenario: Mapping) -> bool:
    """Whether the run's signalling used a transport other than ``ideal`` (for any kind)."""
    sig = scenario.get("signalling") or {}
    used = [sig.get("transport", "ideal"), *(sig.get("kinds") or {}).values()]
    return any(t != "ideal" for t in used)


# ---------------------------------------------------------------------------------------------
# The numbers drawn
# ---------------------------------------------------------------------------------------------


def failure_rows(run: Run, n_resamples: int = FAILURE_RESAMPLES, seed: int = 0) -> list[dict]:
    """Per protocol: ``protocol``, ``failed_frac`` (share of plants that failed) and ``lo``/``hi``,
    the 95% interval the tables give (:func:`netsim.analysis.tails.failure_fraction`: an episode-cluster
    bootstrap widened to the Clopper-Pearson bound on failing episodes, so that it has an upper
    bound above 0 when nothing failed)."""
    rows = []
    proto = np.asarray(run.plants["protocol"])
    for p in run.protocols:
        m = proto == p
        ff = tails.failure_fraction(
            np.asarray(run.plants["failed"], dtype=bool)[m],
            np.asarray(run.plants["episode"])[m],
            n_resamples=n_resamples,
            seed=seed,
        )
        rows.append({"protocol": p, "failed_frac": ff.frac, "lo": ff.lo, "hi": ff.hi})
    return rows


def per_rows(run: Run) -> list[dict]:
    """Per protocol: the pooled ``ul_per`` and ``dl_per`` (failures / attempts; NaN without attempts)."""
    proto = np.asarray(run.plants["protocol"])
    rows = []
    for p in run.protocols:
        m = proto == p
        row = {"protocol": p}
        for link in ("ul", "dl"):
            pl = run.plants
            row[f"{link}_per"] = stats.packet_error_rate(pl[f"{link}_failures"][m], pl[f"{link}_attempts"][m])
        rows.append(row)
    return rows


OVERHEAD_PANELS = (  # (key of netsim.analysis.overhead.overhead_rows, title, needs a non-ideal transport)
    ("signalling_per_episode", "Signalling messages per episode", False),
    ("signalling_bits_per_episode", "Signalling bits per episode", False),
    ("sensing_per_episode", "Sensing operations per episode", False),
    ("signalling_delivered_per_episode", "Signalling delivered per episode", True),
    ("signalling_lost_per_episode", "Signalling lost per episode", True),
    ("signalling_delay_us_mean", "Mean signalling delay (µs)", True),
    ("signalling_airtime_us_per_episode", "Signalling airtime (µs per episode)", True),
)


# ---------------------------------------------------------------------------------------------
# Drawing
# ---------------------------------------------------------------------------------------------


def run_colours(n: int) -> list:
    """Colours of ``n`` overlaid runs: tab10, or viridis beyond ten."""
    if n <= 10:
        return [colormaps["tab10"](i) for i in range(n)]
    return [colormaps["viridis"](x) for x in np.linspace(0, 0.9, n)]


def _union(runs: Sequence[Run], skip: tuple[str, ...] = ()) -> list[str]:
    return [p for p in dict.fromkeys(p for r in runs for p in r.protocols) if p not in skip]


def _title(runs: Sequence[Run]) -> str:
    if len(runs) == 1:
        r = runs[0]
        return f"{r.info.get('scenario', r.label)}: {r.info.get('episodes')} episodes, N = {r.info.get('n_subnets')}"
    names = ", ".join(r.label for r in runs)
    return f"{len(runs)} runs" + (f" ({names})" if len(names) <= 60 else "")


def cost_ccdf(runs: Sequence[Run], path) -> Path:
    """``cost_ccdf.png`` of one run (one axes) or several (one panel per protocol)."""
    costs = [tables.series(r.plants, "cost", r.protocols) for r in runs]
    logx = plots._auto_logx({f"{i}{p}": v for i, c in enumerate(costs) for p, v in c.items()})
    n_max = max((v.size for c in costs for v in c.values()), default=1)
    if len(runs) == 1:
        fig, axes = plots.new_figure(size=(8.6, 4.8))
        ax = axes[0, 0]
        for i, (p, v) in enumerate(costs[0].items()):
            ideal = p == "ideal"
            colour = "black" if ideal else protocol_info.colour(p, i)
            plots._ccdf_curve(ax, v, protocol_info.display_name(p), colour, logx, "--" if ideal else "-")
        _ccdf_axes(ax, logx, n_max)
        plots.legend_outside(ax, "right")
        ax.set_title(_title(runs), fontsize=10)
        return plots.save(fig, path)
    names = _union(runs, skip=("ideal",)) or _union(runs)
    ncols = min(3, len(names))
    nrows = math.ceil(len(names) / ncols)
    fig, axes = plots.new_figure(nrows, ncols, size=(3.6 * ncols + 2.6, 3.0 * nrows + 0.6), sharex=True, sharey=True)
    colours = run_colours(len(runs))
    for k, p in enumerate(names):
        ax = axes[k // ncols, k % ncols]
        for j, (r, c) in enumerate(zip(runs, costs)):
            if p in c:
                plots._ccdf_curve(ax, c[p], r.label, colours[j], logx)
            if "ideal" in c and p != "ideal":
                x, y = stats.ccdf(c["ideal"], inclusive=True)
                keep = x > 0 if logx else np.ones(x.size, bool)
                ax.plot(x[keep], y[keep], drawstyle="steps-pre", color=colours[j], linestyle="--", linewidth=0.9)
        _ccdf_axes(ax, logx, n_max)
        ax.set_title(protocol_info.display_name(p), fontsize=10)
        if k % ncols:
            ax.set_ylabel("")
        if k + ncols < len(names):  # a panel below shows the shared x axis
            ax.set_xlabel("")
        else:
            ax.xaxis.set_tick_params(labelbottom=True)
    for k in range(len(names), nrows * ncols):
        axes[k // ncols, k % ncols].set_visible(False)
    from matplotlib.lines import Line2D

    handles = [Line2D([], [], color=c, linewidth=1.6, label=r.label) for r, c in zip(runs, colours)]
    if any("ideal" in c for c in costs) and names != ["ideal"]:  # only what is drawn
        handles.append(Line2D([], [], color="0.3", linestyle="--", linewidth=0.9, label="Ideal of the same run"))
    fig.legend(handles=handles, loc="outside right upper", fontsize=8)
    _fitted_suptitle(fig, f"CCDF of the finite-horizon cost, {_title(runs)}", fontsize=11)
    return plots.save(fig, path)


def _ccdf_axes(ax, logx: bool, n_max: int) -> None:
    if logx:
        ax.set_xscale("log")
    plots._finish_ccdf_axes(ax, n_max, "Finite-horizon control cost")


def _bars(
    ax, protocols: Sequence[str], values: Sequence[np.ndarray], runs: Sequence[Run], *, log: bool, err=None
) -> None:
    """Grouped bars on ``ax``: one group per protocol, one bar per run (``values[j]`` (P,));
    ``err[j]`` (2, P) lower and upper error lengths. Zeros are marked "0", NaN "n/a"."""
    k = len(values)
    width = 0.8 / k
    colours = run_colours(k)
    x0 = np.arange(len(protocols), dtype=float)
    positive = [float(v) for vals in values for v in vals if np.isfinite(v) and v > 0]
    log = log and bool(positive)
    for j, vals in enumerate(values):
        v = np.asarray(vals, float)
        x = x0 + (j - (k - 1) / 2) * width
        if k == 1:
            colour = [protocol_info.colour(p, i) if p != "ideal" else "0.25" for i, p in enumerate(protocols)]
        else:
            colour = [colours[j]] * len(protocols)
        drawn = np.where(np.isfinite(v) & (v > 0), v, 0.0) if log else np.nan_to_num(v)
        ax.bar(x, drawn, width, color=colour, label=runs[j].label if k > 1 else None)
        if err is not None and err[j] is not None:
            e = np.asarray(err[j], float)
            ok = np.isfinite(e).all(axis=0)
            if ok.any():
                ax.errorbar(x[ok], v[ok], yerr=e[:, ok], fmt="none", ecolor="black", capsize=3, linewidth=1)
        for xi, vi in zip(x, v):
            if not np.isfinite(vi) or vi == 0:
                ax.annotate(
                    "n/a" if not np.isfinite(vi) else "0",
                    xy=(xi, 0.01),
                    xycoords=("data", "axes fraction"),
                    xytext=(2, 0) if err is not None else (0, 0),  # beside the interval's whisker
                    textcoords="offset points",
                    ha="left" if err is not None else "center",
                    va="bottom",
                    fontsize=7,
                    color="0.3",
                )
    if log:
        ax.set_yscale("log")
        ax.set_ylim(bottom=min(positive) / 3)
    elif not positive and ax.get_yscale() == "linear":  # only zeros (e.g. an airtime not spent): a 0..1 axis
        ax.set_ylim(0, 1)
    ax.set_xticks(x0, [protocol_info.short_name(p) for p in protocols], fontsize=8, rotation=30, ha="right")
    ax.grid(True, axis="y", which="both", alpha=0.3)


def _by_protocol(rows: Sequence[Mapping], protocols: Sequence[str], key: str) -> np.ndarray:
    got = {r["protocol"]: r.get(key, math.nan) for r in rows}
    return np.array([float(got.get(p, math.nan)) for p in protocols])


def _run_legend(fig, runs: Sequence[Run]) -> None:
    if len(runs) > 1:
        plots.figure_legend(fig, where="right")


def failures(runs: Sequence[Run], path, n_resamples: int = FAILURE_RESAMPLES) -> Path:
    """``failures.png``: failed plants (%) per protocol with 95% episode-cluster bootstrap intervals."""
    names = _union(runs)
    rows = [failure_rows(r, n_resamples) for r in runs]
    fig, axes = plots.new_figure(size=(7.5 + 1.5 * (len(runs) > 1), 4.2))
    ax = axes[0, 0]
    values = [100 * _by_protocol(rs, names, "failed_frac") for rs in rows]
    err = []
    for v, rs in zip(values, rows):
        lo, hi = 100 * _by_protocol(rs, names, "lo"), 100 * _by_protocol(rs, names, "hi")
        err.append(np.clip(np.vstack([v - lo, hi - v]), 0, None))
    _bars(ax, names, values, runs, log=False, err=err)
    tops = [x for v, e in zip(values, err) for x in np.concatenate([v, v + e[1]]) if np.isfinite(x)]
    ax.set_ylim(0, max(1.0, 1.2 * max(tops, default=0.0)))
    ax.set_ylabel("Failed plants (%)")
    _run_legend(fig, runs)
    _fitted_title(ax, f"Failed plants with the 95% intervals of the tables, {_title(runs)}", fontsize=10)
    return plots.save(fig, path)


def _fitted_suptitle(fig, text: str, fontsize: float) -> None:
    """``text`` as the figure's title, centred over the room left of the figure legends and wrapped
    onto more lines when it is wider than that room (measured with the canvas's renderer, without a draw: the
    figure legends and the title's width do not move with the constrained layout)."""
    import textwrap

    renderer = fig.canvas.get_renderer()
    frame = fig.bbox
    right = min([leg.get_window_extent(renderer).x0 for leg in fig.legends] + [frame.x1])
    room = right - frame.x0
    fig.suptitle(text, fontsize=fontsize, x=0.5 * room / frame.width)
    width = fig._suptitle.get_window_extent(renderer).width
    if width > 0.96 * room:
        wrapped = textwrap.fill(text, max(20, int(len(text) * 0.96 * room / width * 0.95)))
        fig.suptitle(wrapped, fontsize=fontsize, x=0.5 * room / frame.width)


def _fitted_title(ax, text: str, fontsize: float) -> None:
    """``text`` as the title of ``ax``, wrapped onto more lines when it is wider than the axes (the
    figure is drawn once to measure both after the constrained layout)."""
    import textwrap

    ax.set_title(text, fontsize=fontsize)
    ax.figure.canvas.draw()
    width, room = ax.title.get_window_extent().width, ax.get_window_extent().width
    if width > room:
        ax.set_title(textwrap.fill(text, max(20, int(len(text) * room / width * 0.95))), fontsize=fontsize)


def per(runs: Sequence[Run], path) -> Path:
    """``per.png``: pooled UL and DL packet error rates per protocol (log y)."""
    names = _union(runs)
    rows = [per_rows(r) for r in runs]
    fig, axes = plots.new_figure(1, 2, size=(11 + 1.5 * (len(runs) > 1), 4.2), sharey=True)
    for ax, link in zip(axes[0], ("UL", "DL")):
        _bars(ax, names, [_by_protocol(rs, names, f"{link.lower()}_per") for rs in rows], runs, log=True)
        ax.set_title(f"{link} packet error rate", fontsize=10)
    axes[0, 0].set_ylabel("Packet error rate (failures / attempts)")
    _run_legend(fig, runs)
    _fitted_suptitle(fig, _title(runs), fontsize=10)
    return plots.save(fig, path)


def overhead(runs: Sequence[Run], path) -> Path:
    """``overhead.png``: messages, bits and sensing per episode; with a non-ideal transport also the
    delivered and lost messages, mean delay and airtime (netsim.analysis.overhead.overhead_rows)."""
    names = _union(runs)
    rows = [overhead_rows(r.loaded, r.scenario) for r in runs]
    transport = any(non_ideal_transport(r.scenario) for r in runs)
    panels = [p for p in OVERHEAD_PANELS if transport or not p[2]]
    ncols = 3 if transport else len(panels)
    nrows = math.ceil(len(panels) / ncols)
    fig, axes = plots.new_figure(nrows, ncols, size=(4.6 * ncols + 1.5 * (len(runs) > 1), 3.8 * nrows))
    for k, (key, title, _) in enumerate(panels):
        ax = axes[k // ncols, k % ncols]
        _bars(ax, names, [_by_protocol(rs, names, key) for rs in rows], runs, log=True)
        ax.set_title(title, fontsize=10)
    for k in range(len(panels), nrows * ncols):
        axes[k // ncols, k % ncols].set_visible(False)
    _run_legend(fig, runs)
    _fitted_suptitle(fig, f"Overhead counted from the message trace, {_title(runs)}", fontsize=10)
    return plots.save(fig, path)


DRAW: dict[str, Callable[[Sequence[Run], Path], Path]] = {
    "cost_ccdf.png": cost_ccdf,
    "failures.png": failures,
    "per.png": per,
    "overhead.png": overhead,
}


def write_figures(runs: Sequence[Run], out, warn: Callable[[str], None], progress: bool | None = False) -> list[Path]:
    """Write the four figures of ``runs`` (one run, or several overlaid) into ``out`` (created).
    A figure that fails is one line through ``warn`` and is skipped: it never fails the command.
    ``progress``: a tqdm bar (stderr) over the figures (None: only when stderr is a terminal).
    Returns the paths written."""
    from tqdm import tqdm

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    written = []
    disable = None if progress is None else not progress  # tqdm: None is "not a terminal"
    # a handful of figures: redraw at every one (tqdm's default 0.1 s may skip the last before the bar is cleared)
    bar = tqdm(
        FIGURES, desc=f"figures of {len(runs)} run(s)", unit="figure", disable=disable, leave=False, mininterval=0
    )
    for name in bar:
        bar.set_postfix_str(name)
        try:
            written.append(DRAW[name](runs, out / name))
        except Exception as exc:  # a figure must not lose a run
            warn(f"warning: {out / name} not written ({type(exc).__name__}: {' '.join(str(exc).split())})")
    return written
