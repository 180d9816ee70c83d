"""Item 6: the execution cost (sensing, signalling messages and bits per allocation period) counted
from the message trace, beside the paper's formulas."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

from netsim.analysis import protocol_info, tables
from netsim.analysis.figures import plots
from netsim.analysis.overhead import overhead_rows
from netsim.analysis.paper.common import Item, _fig, display, write_table
from netsim.analysis.paper.reference import COMPUTE
from netsim.core import results


def _close(measured: float, formula: float) -> bool:
    return abs(measured - formula) <= 1e-6 * max(1.0, abs(formula))


COLUMNS = [  # of execution_cost.csv/.md, in order (the headers repeat "Paper")
    ("profile", "Profile"),
    ("n_subnets", "N"),
    ("protocol", "Protocol"),
    ("period", "Period (frames)"),
    ("sensing_per_subnet", "Sensing/subnet"),
    ("paper_sensing_per_subnet", "Paper"),
    ("sensing_total", "Sensing total"),
    ("paper_sensing_total", "Paper"),
    ("sensing_per_s", "Sensing/s (all subnets)"),
    ("signalling_per_subnet", "Signalling/subnet"),
    ("signalling_total", "Signalling total"),
    ("paper_signalling_total", "Paper"),
    ("signalling_per_s", "Signalling/s (all subnets)"),
    ("bits_per_subnet", "Signalling bits/subnet"),
    ("bits_total", "Signalling bits total"),
    ("params_msgs_per_episode", "One-off PARAMS msgs/episode"),
    ("compute", "Paper: compute"),
    ("matches_paper", "Counts = paper"),
]

PROFILE_STYLE = {  # measured: profile -> (marker, filled, line), drawn under the formula
    "authors": ("o", True, "-"),
    "paper": ("s", False, "none"),
}


def execution_cost_figure(rows, path) -> Path:
    """Sensing operations and signalling messages per allocation period vs N (two panels, symlog y):
    the counts of ``rows`` (as written to execution_cost.csv: ``profile``, ``n_subnets``,
    ``protocol``, ``sensing_total``, ``paper_sensing_total``, ``signalling_total``,
    ``paper_signalling_total``) per protocol colour and profile marker, and the paper's formula as a
    dotted line with black crosses drawn above them (they coincide where the counts match); one
    legend right of the panels."""
    from matplotlib.lines import Line2D

    fig, axes = plots.new_figure(1, 2, size=(12.5, 4.4))
    panels = (
        (axes[0, 0], "sensing_total", "paper_sensing_total", "Sensing operations per period (all subnetworks)"),
        (axes[0, 1], "signalling_total", "paper_signalling_total", "Signalling messages per period"),
    )
    shown = protocol_info.coordinating(list(dict.fromkeys(r["protocol"] for r in rows)))
    colours = {proto: plots.protocol_color(display(proto), i) for i, proto in enumerate(shown)}
    for ax, key, pkey, title in panels:
        for i, proto in enumerate(shown):
            c = colours[proto]
            # a small offset per protocol so that equal counts (CADIC and Seq Greedy sense L) all show
            dx = 0.25 * (i - (len(shown) - 1) / 2)
            formula: dict[int, float] = {}
            for prof, (marker, filled, line) in PROFILE_STYLE.items():
                pr = sorted(
                    (r for r in rows if r["protocol"] == proto and r["profile"] == prof), key=lambda r: r["n_subnets"]
                )
                formula |= {int(r["n_subnets"]): float(r[pkey]) for r in pr}
                ax.plot(
                    [r["n_subnets"] + dx for r in pr],
                    [r[key] for r in pr],
                    marker=marker,
                    linestyle=line,
                    color=c,
                    markerfacecolor=c if filled else "none",
                    markersize=6 if filled else 8,
                    markeredgewidth=1.4,
                    linewidth=1.2,
                    zorder=2 if filled else 3,
                )
            ns = sorted(formula)
            ax.plot(
                [n + dx for n in ns],
                [formula[n] for n in ns],
                linestyle=":",
                color=c,
                linewidth=1.6,
                marker="x",
                markersize=6,
                markeredgecolor="black",
                zorder=4,
            )
        ax.set_yscale("symlog", linthresh=1)
        ax.set_xticks(sorted({r["n_subnets"] for r in rows}))
        ax.set_xlabel("Number of subnetworks N")
        ax.set_title(title, fontsize=10)
        ax.grid(True, which="both", alpha=0.3)
    axes[0, 0].set_ylabel("Count per allocation period")
    handles = [Line2D([], [], color=colours[p], linewidth=3, label=display(p)) for p in shown]
    handles += [
        Line2D([], [], color="0.3", marker="o", linestyle="-", label="counted, authors' profile"),
        Line2D([], [], color="0.3", marker="s", mfc="none", linestyle="none", label="counted, paper profile"),
        Line2D([], [], color="0.3", linestyle=":", marker="x", markeredgecolor="black", label="paper's formula"),
    ]
    fig.legend(handles=handles, loc="outside right upper", fontsize=8)
    return plots.save(fig, path)


def redraw(directory) -> Path:
    """Redraw ``directory/execution_cost.png`` from its execution_cost.csv (e.g. the published item in
    docs/reproduction/, whose runs are not kept): columns by position, as :data:`COLUMNS`."""
    import csv

    path = Path(directory) / "execution_cost.csv"
    with path.open(encoding="utf-8") as fh:
        lines = list(csv.reader(fh))[1:]
    keys = [k for k, _ in COLUMNS]
    numeric = {"n_subnets", "sensing_total", "paper_sensing_total", "signalling_total", "paper_signalling_total"}
    rows = [{k: (float(v) if k in numeric else v) for k, v in zip(keys, line)} for line in lines]
    for r in rows:
        r["n_subnets"] = int(r["n_subnets"])
    return execution_cost_figure(rows, Path(directory) / "execution_cost.png")


def item6_execution_cost(
    runs: Mapping[tuple[str, int], Path], out, rel: str = "", protocols: Sequence[str] | None = None
) -> Item:
    """Sensing operations, signalling messages and bits per allocation period, per subnetwork and
    in total, counted from the message trace, beside the paper's formulas. ``protocols``: only these
    (e.g. the paper's eight of a run that also holds CADIC variants; default: every one of a run)."""
    item = Item.start(out)
    out = item.out
    rows = []
    for (prof, n), d in sorted(runs.items()):
        run = tables.load_run(d)
        scenario = results.read_scenario(d)
        for r in overhead_rows(run, scenario):
            if not protocol_info.coordinating([r["protocol"]]) or (protocols and r["protocol"] not in protocols):
                continue
            period = r["period"]
            frames = run["run"]["frames"]
            bits_period = r["signalling_bits_per_episode"] * period / frames
            sens_meas = r["sensing_per_subnet_period"]
            sig_meas = r["signalling_per_period"]
            rows.append(
                {
                    "profile": prof,
                    "n_subnets": n,
                    "protocol": r["protocol"],
                    "period": period,
                    "sensing_per_subnet": sens_meas,
                    "paper_sensing_per_subnet": r["paper_sensing"],
                    "sensing_total": sens_meas * n,
                    "paper_sensing_total": r["paper_sensing"] * n,
                    "sensing_per_s": r["sensing_per_s"],
                    "signalling_per_subnet": sig_meas / n,
                    "signalling_total": sig_meas,
                    "paper_signalling_total": r["paper_signalling"],
                    "signalling_per_s": r["signalling_per_s"],
                    "bits_per_subnet": bits_period / n,
                    "bits_total": bits_period,
                    "params_msgs_per_episode": (r.get("PARAMS_per_episode", 0) or 0),
                    "compute": COMPUTE.get(r["protocol"], ""),
                    "matches_paper": bool(
                        _close(sens_meas, r["paper_sensing"]) and _close(sig_meas, r["paper_signalling"])
                    ),
                }
            )
    md = write_table(item, "execution_cost", rows, COLUMNS)
    item.add(execution_cost_figure(rows, out / "execution_cost.png"))
    item.markdown = "\n".join(
        [
            "## Item 6: execution cost counted from the message trace",
            "",
            "Per allocation period (10 frames for SISA, SISA+PC and Seq Greedy, 1 frame for CADIC), counted "
            "from the messages the runs exchanged (`costs.parquet`), beside the paper's formulas "
            "(each protocol class's `paper_cost`): sensing L (CADIC, Seq Greedy) and L(N−1) (SISA) per subnetwork; "
            "signalling 0 (CADIC), N (Seq Greedy) and LN²+N (SISA) in total. CADIC's one-off PARAMS messages "
            "(the policy sent once per episode) are excluded from the per-period counts and listed apart.",
            "",
            _fig(
                f"{rel}execution_cost.png",
                "Sensing operations and signalling messages per allocation period vs N "
                "(circles and squares: counted on the authors' and the paper profile; dotted with crosses, drawn "
                "on top: the paper's formulas; symlog axis).",
            ),
            md,
        ]
    )
    return item.finish()
