"""The combined table and the plot of ``netsim sweep`` (:mod:`netsim.studies.sweep` runs the points).

One row per grid point and protocol, computed from the point's ``plants.parquet`` (one row per
protocol x episode x subnetwork): the grid keys' values, ``episodes``, ``plants``, the failure fraction
``failed_frac`` (share of plants that ever left the failure box) with its interval, the failing episodes
and failed plants per failing episode (:func:`netsim.analysis.tails.failure_fraction`), the median, 99% and
99.9% finite-horizon cost, each with its cluster-bootstrap interval (whole episodes resampled, seed 0:
:func:`netsim.analysis.stats.percentile_ci`; NaN with fewer than two episodes) and the number of plants above
it, the 99% and 99.9% over the plants that did not fail, and the pooled UL packet error rate ``ul_per``
(:func:`netsim.analysis.stats.packet_error_rate`).

A point here is anything with ``index``, ``values`` (grid key -> value) and ``label`` (its directory
under ``out``); a result (for :func:`write`) has ``out, name, grid, points, protocols, rows``, as
:class:`netsim.studies.sweep.SweepResult`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from netsim.analysis import tables, tails
from netsim.core import files, results
from netsim.core.errors import UserError

__all__ = ["STATS", "point_rows", "rows", "render", "markdown", "write_csv", "plot", "write"]

# (column, percentile or None for the failure fraction) of every statistic with an interval
STATS: tuple[tuple[str, float | None], ...] = (("failed_frac", None), ("median", 50.0), ("p99", 99.0), ("p99.9", 99.9))
_LABELS = {"failed_frac": "Failed", "median": "Median", "p99": "99%", "p99.9": "99.9%"}
TAIL_KEYS = tails.CLUSTER_AND_OK_KEYS  # columns without an interval, after the ones with


def point_rows(
    plants: dict[str, np.ndarray],
    protocols: Sequence[str],
    confidence: float = 0.95,
    n_resamples: int = 2000,
) -> list[dict]:
    """One row per protocol present in ``plants`` (columns of plants.parquet), in ``protocols`` order:
    ``protocol, episodes, plants, failed_frac(_lo/_hi), median(_lo/_hi), p99(_lo/_hi), p99.9(_lo/_hi),
    ul_per``. Costs are dimensionless (finite-horizon LQR cost); the fractions are in [0, 1]."""
    from netsim.analysis import stats

    proto = np.asarray(plants["protocol"])
    out = []
    for p in protocols:
        m = proto == p
        if not m.any():
            continue
        cost = np.asarray(plants["cost"], dtype=float)[m]  # (plants,)
        failed = np.asarray(plants["failed"], dtype=bool)[m].astype(float)  # (plants,)
        ep = np.asarray(plants["episode"])[m]  # (plants,)
        _, counts = np.unique(ep, return_counts=True)
        tail = tails.tail_stats(cost, failed.astype(bool), ep, confidence, n_resamples, seed=0)
        row: dict[str, Any] = {
            "protocol": p,
            "episodes": int(counts.size),
            "plants": int(m.sum()),
            "failed_frac": tail["failed_frac"],
            "failed_frac_lo": tail["failed_lo"],
            "failed_frac_hi": tail["failed_hi"],
            "median": float(np.median(cost)),
            "p99": tail["p99"],
            "p99.9": tail["p99.9"],
            **{k: tail[k] for k in TAIL_KEYS},
        }
        clustered = counts.size >= 2 and bool(np.all(counts == counts[0])) and not np.isnan(cost).any()
        kw = dict(confidence=confidence, n_resamples=n_resamples, seed=0, groups=ep)
        if clustered:
            _, lo, hi = stats.percentile_ci(cost, [50.0, 99.0, 99.9], **kw)
        else:
            lo = hi = np.full(3, math.nan)
        for j, key in enumerate(("median", "p99", "p99.9")):
            row[f"{key}_lo"], row[f"{key}_hi"] = float(lo[j]), float(hi[j])
        row["ul_per"] = float(stats.packet_error_rate(plants["ul_failures"][m], plants["ul_attempts"][m]))
        out.append(row)
    return out


def rows(out: Path, points: Sequence, protocols: Sequence[str], confidence: float = 0.95, n_resamples: int = 2000):
    """The combined table: for every point (in order) and protocol, ``point`` (its label), the grid
    keys' values, then :func:`point_rows`'s columns."""
    table = []
    for pt in points:
        path = Path(out) / pt.label / results.PLANTS
        if not path.exists():
            raise UserError(f"{path.parent}: no {results.PLANTS} (the point's run did not finish)")
        plants = tables.read_columns(path)
        for r in point_rows(plants, protocols, confidence, n_resamples):
            table.append({"point": pt.label, **pt.values, **r})
    return table


def _columns(keys: Sequence[str]) -> list[str]:
    cols = ["point", *keys, "protocol", "episodes", "plants"]
    for key, _ in STATS:
        cols += [key, f"{key}_lo", f"{key}_hi"]
    return cols + list(TAIL_KEYS) + ["ul_per"]


def _cell(v: Any) -> str:
    """Full precision: floats as their shortest exact repr, booleans true/false, lists [a, b]."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return repr(v)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_cell(x) for x in v) + "]"
    return str(v)


def write_csv(table: Sequence[dict], keys: Sequence[str]) -> str:
    """The table as CSV text, one row per point x protocol, every number at full precision."""
    return tables.csv_rows(table, _columns(keys), cell=_cell)


def _ci(lo: float, hi: float, digits: int = 4) -> str:
    from netsim.analysis.tables import format_value

    if math.isnan(lo) and math.isnan(hi):
        return ""
    return f"[{format_value(lo, digits)}, {format_value(hi, digits)}]"


def render(table: Sequence[dict], keys: Sequence[str], fmt: str = "table", confidence: float = 0.95) -> str:
    """The table rounded for reading (``fmt`` "table" or "markdown"), the intervals beside each value."""
    from netsim.analysis.tables import render as _render

    pct = f"{100 * confidence:g}%"
    cols: list[tuple[str, str]] = [(k, k) for k in keys] + [("protocol", "Protocol"), ("episodes", "Episodes")]
    for key, _ in STATS:
        cols += [(key, _LABELS[key]), (f"{key}_ci", f"{_LABELS[key]} {pct} CI")]
        if key == "failed_frac":
            cols += [("failing", "Failing episodes"), ("per_failing", "Failed/failing ep.")]
    cols += [("p99_ok", "99% not failed"), ("p99.9_ok", "99.9% not failed"), ("ul_per", "UL PER")]
    shown = []
    for r in table:
        d = {k: _cell(r[k]) if not isinstance(r[k], (int, float)) or isinstance(r[k], bool) else r[k] for k in keys}
        d.update({c: r[c] for c in ("protocol", "episodes", "ul_per")})
        for key, _ in STATS:
            d[key] = tables.marked_cell(r, key)
            d[f"{key}_ci"] = _ci(r[f"{key}_lo"], r[f"{key}_hi"])
        d["failing"] = tables.Cell(f"{r['failing_episodes']} of {r['episodes']}")
        d["per_failing"] = r["failed_per_failing_episode"] if r["failing_episodes"] else None
        for key in ("p99_ok", "p99.9_ok"):
            d[key] = tables.marked_cell(r, key)
        shown.append(d)
    return _render(shown, cols, fmt)


def markdown(result, confidence: float = 0.95) -> str:
    """sweep.md: what was swept, then the table."""
    first = result.points[0].scenario
    lines = [
        f"# Sweep of {result.name}",
        "",
        f"{first.episodes} paired episodes per point (seed {first.seed}: the same episodes at every "
        f"point) x {first.frames} frames; protocols: {', '.join(result.protocols)}.",
        "",
        "Grid (every combination, the first key outermost):",
        "",
    ]
    lines += [f"- `{k}`: {', '.join(_cell(v) for v in vals)}" for k, vals in result.grid.items()]
    lines += [
        "",
        f"Failed: share of plants that ever left the failure box, with its interval (a bootstrap of whole "
        "episodes, widened to the Clopper-Pearson bound on failing episodes: netsim/analysis/tails.py); failing "
        "episodes and failed plants per failing episode say how failures cluster. Costs: finite-horizon "
        f"control cost, over all plants and over those that did not fail; intervals: {100 * confidence:g}% "
        f"percentile bootstrap, whole episodes resampled; * marks a percentile with fewer than {tails.THIN} "
        "plants above it. UL PER: pooled over every UL attempt.",
        "",
        render(result.rows, list(result.grid), "markdown", confidence),
    ]
    return "\n".join(lines)


def _numeric(values: Sequence[Any]) -> bool:
    return all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values)


_STYLES = ("-", "--", ":", "-.")
OFFSET_PT = 5.0  # sideways offset (points) between neighbouring lines of sweep.png
_MARKERS = ("o", "s", "^", "D", "v", "P", "X")


def plot(table: Sequence[dict], grid: dict[str, list[Any]], path, title: str | None = None) -> Path:
    """sweep.png: the failure fraction and the 99% cost (with their intervals as error bars) against the
    first grid key, one line per protocol and per combination of the other keys' values (line style and
    marker). A numeric first key is a numeric axis, any other a categorical one. The lines are offset
    sideways from each other by :data:`OFFSET_PT` points, so that equal values (e.g. protocols that all
    have no failure) do not hide one another; the legend is right of the panels."""
    from matplotlib.transforms import ScaledTranslation

    from netsim.analysis.figures.plots import figure_legend, new_figure, protocol_color, save

    keys = list(grid)
    first, rest = keys[0], keys[1:]
    xs = list(grid[first])
    numeric = _numeric(xs)
    pos = {json_key(v): (float(v) if numeric else float(i)) for i, v in enumerate(xs)}
    protocols = list(dict.fromkeys(r["protocol"] for r in table))
    others = list(dict.fromkeys(tuple(json_key(r[k]) for k in rest) for r in table))
    n_lines = len(protocols) * len(others)
    fig, axes = new_figure(1, 2, size=(12.5, 4.5))
    for ax, key, name in ((axes[0, 0], "failed_frac", "Failure fraction"), (axes[0, 1], "p99", "99% cost")):
        for i, proto in enumerate(protocols):
            for j, other in enumerate(others):
                sel = [r for r in table if r["protocol"] == proto and tuple(json_key(r[k]) for k in rest) == other]
                sel.sort(key=lambda r: pos[json_key(r[first])])
                shift = (i * len(others) + j - (n_lines - 1) / 2) * OFFSET_PT / 72  # inches
                x = np.array([pos[json_key(r[first])] for r in sel])
                y = np.array([float(r[key]) for r in sel])
                lo = np.array([float(r[f"{key}_lo"]) for r in sel])
                hi = np.array([float(r[f"{key}_hi"]) for r in sel])
                yerr = np.clip(np.nan_to_num(np.vstack([y - lo, hi - y]), nan=0.0), 0, None)
                tag = ", ".join(f"{k}={_cell(r_v)}" for k, r_v in zip(rest, [sel[0][k] for k in rest], strict=True))
                ax.errorbar(
                    x,
                    y,
                    yerr=yerr,
                    color=protocol_color(proto, i),
                    linestyle=_STYLES[j % len(_STYLES)],
                    marker=_MARKERS[j % len(_MARKERS)],
                    markersize=4.5,
                    capsize=2,
                    linewidth=1.4,
                    label=f"{proto} ({tag})" if tag else proto,
                    transform=ax.transData + ScaledTranslation(shift, 0, fig.dpi_scale_trans),
                )
                span = np.concatenate([y, y - yerr[0], y + yerr[1]])  # offset lines do not autoscale
                ax.update_datalim(np.column_stack([np.tile(x, 3), span])[np.isfinite(span)])
        ax.margins(x=0.08)
        ax.autoscale_view()
        if key == "p99":
            ys = np.array([float(r[key]) for r in table])
            ys = ys[np.isfinite(ys) & (ys > 0)]
            if ys.size and ys.max() / ys.min() > 50:
                ax.set_yscale("log")
        if numeric:
            ax.set_xticks([float(v) for v in xs], [_cell(v) for v in xs])
        else:
            ax.set_xticks(range(len(xs)), [_cell(v) for v in xs])
        if key == "failed_frac":
            ax.set_ylim(bottom=min(0.0, ax.get_ylim()[0]) if ax.get_ylim()[0] >= -0.05 else 0.0)
        ax.set_xlabel(f"{first} (lines offset sideways)" if n_lines > 1 else first)
        ax.set_ylabel(name)
        ax.set_title(name)
        ax.grid(True, which="both", alpha=0.25)
    figure_legend(fig, where="right", fontsize=7)
    if title:
        fig.suptitle(title)
    return save(fig, path)


def json_key(v: Any) -> str:
    """A hashable, exact key of a grid value (lists and mappings included)."""
    import json

    return json.dumps(v, sort_keys=True, default=str)


def write(result, confidence: float = 0.95) -> None:
    """sweep.csv, sweep.md and sweep.png in ``result.out`` (each written atomically)."""
    out = Path(result.out)
    keys = list(result.grid)
    files.atomic_write(out / "sweep.csv", write_csv(result.rows, keys))
    files.atomic_write(out / "sweep.md", markdown(result, confidence))
    plot(result.rows, result.grid, out / "sweep.png", title=f"Sweep of {result.name}")
