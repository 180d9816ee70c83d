"""Item 1: the plants' response to the sensor inter-arrival time on a perfect channel (Ideal)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from netsim.analysis import tables
from netsim.analysis.figures import plots
from netsim.analysis.paper.common import Item, _errorbar, _fig, percentile_rows, write_table
from netsim.analysis.paper.reference import PAPER_INTERARRIVAL_MS


def interarrival_limit(rows: Sequence[Mapping], plant: int, factor: float | None = None) -> int:
    """The largest inter-arrival k (ms) such that every k' <= k, counted up from the shortest, has
    no failed plant (``failed_frac`` 0) and, if ``factor`` is given, a 99% cost (``p99``) within
    ``factor`` times that of the shortest. 0 if even the shortest fails."""
    pr = sorted((r for r in rows if r["plant"] == plant), key=lambda r: r["interarrival_ms"])
    if not pr:
        raise ValueError(f"no rows of plant {plant}")
    base = pr[0]["p99"]
    limit = 0
    for r in pr:
        if r["failed_frac"] == 0 and (factor is None or r["p99"] <= factor * base):
            limit = r["interarrival_ms"]
        else:
            break
    return limit


def item1_interarrival(runs: Mapping[tuple[int, int], Path], out, n_resamples: int = 2000, rel: str = "") -> Item:
    """``runs[(plant, k)]``: run dir of protocol ideal with sample period k frames (1 ms each),
    all plants of type ``plant``. Median and 99% finite-horizon cost vs k, both plants."""
    item = Item.start(out)
    out = item.out
    rows = []
    for (plant, k), d in sorted(runs.items()):
        run = tables.load_run(d)
        p = tables.select(run["plants"], protocol="ideal")
        row = {
            "plant": plant,
            "interarrival_ms": k,
            "episodes": int(np.unique(p["episode"]).size),
            "plants": int(p["cost"].size),
            "mean": float(np.mean(p["cost"])),
        }
        row.update(percentile_rows(p["cost"], p["episode"], (50.0, 99.0), n_resamples))
        row["failed_frac"] = float(np.mean(p["failed"]))
        rows.append(row)
    plants = [plant for plant in (1, 2) if any(r["plant"] == plant for r in rows)]
    stable = {plant: interarrival_limit(rows, plant) for plant in plants}
    knees = {plant: interarrival_limit(rows, plant, factor=2.0) for plant in plants}
    fig, axes = plots.new_figure(size=(7.5, 4.8))
    ax = axes[0, 0]
    colors = {1: "tab:blue", 2: "tab:orange"}
    for plant in (1, 2):
        pr = sorted((r for r in rows if r["plant"] == plant), key=lambda r: r["interarrival_ms"])
        if not pr:
            continue
        x = [r["interarrival_ms"] for r in pr]
        _errorbar(ax, x, pr, "p99", color=colors[plant], marker="o", linewidth=1.6, label=f"Plant {plant}: 99%")
        _errorbar(
            ax,
            x,
            pr,
            "p50",
            color=colors[plant],
            marker="s",
            linestyle="--",
            linewidth=1.2,
            label=f"Plant {plant}: median",
        )
    for plant, ms in PAPER_INTERARRIVAL_MS.items():
        ax.axvline(ms, color=colors[plant], linestyle=":", linewidth=1)
        ax.annotate(
            f"paper: Plant {plant} < {ms} ms",
            xy=(ms, 1.0),
            xycoords=("data", "axes fraction"),
            xytext=(3, -12),
            textcoords="offset points",
            fontsize=8,
            color=colors[plant],
        )
    ax.set_yscale("log")
    ax.set_xticks(sorted({r["interarrival_ms"] for r in rows}))
    ax.set_xlabel("Sensor inter-arrival time (ms)")
    ax.set_ylabel("Finite-horizon control cost")
    ax.set_title("Plant response to the inter-arrival time, perfect channel (Ideal)")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8, loc="lower right")
    item.add(plots.save(fig, out / "interarrival.png"))
    cols = [
        ("plant", "Plant"),
        ("interarrival_ms", "Inter-arrival (ms)"),
        ("episodes", "Episodes"),
        ("plants", "Plants"),
        ("p50", "Median"),
        ("p50_lo", "Median lo"),
        ("p50_hi", "Median hi"),
        ("p99", "99%"),
        ("p99_lo", "99% lo"),
        ("p99_hi", "99% hi"),
        ("mean", "Mean"),
        ("failed_frac", "Failed"),
    ]
    md = write_table(item, "interarrival", rows, cols)
    stable_text = "; ".join(f"Plant {p}: up to {k} ms" for p, k in stable.items())
    knee_text = "; ".join(f"Plant {p}: up to {k} ms" for p, k in knees.items())
    item.markdown = "\n".join(
        [
            "## Item 1: plant response to the sensor inter-arrival time (perfect channel)",
            "",
            "Protocol Ideal (every packet delivered), `control.sample_periods_frames: [k, k]` for k = 1..10 "
            "frames of 1 ms, all plants of one type (`control.plant1_probability` 1 for Plant 1, 0 for Plant 2). "
            "Median and 99% of the finite-horizon cost with 95% bootstrap intervals (episodes resampled).",
            "",
            _fig(
                f"{rel}interarrival.png",
                "Finite-horizon cost vs sensor inter-arrival time (median dashed, "
                "99% solid); dotted lines: the paper's requirements.",
            ),
            md,
            f"Largest inter-arrival, counted up from 1 ms, at which no plant fails (|θ| or |x| beyond the "
            f"failure limits): {stable_text}. A stricter reading, the 99% cost also within twice its 1 ms "
            f'value: {knee_text}. The paper (Figure "interarrival"): Plant 1 needs closed-loop control '
            f"at least every {PAPER_INTERARRIVAL_MS[1]} ms, Plant 2 at least every {PAPER_INTERARRIVAL_MS[2]} ms.",
            "",
        ]
    )
    return item.finish()
