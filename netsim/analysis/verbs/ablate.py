"""The tables of ``netsim ablate`` (:mod:`netsim.studies.ablate` runs the variants): per variant x protocol
the median, 99% and 99.9% finite-horizon cost with cluster-bootstrap intervals (whole episodes
resampled) and the packet error rates; per variant CADIC (and CADIC (Modified)) against SISA at the
99% and 99.9% cost, paired on the common episodes (:func:`netsim.analysis.stats.paired_difference_ci`), with
the order, its significance and whether it changed relative to the baseline (the first variant, A).

A variant here is anything with ``name`` (its run directory under ``out``) and ``description``; a
result (for :func:`markdown` and :func:`write_tables`) has ``out, a, b, components, variants,
protocols, cost_rows, ranking_rows``, as :class:`netsim.studies.ablate.AblationResult`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from netsim.analysis import tails
from netsim.core import files, results
from netsim.core.errors import UserError

# CADIC variants compared with SISA in the ranking table (those that were run).
RANKED_PAIRS = (("cadic", "sisa"), ("cadic_m", "sisa"))
CSV_DIGITS = 10  # significant digits of the numbers in the written CSV files
RANK_QUANTILES = ((99.0, "p99", "99%"), (99.9, "p99.9", "99.9%"))


def fmt_value(v) -> str:
    """A scenario value as the tables show it: ``true``/``false``, ``[a, b]``, else ``str``."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, list):
        return "[" + ", ".join(fmt_value(x) for x in v) + "]"
    return str(v)


def _load(directory: Path) -> dict:
    from netsim.analysis import tables

    if not (directory / results.PLANTS).exists():
        raise UserError(f"{directory}: no {results.PLANTS} (the variant's run did not finish)")
    return tables.load_run(directory)


def cost_rows(
    out: Path, vs: Sequence, protocols: Sequence[str], confidence: float = 0.95, n_resamples: int = 2000
) -> list[dict]:
    """One row per variant x protocol: ``variant, switched, protocol, episodes, mean, median,
    median_lo/hi, p99, p99_lo/hi, p99.9, p99.9_lo/hi, ul_per, dl_per``, and the tail of
    :func:`netsim.analysis.tails.tail_stats` (``failed_frac`` with its interval, failing episodes, failed
    plants per failing episode, the percentiles over the plants that did not fail, plants above each)."""
    from netsim.analysis import stats, tables

    rows = []
    for v in vs:
        run = _load(Path(out) / v.name)
        ctrl = {
            r["protocol"]: r
            for r in tables.control_table(
                run, protocols=list(protocols), ci=True, confidence=confidence, n_resamples=n_resamples
            )
        }
        plants = run["plants"]
        for p in protocols:
            if p not in ctrl:
                continue
            r = ctrl[p]
            m = np.asarray(plants["protocol"]) == p
            cost = np.asarray(plants["cost"], float)[m]
            ep = np.asarray(plants["episode"])[m]
            mlo = mhi = math.nan
            if np.unique(ep).size >= 2 and not np.isnan(cost).any():
                _, mlo, mhi = stats.percentile_ci(
                    cost, 50.0, confidence=confidence, n_resamples=n_resamples, seed=0, groups=ep
                )
            rows.append(
                {
                    "variant": v.name,
                    "switched": v.description,
                    "protocol": p,
                    "episodes": r["episodes"],
                    "mean": r["mean"],
                    "median": r["median"],
                    "median_lo": float(mlo),
                    "median_hi": float(mhi),
                    "p99": r["p99"],
                    "p99_lo": r["p99_lo"],
                    "p99_hi": r["p99_hi"],
                    "p99.9": r["p99.9"],
                    "p99.9_lo": r["p99.9_lo"],
                    "p99.9_hi": r["p99.9_hi"],
                    "ul_per": r["ul_per"],
                    "dl_per": r["dl_per"],
                    **{k: r[k] for k in TAIL_KEYS},
                }
            )
    return rows


TAIL_KEYS = ("failed_frac", "failed_lo", "failed_hi", *tails.CLUSTER_AND_OK_KEYS)


def _order(a: str, b: str, d: float) -> str:
    if math.isnan(d):
        return "n/a"
    if d == 0:
        return f"{a} = {b}"
    return f"{a} < {b}" if d < 0 else f"{b} < {a}"


def _significant(lo: float, hi: float) -> bool:
    return bool(lo > 0 or hi < 0)


def _change(base: dict | None, row: dict, key: str) -> str:
    """How the order at one quantile compares with the baseline's: ``no`` (same order, same
    significance), ``no (now significant)`` / ``no (no longer significant)``, ``reversed`` (the order
    flips and both orders are significant), ``changed (now significant)`` (it differs from a baseline
    order that was not significant, and is) or ``changed (n.s.)`` (it differs and is not
    significant)."""
    if base is None or math.isnan(row[f"diff_{key}"]) or math.isnan(base[f"diff_{key}"]):
        return "n/a"
    sig, bsig = row[f"sig_{key}"], base[f"sig_{key}"]
    if row[f"order_{key}"] == base[f"order_{key}"]:
        if sig == bsig:
            return "no"
        return "no (now significant)" if sig else "no (no longer significant)"
    if sig and bsig:
        return "reversed"
    return "changed (now significant)" if sig else "changed (n.s.)"


def ranking_rows(
    out: Path,
    vs: Sequence,
    protocols: Sequence[str],
    confidence: float = 0.95,
    n_resamples: int = 2000,
    baseline: str | None = None,
) -> list[dict]:
    """Per variant and ranked pair (CADIC vs SISA, CADIC (Modified) vs SISA, those that were run): the
    99% and 99.9% costs of both, the paired bootstrap interval of their difference on the common
    episodes (whole episodes resampled, the same world for both protocols), the order, whether it is
    significant (interval excludes 0) and whether it changed relative to the baseline variant
    (``baseline``, default the first of ``vs``)."""
    from netsim.analysis import stats, tables

    pairs = [(x, y) for x, y in RANKED_PAIRS if x in protocols and y in protocols]
    if baseline is None:
        baseline = vs[0].name if vs else ""
    rows: list[dict] = []
    base: dict[tuple[str, str], dict] = {}
    for v in vs:
        if not pairs:
            break
        plants = _load(Path(out) / v.name)["plants"]
        for x, y in pairs:
            eps, (mx, my) = tables.paired_matrix(plants, [x, y])
            row: dict = {"variant": v.name, "pair": f"{x} vs {y}", "episodes": int(eps.size)}
            for q, key, _ in RANK_QUANTILES:
                if eps.size >= 2 and np.isfinite(mx).all() and np.isfinite(my).all():
                    d, lo, hi = stats.paired_difference_ci(
                        mx, my, stat=q, confidence=confidence, n_resamples=n_resamples, seed=0
                    )
                    vx, vy = float(np.percentile(mx, q)), float(np.percentile(my, q))
                else:
                    d = lo = hi = vx = vy = math.nan
                sig = _significant(lo, hi) if not math.isnan(lo) else False
                row.update(
                    {
                        f"{x}_{key}": vx,
                        f"{y}_{key}": vy,
                        f"diff_{key}": d,
                        f"diff_{key}_lo": lo,
                        f"diff_{key}_hi": hi,
                        f"order_{key}": _order(x, y, d),
                        f"sig_{key}": sig,
                    }
                )
            if v.name == baseline:
                base[(x, y)] = row
            for _, key, _ in RANK_QUANTILES:
                row[f"change_{key}"] = "(baseline)" if v.name == baseline else _change(base.get((x, y)), row, key)
            row["_x"], row["_y"] = x, y
            rows.append(row)
    return rows


def _ci(lo: float, hi: float) -> str:
    from netsim.analysis.tables import format_value

    if math.isnan(lo) and math.isnan(hi):
        return ""
    return f"[{format_value(lo)}, {format_value(hi)}]"


def _cost_columns(fmt: str, confidence: float) -> list[tuple[str, str]]:
    if fmt == "csv":
        keys = [
            "variant",
            "switched",
            "protocol",
            "episodes",
            "mean",
            "median",
            "median_lo",
            "median_hi",
            "p99",
            "p99_lo",
            "p99_hi",
            "p99.9",
            "p99.9_lo",
            "p99.9_hi",
            "ul_per",
            "dl_per",
            *TAIL_KEYS,
        ]
        return [(k, k) for k in keys]
    pct = f"{100 * confidence:g}%"
    return [
        ("variant", "Variant"),
        ("protocol", "Protocol"),
        ("episodes", "Episodes"),
        ("failed_cell", f"Failed [{pct} CI]"),
        ("failing_cell", "Failing episodes"),
        ("per_failing_cell", "Failed/failing ep."),
        ("median", "Median"),
        ("median_ci", f"Median {pct} CI"),
        ("p99_cell", "99%"),
        ("p99_ci", f"99% {pct} CI"),
        ("p99.9_cell", "99.9%"),
        ("p99.9_ci", f"99.9% {pct} CI"),
        ("p99_ok_cell", "99% not failed"),
        ("p99.9_ok_cell", "99.9% not failed"),
        ("ul_per", "UL PER"),
        ("dl_per", "DL PER"),
    ]


def render_costs(rows: Sequence[dict], fmt: str, confidence: float = 0.95, digits: int = 4) -> str:
    from netsim.analysis.tables import headline_cells, render

    cols = _cost_columns(fmt, confidence)
    if fmt != "csv":
        rows = [
            dict(
                r,
                median_ci=_ci(r["median_lo"], r["median_hi"]),
                p99_ci=_ci(r["p99_lo"], r["p99_hi"]),
                **{"p99.9_ci": _ci(r["p99.9_lo"], r["p99.9_hi"])},
            )
            for r in headline_cells(rows)
        ]
    return render(rows, cols, fmt, digits)


def render_ranking(rows: Sequence[dict], fmt: str, confidence: float = 0.95, digits: int = 4) -> str:
    from netsim.analysis.tables import render

    if not rows:
        return ""
    pct = f"{100 * confidence:g}%"
    if fmt == "csv":
        flat = []
        for r in rows:
            x, y = r["_x"], r["_y"]
            f = {"variant": r["variant"], "pair": r["pair"], "episodes": r["episodes"]}
            for _, key, _ in RANK_QUANTILES:
                f.update(
                    {
                        f"a_{key}": r[f"{x}_{key}"],
                        f"b_{key}": r[f"{y}_{key}"],
                        f"diff_{key}": r[f"diff_{key}"],
                        f"diff_{key}_lo": r[f"diff_{key}_lo"],
                        f"diff_{key}_hi": r[f"diff_{key}_hi"],
                        f"order_{key}": r[f"order_{key}"],
                        f"significant_{key}": r[f"sig_{key}"],
                        f"change_{key}": r[f"change_{key}"],
                    }
                )
            flat.append(f)
        return render(flat, None, "csv", digits)
    disp = []
    cols: list = [("variant", "Variant"), ("pair", "Pair")]
    for _, key, label in RANK_QUANTILES:
        cols += [
            (f"diff_{key}", f"Δ{label}"),
            (f"ci_{key}", f"Δ{label} {pct} CI"),
            (f"rank_{key}", f"Order at {label}"),
            (f"change_{key}", "Changed vs A"),
        ]
    for r in rows:
        d = {"variant": r["variant"], "pair": r["pair"]}
        for _, key, _ in RANK_QUANTILES:
            d[f"diff_{key}"] = r[f"diff_{key}"]
            d[f"ci_{key}"] = _ci(r[f"diff_{key}_lo"], r[f"diff_{key}_hi"])
            d[f"rank_{key}"] = r[f"order_{key}"] + ("" if r[f"sig_{key}"] else " (n.s.)")
            d[f"change_{key}"] = r[f"change_{key}"]
        disp.append(d)
    return render(disp, cols, fmt, digits)


def markdown(result, confidence: float = 0.95) -> str:
    """ablation.md: the components, the cost table and the ranking table."""
    a, b = result.a, result.b
    lines = [
        f"# Ablation: {a.name} → {b.name}",
        "",
        f"{result.variants[0].scenario.episodes} paired episodes (seed {a.seed}, episodes 0.."
        f"{result.variants[0].scenario.episodes - 1}) x {a.frames} frames per variant; "
        f"protocols: {', '.join(result.protocols)}.",
        "",
        "## Components (A → B)",
        "",
    ]
    for c in result.components:
        lines.append(
            f"- **{c.name}**: "
            + ", ".join(f"`{k}` {fmt_value(va)} → {fmt_value(vb)}" for k, (va, vb) in c.changes.items())
        )
    lines += [
        "",
        "Variants: `baseline` is A; `<component>` is A with that component switched to B's values; "
        "`all` switches every component (B's model on A's run settings).",
        "",
        "## Finite-horizon control cost and packet error rate",
        "",
        f"Intervals: {100 * confidence:g}% percentile bootstrap, whole episodes resampled.",
        "",
        render_costs(result.cost_rows, "markdown", confidence),
    ]
    if result.ranking_rows:
        lines += [
            "## CADIC against SISA",
            "",
            f"Δ = cost of the first protocol minus the second's on the common episodes; interval: "
            f"{100 * confidence:g}% paired bootstrap (episodes resampled for both at once). "
            "`(n.s.)`: the interval contains 0. *Changed vs A*: `reversed` when the order flips "
            "with both orders significant.",
            "",
            render_ranking(result.ranking_rows, "markdown", confidence),
        ]
    else:
        lines += ["(No CADIC/SISA pair among the protocols: no ranking table.)", ""]
    return "\n".join(lines)


def write_tables(result, confidence: float = 0.95) -> None:
    """ablation.csv, ablation_ranking.csv (when there is a ranked pair) and ablation.md in ``result.out``."""
    out = result.out
    files.atomic_write(out / "ablation.csv", render_costs(result.cost_rows, "csv", confidence, CSV_DIGITS))
    if result.ranking_rows:
        files.atomic_write(
            out / "ablation_ranking.csv", render_ranking(result.ranking_rows, "csv", confidence, CSV_DIGITS)
        )
    files.atomic_write(out / "ablation.md", markdown(result, confidence))
