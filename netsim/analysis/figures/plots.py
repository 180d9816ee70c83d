"""The paper's figures as PNG files (matplotlib, Agg canvas, no pyplot global state).

Every function takes plain numpy data and an output ``path`` (parent directories are
created), writes one PNG and returns the ``Path``.  Figures are built on
``matplotlib.figure.Figure`` directly, so importing this module never changes the
process-wide matplotlib backend and is safe in worker processes.

CCDF plots draw ``P(X >= x)`` (see :func:`netsim.analysis.stats.ccdf` with ``inclusive=True``) as a
step function on a log y axis, so the tail ends at 1/n instead of vanishing at 0; the 99% and
99.9% levels (P = 1e-2 and 1e-3) are drawn as dashed horizontal lines.  On a log x axis the
values <= 0 (e.g. a BLER of exactly 0) cannot be drawn; they still count in n, so the curve
starts at the share of positive values.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.artist import Artist
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.ticker import FuncFormatter

from netsim.analysis import protocol_info, stats
from netsim.core import files
from netsim.protocols import cadic

__all__ = [
    "protocol_color",
    "new_figure",
    "save",
    "plot_cost_ccdf",
    "plot_bler_ccdf",
    "plot_percentiles_by_density",
    "plot_policy",
    "plot_plant_trace",
    "plot_pareto",
    "legend_outside",
    "figure_legend",
]

_LEVELS = ((1e-2, "99%"), (1e-3, "99.9%"))


def protocol_color(name: str, index: int = 0) -> str:
    """Colour of a protocol (name, display or short name): its class's ``colour``, else one from a
    cycle by ``index`` (netsim.analysis.protocol_info.colour)."""
    return protocol_info.colour(name, index)


def new_figure(nrows=1, ncols=1, size=(6.4, 4.8), **kw):
    """A headless (Agg) figure with constrained layout and its axes grid (always 2-D)."""
    fig = Figure(figsize=size, layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(nrows, ncols, squeeze=False, **kw)
    return fig, axes


def legend_outside(ax, where: str = "right", **kw):
    """A legend of ``ax`` outside its axes, so that it covers no data: ``"right"`` (one column, level
    with the top of the axes) or ``"top"`` (``ncols`` columns, default 3, above the axes). Constrained
    layout (:func:`new_figure`) makes room for it. Extra keywords go to ``Axes.legend``."""
    kw.setdefault("fontsize", 8)
    if where == "right":
        return ax.legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), borderaxespad=0.0, **kw)
    if where == "top":
        kw.setdefault("ncols", 3)
        return ax.legend(loc="lower left", bbox_to_anchor=(0.0, 1.02, 1.0, 0.1), borderaxespad=0.0, **kw)
    raise ValueError(f"where must be 'right' or 'top', not {where!r}")


def figure_legend(fig: Figure, axes=None, where: str = "right", **kw: Any):
    """One legend for all of ``fig``'s axes (or ``axes``), outside them (``"right"`` or ``"top"``),
    each label once, in the order first drawn. Extra keywords go to ``Figure.legend``."""
    handles: dict[str, Artist] = {}
    for ax in axes if axes is not None else fig.axes:
        for h, label in zip(*ax.get_legend_handles_labels()):
            handles.setdefault(label, h)
    kw.setdefault("fontsize", 8)
    if where == "top":
        kw.setdefault("ncols", min(4, max(1, len(handles))))
        return fig.legend(list(handles.values()), list(handles), loc="outside upper center", **kw)
    if where != "right":
        raise ValueError(f"where must be 'right' or 'top', not {where!r}")
    return fig.legend(list(handles.values()), list(handles), loc="outside right upper", **kw)


def save(fig: Figure, path) -> Path:
    """Write ``fig`` as a 150-dpi PNG at ``path`` (parents created, atomically); returns the path."""
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    with files.atomic_path(p) as tmp:
        fig.savefig(tmp, format="png", dpi=150)
    return p


def _ccdf_curve(ax, values, label, color, logx, linestyle="-"):
    """Draw P(X >= x); returns n (number of non-NaN values)."""
    x, p = stats.ccdf(values, inclusive=True)
    n = x.size
    if logx:
        keep = x > 0
        x, p = x[keep], p[keep]
    if x.size:
        ax.plot(x, p, drawstyle="steps-pre", color=color, linestyle=linestyle, label=label, linewidth=1.6)
    else:  # nothing drawable (e.g. all-zero BLER of Ideal): keep the legend entry
        ax.plot([], [], color=color, linestyle=linestyle, label=f"{label} (all 0)")
    return n


# a matplotlib linestyle: a name ("-") or a dash pattern (offset, (on, off, ...))
LineStyle = str | tuple[int, tuple[int, ...]]


def _curve_styles(series: Mapping[str, np.ndarray]) -> dict[str, tuple[str, LineStyle]]:
    """``{name: (label, linestyle)}``: a series equal to an earlier one (as a set of values, NaN
    aside) is drawn dashed on top of it and labelled so, or it would hide behind it unseen."""
    styles: dict[str, tuple[str, LineStyle]] = {}
    seen: list[tuple[str, np.ndarray]] = []
    for name, vals in series.items():
        v = np.sort(np.asarray(vals, float)[~np.isnan(np.asarray(vals, float))])
        twin = next((n for n, w in seen if w.shape == v.shape and np.array_equal(w, v)), None)
        styles[name] = (name, "-") if twin is None else (f"{name} (= {twin})", (0, (4, 3)))
        seen.append((name, v))
    return styles


def _auto_logx(series: Mapping[str, np.ndarray]) -> bool:
    pos = np.concatenate([np.asarray(v, float)[np.asarray(v, float) > 0] for v in series.values()] or [np.zeros(0)])
    if pos.size == 0:
        return False
    return pos.max() / pos.min() > 50


def _finish_ccdf_axes(ax, n_max, xlabel, show_levels=True):
    ax.set_yscale("log")
    floor = 0.5 / max(n_max, 1)
    ax.set_ylim(min(floor, 5e-4), 1.5)
    if show_levels:
        for level, name in _LEVELS:
            ax.axhline(level, color="0.35", linestyle="--", linewidth=0.9)
            ax.annotate(
                name,
                xy=(0.995, level),
                xycoords=("axes fraction", "data"),
                xytext=(0, 2),
                textcoords="offset points",
                fontsize=8,
                color="0.3",
                ha="right",
                va="bottom",
            )
    ax.set_xlabel(xlabel)
    ax.set_ylabel("CCDF  P(X ≥ x)")
    ax.grid(True, which="both", alpha=0.25)


def plot_cost_ccdf(
    series: Mapping[str, np.ndarray],
    path,
    title: str | None = None,
    *,
    logx: bool | None = None,
    xlabel: str = "Finite-horizon control cost",
) -> Path:
    """CCDF of the finite-horizon control cost, one curve per protocol (``{name: costs}``), the legend
    to the right of the axes. ``logx`` defaults to a log x axis when the positive values span more
    than a factor 50."""
    fig, axes = new_figure(size=(8.6, 4.8))
    ax = axes[0, 0]
    logx = _auto_logx(series) if logx is None else logx
    n_max = 0
    styles = _curve_styles(series)
    for i, (name, vals) in enumerate(series.items()):
        label, ls = styles[name]
        n_max = max(n_max, _ccdf_curve(ax, vals, label, protocol_color(name, i), logx, ls))
    if logx:
        ax.set_xscale("log")
    _finish_ccdf_axes(ax, n_max, xlabel)
    legend_outside(ax, "right")  # inside, it hid where the curves cross 99% (issue #17)
    if title:
        ax.set_title(title, fontsize=10)
    return save(fig, path)


def plot_bler_ccdf(
    series_ul: Mapping[str, np.ndarray],
    series_dl: Mapping[str, np.ndarray],
    path,
    title: str | None = None,
    *,
    logx: bool = True,
) -> Path:
    """CCDF of the per-plant BLER, UL and DL side by side (shared y), one curve per protocol.
    Plants with BLER 0 are counted in n but not drawn on the log x axis. One legend, right of the panels."""
    fig, axes = new_figure(1, 2, size=(13, 4.5), sharey=True)
    names = list(dict.fromkeys(list(series_ul) + list(series_dl)))
    for ax, series, link in ((axes[0, 0], series_ul, "UL"), (axes[0, 1], series_dl, "DL")):
        n_max = 0
        styles = _curve_styles(series)
        for i, name in enumerate(names):
            if name in series:
                label, ls = styles[name]
                n_max = max(n_max, _ccdf_curve(ax, series[name], label, protocol_color(name, i), logx, ls))
        if logx:
            ax.set_xscale("log")
        _finish_ccdf_axes(ax, n_max, f"{link} BLER (packet error rate per plant)")
        ax.set_title(f"{link}")
    axes[0, 1].set_ylabel("")
    figure_legend(fig, where="right")
    if title:
        fig.suptitle(title)
    return save(fig, path)


def _density_points(table) -> dict[str, dict[int, Mapping]]:
    """``{protocol: {N: row}}`` from {N: rows} or a flat row list with ``n_subnets``."""
    out: dict[str, dict[int, Mapping]] = {}
    if isinstance(table, Mapping):
        items = [(int(n), r) for n, rows in table.items() for r in rows]
    else:
        items = [(int(r["n_subnets"]), r) for r in table]
    for n, r in items:
        out.setdefault(str(r["protocol"]), {})[n] = r
    return out


def plot_percentiles_by_density(table, path, title: str | None = None) -> Path:
    """99% and 99.9% finite-horizon cost vs the number of subnetworks N, per protocol.

    ``table``: ``{N: control_table rows}`` or a flat list of rows each carrying
    ``n_subnets``; rows need ``protocol``, ``p99``, ``p99.9`` and, when present,
    ``p99_lo/hi``, ``p99.9_lo/hi`` are drawn as error bars.  Two panels, log y, one legend right of them.
    """
    pts = _density_points(table)
    fig, axes = new_figure(1, 2, size=(11, 4.5), sharey=True)
    all_n = sorted({n for d in pts.values() for n in d})
    for ax, key, name in ((axes[0, 0], "p99", "99%"), (axes[0, 1], "p99.9", "99.9%")):
        for i, (proto, d) in enumerate(pts.items()):
            ns = sorted(d)
            y = np.array([float(d[n][key]) for n in ns])
            yerr = None
            if all(f"{key}_lo" in d[n] and f"{key}_hi" in d[n] for n in ns):
                lo = np.array([float(d[n][f"{key}_lo"]) for n in ns])
                hi = np.array([float(d[n][f"{key}_hi"]) for n in ns])
                yerr = np.clip(np.vstack([y - lo, hi - y]), 0, None)
            ax.errorbar(
                ns, y, yerr=yerr, marker="o", capsize=3, label=proto, color=protocol_color(proto, i), linewidth=1.5
            )
        ax.set_yscale("log")
        ax.set_xticks(all_n)
        ax.set_xlabel("Number of subnetworks N")
        ax.set_title(f"{name} finite-horizon control cost")
        ax.grid(True, which="both", alpha=0.25)
    lo, hi = axes[0, 0].get_ylim()
    if lo > 0 and hi / lo < 30:
        # narrow range (the usual 15..60): plain numbers 20, 30, 40 rather than 2x10^1
        plain = FuncFormatter(lambda v, _: f"{v:g}")
        axes[0, 0].yaxis.set_major_formatter(plain)
        axes[0, 0].yaxis.set_minor_formatter(plain)
    axes[0, 0].set_ylabel("Finite-horizon control cost")
    figure_legend(fig, where="right")  # inside the left panel, it covered points (issue #27)
    if title:
        fig.suptitle(title)
    return save(fig, path)


def plot_policy(
    k0: float,
    k1: float,
    thresholds: Sequence[float],
    p_max_dbm: float,
    path,
    chi_max: float | None = None,
    *,
    off_threshold_dbm: float | None = None,
    title: str | None = None,
) -> Path:
    """The CADIC policy: transmit power p = P_max / (1 + exp(-k0 (chi - k1))) in dBm, and the
    number of sub-bands 1 + #{z_i <= chi}, against the instantaneous cost chi.
    ``off_threshold_dbm`` (e.g. -25 for CADIC (Modified)) draws the no-transmission level."""
    z = sorted(float(t) for t in thresholds)
    if chi_max is None:
        chi_max = max(300.0, 1.5 * (z[-1] if z else 0.0), 3.0 * float(k1))
    chi = np.linspace(0.0, chi_max, 2001)
    # the protocol's own policy functions, so the figure draws what CADIC decides
    p_w = cadic.power_policy(chi, 10.0 ** (p_max_dbm / 10.0) * 1e-3, k0, k1)
    with np.errstate(divide="ignore"):
        p_dbm = 10.0 * np.log10(p_w) + 30.0  # an underflowed power is not drawn
    n_sb = cadic.n_subbands_policy(chi, z)
    fig, axes = new_figure(1, 2, size=(11, 4.2))
    ax = axes[0, 0]
    ax.plot(chi, p_dbm, color="tab:blue", linewidth=2)
    ax.axhline(p_max_dbm, color="0.4", linestyle=":", linewidth=1)
    if off_threshold_dbm is not None:
        ax.axhline(
            off_threshold_dbm,
            color="tab:red",
            linestyle="--",
            linewidth=1,
            label=f"no transmission below {off_threshold_dbm:g} dBm",
        )
        ax.legend(fontsize=8, loc="lower right")
    ax.set_xlabel("Instantaneous control cost χ")
    ax.set_ylabel("Transmit power (dBm)")
    ax.set_title(f"Power: k0 = {k0:g}, k1 = {k1:g}")
    ax.grid(True, alpha=0.3)
    ax = axes[0, 1]
    ax.plot(chi, n_sb, drawstyle="steps-post", color="tab:blue", linewidth=2)
    ax.set_yticks(range(1, len(z) + 2))
    ax.set_ylim(0.8, len(z) + 1.2)
    ax.set_xticks(sorted({0.0, *z}))
    ax.set_xlabel("Instantaneous control cost χ")
    ax.set_ylabel("Number of sub-bands")
    ax.set_title("Sub-bands: " + ", ".join(f"z{i + 1} = {v:g}" for i, v in enumerate(z)))
    ax.grid(True, alpha=0.3)
    if title:
        fig.suptitle(title)
    return save(fig, path)


def plot_plant_trace(
    frames, cost, power_dbm, n_subbands, ul_ok, path, title: str | None = None, *, window: int = 20
) -> Path:
    """One plant over time in four stacked panels: instantaneous cost, transmit power (dBm),
    number of sub-bands, UL outcome.

    ``ul_ok`` per frame: 1/True delivered, 0/False lost, NaN or negative for no UL attempt in
    that frame.  The last panel also shows the UL packet error rate over the attempts in a
    sliding ``window`` of frames.  Non-finite powers (not transmitting) leave gaps.
    """
    t = np.asarray(frames, dtype=float)
    cost = np.asarray(cost, dtype=float)
    pw = np.asarray(power_dbm, dtype=float)
    sb = np.asarray(n_subbands, dtype=float)
    ok = np.asarray(ul_ok, dtype=float)
    attempted = np.isfinite(ok) & (ok >= 0)
    fig, axes = new_figure(4, 1, size=(8, 8), sharex=True)
    ax = axes[0, 0]
    ax.plot(t, cost, color="tab:blue", linewidth=1.2)
    if np.all(cost[np.isfinite(cost)] > 0) and np.isfinite(cost).any():
        ax.set_yscale("log")
    ax.set_ylabel("Inst. cost χ")
    ax = axes[1, 0]
    ax.plot(t, np.where(np.isfinite(pw), pw, np.nan), drawstyle="steps-post", color="tab:orange", linewidth=1.2)
    ax.set_ylabel("Power (dBm)")
    ax = axes[2, 0]
    ax.plot(t, np.where(np.isfinite(sb), sb, np.nan), drawstyle="steps-post", color="tab:green", linewidth=1.2)
    top = int(np.nanmax(sb)) if np.isfinite(sb).any() else 1
    ax.set_yticks(range(0, max(top, 1) + 1))
    ax.set_ylabel("Sub-bands")
    ax = axes[3, 0]
    good = attempted & (ok > 0)
    bad = attempted & (ok <= 0)
    ax.plot(t[good], np.ones(good.sum()), "o", color="tab:green", markersize=3, label="UL delivered")
    ax.plot(t[bad], np.zeros(bad.sum()), "x", color="tab:red", markersize=4, label="UL lost")
    if window > 1 and attempted.any():
        kernel = np.ones(int(window))
        fails = np.convolve(bad.astype(float), kernel)[: t.size]
        tries = np.convolve(attempted.astype(float), kernel)[: t.size]
        with np.errstate(invalid="ignore", divide="ignore"):
            per = np.where(tries > 0, fails / tries, np.nan)
        ax.plot(t, per, color="0.3", linewidth=1, label=f"UL PER ({int(window)} frames)")
    ax.set_ylim(-0.1, 1.1)
    ax.set_yticks([0, 0.5, 1])
    ax.set_ylabel("UL outcome")
    ax.set_xlabel("Frame (ms)")
    ax.legend(fontsize=7, loc="center right")
    for a in axes[:, 0]:
        a.grid(True, alpha=0.3)
    if title:
        axes[0, 0].set_title(title)
    return save(fig, path)


def _front_window(x: np.ndarray, y: np.ndarray, log: bool, margin: float = 0.15) -> tuple[tuple, tuple]:
    """x and y limits around the points (x, y) with a ``margin`` of their span (in decades on log axes)."""

    def lim(v: np.ndarray) -> tuple[float, float]:
        v = v[np.isfinite(v) & ((v > 0) if log else True)]
        if log:
            lo, hi = np.log10(v.min()), np.log10(v.max())
            pad = max(margin * (hi - lo), 0.02)
            return 10 ** (lo - pad), 10 ** (hi + pad)
        lo, hi = float(v.min()), float(v.max())
        pad = max(margin * (hi - lo), 0.02 * max(abs(hi), 1e-12))
        return lo - pad, hi + pad

    return lim(x), lim(y)


def _span(v: np.ndarray, log: bool) -> float:
    v = v[np.isfinite(v) & ((v > 0) if log else True)]
    if v.size == 0:
        return 0.0
    return float(np.log10(v.max()) - np.log10(v.min())) if log else float(v.max() - v.min())


def plot_pareto(
    obj_mean, obj_max, pareto_mask, chosen_index: int | None, path, title: str | None = None, *, log: bool | None = None
) -> Path:
    """Tuning trials in the (mean cost, max cost) plane: all trials, the Pareto front (as a
    staircase) and the chosen trial (a hollow star, drawn over the front); one legend right of the
    axes.  When the front spans less than a quarter of the trials' range on both axes, a second
    panel zooms in on it.  ``log`` defaults to log axes when a coordinate spans more than a factor 50."""
    xm = np.asarray(obj_mean, dtype=float)
    xM = np.asarray(obj_max, dtype=float)
    pm = np.asarray(pareto_mask, dtype=bool)
    if log is None:
        fin = np.isfinite(xm) & np.isfinite(xM) & (xm > 0) & (xM > 0)
        log = bool(fin.any()) and (xm[fin].max() / xm[fin].min() > 50 or xM[fin].max() / xM[fin].min() > 50)
    zoom = bool(pm.any()) and all(_span(v[pm], log) < 0.25 * _span(v, log) for v in (xm, xM) if _span(v, log) > 0)
    fig, axes = new_figure(1, 2 if zoom else 1, size=(13.5, 4.8) if zoom else (8.4, 4.8))
    order = np.argsort(xm[pm])
    for ax in axes[0]:
        ax.scatter(xm[~pm], xM[~pm], s=12, color="0.6", alpha=0.7, label="trials")
        ax.plot(
            xm[pm][order],
            xM[pm][order],
            drawstyle="steps-post",
            color="tab:blue",
            marker="o",
            markersize=5,
            linewidth=1.2,
            label="Pareto front",
        )
        if chosen_index is not None:
            ax.plot(
                [xm[chosen_index]],
                [xM[chosen_index]],
                marker="*",
                markersize=16,
                markerfacecolor="none",  # hollow: the front's point under it stays visible (issue #17)
                markeredgecolor="tab:red",
                markeredgewidth=1.6,
                linestyle="none",
                zorder=5,
                label=f"chosen (trial {chosen_index})",
            )
        if log:
            ax.set_xscale("log")
            ax.set_yscale("log")
        ax.set_xlabel("Mean finite-horizon cost over plants")
        ax.set_ylabel("Max finite-horizon cost over plants")
        ax.grid(True, which="both", alpha=0.3)
    if zoom:  # on linear axes: the front spans a small range
        ax = axes[0, 1]
        ax.set_xscale("linear")
        ax.set_yscale("linear")
        xlim, ylim = _front_window(xm[pm], xM[pm], False)
        ax.set_xlim(*xlim)
        ax.set_ylim(*ylim)
        ax.set_title(f"The Pareto front ({int(pm.sum())} trials), zoomed in", fontsize=10)
    legend_outside(axes[0, -1], "right")
    if title:
        axes[0, 0].set_title(title, fontsize=10)
    return save(fig, path)
