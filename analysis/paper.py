"""The paper's Main Results, item by item, from finished netsim result directories.

Each ``item*`` builder reads run directories (``netsim run``), tuning directories (``netsim tune``)
or an ablation directory (``netsim ablate``), writes its PNG figures and its tables (CSV and a
Markdown rendering of each) into ``out`` and returns an :class:`Item`: the files it wrote and a
Markdown section for ``report.md`` (also written to ``out/section.md``, so a report can be stitched
again without recomputing anything). Nothing here runs the simulator.

Conventions: percentiles are numpy's linear ones (``analysis.stats``); their intervals are
percentile-bootstrap intervals resampling whole episodes (the subnetworks of an episode share one
world); comparisons between protocols are paired on common episodes (common random numbers:
every protocol, and every run of the same scenario seed, sees the same worlds) with
:func:`analysis.stats.paired_difference_ci`.

The paper (goal-oriented-interference-coordination.tex) is quoted for the numbers it reports, in
columns or lines marked "paper", beside ours; none of ours is taken from it.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Mapping, Sequence

import numpy as np

from . import plots, stats, tables

__all__ = [
    "Item",
    "DISPLAY",
    "display",
    "write_table",
    "merge_plants",
    "percentile_rows",
    "paired_rows",
    "subband_shares",
    "share_spread_ci",
    "plant_frames",
    "pick_trace_subnet",
    "interarrival_limit",
    "lowest_power_dbm",
    "read_params",
    "params_min_mean",
    "item1_interarrival",
    "item2_n15",
    "item3_cadic",
    "item4_density",
    "item5_sensitivity",
    "item6_execution_cost",
    "item7_usage",
    "ablation_section",
]

# Names as in the paper's figures.
DISPLAY = {
    "ideal": "Ideal", "fp": "FP", "random": "Random", "seq_greedy": "Seq Greedy", "sisa": "SISA",
    "sisa_pc": "SISA+PC", "cadic": "CADIC (Proposed)", "cadic_m": "CADIC (Modified)",
}
SHORT = {"ideal": "Ideal", "fp": "FP", "random": "Random", "seq_greedy": "Seq G.", "sisa": "SISA",
         "sisa_pc": "SISA+PC", "cadic": "CADIC-P", "cadic_m": "CADIC-M"}  # the paper's density figure
RETUNED = " (re-tuned)"
PAPER_PARAMS = {"k0": 0.49, "k1": 16.0, "thresholds": [100.0, 186.0]}
# Table "sensitivity" of the paper: train N -> (k0, k1, z1, z2) and 99.9% cost at execution N.
PAPER_SENSITIVITY = {
    10: ((0.4, 20, 96, 146), {10: 17.00, 15: 17.60, 20: 18.10}),
    15: ((0.49, 16, 100, 186), {10: 17.04, 15: 17.64, 20: 20.74}),
    20: ((0.66, 14, 130, 246), {10: 17.60, 15: 17.00, 20: 18.00}),
}
P_MAX_DBM, MIN_POWER_DBM = 0.0, -25.0  # the paper's table; CADIC (Modified)'s muting level
PERCENTILES = ((99.0, "p99", "99%"), (99.9, "p99.9", "99.9%"))


def lowest_power_dbm(k0: float, k1: float, p_max_dbm: float = P_MAX_DBM) -> float:
    """CADIC's transmit power at χ = 0, the least it ever uses (χ >= 0), in dBm."""
    from protocols.cadic import power_policy

    return p_max_dbm + 10.0 * math.log10(float(power_policy(np.zeros(1), 1.0, k0, k1)[0]))


def display(name: str) -> str:
    """The paper's name of a protocol key; ``"cadic (re-tuned)"`` -> ``"CADIC (Proposed, re-tuned)"``."""
    if name.endswith(RETUNED):
        base = DISPLAY.get(name[: -len(RETUNED)], name[: -len(RETUNED)])
        return base[:-1] + ", re-tuned)" if base.endswith(")") else base + RETUNED
    return DISPLAY.get(name, name)


@dataclass
class Item:
    """What a builder produced: files (relative to its ``out``), the report section."""

    out: Path
    files: list[str] = field(default_factory=list)
    markdown: str = ""

    @classmethod
    def start(cls, out) -> "Item":
        """An empty item writing into ``out`` (created)."""
        out = Path(out)
        out.mkdir(parents=True, exist_ok=True)
        return cls(out)

    def add(self, path: Path) -> Path:
        self.files.append(Path(path).relative_to(self.out).as_posix())
        return Path(path)

    def finish(self) -> "Item":
        (self.out / "section.md").write_text(self.markdown)
        return self


# ---------------------------------------------------------------------------------------------
# Small helpers (tested in tests/test_reproduce.py)
# ---------------------------------------------------------------------------------------------

def write_table(item: Item, stem: str, rows: Sequence[Mapping], columns=None, digits: int = 4) -> str:
    """``stem.csv`` (10 significant digits) and ``stem.md``; returns the Markdown text."""
    csv_text = tables.render(rows, columns, "csv", 10)
    md = tables.render(rows, columns, "markdown", digits)
    item.add(item.out / f"{stem}.csv").write_text(csv_text)
    item.add(item.out / f"{stem}.md").write_text(md)
    return md


def merge_plants(parts: Sequence[tuple[Mapping[str, np.ndarray], Mapping[str, str] | None]]
                 ) -> dict[str, np.ndarray]:
    """Concatenate plants column tables, renaming protocols (``{old: new}``; ``None`` keeps all).
    With a mapping only the protocols it names are kept."""
    cols: dict[str, list[np.ndarray]] = {}
    for plants, rename in parts:
        proto = np.asarray(plants["protocol"])
        keep = np.ones(proto.size, bool) if rename is None else np.isin(proto, list(rename))
        for k, v in plants.items():
            v = np.asarray(v)[keep]
            if k == "protocol" and rename is not None:
                v = np.array([rename[p] for p in v.tolist()], dtype=str)
            cols.setdefault(k, []).append(v)
    out = {}
    for k, vs in cols.items():
        if vs and vs[0].dtype.kind in "US":
            out[k] = np.concatenate([np.asarray(v, dtype=str) for v in vs])
        else:
            out[k] = np.concatenate(vs)
    return out


def percentile_rows(values, groups, qs=(50.0, 99.0), n_resamples: int = 2000, seed: int = 0) -> dict:
    """``{"p50": .., "p50_lo": .., "p50_hi": .., "p99": ..}``: percentiles with bootstrap CIs
    resampling whole groups (episodes) when the groups are of equal size, values otherwise."""
    v = np.asarray(values, float)
    g = np.asarray(groups)
    _, counts = np.unique(g, return_counts=True)
    clustered = counts.size >= 2 and np.all(counts == counts[0])
    out: dict = {}
    if v.size >= 2:
        est, lo, hi = stats.percentile_ci(v, list(qs), n_resamples=n_resamples, seed=seed,
                                          groups=g if clustered else None)
    else:
        est = np.atleast_1d(stats.percentile(v, list(qs)))
        lo = hi = np.full(len(qs), math.nan)
    for q, e, a, b in zip(qs, np.atleast_1d(est), np.atleast_1d(lo), np.atleast_1d(hi)):
        key = f"p{q:g}"
        out[key], out[f"{key}_lo"], out[f"{key}_hi"] = float(e), float(a), float(b)
    return out


def paired_rows(plants: Mapping[str, np.ndarray], pairs: Sequence[tuple[str, str]],
                n_resamples: int = 2000, seed: int = 0, **extra) -> list[dict]:
    """Paired bootstrap of ``P_q(a) - P_q(b)`` at 99% and 99.9% on the common episodes of each
    pair present in ``plants``; rows carry ``extra`` first (e.g. profile, N)."""
    have = set(np.asarray(plants["protocol"]).tolist())
    rows = []
    for a, b in pairs:
        if a not in have or b not in have:
            continue
        eps, (ma, mb) = tables.paired_matrix(plants, [a, b])
        row = dict(extra, a=a, b=b, episodes=int(eps.size))
        for q, key, _ in PERCENTILES:
            if eps.size >= 2:
                d, lo, hi = stats.paired_difference_ci(ma, mb, q, n_resamples=n_resamples, seed=seed)
            else:
                d = float(np.percentile(ma, q) - np.percentile(mb, q)) if eps.size else math.nan
                lo = hi = math.nan
            row[f"a_{key}"] = float(np.percentile(ma, q)) if eps.size else math.nan
            row[f"b_{key}"] = float(np.percentile(mb, q)) if eps.size else math.nan
            row[f"diff_{key}"], row[f"diff_{key}_lo"], row[f"diff_{key}_hi"] = d, lo, hi
            row[f"verdict_{key}"] = _verdict(a, b, lo, hi)
        rows.append(row)
    return rows


def _verdict(a: str, b: str, lo: float, hi: float) -> str:
    if not (np.isfinite(lo) and np.isfinite(hi)):
        return "n/a"
    if hi < 0:
        return f"{a} lower"
    if lo > 0:
        return f"{b} lower"
    return "n.s."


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


def share_spread_ci(counts: np.ndarray, n_resamples: int = 2000, seed: int = 0,
                    confidence: float = 0.95) -> tuple[float, float, float]:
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


def plant_frames(trace: Mapping[str, np.ndarray], plant_trace: Mapping[str, np.ndarray],
                 subnet: int, frames: int, protocol: str = "cadic", lane: int = 0) -> dict[str, np.ndarray]:
    """Per-frame series of one plant from a ``--trace`` run: ``frame, cost`` (instantaneous, from
    plant_trace.parquet), ``power_dbm``, ``n_subbands`` (of the frame's UL_DATA transmission, NaN
    without one) and ``ul_ok`` (1 delivered, 0 lost, NaN no UL attempt) from trace.parquet."""
    f = np.arange(frames)
    cost = np.full(frames, np.nan)
    pt = plant_trace
    m = ((np.asarray(pt["protocol"]) == protocol) & (np.asarray(pt["lane"]) == lane)
         & (np.asarray(pt["subnet"]) == subnet))
    fr = np.asarray(pt["frame"])[m]
    ok = fr < frames
    cost[fr[ok]] = np.asarray(pt["cost"], float)[m][ok]
    power = np.full(frames, np.nan)
    nsb = np.full(frames, np.nan)
    ul_ok = np.full(frames, np.nan)
    t = trace
    m = ((np.asarray(t["protocol"]) == protocol) & (np.asarray(t["lane"]) == lane)
         & (np.asarray(t["subnet"]) == subnet) & (np.asarray(t["kind"]) == "UL_DATA"))
    ev = np.asarray(t["event"])[m]
    tf = np.asarray(t["frame"])[m]
    pw = np.asarray(t["power_dbm"], float)[m]
    sbs = np.asarray(t["subbands"])[m]
    oks = np.asarray(t["ok"])[m]
    for e, fr_, p, s, o in zip(ev, tf, pw, sbs, oks):
        if not 0 <= fr_ < frames:
            continue
        if e == "tx":
            power[fr_] = p
            nsb[fr_] = str(s).count("1")
        elif e in ("rx", "drop"):
            good = 1.0 if (e == "rx" and (o is None or bool(o))) else 0.0
            # several UL messages in one frame: the frame counts as delivered if any got through
            ul_ok[fr_] = good if np.isnan(ul_ok[fr_]) else max(ul_ok[fr_], good)
    return {"frame": f, "cost": cost, "power_dbm": power, "n_subbands": nsb, "ul_ok": ul_ok}


def pick_trace_subnet(trace: Mapping[str, np.ndarray], plant_trace: Mapping[str, np.ndarray],
                      n_subnets: int, frames: int, protocol: str = "cadic", lane: int = 0) -> int:
    """The plant whose trace shows CADIC at work best: the most distinct sub-band counts used,
    then the widest spread of its UL power (10th to 90th percentile, dB), then the highest peak
    instantaneous cost; lowest index on ties."""
    best, key = 0, None
    for n in range(n_subnets):
        s = plant_frames(trace, plant_trace, n, frames, protocol, lane)
        sb = s["n_subbands"][np.isfinite(s["n_subbands"])]
        pw = s["power_dbm"][np.isfinite(s["power_dbm"])]
        c = s["cost"][np.isfinite(s["cost"])]
        k = (np.unique(sb).size, float(np.percentile(pw, 90) - np.percentile(pw, 10)) if pw.size else 0.0,
             float(c.max()) if c.size else 0.0)
        if key is None or k > key:
            best, key = n, k
    return best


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


def read_params(path) -> dict:
    """k0, k1, thresholds from a flat dotted-key YAML (best.yaml of ``netsim tune``)."""
    import yaml

    data = yaml.safe_load(Path(path).read_text()) or {}
    return {"k0": float(data["protocol.cadic.k0"]), "k1": float(data["protocol.cadic.k1"]),
            "thresholds": [float(z) for z in data["protocol.cadic.thresholds"]]}


def params_min_mean(trials_csv) -> tuple[int, dict]:
    """The finished trial of a ``netsim tune`` trials.csv with the lowest mean cost (the paper's
    choice for its sensitivity table): ``(trial number, params)``."""
    with open(trials_csv, newline="") as fh:
        rows = list(csv.DictReader(fh))
    if not rows:
        raise ValueError(f"{trials_csv}: no finished trial")
    best = min(rows, key=lambda r: (float(r["mean_cost"]), int(r["number"])))
    zs = sorted((k for k in best if k.startswith("z") and k[1:].isdigit()), key=lambda k: int(k[1:]))
    return int(best["number"]), {"k0": float(best["k0"]), "k1": float(best["k1"]),
                                 "thresholds": [float(best[z]) for z in zs]}


def _groups(values: Mapping) -> list[list]:
    """Keys grouped by equal value."""
    out: dict = {}
    for k, v in values.items():
        out.setdefault(v, []).append(k)
    return list(out.values())


def _fmt_params(p: Mapping) -> str:
    return ", ".join(f"{v:.3g}" for v in [p["k0"], p["k1"], *p["thresholds"]])


# ---------------------------------------------------------------------------------------------
# Figures of our own (the shared ones are in analysis.plots)
# ---------------------------------------------------------------------------------------------

def _errorbar(ax, x, rows, key, **kw):
    y = np.array([r[key] for r in rows], float)
    lo = np.array([r.get(f"{key}_lo", math.nan) for r in rows], float)
    hi = np.array([r.get(f"{key}_hi", math.nan) for r in rows], float)
    err = np.vstack([np.nan_to_num(y - lo), np.nan_to_num(hi - y)]).clip(0)
    ax.errorbar(x, y, yerr=err, capsize=3, **kw)


def _fig(md_path: str, caption: str) -> str:
    return f"![{caption}]({md_path})\n\n*{caption}*\n"


def _ci_text(v, lo, hi, digits: int = 4) -> str:
    f = tables.format_value
    if not (np.isfinite(lo) and np.isfinite(hi)):
        return f(v, digits)
    return f"{f(v, digits)} [{f(lo, digits)}, {f(hi, digits)}]"


# ---------------------------------------------------------------------------------------------
# Item 1: plant response to the sensor inter-arrival time, perfect channel
# ---------------------------------------------------------------------------------------------

def item1_interarrival(runs: Mapping[tuple[int, int], Path], out, n_resamples: int = 2000,
                       rel: str = "") -> Item:
    """``runs[(plant, k)]``: run dir of protocol ideal with sample period k frames (1 ms each),
    all plants of type ``plant``. Median and 99% finite-horizon cost vs k, both plants."""
    item = Item.start(out)
    out = item.out
    rows = []
    for (plant, k), d in sorted(runs.items()):
        run = tables.load_run(d)
        p = tables.select(run["plants"], protocol="ideal")
        row = {"plant": plant, "interarrival_ms": k, "episodes": int(np.unique(p["episode"]).size),
               "plants": int(p["cost"].size), "mean": float(np.mean(p["cost"]))}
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
        _errorbar(ax, x, pr, "p99", color=colors[plant], marker="o", linewidth=1.6,
                  label=f"Plant {plant}: 99%")
        _errorbar(ax, x, pr, "p50", color=colors[plant], marker="s", linestyle="--", linewidth=1.2,
                  label=f"Plant {plant}: median")
    for ms, plant in ((2, 1), (4, 2)):
        ax.axvline(ms, color=colors[plant], linestyle=":", linewidth=1)
        ax.annotate(f"paper: Plant {plant} < {ms} ms", xy=(ms, 1.0), xycoords=("data", "axes fraction"),
                    xytext=(3, -12), textcoords="offset points", fontsize=8, color=colors[plant])
    ax.set_yscale("log")
    ax.set_xticks(sorted({r["interarrival_ms"] for r in rows}))
    ax.set_xlabel("Sensor inter-arrival time (ms)")
    ax.set_ylabel("Finite-horizon control cost")
    ax.set_title("Plant response to the inter-arrival time, perfect channel (Ideal)")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8, loc="lower right")
    item.add(plots.save(fig, out / "interarrival.png"))
    cols = [("plant", "Plant"), ("interarrival_ms", "Inter-arrival (ms)"), ("episodes", "Episodes"),
            ("plants", "Plants"), ("p50", "Median"), ("p50_lo", "Median lo"), ("p50_hi", "Median hi"),
            ("p99", "99%"), ("p99_lo", "99% lo"), ("p99_hi", "99% hi"), ("mean", "Mean"),
            ("failed_frac", "Failed")]
    md = write_table(item, "interarrival", rows, cols)
    stable_text = "; ".join(f"Plant {p}: up to {k} ms" for p, k in stable.items())
    knee_text = "; ".join(f"Plant {p}: up to {k} ms" for p, k in knees.items())
    item.markdown = "\n".join([
        "## Item 1: plant response to the sensor inter-arrival time (perfect channel)", "",
        "Protocol Ideal (every packet delivered), `control.sample_periods_frames: [k, k]` for k = 1..10 "
        "frames of 1 ms, all plants of one type (`control.plant1_probability` 1 for Plant 1, 0 for Plant 2). "
        "Median and 99% of the finite-horizon cost with 95% bootstrap intervals (episodes resampled).", "",
        _fig(f"{rel}interarrival.png", "Finite-horizon cost vs sensor inter-arrival time (median dashed, "
             "99% solid); dotted lines: the paper's requirements."),
        md,
        f"Largest inter-arrival, counted up from 1 ms, at which no plant fails (|θ| or |x| beyond the "
        f"failure limits): {stable_text}. A stricter reading, the 99% cost also within twice its 1 ms "
        f"value: {knee_text}. The paper (Figure \"interarrival\"): Plant 1 needs closed-loop control "
        "at least every 2 ms, Plant 2 at least every 4 ms.", ""])
    return item.finish()


# ---------------------------------------------------------------------------------------------
# Item 2: CCDFs of the cost and of the BLER at N = 15
# ---------------------------------------------------------------------------------------------

N15_PAIRS = (("cadic", "sisa"), ("cadic_m", "sisa"), ("cadic", "sisa_pc"), ("cadic", "seq_greedy"),
             ("cadic", "ideal"), ("cadic_m", "cadic"), ("cadic (re-tuned)", "cadic"),
             ("cadic (re-tuned)", "sisa"), ("cadic_m (re-tuned)", "cadic_m"))

CONTROL_COLS = [("profile", "Profile"), ("protocol", "Protocol"), ("episodes", "Episodes"),
                ("median", "Median"), ("p99", "99%"), ("p99_lo", "99% lo"), ("p99_hi", "99% hi"),
                ("p99.9", "99.9%"), ("p99.9_lo", "99.9% lo"), ("p99.9_hi", "99.9% hi"),
                ("mean", "Mean"), ("failed_frac", "Failed"), ("ul_per", "UL PER"),
                ("dl_per", "DL PER"), ("tx_frac", "Tx frac")]

PAIRED_COLS = [("a", "A"), ("b", "B"), ("episodes", "Episodes"),
               ("a_p99", "A 99%"), ("b_p99", "B 99%"), ("diff_p99", "Δ 99%"),
               ("diff_p99_lo", "Δ 99% lo"), ("diff_p99_hi", "Δ 99% hi"), ("verdict_p99", "At 99%"),
               ("a_p99.9", "A 99.9%"), ("b_p99.9", "B 99.9%"), ("diff_p99.9", "Δ 99.9%"),
               ("diff_p99.9_lo", "Δ 99.9% lo"), ("diff_p99.9_hi", "Δ 99.9% hi"),
               ("verdict_p99.9", "At 99.9%")]


def _profile_plants(profile: Mapping) -> tuple[dict, list[str], int]:
    """Merge a profile's runs: ``profile = {"run": dir, "extra": [(dir, {old: new})]}``."""
    base = tables.load_run(profile["run"])
    order = list(base["run"].get("protocols") or tables.protocols_in(base["plants"]))
    parts = [(base["plants"], None)]
    for d, rename in profile.get("extra", ()):
        parts.append((tables.load_run(d)["plants"], rename))
        order += [v for v in rename.values() if v not in order]
    return merge_plants(parts), order, int(base["run"].get("frames", tables.DEFAULT_FRAMES))


def item2_n15(profiles: Mapping[str, Mapping], out, n_resamples: int = 2000, rel: str = "",
              retuned: Mapping | None = None, pareto: str | None = None) -> Item:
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
        f1 = item.add(plots.plot_cost_ccdf(costs, out / f"cost_ccdf_{prof}.png",
                                           title=f"CCDF of the finite-horizon cost, N = 15, {prof} profile "
                                                 f"({n_ep} episodes)"))
        ul = {display(p): v for p, v in tables.bler_series(plants, "ul", order).items()}
        dl = {display(p): v for p, v in tables.bler_series(plants, "dl", order).items()}
        f2 = item.add(plots.plot_bler_ccdf(ul, dl, out / f"bler_ccdf_{prof}.png",
                                           title=f"CCDF of the per-plant BLER, N = 15, {prof} profile"))
        figs.append((prof, f1.name, f2.name, n_ep))
        for r in tables.control_table(plants, frames, protocols=order, ci=True, n_resamples=n_resamples):
            control.append({"profile": prof, **r})
        paired += paired_rows(plants, N15_PAIRS, n_resamples, profile=prof)
    md_c = write_table(item, "n15_control", control, CONTROL_COLS)
    md_p = write_table(item, "n15_paired", paired, [("profile", "Profile")] + PAIRED_COLS)
    lines = ["## Item 2: CCDF of the finite-horizon cost and of the BLER at N = 15", ""]
    if retuned:
        lines += [f"`cadic (re-tuned)` / `cadic_m (re-tuned)`: CADIC and CADIC (Modified) on the paper "
                  f"profile with the parameters `netsim tune` chose on paper-n15 ({_fmt_params(retuned)} "
                  "for k0, k1, z1, z2); the others use the paper's 0.49, 16, 100, 186.", ""]
        floor_dbm = lowest_power_dbm(retuned["k0"], retuned["k1"])
        if floor_dbm >= MIN_POWER_DBM:
            lines += [f"With these parameters the policy's lowest power (at χ = 0) is {floor_dbm:.1f} dBm, "
                      f"above CADIC (Modified)'s {MIN_POWER_DBM:g} dBm no-transmission level, so the two "
                      "re-tuned protocols coincide.", ""]
        if pareto:
            lines += [_fig(pareto, "The re-tuning on paper-n15: every trial's mean and maximum cost, the "
                           "Pareto front and the chosen trial (netsim tune).")]
    for prof, f1, f2, n_ep in figs:
        lines += [f"### {prof} profile ({n_ep} episodes)", "",
                  _fig(f"{rel}{f1}", f"CCDF of the finite-horizon cost, N = 15, {prof} profile; dashed "
                       "lines: the 99% and 99.9% levels."),
                  _fig(f"{rel}{f2}", f"CCDF of the per-plant UL and DL BLER, N = 15, {prof} profile "
                       "(plants with BLER 0 count but are not drawn on the log axis).")]
    lines += ["### Control cost and packet error rates", "",
              "Pooled packet error rate per attempt; 95% bootstrap intervals of the percentiles "
              "(episodes resampled).", "", md_c,
              "### Paired comparisons (common episodes)", "",
              "Δ = percentile of A minus that of B over the same episodes; 95% paired bootstrap interval; "
              "`n.s.`: the interval contains 0. The paper: CADIC at or below SISA, SISA+PC and Seq Greedy, "
              "comparable to Ideal up to the 99.9th percentile.", "", md_p]
    item.markdown = "\n".join(lines)
    return item.finish()


# ---------------------------------------------------------------------------------------------
# Item 3: CADIC policy and one plant's trace
# ---------------------------------------------------------------------------------------------

def item3_cadic(trace_run, out, params: Mapping = PAPER_PARAMS, p_max_dbm: float = P_MAX_DBM,
                min_power_dbm: float = MIN_POWER_DBM, rel: str = "") -> Item:
    """The policy curves (the paper's k0, k1, z) and the trace of one plant of a ``--trace`` run
    of protocol cadic (one episode)."""
    item = Item.start(out)
    out = item.out
    item.add(plots.plot_policy(params["k0"], params["k1"], params["thresholds"], p_max_dbm,
                               out / "cadic_policy.png", off_threshold_dbm=min_power_dbm,
                               title="CADIC policy (k0 = {:g}, k1 = {:g}, z = {})".format(
                                   params["k0"], params["k1"], ", ".join(f"{z:g}" for z in params["thresholds"]))))
    d = Path(trace_run)
    run = tables.load_run(d)
    frames = int(run["run"]["frames"])
    n = int(run["run"]["n_subnets"])
    trace = tables.read_columns(d / "trace.parquet")
    ptrace = tables.read_columns(d / "plant_trace.parquet")
    subnet = pick_trace_subnet(trace, ptrace, n, frames)
    s = plant_frames(trace, ptrace, subnet, frames)
    ptype = tables.select(run["plants"], protocol="cadic", subnet=subnet, episode=0)["plant_type"]
    ptype = int(ptype[0]) if ptype.size else 0
    item.add(plots.plot_plant_trace(s["frame"], s["cost"], s["power_dbm"], s["n_subbands"], s["ul_ok"],
                                    out / "cadic_trace.png",
                                    title=f"CADIC, subnetwork {subnet} (Plant {ptype}), first {frames} ms"))
    frame_rows = [{"frame": int(f), "cost": c, "power_dbm": p, "n_subbands": (int(b) if np.isfinite(b) else None),
                   "ul_ok": (int(o) if np.isfinite(o) else None)}
                  for f, c, p, b, o in zip(s["frame"], s["cost"], s["power_dbm"], s["n_subbands"], s["ul_ok"])]
    write_table(item, "cadic_trace_frames", frame_rows)
    tx = np.isfinite(s["power_dbm"])
    med = float(np.nanmedian(s["cost"]))
    low, high = tx & (s["cost"] <= med), tx & (s["cost"] > med)
    att = np.isfinite(s["ul_ok"])

    def per(mask):
        m = mask & att
        return float(1 - np.mean(s["ul_ok"][m])) if m.any() else math.nan

    summary = [{"subnet": subnet, "plant": ptype, "frames": frames, "ul_tx_frames": int(tx.sum()),
                "multi_subband_frames": int(np.sum(s["n_subbands"] > 1)),
                "power_low_cost_dbm": float(np.mean(s["power_dbm"][low])) if low.any() else math.nan,
                "power_high_cost_dbm": float(np.mean(s["power_dbm"][high])) if high.any() else math.nan,
                "ul_per_low_cost": per(low), "ul_per_high_cost": per(high),
                "peak_cost": float(np.nanmax(s["cost"])), "median_cost": med}]
    cols = [("subnet", "Subnet"), ("plant", "Plant"), ("frames", "Frames"), ("ul_tx_frames", "UL tx frames"),
            ("multi_subband_frames", "Frames with >1 sub-band"),
            ("power_low_cost_dbm", "Mean power, cost ≤ median (dBm)"),
            ("power_high_cost_dbm", "Mean power, cost > median (dBm)"),
            ("ul_per_low_cost", "UL PER, cost ≤ median"), ("ul_per_high_cost", "UL PER, cost > median"),
            ("median_cost", "Median inst. cost"), ("peak_cost", "Peak inst. cost")]
    md = write_table(item, "cadic_trace_summary", summary, cols)
    item.markdown = "\n".join([
        "## Item 3: CADIC policy and one plant's trace", "",
        _fig(f"{rel}cadic_policy.png", "CADIC policy with the paper's k0 = 0.49, k1 = 16, z1 = 100, z2 = 186: "
             "transmit power (logistic) and number of sub-bands (step) vs the instantaneous cost; the red "
             "line is CADIC (Modified)'s no-transmission level."),
        _fig(f"{rel}cadic_trace.png", f"One plant over the first {frames} ms (authors profile, CADIC, "
             f"episode 0, subnetwork {subnet}): instantaneous cost, UL transmit power, sub-bands, UL outcome."),
        "The plant shown is the one of episode 0 that used the most distinct numbers of sub-bands (then "
        "the widest spread of UL power, 10th to 90th percentile). Per-frame data: `cadic_trace_frames.csv`.",
        "", md,
        "The paper: low power and high BLER while the plant is stable, more power and momentarily more "
        "sub-bands when its cost rises.", ""])
    return item.finish()


# ---------------------------------------------------------------------------------------------
# Item 4: 99% and 99.9% cost vs density
# ---------------------------------------------------------------------------------------------

DENSITY_PAIRS = (("cadic", "sisa"), ("cadic_m", "sisa"), ("cadic", "sisa_pc"), ("cadic", "seq_greedy"),
                 ("cadic", "ideal"))


def item4_density(runs: Mapping[tuple[str, int], Path], out, n_resamples: int = 2000, rel: str = "") -> Item:
    """``runs[(profile, N)]``: all protocols at N subnetworks. 99% and 99.9% cost with bootstrap
    intervals per protocol, figure per profile, paired CADIC comparisons per N."""
    item = Item.start(out)
    out = item.out
    rows, paired, figs = [], [], []
    for prof in dict.fromkeys(p for p, _ in runs):
        by_n = {}
        for (p, n), d in sorted(runs.items()):
            if p != prof:
                continue
            run = tables.load_run(d)
            ctrl = tables.control_table(run, ci=True, n_resamples=n_resamples)
            by_n[n] = [dict(r, protocol=display(r["protocol"])) for r in ctrl]
            rows += [{"profile": prof, "n_subnets": n, **r} for r in ctrl]
            paired += paired_rows(run["plants"], DENSITY_PAIRS, n_resamples, profile=prof, n_subnets=n)
        eps = ", ".join(f"N = {n}: {rs[0]['episodes']}" for n, rs in by_n.items() if rs)
        f = item.add(plots.plot_percentiles_by_density(
            by_n, out / f"density_{prof}.png",
            title=f"99% and 99.9% finite-horizon cost vs density, {prof} profile"))
        figs.append((prof, f.name, eps))
    cols = [("profile", "Profile"), ("n_subnets", "N")] + [c for c in CONTROL_COLS if c[0] != "profile"]
    md = write_table(item, "density", rows, cols)
    md_p = write_table(item, "density_paired", paired,
                       [("profile", "Profile"), ("n_subnets", "N")] + PAIRED_COLS)
    lines = ["## Item 4: 99% and 99.9% finite-horizon cost for N = 10, 15, 20", "",
             "CADIC and CADIC (Modified) with the paper's N = 15 parameters at every density. Error bars: "
             "95% bootstrap intervals (episodes resampled).", ""]
    for prof, f, eps in figs:
        lines += [_fig(f"{rel}{f}", f"99% (left) and 99.9% (right) finite-horizon cost vs N, {prof} profile "
                       f"(episodes: {eps}).")]
    lines += [md, "### Paired comparisons per density", "", md_p,
              "The paper: CADIC stays close to Ideal up to N = 20 at both percentiles while SISA and "
              "SISA+PC (at 99.9%, N = 15 and 20) and Seq Greedy degrade.", ""]
    item.markdown = "\n".join(lines)
    return item.finish()


# ---------------------------------------------------------------------------------------------
# Item 5: train-N x execution-N sensitivity
# ---------------------------------------------------------------------------------------------

def item5_sensitivity(cells: Mapping[tuple[int, int], Path], params: Mapping[int, Mapping], out,
                      n_resamples: int = 2000, rel: str = "", reference: Mapping[int, Path] | None = None,
                      chosen: Mapping[int, str] | None = None, pareto: Mapping[int, str] | None = None) -> Item:
    """``cells[(train N, test N)]``: runs of cadic at test N with the parameters tuned at train N
    (``params[train N]``). ``reference[test N]``: runs with the paper's parameters (a row "paper
    params"). 99.9% cost with bootstrap intervals; the paper's table beside."""
    item = Item.start(out)
    out = item.out
    long_rows, values, cis = [], {}, {}

    def cell(d):
        p = tables.select(tables.load_run(d)["plants"], protocol="cadic")
        return percentile_rows(p["cost"], p["episode"], (99.0, 99.9), n_resamples), int(np.unique(p["episode"]).size)

    for (tr, te), d in sorted(cells.items()):
        r, e = cell(d)
        values[(tr, te)] = r["p99.9"]
        cis[(tr, te)] = (r["p99.9_lo"], r["p99.9_hi"])
        long_rows.append({"train_n": tr, "test_n": te, "params": _fmt_params(params[tr]),
                          "episodes": e, **r,
                          "paper_p99.9": PAPER_SENSITIVITY.get(tr, (None, {}))[1].get(te, math.nan)})
    ref_vals = {}
    for te, d in sorted((reference or {}).items()):
        r, e = cell(d)
        ref_vals[te] = (r["p99.9"], r["p99.9_lo"], r["p99.9_hi"])
        long_rows.append({"train_n": "paper", "test_n": te, "params": _fmt_params(PAPER_PARAMS),
                          "episodes": e, **r, "paper_p99.9": PAPER_SENSITIVITY[15][1].get(te, math.nan)})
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
    paper_grid = [{"train N": tr, "params": ", ".join(f"{v:g}" for v in pp),
                   **{f"test N={te}": v for te, v in vals.items()}}
                  for tr, (pp, vals) in PAPER_SENSITIVITY.items()]
    md_grid = write_table(item, "sensitivity", grid)
    cols = [("train_n", "Train N"), ("test_n", "Execution N"), ("params", "k0, k1, z1, z2"),
            ("episodes", "Episodes"), ("p99", "99%"), ("p99_lo", "99% lo"), ("p99_hi", "99% hi"),
            ("p99.9", "99.9%"), ("p99.9_lo", "99.9% lo"), ("p99.9_hi", "99.9% hi"),
            ("paper_p99.9", "Paper 99.9%")]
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
            ax.text(j, i, txt, ha="center", va="center", fontsize=9,
                    color="white" if np.isfinite(v) and v > np.nanmean(m) else "black")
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
        rule = ("The tunings at " + "; ".join(" and ".join(f"N = {n}" for n in g) for g in same)
                + " chose the same parameters (with few trials the choice is often a start-up trial, and the "
                "start-up trials come from the same sampler seed at every N). ")
    if chosen:
        rule += ("Parameters per training density: "
                 + "; ".join(f"N = {tr}: {c}" for tr, c in sorted(chosen.items())) + ". ")
    item.markdown = "\n".join([
        "## Item 5: sensitivity of the tuned parameters to the density (train N × execution N)", "",
        "CADIC tuned with `netsim tune` on the authors profile at N = 10, 15 and 20, each parameter set "
        "executed at N = 10, 15 and 20. " + rule +
        "As the paper (\"we consider parameters that minimize the mean finite-horizon control costs\"), "
        "the trial with the lowest mean cost is used. Cells: 99.9% cost [95% bootstrap interval].", "",
        _fig(f"{rel}sensitivity.png", "99.9% finite-horizon cost of CADIC, train N (rows) × execution N (columns)."),
        md_grid, "The paper's Table \"sensitivity\" (99.9% cost; parameters k0, k1, z1, z2):", "", md_paper,
        "Details with 99% and intervals: `sensitivity_long.csv`."
        + ("" if not pareto else " Tuning trials and Pareto fronts: "
           + ", ".join(f"[N = {n}]({link})" for n, link in sorted(pareto.items())) + "."), ""])
    return item.finish()


# ---------------------------------------------------------------------------------------------
# Item 6: execution cost from the trace counters
# ---------------------------------------------------------------------------------------------

COMPUTE = {"cadic": "O(1)", "cadic_m": "O(1)", "seq_greedy": "O(1)", "sisa": "O(N)", "sisa_pc": "O(N)"}
COORDINATING = ("cadic", "cadic_m", "seq_greedy", "sisa", "sisa_pc")


def _close(measured: float, formula: float) -> bool:
    return abs(measured - formula) <= 1e-6 * max(1.0, abs(formula))


def item6_execution_cost(runs: Mapping[tuple[str, int], Path], out, rel: str = "") -> Item:
    """Sensing operations, signalling messages and bits per allocation period, per subnetwork and
    in total, counted from the message trace, beside the paper's formulas."""
    import yaml

    from netsim.report import overhead_rows

    item = Item.start(out)
    out = item.out
    rows = []
    for (prof, n), d in sorted(runs.items()):
        run = tables.load_run(d)
        scenario = yaml.safe_load((Path(d) / "scenario.yaml").read_text()) or {}
        for r in overhead_rows(run, scenario):
            if r["protocol"] not in COORDINATING:
                continue
            period = r["period"]
            frames = run["run"]["frames"]
            bits_period = r["signalling_bits_per_episode"] * period / frames
            sens_meas = r["sensing_per_subnet_period"]
            sig_meas = r["signalling_per_period"]
            rows.append({
                "profile": prof, "n_subnets": n, "protocol": r["protocol"], "period": period,
                "sensing_per_subnet": sens_meas, "paper_sensing_per_subnet": r["paper_sensing"],
                "sensing_total": sens_meas * n, "paper_sensing_total": r["paper_sensing"] * n,
                "signalling_per_subnet": sig_meas / n, "signalling_total": sig_meas,
                "paper_signalling_total": r["paper_signalling"],
                "bits_per_subnet": bits_period / n, "bits_total": bits_period,
                "params_msgs_per_episode": (r.get("PARAMS_per_episode", 0) or 0),
                "compute": COMPUTE.get(r["protocol"], ""),
                "matches_paper": bool(_close(sens_meas, r["paper_sensing"])
                                      and _close(sig_meas, r["paper_signalling"])),
            })
    cols = [("profile", "Profile"), ("n_subnets", "N"), ("protocol", "Protocol"), ("period", "Period (frames)"),
            ("sensing_per_subnet", "Sensing/subnet"), ("paper_sensing_per_subnet", "Paper"),
            ("sensing_total", "Sensing total"), ("paper_sensing_total", "Paper"),
            ("signalling_per_subnet", "Signalling/subnet"), ("signalling_total", "Signalling total"),
            ("paper_signalling_total", "Paper"), ("bits_per_subnet", "Signalling bits/subnet"),
            ("bits_total", "Signalling bits total"), ("params_msgs_per_episode",
                                                        "One-off PARAMS msgs/episode"),
            ("compute", "Paper: compute"), ("matches_paper", "Counts = paper")]
    md = write_table(item, "execution_cost", rows, cols)
    fig, axes = plots.new_figure(1, 2, size=(11, 4.4))
    panels = ((axes[0, 0], "sensing_total", "paper_sensing_total", "Sensing operations per period (all subnetworks)"),
              (axes[0, 1], "signalling_total", "paper_signalling_total", "Signalling messages per period"))
    for ax, key, pkey, title in panels:
        for i, proto in enumerate(COORDINATING):
            for prof, ls in (("authors", "-"), ("paper", "--")):
                pr = sorted((r for r in rows if r["protocol"] == proto and r["profile"] == prof),
                            key=lambda r: r["n_subnets"])
                if not pr:
                    continue
                c = plots.protocol_color(display(proto), i)
                # a small offset per protocol so that equal counts (CADIC and Seq Greedy sense L) all show
                x = [r["n_subnets"] + 0.25 * (i - 2) for r in pr]
                ax.plot(x, [r[key] for r in pr], marker="o", linestyle="none" if prof == "paper" else ls,
                        color=c, markersize=7 if prof == "authors" else 4,
                        label=f"{display(proto)} ({prof})" if prof == "authors" else None)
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
    item.markdown = "\n".join([
        "## Item 6: execution cost counted from the message trace", "",
        "Per allocation period (10 frames for SISA, SISA+PC and Seq Greedy, 1 frame for CADIC), counted "
        "from the messages the runs exchanged (`costs.parquet`), beside the paper's formulas "
        "(`netsim.report.paper_formula`): sensing L (CADIC, Seq Greedy) and L(N−1) (SISA) per subnetwork; "
        "signalling 0 (CADIC), N (Seq Greedy) and LN²+N (SISA) in total. CADIC's one-off PARAMS messages "
        "(the policy sent once per episode) are excluded from the per-period counts and listed apart.", "",
        _fig(f"{rel}execution_cost.png", "Sensing operations and signalling messages per allocation period vs N "
             "(markers: counted; dotted: the paper's formulas; symlog axis)."),
        md])
    return item.finish()


# ---------------------------------------------------------------------------------------------
# Item 7: sub-band balance and transmissions relative to SISA
# ---------------------------------------------------------------------------------------------

def item7_usage(usage_runs: Mapping[str, Path], tx_runs: Mapping[tuple[str, int], Path], out,
                n_resamples: int = 2000, rel: str = "") -> Item:
    """``usage_runs[profile]``: the N = 20 run (usage.parquet); ``tx_runs[(profile, N)]``: runs
    for the UL transmissions of CADIC and CADIC (Modified) relative to SISA."""
    item = Item.start(out)
    out = item.out
    usage_rows = []
    share_plot = {}
    for prof, d in usage_runs.items():
        usage = tables.read_columns(Path(d) / "usage.parquet")
        n = int(tables.load_run(d)["run"]["n_subnets"])
        for proto in tables.protocols_in(usage):
            shares, mat = subband_shares(usage, proto)
            if not np.isfinite(shares).all():
                continue
            est, lo, hi = share_spread_ci(mat, n_resamples)
            usage_rows.append({"profile": prof, "n_subnets": n, "protocol": proto, "episodes": mat.shape[0],
                               **{f"share_{k}": float(s) for k, s in enumerate(shares)},
                               "spread": est, "spread_lo": lo, "spread_hi": hi,
                               "below_3pct": bool(est < 0.03)})
            share_plot[(prof, proto)] = shares
    tx_rows = []
    for (prof, n), d in sorted(tx_runs.items()):
        run = tables.load_run(d)
        ctrl = tables.control_table(run, reference="sisa")
        for r in ctrl:
            if r["protocol"] in ("cadic", "cadic_m", "sisa"):
                tx_rows.append({"profile": prof, "n_subnets": n, "protocol": r["protocol"],
                                "tx_frac": r["tx_frac"], "tx_rel": r["tx_rel"]})
    L = max((len(s) for s in share_plot.values()), default=0)
    fig, axes = plots.new_figure(1, 2, size=(13, 4.8), gridspec_kw={"width_ratios": [1.6, 1]})
    ax = axes[0, 0]
    keys = [k for k in share_plot if k[1] in ("cadic", "cadic_m", "random", "seq_greedy", "sisa", "sisa_pc")]
    width = 0.8 / max(L, 1)
    for k in range(L):
        ax.bar(np.arange(len(keys)) + (k - (L - 1) / 2) * width, [100 * share_plot[key][k] for key in keys],
               width, label=f"sub-band {k}")
    if L:
        ax.axhline(100 / L, color="0.3", linestyle="--", linewidth=1, label=f"equal share {100 / L:.1f}%")
    ax.set_xticks(range(len(keys)), [f"{SHORT.get(p, p)}\n{prof}" for prof, p in keys], fontsize=8)
    ax.set_ylabel("Share of UL sub-band transmissions (%)")
    n20 = sorted({r["n_subnets"] for r in usage_rows})
    ax.set_title(f"Sub-band usage at N = {', '.join(map(str, n20))}", fontsize=10)
    ax.legend(fontsize=7, loc="lower right")
    ax.grid(True, axis="y", alpha=0.3)
    ax = axes[0, 1]
    combos = sorted({(r["profile"], r["protocol"]) for r in tx_rows if r["protocol"] != "sisa"})
    for i, (prof, proto) in enumerate(combos):
        pr = sorted((r for r in tx_rows if (r["profile"], r["protocol"]) == (prof, proto)),
                    key=lambda r: r["n_subnets"])
        ax.plot([r["n_subnets"] for r in pr], [100 * r["tx_rel"] for r in pr], marker="o",
                linestyle="-" if prof == "authors" else "--", color=plots.protocol_color(display(proto), i),
                label=f"{display(proto)} ({prof})")
    ax.axhline(60, color="0.3", linestyle=":", linewidth=1)
    ax.annotate("paper: CADIC (Modified) ≈ 60%", xy=(0.02, 60), xycoords=("axes fraction", "data"),
                xytext=(0, 3), textcoords="offset points", fontsize=8, color="0.3")
    ax.set_xticks(sorted({r["n_subnets"] for r in tx_rows}))
    ax.set_xlabel("Number of subnetworks N")
    ax.set_ylabel("UL transmissions relative to SISA (%)")
    ax.set_title("Transmission frames relative to SISA", fontsize=10)
    ax.legend(fontsize=7)
    ax.grid(True, alpha=0.3)
    item.add(plots.save(fig, out / "usage.png"))
    ucols = ([("profile", "Profile"), ("n_subnets", "N"), ("protocol", "Protocol"), ("episodes", "Episodes")]
             + [(f"share_{k}", f"Sub-band {k}") for k in range(L)]
             + [("spread", "Most − least"), ("spread_lo", "lo"), ("spread_hi", "hi"), ("below_3pct", "< 3%")])
    md_u = write_table(item, "subband_usage", usage_rows, ucols)
    md_t = write_table(item, "tx_relative", tx_rows, [("profile", "Profile"), ("n_subnets", "N"),
                                                      ("protocol", "Protocol"), ("tx_frac", "Tx frac"),
                                                      ("tx_rel", "Relative to SISA")])
    cad = [r for r in usage_rows if r["protocol"] == "cadic"]
    cm = [r for r in tx_rows if r["protocol"] == "cadic_m"]
    summary = "; ".join(f"CADIC {r['profile']}: {100 * r['spread']:.2f} percentage points "
                        f"[{100 * r['spread_lo']:.2f}, {100 * r['spread_hi']:.2f}]" for r in cad)
    summary_t = "; ".join(f"{r['profile']} N = {r['n_subnets']}: {100 * r['tx_rel']:.0f}%" for r in cm)
    item.markdown = "\n".join([
        "## Item 7: sub-band usage balance and transmissions relative to SISA", "",
        _fig(f"{rel}usage.png", "Left: share of each sub-band among the UL sub-band transmissions at N = 20. "
             "Right: frames with a UL transmission relative to SISA."),
        "Share of the UL sub-band transmissions (`usage.parquet`, pooled over episodes), most-used minus "
        "least-used share with a 95% bootstrap interval over episodes (the paper: < 3% for CADIC at N = 20). "
        f"{summary}.", "", md_u,
        "Frames with a UL transmission (`tx_frames`) relative to SISA (`control_table(reference=\"sisa\")`; "
        f"the paper: CADIC (Modified) about 60%). CADIC (Modified): {summary_t}.", "", md_t])
    return item.finish()


def ablation_section(directory, rel: str = "") -> str:
    """ablation.md of ``netsim ablate`` with its headings moved two levels down."""
    text = (Path(directory) / "ablation.md").read_text()
    out = []
    for line in text.splitlines():
        if line.startswith("#"):
            line = "##" + line
        out.append(line)
    return "\n".join(out) + "\n"
