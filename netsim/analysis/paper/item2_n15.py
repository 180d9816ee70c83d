"""Item 2: CCDFs of the finite-horizon cost and of the per-plant BLER at N = 15, the control table and
the paired comparisons, with CADIC re-tuned on the paper profile."""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np

from netsim.analysis import tables
from netsim.analysis.figures import plots
from netsim.analysis.paper.common import (
    CONTROL_COLS,
    PAIRED_COLS,
    Item,
    _fig,
    _fmt_params,
    display,
    merge_plants,
    paired_rows,
    write_table,
)
from netsim.analysis.paper.reference import MIN_POWER_DBM, P_MAX_DBM


def lowest_power_dbm(k0: float, k1: float, p_max_dbm: float = P_MAX_DBM) -> float:
    """CADIC's transmit power at χ = 0, the least it ever uses (χ >= 0), in dBm."""
    from netsim.protocols.cadic import power_policy

    return p_max_dbm + 10.0 * math.log10(float(power_policy(np.zeros(1), 1.0, k0, k1)[0]))


N15_PAIRS = (
    ("cadic", "sisa"),
    ("cadic_m", "sisa"),
    ("cadic", "sisa_pc"),
    ("cadic", "seq_greedy"),
    ("cadic", "ideal"),
    ("cadic_m", "cadic"),
    ("cadic (re-tuned)", "cadic"),
    ("cadic (re-tuned)", "sisa"),
)


def _profile_plants(profile: Mapping) -> tuple[dict, list[str], int]:
    """Merge a profile's runs: ``profile = {"run": dir, "protocols": [...], "extra": [(dir, {old: new})]}``
    (``protocols``, optional: only these of the base run; an extra run keeps only the protocols it renames)."""
    base = tables.load_run(profile["run"])
    order = list(base["run"].get("protocols") or tables.protocols_in(base["plants"]))
    keep = profile.get("protocols")
    if keep is not None:
        order = [p for p in order if p in keep]
    parts = [(base["plants"], None if keep is None else {p: p for p in order})]
    for d, rename in profile.get("extra", ()):
        parts.append((tables.load_run(d)["plants"], rename))
        order += [v for v in rename.values() if v not in order]
    return merge_plants(parts), order, int(base["run"].get("frames", tables.DEFAULT_FRAMES))


def item2_n15(
    profiles: Mapping[str, Mapping],
    out,
    n_resamples: int = 2000,
    rel: str = "",
    retuned: Mapping | None = None,
    pareto: str | None = None,
) -> Item:
    """CCDF of the finite-horizon cost and of the per-plant UL/DL BLER at N = 15, one figure of
    each per profile (``{"authors": {"run": dir}, "paper": {"run": dir, "extra": [...]}}``), the
    control table with bootstrap intervals and the paired comparisons."""
    item = Item.start(out)
    out = item.out
    control, paired, figs = [], [], []
    for prof, spec in profiles.items():
        plants, order, frames = _profile_plants(spec)
        n_ep = int(np.unique(plants["episode"]).size)
        costs = {display(p): v for p, v in tables.series(plants, "cost", order).items()}
        f1 = item.add(
            plots.plot_cost_ccdf(
                costs,
                out / f"cost_ccdf_{prof}.png",
                title=f"CCDF of the finite-horizon cost, N = 15, {prof} profile ({n_ep} episodes)",
            )
        )
        ul = {display(p): v for p, v in tables.bler_series(plants, "ul", order).items()}
        dl = {display(p): v for p, v in tables.bler_series(plants, "dl", order).items()}
        f2 = item.add(
            plots.plot_bler_ccdf(
                ul, dl, out / f"bler_ccdf_{prof}.png", title=f"CCDF of the per-plant BLER, N = 15, {prof} profile"
            )
        )
        figs.append((prof, f1.name, f2.name, n_ep))
        for r in tables.control_table(plants, frames, protocols=order, ci=True, n_resamples=n_resamples):
            control.append({"profile": prof, **r})
        paired += paired_rows(plants, N15_PAIRS, n_resamples, profile=prof)
    md_c = write_table(item, "n15_control", control, CONTROL_COLS)
    md_p = write_table(item, "n15_paired", paired, [("profile", "Profile")] + PAIRED_COLS)
    lines = ["## Item 2: CCDF of the finite-horizon cost and of the BLER at N = 15", ""]
    if retuned:
        lines += [
            "`cadic (re-tuned)`: CADIC on the paper profile with the parameters `netsim tune` chose on "
            f"paper-n15 ({_fmt_params(retuned)} for k0, k1, z1, z2); the others use the paper's 0.49, 16, "
            "100, 186. CADIC (Modified) is not re-tuned.",
            "",
        ]
        floor_dbm = lowest_power_dbm(retuned["k0"], retuned["k1"])
        if floor_dbm >= MIN_POWER_DBM:
            lines += [
                f"With these parameters the policy's lowest power (at χ = 0) is {floor_dbm:.1f} dBm, "
                f"above CADIC (Modified)'s {MIN_POWER_DBM:g} dBm no-transmission level, so CADIC "
                "(Modified) re-tuned would coincide with CADIC re-tuned.",
                "",
            ]
        if pareto:
            lines += [
                _fig(
                    pareto,
                    "The re-tuning on paper-n15: every trial's mean and maximum cost, the "
                    "Pareto front and the chosen trial (netsim tune).",
                )
            ]
    for prof, name1, name2, n_ep in figs:
        lines += [
            f"### {prof} profile ({n_ep} episodes)",
            "",
            _fig(
                f"{rel}{name1}",
                f"CCDF of the finite-horizon cost, N = 15, {prof} profile; dashed lines: the 99% and 99.9% levels.",
            ),
            _fig(
                f"{rel}{name2}",
                f"CCDF of the per-plant UL and DL BLER, N = 15, {prof} profile "
                "(plants with BLER 0 count but are not drawn on the log axis).",
            ),
        ]
    lines += [
        "### Control cost and packet error rates",
        "",
        "Pooled packet error rate per attempt; 95% bootstrap intervals of the percentiles (episodes resampled).",
        "",
        md_c,
        "### Paired comparisons (common episodes)",
        "",
        "Δ = percentile of A minus that of B over the same episodes; 95% paired bootstrap interval; "
        "`n.s.`: the interval contains 0. The paper: CADIC at or below SISA, SISA+PC and Seq Greedy, "
        "comparable to Ideal up to the 99.9th percentile.",
        "",
        md_p,
    ]
    item.markdown = "\n".join(lines)
    return item.finish()
