"""Item 4: the 99% and 99.9% finite-horizon cost for N = 10, 15, 20, with paired CADIC comparisons."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

from netsim.analysis import tables
from netsim.analysis.figures import plots
from netsim.analysis.paper.common import CONTROL_COLS, PAIRED_COLS, Item, _fig, display, paired_rows, write_table

DENSITY_PAIRS = (
    ("cadic", "sisa"),
    ("cadic_m", "sisa"),
    ("cadic", "sisa_pc"),
    ("cadic", "seq_greedy"),
    ("cadic", "ideal"),
)


def item4_density(
    runs: Mapping[tuple[str, int], Path],
    out,
    n_resamples: int = 2000,
    rel: str = "",
    protocols: Sequence[str] | None = None,
) -> Item:
    """``runs[(profile, N)]``: all protocols at N subnetworks. 99% and 99.9% cost with bootstrap
    intervals per protocol, figure per profile, paired CADIC comparisons per N. ``protocols``: only
    these (e.g. the paper's eight of a run that also holds CADIC variants; default: the run's)."""
    item = Item.start(out)
    out = item.out
    rows, paired, figs = [], [], []
    for prof in dict.fromkeys(p for p, _ in runs):
        by_n = {}
        for (p, n), d in sorted(runs.items()):
            if p != prof:
                continue
            run = tables.load_run(d)
            if protocols is not None:  # only these: a filter of the plants (the protocol list orders only)
                ctrl = tables.control_table(run, ci=True, n_resamples=n_resamples, protocol=list(protocols))
            else:
                ctrl = tables.control_table(run, ci=True, n_resamples=n_resamples)
            by_n[n] = [dict(r, protocol=display(r["protocol"])) for r in ctrl]
            rows += [{"profile": prof, "n_subnets": n, **r} for r in ctrl]
            paired += paired_rows(run["plants"], DENSITY_PAIRS, n_resamples, profile=prof, n_subnets=n)
        eps = ", ".join(f"N = {n}: {rs[0]['episodes']}" for n, rs in by_n.items() if rs)
        f = item.add(
            plots.plot_percentiles_by_density(
                by_n, out / f"density_{prof}.png", title=f"99% and 99.9% finite-horizon cost vs density, {prof} profile"
            )
        )
        figs.append((prof, f.name, eps))
    cols = [("profile", "Profile"), ("n_subnets", "N")] + [c for c in CONTROL_COLS if c[0] != "profile"]
    md = write_table(item, "density", rows, cols)
    md_p = write_table(item, "density_paired", paired, [("profile", "Profile"), ("n_subnets", "N")] + PAIRED_COLS)
    lines = [
        "## Item 4: 99% and 99.9% finite-horizon cost for N = 10, 15, 20",
        "",
        "CADIC and CADIC (Modified) with the paper's N = 15 parameters at every density. Error bars: "
        "95% bootstrap intervals (episodes resampled).",
        "",
    ]
    for prof, fig_name, eps in figs:
        lines += [
            _fig(
                f"{rel}{fig_name}",
                f"99% (left) and 99.9% (right) finite-horizon cost vs N, {prof} profile (episodes: {eps}).",
            )
        ]
    lines += [
        md,
        "### Paired comparisons per density",
        "",
        md_p,
        "The paper: CADIC stays close to Ideal up to N = 20 at both percentiles while SISA and "
        "SISA+PC (at 99.9%, N = 15 and 20) and Seq Greedy degrade.",
        "",
    ]
    item.markdown = "\n".join(lines)
    return item.finish()
