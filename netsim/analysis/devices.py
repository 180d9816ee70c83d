"""The tables and the figure of docs/DEVICES.md (issue #26 item 5), from the study's run directories
(one ``netsim run`` per cell, ``RUNS/<cell>/``, written by ``docs/devices/run.sh``).

    python -m netsim.analysis.devices tables RUNS --out docs/devices
    python -m netsim.analysis.devices tables RUNS --design addendum --with RUNS_WITH_SISA --out DIR
    python -m netsim.analysis.devices same RUNS OTHER [--arms ideal,sisa,cadic]

Runs nothing itself; cells whose run has not finished are left out (and named). The plan, fixed
before the runs (docs/DEVICES.md): per cell, each arm's fraction of failed plants (a plant is one
device's loop, M N per episode) with its 95% episode-bootstrap interval
(:func:`netsim.analysis.tails.failure_fraction`); the paired differences ``arm - sisa`` of the three
CADIC arms in failed plants (percentage points) with 95% intervals and at the Bonferroni level over
the 30 contrasts (10 cells x 3 arms). Secondary: median and 99% cost (the 99% compared only where
both arms fail fewer than 1% of their plants), sensing and signalling per subnetwork and second
(``overhead.csv``, counted from the trace), and UL transmissions per device and second (the
``UL_DATA`` messages of the trace, ``plants.parquet``'s ``ul_attempts``).
"""

from __future__ import annotations

import argparse
import csv
import sys
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from netsim.analysis import stats, tables, tails
from netsim.core import files, results
from netsim.core.timing import FRAME_S


@dataclass(frozen=True)
class Cell:
    """One cell of the study: M devices per subnetwork, the AP's scheduling of them, the traffic."""

    devices: int
    scheduling: str  # radio.device_scheduling: minislot | subband (irrelevant at M = 1)
    trigger: str  # control.trigger: periodic | event

    @property
    def name(self) -> str:
        """The run directory's name, as docs/devices/run.sh writes it."""
        return f"m1-{self.trigger}" if self.devices == 1 else f"m{self.devices}-{self.scheduling}-{self.trigger}"


#: the pre-registered cells, in docs/DEVICES.md's order (docs/devices/run.sh runs the same list)
CELLS = tuple(
    Cell(m, s, t)
    for m, s in ((1, "minislot"), (2, "minislot"), (2, "subband"), (3, "subband"), (4, "minislot"))
    for t in ("periodic", "event")
)
ARMS = ("ideal", "sisa", "cadic", "cadic_pred_rt", "pair_guard")
COMPARATOR = "sisa"
CONTRASTED = ("cadic", "cadic_pred_rt", "pair_guard")
CONFIDENCE = 0.95


@dataclass(frozen=True)
class Design:
    """The arms a study's tables show and those contrasted with SISA; its Bonferroni family is every
    cell x every contrasted arm."""

    arms: tuple[str, ...]
    contrasted: tuple[str, ...]

    @property
    def adjusted(self) -> float:
        return 1.0 - (1.0 - CONFIDENCE) / (len(CELLS) * len(self.contrasted))


#: the plan's study, and the addendum of the verdict's other two deployable arms (docs/DEVICES.md)
DESIGNS = {
    "study": Design(ARMS, CONTRASTED),
    "addendum": Design(("ideal", "cadic_ack_rt", "cadic_dchi"), ("cadic_ack_rt", "cadic_dchi")),
}
#: the Bonferroni level over the plan's family: every cell x every contrasted arm
ADJUSTED = DESIGNS["study"].adjusted
SECONDARY_MAX_FAILED = 0.01  # the 99% cost is compared only where both arms fail fewer than this


def _overhead(directory: Path) -> dict[str, dict[str, str]]:
    with open(directory / results.csv_file("overhead"), newline="") as f:
        return {row["protocol"]: row for row in csv.DictReader(f)}


def arm_rows(
    cell: Cell,
    directory: Path,
    plants: Mapping[str, np.ndarray],
    n_resamples: int = stats.DEFAULT_RESAMPLES,
    design: Design = DESIGNS["study"],
) -> list[dict]:
    """Per arm of one finished cell (its run ``directory`` and its plants table): failed plants with
    interval, cost quantiles, sensing, signalling and UL transmissions; arms missing from the run are
    left out."""
    frames = int(results.read_info(directory)["frames"])
    overhead = _overhead(directory)
    present = set(tables.protocols_in(plants))
    rows = []
    for arm in (a for a in design.arms if a in present):
        sel = tables.select(plants, protocol=arm)
        ff = tails.failure_fraction(sel["failed"], sel["episode"], confidence=CONFIDENCE, n_resamples=n_resamples)
        cost = np.asarray(sel["cost"], dtype=float)
        oh = overhead.get(arm, {})
        row: dict[str, Any] = {"cell": cell.name, "devices": cell.devices, "scheduling": cell.scheduling}
        row |= {"trigger": cell.trigger, "arm": arm, "episodes": ff.episodes, "plants": int(cost.size)}
        row |= {"failed": ff.frac, "failed_lo": ff.lo, "failed_hi": ff.hi, "failing_episodes": ff.failing_episodes}
        row |= {"median": float(stats.percentile(cost, 50.0)), "p99": float(stats.percentile(cost, 99.0))}
        row["p99_comparable"] = bool(ff.frac < SECONDARY_MAX_FAILED)
        for kind in ("sensing", "signalling"):
            per_frame = oh.get(f"{kind}_per_subnet_frame", "")
            row[f"{kind}_per_subnet_s"] = float(per_frame) / FRAME_S if per_frame != "" else float("nan")
        ul = np.asarray(sel["ul_attempts"], dtype=float)
        row["ul_tx_per_device_s"] = float(ul.sum() / (ul.size * frames * FRAME_S))
        rows.append(row)
    return rows


def contrast_rows(
    cell: Cell,
    plants: Mapping[str, np.ndarray],
    n_resamples: int = stats.DEFAULT_RESAMPLES,
    design: Design = DESIGNS["study"],
) -> list[dict]:
    """The plan's paired contrasts of one finished cell (its plants table), ``arm - sisa`` on the
    episodes both hold."""
    present = set(tables.protocols_in(plants))
    if COMPARATOR not in present:
        return []
    rows = []
    for arm in (a for a in design.contrasted if a in present):
        pair = [arm, COMPARATOR]
        episodes, (fa, fb) = tables.paired_matrix(plants, pair, column="failed")
        _, (ca, cb) = tables.paired_matrix(plants, pair)
        d, lo, hi = stats.paired_difference_ci(fa, fb, np.mean, confidence=CONFIDENCE, n_resamples=n_resamples)
        _, alo, ahi = stats.paired_difference_ci(fa, fb, np.mean, confidence=design.adjusted, n_resamples=n_resamples)
        row: dict[str, Any] = {"cell": cell.name, "arm": arm, "against": COMPARATOR, "episodes": int(episodes.size)}
        row |= {"d_failed_pts": 100 * d, "d_failed_lo": 100 * lo, "d_failed_hi": 100 * hi}
        row |= {"d_failed_adj_lo": 100 * alo, "d_failed_adj_hi": 100 * ahi}
        row["verdict"] = stats.interval_verdict(lo, hi, arm, COMPARATOR)
        row["verdict_adjusted"] = stats.interval_verdict(alo, ahi, arm, COMPARATOR)
        d, lo, hi = stats.paired_difference_ci(ca, cb, 50.0, confidence=CONFIDENCE, n_resamples=n_resamples)
        row |= {"d_median": d, "d_median_lo": lo, "d_median_hi": hi}
        if fa.mean() < SECONDARY_MAX_FAILED and fb.mean() < SECONDARY_MAX_FAILED:
            d, lo, hi = stats.paired_difference_ci(ca, cb, 99.0, confidence=CONFIDENCE, n_resamples=n_resamples)
            row |= {"d_p99": d, "d_p99_lo": lo, "d_p99_hi": hi}
        rows.append(row)
    return rows


def finished_cells(runs: Path) -> tuple[list[Cell], list[Cell]]:
    """(finished, not finished) cells of the plan under ``runs``."""
    done = [c for c in CELLS if results.is_finished(Path(runs) / c.name)]
    return done, [c for c in CELLS if c not in done]


def _pct(v: float) -> str:
    return f"{100 * v:.2f}"


def markdown(arms: Sequence[Mapping], contrasts: Sequence[Mapping], adjusted: float = ADJUSTED) -> str:
    """The two tables of docs/DEVICES.md's results: failures first, then the paired contrasts."""
    out = [
        "| cell | arm | failed % [95 %] | failing episodes | median | 99 % | sensing/subnet/s "
        "| signalling/subnet/s | UL tx/device/s |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for r in arms:
        p99 = f"{r['p99']:.3g}" if r["p99_comparable"] else f"({r['p99']:.3g})"
        out.append(
            f"| {r['cell']} | {r['arm']} | {_pct(r['failed'])} [{_pct(r['failed_lo'])}, {_pct(r['failed_hi'])}] "
            f"| {r['failing_episodes']} of {r['episodes']} | {r['median']:.3f} | {p99} "
            f"| {r['sensing_per_subnet_s']:.4g} | {r['signalling_per_subnet_s']:.4g} | {r['ul_tx_per_device_s']:.1f} |"
        )
    out += [
        "",
        f"| cell | arm − {COMPARATOR} | Δ failed (pts) | 95 % | Bonferroni ({100 * adjusted:.3f} %) "
        "| verdict (Bonferroni) | Δ 99 % cost |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in contrasts:
        p99 = f"{r['d_p99']:+.3g} [{r['d_p99_lo']:+.3g}, {r['d_p99_hi']:+.3g}]" if "d_p99" in r else "not compared"
        out.append(
            f"| {r['cell']} | {r['arm']} | {r['d_failed_pts']:+.3f} "
            f"| [{r['d_failed_lo']:+.3f}, {r['d_failed_hi']:+.3f}] "
            f"| [{r['d_failed_adj_lo']:+.3f}, {r['d_failed_adj_hi']:+.3f}] | {r['verdict_adjusted']} | {p99} |"
        )
    return "\n".join(out) + "\n"


def figure(arms: Sequence[Mapping], path: Path) -> None:
    """Each arm's failed fraction against M, one panel per traffic, minislot solid and subband dashed
    (descriptive: cells of different M are different worlds, not paired)."""
    from netsim.analysis.figures import plots

    triggers = ("periodic", "event")
    fig, grid = plots.new_figure(1, 2, size=(10, 4), sharey=True)
    axes = grid[0]
    for ax, trigger in zip(axes, triggers, strict=True):
        for i, arm in enumerate(dict.fromkeys(r["arm"] for r in arms)):
            for scheduling, style in (("minislot", "-"), ("subband", "--")):
                pts = sorted(
                    [
                        (r["devices"], r)
                        for r in arms
                        if r["arm"] == arm
                        and r["trigger"] == trigger
                        and (r["devices"] == 1 or r["scheduling"] == scheduling)
                    ],
                    key=lambda t: t[0],
                )
                if not pts:
                    continue
                m = np.array([p[0] for p in pts])
                f = np.array([100 * p[1]["failed"] for p in pts])
                err = np.array(
                    [
                        [100 * (p[1]["failed"] - p[1]["failed_lo"]), 100 * (p[1]["failed_hi"] - p[1]["failed"])]
                        for p in pts
                    ]
                ).T
                label = f"{arm} ({scheduling})"
                ax.errorbar(
                    m + 0.04 * (i - 2),
                    f,
                    yerr=err,
                    fmt=style + "o",
                    color=plots.protocol_color(arm, i),
                    ms=4,
                    capsize=2,
                    label=label,
                )
        ax.set_title(f"{trigger} traffic")
        ax.set_xlabel("devices per subnetwork M")
        ax.set_xticks([1, 2, 3, 4])
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("failed plants (%), 95 % interval")
    plots.figure_legend(fig, where="right")
    plots.save(fig, path)


def _with_comparator(plants: dict[str, np.ndarray], other: Path) -> dict[str, np.ndarray]:
    """``plants`` and the comparator's rows of the plants table ``other`` (the same episodes of another
    run of the cell), for the contrasts; columns that both tables have."""
    theirs = results.read_columns(other)
    keep = theirs["protocol"] == COMPARATOR
    return {c: np.concatenate([plants[c], theirs[c][keep]]) for c in plants if c in theirs}


def build(
    runs: Path,
    out: Path,
    n_resamples: int = stats.DEFAULT_RESAMPLES,
    design: str = "study",
    comparator_runs: Path | None = None,
) -> dict[str, Any]:
    """Write ``arms.csv``, ``contrasts.csv``, ``tables.md`` and ``failed_vs_m.png`` into ``out`` from
    the finished cells of ``design`` (a name in :data:`DESIGNS`); ``comparator_runs``: where SISA's rows
    come from (the same cells run with it), if not from ``runs``. Returns the row counts and the cells
    still missing."""
    plan = DESIGNS[design]
    done, missing = finished_cells(runs)
    arms: list[dict] = []
    contrasts: list[dict] = []
    for cell in done:
        directory = Path(runs) / cell.name
        plants = results.read_columns(directory / results.PLANTS)
        arms += arm_rows(cell, directory, plants, n_resamples, plan)
        if comparator_runs is not None:
            plants = _with_comparator(plants, Path(comparator_runs) / cell.name / results.PLANTS)
        contrasts += contrast_rows(cell, plants, n_resamples, plan)
    out.mkdir(parents=True, exist_ok=True)
    for name, rows in {"arms": arms, "contrasts": contrasts}.items():
        keys = list(dict.fromkeys(k for r in rows for k in r))
        files.atomic_write(out / f"{name}.csv", tables.csv_rows(rows, keys) if rows else "")
    files.atomic_write(out / "tables.md", markdown(arms, contrasts, plan.adjusted))
    if arms:
        figure(arms, out / "failed_vs_m.png")
    return {"arms": len(arms), "contrasts": len(contrasts), "missing": [c.name for c in missing]}


def same_rows(a: Path, b: Path, arms: Sequence[str]) -> list[tuple[str, str, bool]]:
    """(cell, table, equal) for each cell finished under both ``a`` and ``b`` and each of its plants, costs
    and usage tables: whether the rows of ``arms`` are equal, every column (NaN equals NaN). The check of
    a re-run that should change other arms only (docs/DEVICES.md, "Deviations")."""
    out = []
    for cell in CELLS:
        if not (results.is_finished(Path(a) / cell.name) and results.is_finished(Path(b) / cell.name)):
            continue
        for name in (results.PLANTS, results.COSTS, results.USAGE):
            ta, tb = (results.read_columns(Path(d) / cell.name / name) for d in (a, b))
            ka, kb = np.isin(ta["protocol"], list(arms)), np.isin(tb["protocol"], list(arms))
            equal = ta.keys() == tb.keys() and all(
                np.array_equal(ta[c][ka], tb[c][kb], equal_nan=ta[c].dtype.kind == "f") for c in ta
            )
            out.append((cell.name, name, bool(equal and ka.any())))
    return out


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m netsim.analysis.devices", description=__doc__.split("\n\n")[0])
    ap.add_argument("action", choices=("tables", "same"))
    ap.add_argument("runs", type=Path, help="directory of the study's cell runs (docs/devices/run.sh's RUNS)")
    ap.add_argument("other", type=Path, nargs="?", help="same: the runs to compare with")
    ap.add_argument("--out", type=Path, default=Path("docs/devices"))
    ap.add_argument("--resamples", type=int, default=stats.DEFAULT_RESAMPLES)
    ap.add_argument("--arms", default="ideal,sisa,cadic", help="same: the arms whose rows must be equal")
    ap.add_argument("--design", choices=tuple(DESIGNS), default="study", help="tables: the study or its addendum")
    ap.add_argument("--with", dest="comparator_runs", type=Path, help="tables: the runs SISA's rows come from")
    args = ap.parse_args(argv)
    if args.action == "same":
        if args.other is None:
            ap.error("same: give two run directories")
        rows = same_rows(args.runs, args.other, args.arms.split(","))
        for cell, name, equal in rows:
            print(f"{cell} {name}: {'equal' if equal else 'DIFFERENT'}")
        print(f"{sum(e for *_, e in rows)} of {len(rows)} tables equal in {len({c for c, *_ in rows})} cells")
        return 0 if rows and all(e for *_, e in rows) else 1
    written = build(args.runs, args.out, args.resamples, args.design, args.comparator_runs)
    print(f"arms.csv: {written['arms']} rows, contrasts.csv: {written['contrasts']} rows")
    if written["missing"]:
        print(f"not finished: {', '.join(written['missing'])}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
