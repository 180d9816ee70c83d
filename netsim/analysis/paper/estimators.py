"""REPRODUCTION's three summary columns (issue #14 item 2): CADIC on the authors' profile, on the
paper-text physics with the paper's χ (the true cost), and with each deployable estimator of it
(``predicted``, ``predicted_ack``), each with the paper's parameters and re-tuned, against SISA on
the same episodes.

Input: one run per profile made with the CADIC variants of ``netsim/protocols/variants/cadic_variants.py``
(commands in ``docs/reproduction/estimators/*.yaml``). Output in OUT: ``summary.csv`` (full
precision), ``summary.md`` (failure fraction first), ``failures.png`` (each cell's failure fraction
with its interval, SISA's beside it), and the cost CCDFs ``cost_ccdf_{profile}.png``::

    python -m netsim.analysis.paper.estimators --authors RUN --paper RUN --out docs/reproduction/estimators
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
from matplotlib.ticker import FuncFormatter

from netsim.analysis import stats, tables
from netsim.analysis.figures import plots
from netsim.analysis.figures.plots import new_figure, save
from netsim.analysis.paper.common import Item, display, write_table
from netsim.core import files

#: (profile, column of the summary, CADIC's parameters, protocol in the profile's run)
CELLS: tuple[tuple[str, str, str, str], ...] = (
    ("authors", "authors' profile", "paper's", "cadic"),
    ("authors", "authors' profile", "re-tuned", "cadic_rt"),
    ("paper", "paper-text, χ true", "paper's", "cadic"),
    ("paper", "paper-text, χ true", "re-tuned", "cadic_rt"),
    ("paper", "paper-text, χ̂ predicted", "paper's", "cadic_pred"),
    ("paper", "paper-text, χ̂ predicted", "re-tuned", "cadic_pred_rt"),
    ("paper", "paper-text, χ̂ predicted_ack", "paper's", "cadic_ack"),
    ("paper", "paper-text, χ̂ predicted_ack", "re-tuned", "cadic_ack_rt"),
)
REFERENCE = "sisa"
PROFILE_LABEL = {"authors": "authors' profile", "paper": "paper-text (χ not used)"}  # the reference rows
FLOOR_PERCENT = 0.01  # the failure-fraction axis starts here (log scale); a 0 is drawn on it

COLUMNS = [
    ("column", "Column"),
    ("params", "CADIC parameters"),
    ("protocol", "Protocol"),
    ("episodes", "Episodes"),
    ("failed_cell", "Failed [95% CI]"),
    ("failing_cell", "Failing episodes"),
    ("per_failing_cell", "Failed/failing ep."),
    ("p99_cell", "99%"),
    ("p99.9_cell", "99.9%"),
    ("p99_ok_cell", "99% not failed"),
    ("p99.9_ok_cell", "99.9% not failed"),
    ("d_failed_cell", "Δ failed vs SISA [95% CI]"),
    ("d_p99_cell", "Δ 99% vs SISA [95% CI]"),
    ("ul_per", "UL PER"),
]
DATA_KEYS = [
    "profile",
    "column",
    "params",
    "protocol",
    "episodes",
    "failed_frac",
    "failed_lo",
    "failed_hi",
    "failing_episodes",
    "failed_per_failing_episode",
    "p99",
    "p99_lo",
    "p99_hi",
    "p99.9",
    "p99.9_above",
    "p99_ok",
    "p99.9_ok",
    "d_failed",
    "d_failed_lo",
    "d_failed_hi",
    "d_p99",
    "d_p99_lo",
    "d_p99_hi",
    "ul_per",
]


def _paired(plants: Mapping[str, np.ndarray], a: str, b: str, n_resamples: int) -> dict[str, float]:
    """Paired bootstrap (whole episodes) of a - b: failure fraction and 99% cost."""
    _, (ca, cb) = tables.paired_matrix(plants, [a, b])
    _, (fa, fb) = tables.paired_matrix(plants, [a, b], column="failed")
    out: dict[str, float] = {}
    for key, (ma, mb, stat) in {"d_failed": (fa, fb, np.mean), "d_p99": (ca, cb, 99.0)}.items():
        d, lo, hi = stats.paired_difference_ci(ma, mb, stat, n_resamples=n_resamples, seed=0)
        out[key], out[f"{key}_lo"], out[f"{key}_hi"] = float(d), float(lo), float(hi)
    return out


def summary_rows(runs: Mapping[str, Mapping], n_resamples: int = stats.DEFAULT_RESAMPLES) -> list[dict]:
    """One row per cell of :data:`CELLS` whose profile has a run (``runs``: profile -> load_run
    dict), then per profile SISA and Ideal for reference. Row keys: :data:`DATA_KEYS`."""
    rows: list[dict] = []
    for profile, run in runs.items():
        plants, frames = run["plants"], int(run["run"].get("frames", tables.DEFAULT_FRAMES))
        have = set(np.asarray(plants["protocol"]).tolist())
        cells = [c for c in CELLS if c[0] == profile and c[3] in have]
        extra = [(profile, PROFILE_LABEL.get(profile, profile), "-", p) for p in (REFERENCE, "ideal") if p in have]
        by_name = {
            r["protocol"]: r
            for r in tables.control_table(
                plants, frames, protocols=[c[3] for c in cells + extra], ci=True, n_resamples=n_resamples
            )
        }
        for prof, column, params, proto in cells + extra:
            row = dict(by_name[proto], profile=prof, column=column, params=params)
            if proto != REFERENCE and REFERENCE in have:
                row.update(_paired(plants, proto, REFERENCE, n_resamples))
            rows.append(row)
    return rows


def _interval(d: float, lo: float, hi: float, scale: float = 1.0, unit: str = "") -> tables.Cell:
    if d is None or math.isnan(d):
        return tables.Cell("-")
    fmt = lambda v: tables.format_value(scale * v, 3) + unit  # noqa: E731
    return tables.Cell(f"{fmt(d)} [{fmt(lo)}, {fmt(hi)}]")


def human_rows(rows: Sequence[Mapping]) -> list[dict]:
    """``rows`` with the cells of :data:`COLUMNS` (percent for fractions, pt for their differences)."""
    out = []
    for r in tables.headline_cells(rows):
        r["d_failed_cell"] = _interval(
            r.get("d_failed", math.nan), r.get("d_failed_lo", math.nan), r.get("d_failed_hi", math.nan), 100, " pt"
        )
        r["d_p99_cell"] = _interval(r.get("d_p99", math.nan), r.get("d_p99_lo", math.nan), r.get("d_p99_hi", math.nan))
        out.append(r)
    return out


def plot_failures(rows: Sequence[Mapping], path: Path) -> Path:
    """Each cell's failure fraction (%) with its 95% interval, SISA's per profile as a dashed band."""
    cells = [r for r in rows if r["params"] != "-"]
    fig, axes = new_figure(size=(9.0, 4.6))
    ax = axes[0, 0]
    x = np.arange(len(cells))
    for params, marker, colour in (("paper's", "o", "tab:green"), ("re-tuned", "s", "tab:olive")):
        idx = [i for i, r in enumerate(cells) if r["params"] == params]
        y = np.maximum([100 * cells[i]["failed_frac"] for i in idx], FLOOR_PERCENT)  # 0 drawn at the floor
        lo = np.minimum(np.maximum([100 * cells[i]["failed_lo"] for i in idx], FLOOR_PERCENT), y)
        hi = np.array([100 * cells[i]["failed_hi"] for i in idx])
        ax.errorbar(
            x[idx], y, yerr=[y - lo, hi - y], fmt=marker, color=colour, capsize=4, label=f"CADIC, {params} parameters"
        )
    for r in rows:
        if r["protocol"] == REFERENCE:
            span = [i for i, c in enumerate(cells) if c["profile"] == r["profile"]]
            if span:
                xs = [min(span) - 0.4, max(span) + 0.4]
                band = [max(100 * r["failed_lo"], FLOOR_PERCENT), max(100 * r["failed_hi"], FLOOR_PERCENT)]
                ax.fill_between(xs, *band, color="tab:red", alpha=0.15, lw=0)
                ax.plot(xs, [max(100 * r["failed_frac"], FLOOR_PERCENT)] * 2, "--", color="tab:red")
    ax.plot([], [], "--", color="tab:red", label="SISA (band: its 95% interval)")
    ax.set_yscale("log")
    ax.yaxis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}%"))
    ax.set_xticks(x, [f"{r['column']}\n{r['params']}" for r in cells], rotation=30, ha="right", fontsize=8)
    ax.set_ylim(bottom=FLOOR_PERCENT / 1.5)
    ax.set_ylabel(f"failed plants (log; 0 drawn at {FLOOR_PERCENT:g}%)")
    ax.set_title(f"Failure fraction at N = 15 ({cells[0]['episodes'] if cells else 0} episodes per cell)")
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8)
    return save(fig, path)


def build(runs: Mapping[str, Path], out: Path, n_resamples: int = stats.DEFAULT_RESAMPLES) -> Item:
    """Write the summary table, its figure and one cost CCDF per profile into ``out``."""
    from netsim.protocols.variants import cadic_variants  # registers the variants only when a summary is built

    cadic_variants.register()  # again after a test unregistered them: their labels and colours
    item = Item.start(out)
    loaded = {prof: tables.load_run(d) for prof, d in runs.items()}
    rows = summary_rows(loaded, n_resamples)
    md = write_table(item, "summary", human_rows(rows), COLUMNS)
    files.atomic_write(item.out / "summary.csv", tables.render(rows, DATA_KEYS, "csv", 10))  # numbers, not cells
    item.add(plot_failures(rows, item.out / "failures.png"))
    for prof, run in loaded.items():
        order = list(run["run"].get("protocols") or tables.protocols_in(run["plants"]))
        series = {display(p): v for p, v in tables.series(run["plants"], "cost", order).items()}
        n_ep = int(np.unique(run["plants"]["episode"]).size)
        item.add(
            plots.plot_cost_ccdf(
                series,
                item.out / f"cost_ccdf_{prof}.png",
                title=f"CCDF of the finite-horizon cost, N = 15, {prof} ({n_ep} episodes)",
            )
        )
    item.markdown = md
    return item.finish()


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        prog="python -m netsim.analysis.paper.estimators", description=__doc__.split("\n\n")[0]
    )
    ap.add_argument("--authors", type=Path, help="the authors'-profile run")
    ap.add_argument("--paper", type=Path, help="the paper-text run")
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--resamples", type=int, default=stats.DEFAULT_RESAMPLES)
    args = ap.parse_args(argv)
    runs = {p: d for p, d in (("authors", args.authors), ("paper", args.paper)) if d is not None}
    if not runs:
        ap.error("give --authors RUN and/or --paper RUN")
    item = build(runs, args.out, args.resamples)
    print(item.markdown)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
