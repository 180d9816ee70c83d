"""The density capacity's targets, the verdict of one point, and the tables and plot of ``netsim capacity``
(:mod:`netsim.studies.capacity` searches and runs the points).

A target is ``METRIC OP BOUND``: ``failed`` (the failure fraction), ``p99``, ``p999``, ``median`` or
``mean`` (finite-horizon control cost over all plants, dimensionless); ``<=`` or ``<``; a number, or
``K*PROTO`` (K times the same metric of protocol PROTO at the same N and on the same episodes; a bare
``PROTO`` is ``1*PROTO``).

**The upper-bound rule.** A protocol meets a target at N only if the UPPER end of its interval meets it:
``failed``: :func:`netsim.analysis.tails.failure_fraction`'s ``hi`` (an episode bootstrap widened to the
Clopper-Pearson bound); ``median``, ``p99``, ``p999``: the episode-cluster bootstrap
:func:`netsim.analysis.stats.percentile_ci` (as :func:`netsim.analysis.verbs.sweep.point_rows` computes them); ``mean``:
:func:`netsim.analysis.stats.bootstrap_ci` of the mean, whole episodes resampled. A ``K*PROTO`` bound is K times
PROTO's ESTIMATE (not its lower bound): PROTO runs on the same episodes (common random numbers), so the
protocol's own interval carries the uncertainty of the comparison. An interval that cannot be computed
(NaN) fails.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from netsim.analysis import stats, tables, tails
from netsim.analysis.verbs import sweep as sweep_tables
from netsim.core import files
from netsim.core.errors import UserError

__all__ = [
    "METRICS",
    "Target",
    "parse_target",
    "point_metrics",
    "verdict",
    "zero_failure_bound",
    "points_rows",
    "capacity_rows",
    "ratio",
    "write",
]

# target metric -> (column of netsim.analysis.verbs.sweep.point_rows, what it is)
METRICS: dict[str, tuple[str, str]] = {
    "failed": ("failed_frac", "failure fraction"),
    "p99": ("p99", "99% cost"),
    "p999": ("p99.9", "99.9% cost"),
    "median": ("median", "median cost"),
    "mean": ("mean", "mean cost"),
}
OPS = ("<=", "<")
_TARGET = re.compile(r"^\s*([A-Za-z_][A-Za-z0-9_]*)\s*(<=|<(?!=))\s*(\S.*?)\s*$")
_SCALED = re.compile(r"^(?:([0-9.eE+-]+)\s*\*\s*)?([A-Za-z_][A-Za-z0-9_]*)$")
_EXAMPLE = "e.g. 'failed<=0.001' or 'p999<=2*ideal'"


@dataclass(frozen=True)
class Target:
    """One target: ``metric`` (a key of :data:`METRICS`), ``op`` ("<=" or "<") and either a number
    ``value`` or ``factor`` times the metric of protocol ``ref`` at the same N."""

    metric: str
    op: str
    value: float | None = None
    factor: float = 1.0
    ref: str | None = None

    @property
    def text(self) -> str:
        """The canonical form, e.g. ``failed<=0.001``, ``p999<=2*ideal``."""
        if self.ref is None:
            bound = f"{self.value:g}"
        else:
            bound = self.ref if self.factor == 1.0 else f"{self.factor:g}*{self.ref}"
        return f"{self.metric}{self.op}{bound}"

    @property
    def column(self) -> str:
        return METRICS[self.metric][0]

    def bound(self, metrics: Mapping[str, Mapping[str, Any]]) -> float:
        """The bound at one point: the number, or K times ``ref``'s estimate in ``metrics`` (protocol ->
        :func:`point_metrics` row of the same N)."""
        if self.ref is None:
            return float(self.value)  # type: ignore[arg-type]
        return self.factor * float(metrics[self.ref][self.column])

    def meets(self, upper: float, bound: float) -> bool:
        """Whether an interval's upper end meets the bound (NaN never does)."""
        if math.isnan(upper) or math.isnan(bound):
            return False
        return upper <= bound if self.op == "<=" else upper < bound


def _number(text: str, what: str, target: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise UserError(f"--target {target}: {what} {text!r} is not a number ({_EXAMPLE})") from None
    if not math.isfinite(v) or v < 0:
        raise UserError(f"--target {target}: {what} {text!r} must be a finite number >= 0")
    return v


def parse_target(text: str, protocols: Sequence[str]) -> Target:
    """``'failed<=0.001'``, ``'p999 <= 2*ideal'`` -> :class:`Target`; ``protocols``: the known protocol
    names (a ``K*PROTO`` bound must name one). One-line :class:`UserError` otherwise."""
    m = _TARGET.match(text)
    if not m:
        raise UserError(f"--target {text!r}: cannot be parsed; expected METRIC<=BOUND or METRIC<BOUND ({_EXAMPLE})")
    metric, op, bound = m.groups()
    if metric not in METRICS:
        raise UserError(f"--target {text}: unknown metric {metric!r} (use {', '.join(METRICS)})")
    try:
        value = float(bound)
    except ValueError:
        value = None
    if value is not None:
        if not math.isfinite(value) or value < 0:
            raise UserError(f"--target {text}: the bound must be a finite number >= 0")
        return Target(metric, op, value=value)
    s = _SCALED.match(bound)
    if not s:
        raise UserError(f"--target {text}: the bound {bound!r} is neither a number nor K*PROTO ({_EXAMPLE})")
    k, ref = s.groups()
    factor = 1.0 if k is None else _number(k, "factor", text)
    if factor <= 0:
        raise UserError(f"--target {text}: the factor must be positive")
    if ref not in protocols:
        raise UserError(f"--target {text}: unknown protocol {ref!r} (known: {', '.join(protocols)})")
    return Target(metric, op, factor=factor, ref=ref)


# ---------------------------------------------------------------------------------------------
# One point
# ---------------------------------------------------------------------------------------------


def point_metrics(
    plants: Mapping[str, np.ndarray],
    protocols: Sequence[str],
    metrics: Sequence[str] = tuple(METRICS),
    confidence: float = 0.95,
    n_resamples: int = 2000,
) -> dict[str, dict[str, Any]]:
    """Protocol -> the target metrics at one N: ``episodes``, and for each metric's column ``c`` (see
    :data:`METRICS`) ``c``, ``c_lo``, ``c_hi``. ``plants``: columns of plants.parquet (``protocol``,
    ``episode``, ``cost``, ``failed``, and what :func:`netsim.analysis.verbs.sweep.point_rows` reads), one row per
    plant. The failure fraction and the percentiles are :func:`netsim.analysis.verbs.sweep.point_rows`'s."""
    full = dict(plants)
    n = len(full["protocol"])
    for col in ("ul_failures", "ul_attempts"):  # point_rows also reports the UL PER
        full.setdefault(col, np.ones(n, dtype=np.int64))
    rows = {r["protocol"]: r for r in sweep_tables.point_rows(full, protocols, confidence, n_resamples)}
    out: dict[str, dict[str, Any]] = {}
    proto = np.asarray(full["protocol"])
    for p in protocols:
        if p not in rows:
            raise UserError(f"protocol {p}: no plants at this point (did its run finish?)")
        r = rows[p]
        row: dict[str, Any] = {"episodes": r["episodes"]}
        for metric in metrics:
            col = METRICS[metric][0]
            if metric == "mean":
                m = proto == p
                cost = np.asarray(full["cost"], dtype=float)[m]
                ep = np.asarray(full["episode"])[m]
                _, counts = np.unique(ep, return_counts=True)
                row["mean"] = float(np.mean(cost))
                if counts.size >= 2 and bool(np.all(counts == counts[0])) and not np.isnan(cost).any():
                    _, row["mean_lo"], row["mean_hi"] = stats.bootstrap_ci(
                        cost, np.mean, confidence, n_resamples, seed=0, groups=ep
                    )
                else:
                    row["mean_lo"] = row["mean_hi"] = math.nan
            else:
                row[col], row[f"{col}_lo"], row[f"{col}_hi"] = r[col], r[f"{col}_lo"], r[f"{col}_hi"]
        out[p] = row
    return out


def verdict(metrics: Mapping[str, Mapping[str, Any]], protocol: str, targets: Sequence[Target]) -> list[dict]:
    """Per target: ``{"bound", "upper", "pass"}`` of ``protocol`` at one point (``metrics``: protocol ->
    :func:`point_metrics` row, holding every target's reference protocol too)."""
    out = []
    for t in targets:
        bound = t.bound(metrics)
        upper = float(metrics[protocol][f"{t.column}_hi"])
        out.append({"bound": bound, "upper": upper, "pass": t.meets(upper, bound)})
    return out


def zero_failure_bound(episodes: int, n_subnets: int, confidence: float = 0.95) -> float:
    """The upper bound :func:`netsim.analysis.tails.failure_fraction` gives when no plant of ``episodes``
    episodes of ``n_subnets`` failed (its Clopper-Pearson bound on failing episodes, 0 of E, times one
    plant in N): a ``failed`` target below it cannot pass at a point without failures."""
    e = np.repeat(np.arange(episodes), n_subnets)
    return tails.failure_fraction(np.zeros(e.size, dtype=bool), e, confidence, n_resamples=10).hi


# ---------------------------------------------------------------------------------------------
# Tables
# ---------------------------------------------------------------------------------------------


def _metric_columns(targets: Sequence[Target]) -> list[str]:
    return list(dict.fromkeys(t.column for t in targets))


def points_rows(result) -> list[dict]:
    """points.csv: one row per evaluated N x protocol (N ascending, then the search's protocol order,
    references after): ``n``, ``protocol``, ``role`` (searched / reference), ``dir`` (its run directory),
    ``episodes``, every target metric with ``_lo``/``_hi``, then per target ``TARGET bound`` and
    ``TARGET pass``, and ``pass`` (every target met; empty for a reference only)."""
    order = list(result.protocols) + [p for p in result.references if p not in result.protocols]
    out = []
    for n in sorted(result.metrics):
        at = result.metrics[n]
        for p in order:
            if p not in at:
                continue
            row: dict[str, Any] = {
                "n": n,
                "protocol": p,
                "role": "searched" if p in result.protocols else "reference",
                "dir": result.dirs[n][p],
                "episodes": at[p]["episodes"],
            }
            for c in _metric_columns(result.targets):
                row.update({k: at[p][k] for k in (c, f"{c}_lo", f"{c}_hi")})
            if p in result.protocols:
                v = verdict(at, p, result.targets)
                for t, x in zip(result.targets, v, strict=True):
                    row[f"{t.text} bound"], row[f"{t.text} pass"] = x["bound"], x["pass"]
                row["pass"] = all(x["pass"] for x in v)
            out.append(row)
    return out


def _points_columns(targets: Sequence[Target]) -> list[str]:
    cols = ["n", "protocol", "role", "dir", "episodes"]
    for c in _metric_columns(targets):
        cols += [c, f"{c}_lo", f"{c}_hi"]
    for t in targets:
        cols += [f"{t.text} bound", f"{t.text} pass"]
    return cols + ["pass"]


def capacity_rows(result) -> list[dict]:
    """capacity.csv: one row per searched protocol: ``protocol``, ``capacity`` (the largest N that met
    every target below the first failing N; the top of the grid when none failed; None when the
    smallest grid N failed), ``status`` (``bracketed``, ``at least`` or ``below grid``), ``last_pass``
    and ``first_fail`` (the bounds: adjacent once bisected), every target metric's estimate and upper
    bound at both (``<col>_at_pass``, ``<col>_hi_at_pass``, ``<col>_at_fail``, ``<col>_hi_at_fail``),
    ``points`` (the N evaluated for it) and ``non_monotone`` (grid N above the first failure that
    passed: capacity is monotone by assumption, they are ignored)."""
    out = []
    for p in result.protocols:
        s = result.searches[p]
        row: dict[str, Any] = {
            "protocol": p,
            "capacity": s.last_pass,
            "status": s.status,
            "last_pass": s.last_pass,
            "first_fail": s.first_fail,
        }
        for c in _metric_columns(result.targets):
            for tag, n in (("pass", s.last_pass), ("fail", s.first_fail)):
                m = result.metrics[n][p] if n is not None else None
                row[f"{c}_at_{tag}"] = m[c] if m else None
                row[f"{c}_hi_at_{tag}"] = m[f"{c}_hi"] if m else None
        row["points"] = " ".join(str(n) for n, _ in s.trail)
        row["non_monotone"] = " ".join(str(n) for n in s.non_monotone)
        out.append(row)
    return out


def _capacity_columns(targets: Sequence[Target]) -> list[str]:
    cols = ["protocol", "capacity", "status", "last_pass", "first_fail"]
    for c in _metric_columns(targets):
        cols += [f"{c}_at_pass", f"{c}_hi_at_pass", f"{c}_at_fail", f"{c}_hi_at_fail"]
    return cols + ["points", "non_monotone"]


def ratio(rows: Sequence[Mapping], a: str, b: str) -> tuple[float, float, float]:
    """capacity(a) / capacity(b) and its bracket from the bounds: read as a density threshold, each
    protocol's capacity lies in [last_pass, first_fail), so the ratio lies in
    [last_pass_a / first_fail_b, first_fail_a / last_pass_b]. A missing bound opens its side (a without a
    last pass or b without a first fail: 0 below; a without a first fail or b without a last pass: inf
    above); the estimate is NaN when either capacity is missing."""
    by = {r["protocol"]: r for r in rows}
    ra, rb = by[a], by[b]

    def div(x, y, none: float) -> float:
        return none if x is None or y is None or y == 0 else x / y

    est = div(ra["capacity"], rb["capacity"], math.nan)
    lo = 0.0 if ra["last_pass"] is None or rb["first_fail"] is None else ra["last_pass"] / rb["first_fail"]
    hi = div(ra["first_fail"], rb["last_pass"], math.inf)
    return est, lo, hi


def ratio_line(rows: Sequence[Mapping], a: str, b: str) -> str:
    est, lo, hi = ratio(rows, a, b)
    f = tables.format_value
    return f"capacity {a}/{b} = {f(est)} [{f(lo)}, {f(hi)}] (bracket from the capacities' bounds)"


def _cell(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    return tables.full_precision_cell(v)


def markdown(result, rows: Sequence[Mapping], ratios: Sequence[tuple[str, str]] = ()) -> str:
    """capacity.md: the search, the capacity table (metrics at the bounds rounded), the ratios."""
    conf = f"{100 * result.confidence:g}%"
    lines = [
        f"# Density capacity of {result.name}",
        "",
        f"The largest N (subnetworks) at which each protocol meets every target: "
        f"{', '.join('`' + t.text + '`' for t in result.targets)}. {result.episodes} paired episodes per N "
        f"(seed {result.seed}: every protocol at one N sees the same episodes); grid N = "
        f"{', '.join(str(n) for n in result.grid)}, then bisection between the last passing and the first "
        "failing N until they are adjacent.",
        "",
        f"A point counts only if the upper end of the {conf} interval meets the target (failure fraction: "
        "episode bootstrap widened to the Clopper-Pearson bound, netsim/analysis/tails.py; percentiles and mean: "
        "episode-cluster bootstrap); a `K*PROTO` bound is K times PROTO's estimate at the same N. Capacity "
        "is assumed monotone in N: a grid N that passes above the first failure is listed under "
        "'non-monotone' and ignored.",
        "",
    ]
    cols: list[tuple[str, str]] = [
        ("protocol", "Protocol"),
        ("capacity", "Capacity"),
        ("status", "Status"),
        ("last_pass", "Last pass"),
        ("first_fail", "First fail"),
    ]
    shown = []
    for r in rows:
        d = {k: r[k] for k, _ in cols}
        for c in _metric_columns(result.targets):
            for tag in ("pass", "fail"):
                est, hi = r[f"{c}_at_{tag}"], r[f"{c}_hi_at_{tag}"]
                d[f"{c}_{tag}"] = (
                    tables.Cell(f"{tables.format_value(est)} (upper {tables.format_value(hi)})")
                    if est is not None
                    else ""
                )
        d["points"], d["non_monotone"] = r["points"], r["non_monotone"]
        shown.append(d)
    for c in _metric_columns(result.targets):
        label = next(v[1] for v in METRICS.values() if v[0] == c)
        cols += [(f"{c}_pass", f"{label} at last pass (upper)"), (f"{c}_fail", f"{label} at first fail (upper)")]
    cols += [("points", "N evaluated"), ("non_monotone", "Non-monotone")]
    lines.append(tables.render(shown, cols, "markdown"))
    if ratios:
        lines += ["", *(f"- {ratio_line(rows, a, b)}" for a, b in ratios)]
    lines += ["", "Every point: points.csv; the run directories: n=N/ (capacity.yaml lists them)."]
    return "\n".join(lines) + "\n"


def plot(result, rows: Sequence[Mapping], path) -> Path:
    """capacity.png: one panel per target metric, its estimate against N with the interval as error bars,
    one line per protocol; the target line (a number: horizontal; ``K*PROTO``: K times PROTO's estimate,
    dashed) and each protocol's capacity (a dotted vertical line in its colour)."""
    from netsim.analysis.figures.plots import new_figure, protocol_color, save

    cols = _metric_columns(result.targets)
    fig, axes = new_figure(1, len(cols), size=(5.5 * len(cols), 4.5))
    order = list(result.protocols) + [p for p in result.references if p not in result.protocols]
    caps = {r["protocol"]: r["capacity"] for r in rows}
    for ax, c in zip(axes[0], cols, strict=True):
        for i, p in enumerate(order):
            ns = [n for n in sorted(result.metrics) if p in result.metrics[n]]
            y = np.array([float(result.metrics[n][p][c]) for n in ns])
            lo = np.array([float(result.metrics[n][p][f"{c}_lo"]) for n in ns])
            hi = np.array([float(result.metrics[n][p][f"{c}_hi"]) for n in ns])
            yerr = np.clip(np.nan_to_num(np.vstack([y - lo, hi - y]), nan=0.0), 0, None)
            colour = protocol_color(p, i)
            ref = p not in result.protocols
            ax.errorbar(
                ns,
                y,
                yerr=yerr,
                color=colour,
                marker="o",
                capsize=3,
                linewidth=1.0 if ref else 1.4,
                alpha=0.6 if ref else 1.0,
                label=p + (" (reference)" if ref else ""),
            )
            if caps.get(p) is not None:
                ax.axvline(caps[p], color=colour, linestyle=":", linewidth=1.2)
        for t in result.targets:
            if t.column != c:
                continue
            if t.ref is None:
                ax.axhline(float(t.value), color="black", linestyle="--", linewidth=1, label=t.text)  # type: ignore[arg-type]
            else:
                ns = [n for n in sorted(result.metrics) if t.ref in result.metrics[n]]
                ax.plot(
                    ns,
                    [t.factor * float(result.metrics[n][t.ref][c]) for n in ns],
                    color="black",
                    linestyle="--",
                    linewidth=1,
                    label=t.text,
                )
        vals = np.array([float(m[p][f"{c}_hi"]) for m in result.metrics.values() for p in m])
        vals = vals[np.isfinite(vals) & (vals > 0)]
        if vals.size and vals.max() / vals.min() > 50:
            ax.set_yscale("log")
        label = next(v[1] for v in METRICS.values() if v[0] == c)
        ns = sorted(result.metrics)
        if len(ns) <= 20:
            ax.set_xticks(ns, [str(n) for n in ns])
        ax.set_xlabel("N (subnetworks)")
        ax.set_ylabel(label)
        ax.set_title(
            f"{label.capitalize()}: bars {100 * result.confidence:g}% interval (its top counts), dotted capacity",
            fontsize=9,
        )
        ax.grid(True, which="both", alpha=0.25)
        ax.legend(fontsize=7)
    fig.suptitle(f"Density capacity of {result.name}")
    return save(fig, path)


def write(result, ratios: Sequence[tuple[str, str]] = ()) -> list[dict]:
    """points.csv, capacity.csv, capacity.md and capacity.png in ``result.out`` (atomically); returns the
    capacity rows."""
    out = Path(result.out)
    caps = capacity_rows(result)
    files.atomic_write(out / "points.csv", tables.csv_rows(points_rows(result), _points_columns(result.targets), _cell))
    files.atomic_write(out / "capacity.csv", tables.csv_rows(caps, _capacity_columns(result.targets), _cell))
    files.atomic_write(out / "capacity.md", markdown(result, caps, ratios))
    plot(result, caps, out / "capacity.png")
    return caps
