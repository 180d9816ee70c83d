"""Item 7: the sub-band usage balance and the UL transmissions relative to SISA."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from netsim.analysis import protocol_info, tables
from netsim.analysis.figures import plots
from netsim.analysis.paper.common import Item, _fig, display, write_table
from netsim.analysis.paper.reference import PAPER_SPREAD_MAX, PAPER_TX_REL_CADIC_M
from netsim.core import results


def subband_shares(usage: Mapping[str, np.ndarray], protocol: str) -> tuple[np.ndarray, np.ndarray]:
    """``(shares (L,), per-episode counts (E, L))``: the share of all UL sub-band transmissions of
    ``protocol`` that went to each sub-band (pooled over episodes)."""
    proto = np.asarray(usage["protocol"])
    m = proto == protocol
    ep = np.asarray(usage["episode"])[m]
    sb = np.asarray(usage["subband"])[m]
    tx = np.asarray(usage["ul_tx"], float)[m]
    eps = np.unique(ep)
    L = int(np.asarray(usage["subband"]).max()) + 1
    mat = np.zeros((eps.size, L))
    np.add.at(mat, (np.searchsorted(eps, ep), sb), tx)
    total = mat.sum()
    shares = mat.sum(axis=0) / total if total > 0 else np.full(L, math.nan)
    return shares, mat


def share_spread_ci(
    counts: np.ndarray, n_resamples: int = 2000, seed: int = 0, confidence: float = 0.95
) -> tuple[float, float, float]:
    """Most-used minus least-used sub-band share of pooled ``counts`` (E, L), with a percentile
    bootstrap interval over episodes: ``(estimate, low, high)``."""
    c = np.asarray(counts, float)

    def spread(m: np.ndarray) -> np.ndarray:
        s = m.sum(axis=-2)
        s = s / s.sum(axis=-1, keepdims=True)
        return s.max(axis=-1) - s.min(axis=-1)

    est = float(spread(c))
    if c.shape[0] < 2:
        return est, math.nan, math.nan
    rng = np.random.default_rng(seed)
    idx = rng.integers(0, c.shape[0], size=(n_resamples, c.shape[0]))
    boot = spread(c[idx])
    a = (1 - confidence) / 2
    return est, float(np.quantile(boot, a)), float(np.quantile(boot, 1 - a))


def usage_figure(
    share_plot: Mapping[tuple[str, str], np.ndarray], tx_rows: Sequence[Mapping], path, n_usage: str = ""
) -> Path:
    """Left: each sub-band's share (%) of the UL sub-band transmissions, ``share_plot[(profile,
    protocol)]`` (L,), one group of bars per key; right: the UL transmission frames relative to SISA
    (``tx_rows``: ``profile``, ``n_subnets``, ``protocol``, ``tx_rel``) vs N. ``n_usage`` names the
    N of the usage runs in the title. Both legends right of their panels (they cover no bar)."""
    L = max((len(s) for s in share_plot.values()), default=0)
    fig, axes = plots.new_figure(1, 2, size=(14.5, 4.8), gridspec_kw={"width_ratios": [1.6, 1]})
    ax = axes[0, 0]
    keys = [k for k in share_plot if k[1] in ("cadic", "cadic_m", "random", "seq_greedy", "sisa", "sisa_pc")]
    width = 0.8 / max(L, 1)
    for k in range(L):
        ax.bar(
            np.arange(len(keys)) + (k - (L - 1) / 2) * width,
            [100 * share_plot[key][k] for key in keys],
            width,
            label=f"sub-band {k}",
        )
    if L:
        ax.axhline(100 / L, color="0.3", linestyle="--", linewidth=1, label=f"equal share {100 / L:.1f}%")
    labels = [f"{protocol_info.short_name(p)}\n{prof}" for prof, p in keys]
    ax.set_xticks(range(len(keys)), labels, fontsize=8, rotation=35, ha="right", rotation_mode="anchor")
    ax.set_ylabel("Share of UL sub-band transmissions (%)")
    ax.set_title("Sub-band usage" + (f" at N = {n_usage}" if n_usage else ""), fontsize=10)
    plots.legend_outside(ax, "right", fontsize=7)  # inside, it hid the last bars (issue #17)
    ax.grid(True, axis="y", alpha=0.3)
    ax = axes[0, 1]
    combos = sorted({(r["profile"], r["protocol"]) for r in tx_rows if r["protocol"] != "sisa"})
    for i, (prof, proto) in enumerate(combos):
        pr = sorted(
            (r for r in tx_rows if (r["profile"], r["protocol"]) == (prof, proto)), key=lambda r: r["n_subnets"]
        )
        ax.plot(
            [r["n_subnets"] for r in pr],
            [100 * r["tx_rel"] for r in pr],
            marker="o",
            linestyle="-" if prof == "authors" else "--",
            color=plots.protocol_color(display(proto), i),
            label=f"{display(proto)} ({prof})",
        )
    tx_paper = 100 * PAPER_TX_REL_CADIC_M
    ax.axhline(tx_paper, color="0.3", linestyle=":", linewidth=1)
    ax.annotate(
        f"paper: CADIC (Modified) ≈ {tx_paper:.0f}%",
        xy=(0.5, tx_paper),
        xycoords=("axes fraction", "data"),
        xytext=(0, -3),
        textcoords="offset points",
        ha="center",
        va="top",
        fontsize=8,
        color="0.3",
    )
    ax.set_xticks(sorted({r["n_subnets"] for r in tx_rows}))
    ax.set_xlabel("Number of subnetworks N")
    ax.set_ylabel("UL transmissions relative to SISA (%)")
    ax.set_title("Transmission frames relative to SISA", fontsize=10)
    plots.legend_outside(ax, "right", fontsize=7)
    ax.grid(True, alpha=0.3)
    return plots.save(fig, path)


def redraw(directory) -> Path:
    """Redraw ``directory/usage.png`` from its subband_usage.csv and tx_relative.csv (e.g. the
    published item in docs/reproduction/, whose runs are not kept)."""
    import csv

    d = Path(directory)
    with (d / "subband_usage.csv").open(encoding="utf-8") as fh:
        usage = list(csv.DictReader(fh))
    with (d / "tx_relative.csv").open(encoding="utf-8") as fh:
        tx = list(csv.DictReader(fh))
    bands = [k for k in usage[0] if k.startswith("Sub-band ")] if usage else []
    shares = {(r["Profile"], r["Protocol"]): np.array([float(r[b]) for b in bands]) for r in usage}
    tx_rows = [
        {
            "profile": r["Profile"],
            "n_subnets": int(r["N"]),
            "protocol": r["Protocol"],
            "tx_rel": float(r["Relative to SISA"]),
        }
        for r in tx
    ]
    n_usage = ", ".join(sorted({r["N"] for r in usage}, key=int))
    return usage_figure(shares, tx_rows, d / "usage.png", n_usage)


def item7_usage(
    usage_runs: Mapping[str, Path], tx_runs: Mapping[tuple[str, int], Path], out, n_resamples: int = 2000, rel: str = ""
) -> Item:
    """``usage_runs[profile]``: the N = 20 run (usage.parquet); ``tx_runs[(profile, N)]``: runs
    for the UL transmissions of CADIC and CADIC (Modified) relative to SISA."""
    item = Item.start(out)
    out = item.out
    usage_rows = []
    share_plot = {}
    for prof, d in usage_runs.items():
        usage = tables.read_columns(Path(d) / results.USAGE)
        n = int(tables.load_run(d)["run"]["n_subnets"])
        for proto in tables.protocols_in(usage):
            shares, mat = subband_shares(usage, proto)
            if not np.isfinite(shares).all():
                continue
            est, lo, hi = share_spread_ci(mat, n_resamples)
            usage_rows.append(
                {
                    "profile": prof,
                    "n_subnets": n,
                    "protocol": proto,
                    "episodes": mat.shape[0],
                    **{f"share_{k}": float(s) for k, s in enumerate(shares)},
                    "spread": est,
                    "spread_lo": lo,
                    "spread_hi": hi,
                    "below_3pct": bool(est < PAPER_SPREAD_MAX),
                }
            )
            share_plot[(prof, proto)] = shares
    tx_rows = []
    for (prof, n), d in sorted(tx_runs.items()):
        run = tables.load_run(d)
        ctrl = tables.control_table(run, reference="sisa")
        for r in ctrl:
            if r["protocol"] in ("cadic", "cadic_m", "sisa"):
                tx_rows.append(
                    {
                        "profile": prof,
                        "n_subnets": n,
                        "protocol": r["protocol"],
                        "tx_frac": r["tx_frac"],
                        "tx_rel": r["tx_rel"],
                    }
                )
    L = max((len(s) for s in share_plot.values()), default=0)
    tx_paper = 100 * PAPER_TX_REL_CADIC_M
    n_usage = ", ".join(map(str, sorted({r["n_subnets"] for r in usage_rows})))
    item.add(usage_figure(share_plot, tx_rows, out / "usage.png", n_usage))
    ucols = (
        [("profile", "Profile"), ("n_subnets", "N"), ("protocol", "Protocol"), ("episodes", "Episodes")]
        + [(f"share_{k}", f"Sub-band {k}") for k in range(L)]
        + [
            ("spread", "Most − least"),
            ("spread_lo", "lo"),
            ("spread_hi", "hi"),
            ("below_3pct", f"< {100 * PAPER_SPREAD_MAX:g}%"),
        ]
    )
    md_u = write_table(item, "subband_usage", usage_rows, ucols)
    md_t = write_table(
        item,
        "tx_relative",
        tx_rows,
        [
            ("profile", "Profile"),
            ("n_subnets", "N"),
            ("protocol", "Protocol"),
            ("tx_frac", "Tx frac"),
            ("tx_rel", "Relative to SISA"),
        ],
    )
    cad = [r for r in usage_rows if r["protocol"] == "cadic"]
    cm = [r for r in tx_rows if r["protocol"] == "cadic_m"]
    summary = "; ".join(
        f"CADIC {r['profile']}: {100 * r['spread']:.2f} percentage points "
        f"[{100 * r['spread_lo']:.2f}, {100 * r['spread_hi']:.2f}]"
        for r in cad
    )
    summary_t = "; ".join(f"{r['profile']} N = {r['n_subnets']}: {100 * r['tx_rel']:.0f}%" for r in cm)
    item.markdown = "\n".join(
        [
            "## Item 7: sub-band usage balance and transmissions relative to SISA",
            "",
            _fig(
                f"{rel}usage.png",
                "Left: share of each sub-band among the UL sub-band transmissions at N = 20. "
                "Right: frames with a UL transmission relative to SISA.",
            ),
            "Share of the UL sub-band transmissions (`usage.parquet`, pooled over episodes), most-used minus "
            "least-used share with a 95% bootstrap interval over episodes (the paper: "
            f"< {100 * PAPER_SPREAD_MAX:g}% for CADIC at N = 20). "
            f"{summary}.",
            "",
            md_u,
            'Frames with a UL transmission (`tx_frames`) relative to SISA (`control_table(reference="sisa")`; '
            f"the paper: CADIC (Modified) about {tx_paper:.0f}%). CADIC (Modified): {summary_t}.",
            "",
            md_t,
        ]
    )
    return item.finish()
