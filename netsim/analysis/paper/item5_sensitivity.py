"""Item 5: sensitivity of the tuned parameters to the density (train N x execution N)."""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from netsim.analysis import tables
from netsim.analysis.figures import plots
from netsim.analysis.paper.common import Item, _ci_text, _fig, _fmt_params, _groups, percentile_rows, write_table
from netsim.analysis.paper.reference import PAPER_PARAMS, PAPER_SENSITIVITY


def item5_sensitivity(
    cells: Mapping[tuple[int, int], Path | tuple[Path, str]],
    params: Mapping[int, Mapping],
    out,
    n_resamples: int = 2000,
    rel: str = "",
    reference: Mapping[int, Path] | None = None,
    chosen: Mapping[int, str] | None = None,
    pareto: Mapping[int, str] | None = None,
) -> Item:
    """``cells[(train N, test N)]``: runs of cadic at test N with the parameters tuned at train N
    (``params[train N]``), each a run directory (its ``cadic``) or (run directory, protocol): one run
    of a test N may hold every train N's parameters as CADIC variants (netsim/protocols/variants/cadic_variants.py).
    ``reference[test N]``: runs with the paper's parameters (a row "paper params"). 99.9% cost with
    bootstrap intervals; the paper's table beside."""
    item = Item.start(out)
    out = item.out
    long_rows, values, cis = [], {}, {}

    def cell(d):
        d, protocol = d if isinstance(d, tuple) else (d, "cadic")
        p = tables.select(tables.load_run(d)["plants"], protocol=protocol)
        return percentile_rows(p["cost"], p["episode"], (99.0, 99.9), n_resamples), int(np.unique(p["episode"]).size)

    for (tr, te), d in sorted(cells.items()):
        r, e = cell(d)
        values[(tr, te)] = r["p99.9"]
        cis[(tr, te)] = (r["p99.9_lo"], r["p99.9_hi"])
        long_rows.append(
            {
                "train_n": tr,
                "test_n": te,
                "params": _fmt_params(params[tr]),
                "episodes": e,
                **r,
                "paper_p99.9": PAPER_SENSITIVITY.get(tr, (None, {}))[1].get(te, math.nan),
            }
        )
    ref_vals = {}
    for te, d in sorted((reference or {}).items()):
        r, e = cell(d)
        ref_vals[te] = (r["p99.9"], r["p99.9_lo"], r["p99.9_hi"])
        long_rows.append(
            {
                "train_n": "paper",
                "test_n": te,
                "params": _fmt_params(PAPER_PARAMS),
                "episodes": e,
                **r,
                "paper_p99.9": PAPER_SENSITIVITY[15][1].get(te, math.nan),
            }
        )
    grid = tables.sensitivity_table(values, {tr: [p["k0"], p["k1"], *p["thresholds"]] for tr, p in params.items()})
    for row in grid:  # the intervals beside the values
        tr = row["train N"]
        row["params"] = _fmt_params(params[tr])
        for key in list(row):
            if key.startswith("test N="):
                te = int(key.split("=")[1])
                if (tr, te) in cis:
                    row[key] = _ci_text(values[(tr, te)], *cis[(tr, te)])
    if ref_vals:
        row = {"train N": "paper's parameters", "params": _fmt_params(PAPER_PARAMS)}
        for te, (v, lo, hi) in ref_vals.items():
            row[f"test N={te}"] = _ci_text(v, lo, hi)
        grid.append(row)
    paper_grid = [
        {"train N": tr, "params": ", ".join(f"{v:g}" for v in pp), **{f"test N={te}": v for te, v in vals.items()}}
        for tr, (pp, vals) in PAPER_SENSITIVITY.items()
    ]
    md_grid = write_table(item, "sensitivity", grid)
    cols = [
        ("train_n", "Train N"),
        ("test_n", "Execution N"),
        ("params", "k0, k1, z1, z2"),
        ("episodes", "Episodes"),
        ("p99", "99%"),
        ("p99_lo", "99% lo"),
        ("p99_hi", "99% hi"),
        ("p99.9", "99.9%"),
        ("p99.9_lo", "99.9% lo"),
        ("p99.9_hi", "99.9% hi"),
        ("paper_p99.9", "Paper 99.9%"),
    ]
    write_table(item, "sensitivity_long", long_rows, cols)
    md_paper = write_table(item, "sensitivity_paper", paper_grid)
    trains = sorted({k[0] for k in cells})
    tests = sorted({k[1] for k in cells})
    fig, axes = plots.new_figure(size=(6.8, 4.6))
    ax = axes[0, 0]
    m = np.array([[values.get((tr, te), math.nan) for te in tests] for tr in trains])
    im = ax.imshow(m, cmap="viridis_r", aspect="auto")
    for i, tr in enumerate(trains):
        for j, te in enumerate(tests):
            v = m[i, j]
            lo, hi = cis.get((tr, te), (math.nan, math.nan))
            txt = tables.format_value(v, 4) + (f"\n[{lo:.3g}, {hi:.3g}]" if np.isfinite(lo) else "")
            ax.text(
                j,
                i,
                txt,
                ha="center",
                va="center",
                fontsize=9,
                color="white" if np.isfinite(v) and v > np.nanmean(m) else "black",
            )
    ax.set_xticks(range(len(tests)), [f"{te}" for te in tests])
    ax.set_yticks(range(len(trains)), [f"{tr}\n({_fmt_params(params[tr])})" for tr in trains], fontsize=8)
    ax.set_xlabel("Execution N")
    ax.set_ylabel("Train N (k0, k1, z1, z2)")
    ax.set_title("CADIC 99.9% finite-horizon cost, authors profile")
    fig.colorbar(im, ax=ax, label="99.9% cost")
    item.add(plots.save(fig, out / "sensitivity.png"))
    keyed = {tr: tuple([p["k0"], p["k1"], *p["thresholds"]]) for tr, p in params.items()}
    same = [sorted(g) for g in _groups(keyed) if len(g) > 1]
    rule = ""
    if same:
        rule = (
            "The tunings at "
            + "; ".join(" and ".join(f"N = {n}" for n in g) for g in same)
            + " chose the same parameters (with few trials the choice is often a start-up trial, and the "
            "start-up trials come from the same sampler seed at every N). "
        )
    if chosen:
        rule += (
            "Parameters per training density: " + "; ".join(f"N = {tr}: {c}" for tr, c in sorted(chosen.items())) + ". "
        )
    item.markdown = "\n".join(
        [
            "## Item 5: sensitivity of the tuned parameters to the density (train N × execution N)",
            "",
            "CADIC tuned with `netsim tune` on the authors profile at N = 10, 15 and 20, each parameter set "
            "executed at N = 10, 15 and 20. "
            + rule
            + 'As the paper ("we consider parameters that minimize the mean finite-horizon control costs"), '
            "the trial with the lowest mean cost is used. Cells: 99.9% cost [95% bootstrap interval].",
            "",
            _fig(
                f"{rel}sensitivity.png", "99.9% finite-horizon cost of CADIC, train N (rows) × execution N (columns)."
            ),
            md_grid,
            'The paper\'s Table "sensitivity" (99.9% cost; parameters k0, k1, z1, z2):',
            "",
            md_paper,
            "Details with 99% and intervals: `sensitivity_long.csv`."
            + (
                ""
                if not pareto
                else " Tuning trials and Pareto fronts: "
                + ", ".join(f"[N = {n}]({link})" for n, link in sorted(pareto.items()))
                + "."
            ),
            "",
        ]
    )
    return item.finish()
