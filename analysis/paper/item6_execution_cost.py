"""Item 6: the execution cost (sensing, signalling messages and bits per allocation period) counted
from the message trace, beside the paper's formulas."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

from analysis import plots, protocol_info, tables
from analysis.overhead import overhead_rows
from analysis.paper.common import Item, _fig, display, write_table
from analysis.paper.reference import COMPUTE


def _close(measured: float, formula: float) -> bool:
    return abs(measured - formula) <= 1e-6 * max(1.0, abs(formula))


def item6_execution_cost(runs: Mapping[tuple[str, int], Path], out, rel: str = "") -> Item:
    """Sensing operations, signalling messages and bits per allocation period, per subnetwork and
    in total, counted from the message trace, beside the paper's formulas."""
    import yaml

    item = Item.start(out)
    out = item.out
    rows = []
    for (prof, n), d in sorted(runs.items()):
        run = tables.load_run(d)
        scenario = yaml.safe_load((Path(d) / "scenario.yaml").read_text()) or {}
        for r in overhead_rows(run, scenario):
            if not protocol_info.coordinating([r["protocol"]]):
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
    cols = [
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
    md = write_table(item, "execution_cost", rows, cols)
    fig, axes = plots.new_figure(1, 2, size=(11, 4.4))
    panels = (
        (axes[0, 0], "sensing_total", "paper_sensing_total", "Sensing operations per period (all subnetworks)"),
        (axes[0, 1], "signalling_total", "paper_signalling_total", "Signalling messages per period"),
    )
    shown = protocol_info.coordinating(list(dict.fromkeys(r["protocol"] for r in rows)))
    for ax, key, pkey, title in panels:
        for i, proto in enumerate(shown):
            for prof, ls in (("authors", "-"), ("paper", "--")):
                pr = sorted(
                    (r for r in rows if r["protocol"] == proto and r["profile"] == prof), key=lambda r: r["n_subnets"]
                )
                if not pr:
                    continue
                c = plots.protocol_color(display(proto), i)
                # a small offset per protocol so that equal counts (CADIC and Seq Greedy sense L) all show
                x = [r["n_subnets"] + 0.25 * (i - 2) for r in pr]
                ax.plot(
                    x,
                    [r[key] for r in pr],
                    marker="o",
                    linestyle="none" if prof == "paper" else ls,
                    color=c,
                    markersize=7 if prof == "authors" else 4,
                    label=f"{display(proto)} ({prof})" if prof == "authors" else None,
                )
                if prof == "authors":
                    ax.plot(x, [r[pkey] for r in pr], linestyle=":", color=c, linewidth=1.2)
        ax.set_yscale("symlog", linthresh=1)
        ax.set_xticks(sorted({r["n_subnets"] for r in rows}))
        ax.set_xlabel("Number of subnetworks N")
        ax.set_title(title, fontsize=10)
        ax.grid(True, which="both", alpha=0.3)
    axes[0, 0].set_ylabel("Count per allocation period")
    axes[0, 0].legend(fontsize=7, title="markers: measured; dotted: paper formula", title_fontsize=7)
    item.add(plots.save(fig, out / "execution_cost.png"))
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
                "(markers: counted; dotted: the paper's formulas; symlog axis).",
            ),
            md,
        ]
    )
    return item.finish()
