"""The tables of docs/VERDICT.md, from the pre-registered plan ``docs/verdict/plan.yaml`` and the
study's run directories (one ``netsim run`` directory per point, ``RUNS/<point id>/``).

    python -m netsim.analysis.paper.verdict commands RUNS [--tuned FILE_PATTERN]   # the study's netsim commands
    python -m netsim.analysis.paper.verdict tables RUNS --out docs/verdict           # its tables, from finished runs
    python -m netsim.analysis.paper.verdict timing RUNS          # the traced re-runs of the failure timing
    (netsim.studies.rerun)
    python -m netsim.analysis.paper.verdict timing-table RUNS --out docs/verdict     # timing.csv, timing_counts.csv

Runs nothing itself. A point is one profile x N x minimum AP separation x transport; every arm of
a point ran in the one run, on the same episodes of the plan's seed, so every difference is paired
(netsim.analysis.stats.paired_difference_ci resamples whole episodes of both arms together).

Endpoint (docs/VERDICT.md): the paired difference in failed plants, arm - comparator (tuned SISA),
in percentage points, with its 95% interval; on the headline family (headline points x deployable
arms) also at the Bonferroni level 1 - 0.05 / family size. Secondary: the paired difference in
the 99% cost, only where both arms fail fewer than ``secondary_max_failed`` of their plants.
"""

from __future__ import annotations

import argparse
import itertools
import shlex
import sys
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from netsim.analysis import failure_timing, stats, tables, tails
from netsim.core import files, results
from netsim.physics.control import ControlParams

ROOT = Path(__file__).resolve().parents[3]
PLAN_PATH = ROOT / "docs" / "verdict" / "plan.yaml"
#: the plugins registering the arms' variant protocols (CADIC's χ variants; SISA+PC under its own section)
PLUGINS = ("netsim/protocols/variants/cadic_variants.py", "netsim/protocols/variants/verdict_arms.py")


@dataclass(frozen=True)
class Point:
    """One point of the study: a physics profile, N, the minimum AP separation (m) and a transport."""

    profile: str
    n_subnets: int
    min_ap_distance_m: float
    transport: str
    episodes: int
    headline: bool

    @property
    def id(self) -> str:
        return f"{self.profile}-n{self.n_subnets}-sep{self.min_ap_distance_m:g}-{self.transport}"

    @property
    def scenario(self) -> str:
        return f"scenarios/{self.profile}-n{self.n_subnets}.yaml"


def load_plan(path: Path = PLAN_PATH) -> dict:
    return yaml.safe_load(Path(path).read_text())


def points(plan: Mapping) -> list[Point]:
    """Every point of the plan, in a fixed order (profile, N, separation, transport)."""
    head = plan["headline"]
    out = []
    for profile, n, sep, transport in itertools.product(
        plan["profiles"], plan["n_subnets"], plan["min_ap_distance_m"], plan["transports"]
    ):
        headline = n in head["n_subnets"] and sep in head["min_ap_distance_m"] and transport in head["transports"]
        episodes = head["episodes"] if headline else plan["episodes"]
        out.append(Point(profile, int(n), float(sep), transport, int(episodes), headline))
    return out


def overrides(plan: Mapping, point: Point) -> dict[str, Any]:
    """The scenario overrides of a point (``--set KEY=VALUE``), besides the tuned parameters."""
    return {"deployment.min_ap_distance_m": point.min_ap_distance_m, **plan["transports"][point.transport]}


def command(plan: Mapping, point: Point, runs: Path, tuned: str | None = None) -> list[str]:
    """The ``netsim run`` argv of a point; ``tuned`` a path pattern with ``{profile}`` for the file of
    every arm's tuned sections (docs/VERDICT.md, "Tuning")."""
    protocols = ",".join(arm["protocol"] for arm in plan["arms"].values())
    argv = ["netsim", "run", point.scenario, *(a for p in PLUGINS for a in ("--plugin", p))]
    argv += ["--seed", str(plan["seed"])]
    argv += ["--episodes", str(point.episodes), "--protocols", protocols, "--out", str(Path(runs) / point.id)]
    if tuned:
        argv += ["--set-file", tuned.format(profile=point.profile)]
    for key, value in overrides(plan, point).items():
        argv += ["--set", f"{key}={value}"]
    return argv


def headline_family(plan: Mapping) -> int:
    """The number of comparisons of the headline question: headline points x deployable arms."""
    deployable = sum(1 for arm in plan["arms"].values() if arm["deployable"])
    return sum(1 for p in points(plan) if p.headline) * deployable


def arm_rows(plan: Mapping, point: Point, plants: Mapping[str, np.ndarray], n_resamples: int) -> list[dict]:
    """Per arm of one point: failure fraction with its interval (netsim.analysis.tails), 99% cost, and the
    paired differences against the comparator (failed plants in points; 99% cost where both fail
    fewer than the plan's bound). Arms missing from the run are left out."""
    confidence = float(plan["confidence"])
    adjusted = 1.0 - (1.0 - confidence) / headline_family(plan)
    present = set(np.asarray(plants["protocol"]).tolist())
    comparator = plan["arms"][plan["comparator"]]["protocol"]
    rows = []
    for name, arm in plan["arms"].items():
        proto = arm["protocol"]
        if proto not in present:
            continue
        sel = tables.select(plants, protocol=proto)
        ff = tails.failure_fraction(sel["failed"], sel["episode"], confidence=confidence, n_resamples=n_resamples)
        row: dict[str, Any] = {"point": point.id, "headline": point.headline, "arm": name, "protocol": proto}
        row.update(episodes=ff.episodes, failed=ff.frac, failed_lo=ff.lo, failed_hi=ff.hi)
        row["p99"] = float(stats.percentile(np.asarray(sel["cost"], dtype=float), 99.0))
        if proto != comparator and comparator in present:
            _, (fa, fb) = tables.paired_matrix(plants, [proto, comparator], column="failed")
            _, (ca, cb) = tables.paired_matrix(plants, [proto, comparator])
            d, lo, hi = stats.paired_difference_ci(fa, fb, np.mean, confidence=confidence, n_resamples=n_resamples)
            row.update(d_failed_pts=100 * d, d_failed_lo=100 * lo, d_failed_hi=100 * hi)
            row["verdict"] = stats.interval_verdict(lo, hi, name, plan["comparator"])
            if point.headline and arm["deployable"]:
                _, alo, ahi = stats.paired_difference_ci(fa, fb, np.mean, confidence=adjusted, n_resamples=n_resamples)
                row.update(d_failed_adj_lo=100 * alo, d_failed_adj_hi=100 * ahi)
                row["verdict_adjusted"] = stats.interval_verdict(alo, ahi, name, plan["comparator"])
            bound = float(plan["secondary_max_failed"])
            if np.nanmean(fa) < bound and np.nanmean(fb) < bound:
                d, lo, hi = stats.paired_difference_ci(ca, cb, 99.0, confidence=confidence, n_resamples=n_resamples)
                row.update(d_p99=d, d_p99_lo=lo, d_p99_hi=hi)
        rows.append(row)
    return rows


def winner_row(plan: Mapping, point: Point, plants: Mapping[str, np.ndarray], n_resamples: int) -> dict:
    """The arm that fails fewest plants at a point (Ideal left out: it is the interference-free
    reference), and the arms it is not separated from (paired interval of the difference
    containing 0)."""
    present = set(np.asarray(plants["protocol"]).tolist())
    arms = {n: a["protocol"] for n, a in plan["arms"].items() if n != plan["reference"] and a["protocol"] in present}
    if not arms:
        return {"point": point.id, "fewest_failed": "", "tied_with": ""}
    frac = {n: float(np.mean(tables.select(plants, protocol=p)["failed"])) for n, p in arms.items()}
    best = min(frac, key=lambda n: (frac[n], n))
    tied = []
    for other in arms:
        if other == best:
            continue
        _, (fa, fb) = tables.paired_matrix(plants, [arms[best], arms[other]], column="failed")
        _, _, hi = stats.paired_difference_ci(fa, fb, np.mean, confidence=plan["confidence"], n_resamples=n_resamples)
        if hi >= 0:
            tied.append(other)
    return {"point": point.id, "fewest_failed": best, "failed": frac[best], "tied_with": " ".join(tied)}


def contrast_rows(plan: Mapping, loaded: Mapping[str, Mapping[str, np.ndarray]], n_resamples: int) -> list[dict]:
    """What each transport costs each arm: arm at the point minus the same arm with ideal
    signalling at the same profile, N and separation, paired on the episodes both runs hold."""
    rows = []
    by_id = {p.id: p for p in points(plan)}
    for pid, plants in loaded.items():
        point = by_id[pid]
        if point.transport == "ideal":
            continue
        base_id = Point(point.profile, point.n_subnets, point.min_ap_distance_m, "ideal", 0, False).id
        if base_id not in loaded:
            continue
        base = loaded[base_id]
        for name, arm in plan["arms"].items():
            proto = arm["protocol"]
            ma, mb = (_episode_matrix(t, proto) for t in (plants, base))
            if ma is None or mb is None:
                continue
            mats = (ma, mb)
            common = np.intersect1d(mats[0][0], mats[1][0])
            if common.size == 0:
                continue
            a, b = (m[1][np.searchsorted(m[0], common)] for m in mats)
            d, lo, hi = stats.paired_difference_ci(
                a, b, np.mean, confidence=plan["confidence"], n_resamples=n_resamples
            )
            rows.append(
                {"point": pid, "against": base_id, "arm": name, "episodes": int(common.size)}
                | {"d_failed_pts": 100 * d, "d_failed_lo": 100 * lo, "d_failed_hi": 100 * hi}
            )
    return rows


def _episode_matrix(plants: Mapping[str, np.ndarray], protocol: str) -> tuple[np.ndarray, np.ndarray] | None:
    """(episodes (E,), failed (E, N) as float) of one protocol, rows sorted by episode; None if absent."""
    if protocol not in set(np.asarray(plants["protocol"]).tolist()):
        return None
    episodes, (mat,) = tables.paired_matrix(plants, [protocol], column="failed")
    return episodes, mat


def finished_points(plan: Mapping, runs: Path) -> dict[str, Mapping[str, np.ndarray]]:
    """The plants tables of the points whose run has finished (its plants table exists)."""
    loaded: dict[str, Mapping[str, np.ndarray]] = {}
    for point in points(plan):
        path = Path(runs) / point.id / results.PLANTS
        if path.is_file():
            loaded[point.id] = tables.read_columns(path)
    return loaded


def _pct(v: float) -> str:
    return f"{100 * v:.3f}"


def headline_markdown(plan: Mapping, arms: Sequence[Mapping], winners: Sequence[Mapping]) -> str:
    """The headline question's table (the headline points x the deployable arms, each against the
    comparator at the Bonferroni level and at 95%), then every point's fewest-failing arm."""
    level = 100 * (1.0 - (1.0 - float(plan["confidence"])) / headline_family(plan))
    comparator = plan["comparator"]
    failed = {(r["point"], r["arm"]): r for r in arms}
    out = [
        f"| point | arm | failed % [95 %] | {comparator} failed % | Δ failed (pts) | 95 % | {level:.2f} % "
        f"| verdict at {level:.2f} % |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in (r for r in arms if r.get("headline") and "d_failed_adj_lo" in r):
        base = failed.get((r["point"], comparator))
        base_cell = _pct(base["failed"]) if base else ""
        out.append(
            f"| {r['point']} | {r['arm']} | {_pct(r['failed'])} [{_pct(r['failed_lo'])}, {_pct(r['failed_hi'])}] "
            f"| {base_cell} | {r['d_failed_pts']:+.3f} | [{r['d_failed_lo']:+.3f}, {r['d_failed_hi']:+.3f}] "
            f"| [{r['d_failed_adj_lo']:+.3f}, {r['d_failed_adj_hi']:+.3f}] | {r['verdict_adjusted']} |"
        )
    out += ["", "| point | fewest failed | failed % | not separated from (95 %) |", "|---|---|---|---|"]
    for w in winners:
        if w.get("fewest_failed"):
            out.append(f"| {w['point']} | {w['fewest_failed']} | {_pct(w['failed'])} | {w['tied_with'] or 'none'} |")
    return "\n".join(out) + "\n"


def _cell(r: Mapping) -> str:
    """``+0.146 [+0.106, +0.186]``: a paired difference in failed plants (points) with its 95 % interval."""
    return f"{r['d_failed_pts']:+.3f} [{r['d_failed_lo']:+.3f}, {r['d_failed_hi']:+.3f}]"


def points_markdown(plan: Mapping, arms: Sequence[Mapping]) -> str:
    """Every finished point in a row: the comparator's failed %, then per arm its paired difference in
    failed plants against the comparator (points, 95 % interval; ``↓`` the arm fails fewer, ``↑`` more)."""
    comparator = plan["comparator"]
    names = [n for n in plan["arms"] if n != comparator and any(r["arm"] == n and "d_failed_pts" in r for r in arms)]
    by = {(r["point"], r["arm"]): r for r in arms}
    out = [f"| point | {comparator} failed % | " + " | ".join(f"{n} − {comparator}" for n in names) + " |"]
    out.append("|---|---|" + "---|" * len(names))
    for pid in (p.id for p in points(plan)):
        base = by.get((pid, comparator))
        if base is None:
            continue
        cells = []
        for n in names:
            r = by.get((pid, n))
            if r is None or "d_failed_pts" not in r:
                cells.append("")
                continue
            mark = " ↓" if r["d_failed_hi"] < 0 else " ↑" if r["d_failed_lo"] > 0 else ""
            cells.append(_cell(r) + mark)
        out.append(f"| {pid} | {_pct(base['failed'])} | " + " | ".join(cells) + " |")
    return "\n".join(out) + "\n"


def contrasts_markdown(plan: Mapping, contrasts: Sequence[Mapping]) -> str:
    """Every non-ideal finished point in a row: per arm, the arm there minus itself with ideal signalling
    at the same profile, N and separation (failed plants, points, 95 % interval)."""
    names = [n for n in plan["arms"] if any(r["arm"] == n for r in contrasts)]
    by = {(r["point"], r["arm"]): r for r in contrasts}
    out = ["| point − its ideal point | " + " | ".join(names) + " |", "|---|" + "---|" * len(names)]
    for pid in (p.id for p in points(plan)):
        if any(k[0] == pid for k in by):
            out.append(f"| {pid} | " + " | ".join(_cell(by[(pid, n)]) if (pid, n) in by else "" for n in names) + " |")
    return "\n".join(out) + "\n"


def differences_figure(plan: Mapping, arms: Sequence[Mapping], path: Path) -> Path:
    """A forest plot: per arm (a panel each), every finished point's paired difference in failed plants
    against the comparator (points), with its 95% interval, and at the headline points of the
    deployable arms the Bonferroni interval too (wider, lighter)."""
    from netsim.analysis.figures import plots

    order = [p.id for p in points(plan)]
    shown = [pid for pid in order if any(r["point"] == pid and "d_failed_pts" in r for r in arms)]
    names = [n for n in plan["arms"] if any(r["arm"] == n and "d_failed_pts" in r for r in arms)]
    fig, axes = plots.new_figure(
        1, max(1, len(names)), size=(2.2 * max(1, len(names)) + 2.5, 0.22 * len(shown) + 1.5), sharey=True
    )
    y = {pid: i for i, pid in enumerate(shown)}
    for ax, name in zip(axes[0], names, strict=False):
        for r in (r for r in arms if r["arm"] == name and "d_failed_pts" in r):
            yy = y[r["point"]]
            if "d_failed_adj_lo" in r:
                ax.plot([r["d_failed_adj_lo"], r["d_failed_adj_hi"]], [yy, yy], color="C0", alpha=0.35, lw=4)
            ax.plot([r["d_failed_lo"], r["d_failed_hi"]], [yy, yy], color="k", lw=1.2)
            ax.plot(r["d_failed_pts"], yy, "o", color="C3" if r["d_failed_hi"] < 0 else "k", ms=3)
        ax.axvline(0.0, color="0.5", lw=0.8)
        ax.set_title(name, fontsize=9)
        ax.set_xlabel(f"Δ failed vs {plan['comparator']} (pts)", fontsize=8)
        ax.grid(axis="x", alpha=0.3)
    axes[0][0].set_yticks(range(len(shown)), shown, fontsize=7)
    axes[0][0].invert_yaxis()
    fig.suptitle(
        "paired difference in failed plants, arm − comparator: 95 % interval (black; red dot: the arm fails fewer), "
        "Bonferroni interval at the headline points (blue)",
        fontsize=9,
    )
    return plots.save(fig, path)


def build(plan: Mapping, runs: Path, out: Path, n_resamples: int = stats.DEFAULT_RESAMPLES) -> dict[str, int]:
    """Write ``arms.csv``, ``winners.csv`` and ``contrasts.csv`` into ``out``, ``headline.md`` (the
    headline question's table), ``points.md`` and ``contrasts.md`` (:func:`points_markdown`,
    :func:`contrasts_markdown`) and ``differences.png`` (:func:`differences_figure`); returns the CSVs'
    row counts."""
    loaded = finished_points(plan, runs)
    by_id = {p.id: p for p in points(plan)}
    arms, winners = [], []
    for pid, plants in loaded.items():
        arms += arm_rows(plan, by_id[pid], plants, n_resamples)
        winners.append(winner_row(plan, by_id[pid], plants, n_resamples))
    contrasts = contrast_rows(plan, loaded, n_resamples)
    out.mkdir(parents=True, exist_ok=True)
    written = {}
    for name, rows in {"arms": arms, "winners": winners, "contrasts": contrasts}.items():
        keys = list(dict.fromkeys(k for r in rows for k in r))
        files.atomic_write(out / f"{name}.csv", tables.csv_rows(rows, keys) if rows else "")
        written[name] = len(rows)
    files.atomic_write(out / "headline.md", headline_markdown(plan, arms, winners))
    files.atomic_write(out / "points.md", points_markdown(plan, arms))
    files.atomic_write(out / "contrasts.md", contrasts_markdown(plan, contrasts))
    if any("d_failed_pts" in r for r in arms):
        differences_figure(plan, arms, out / "differences.png")
    return written


TIMING_DIR = "timing"  # RUNS/timing/<point id>/<arm>/: the traced re-run of an arm's multi-failure episodes


def timing_commands(plan: Mapping, runs: Path) -> list[list[str]]:
    """The ``python -m netsim.studies.rerun`` argv of every finished point and arm with episodes of two or more
    failed plants: exactly those episodes, traced, into ``RUNS/timing/<point id>/<arm>``, with the arms'
    plugin files of this checkout (:data:`PLUGINS`; ``run.json`` holds the paths of the checkout that ran)."""
    out = []
    for pid, plants in finished_points(plan, runs).items():
        for name, arm in plan["arms"].items():
            episodes = failure_timing.multi_failure_episodes(plants, arm["protocol"])
            if episodes:
                argv = ["python", "-m", "netsim.studies.rerun", str(Path(runs) / pid), "--protocols", arm["protocol"]]
                argv += ["--episodes", ",".join(map(str, episodes)), "--out", str(Path(runs) / TIMING_DIR / pid / name)]
                argv += [a for p in PLUGINS for a in ("--plugin", p)]  # today's files, not the run's paths
                out.append(argv)
    return out


def build_timing(plan: Mapping, runs: Path, out: Path) -> dict[str, int]:
    """Write ``timing.csv`` (one row per traced multi-failure episode) and ``timing_counts.csv`` (close
    pairs and cascades per point and arm) from the traced re-runs; returns row counts. An arm whose
    re-run is missing counts its multi-failure episodes with ``traced`` 0."""
    rules = plan["failure_timing"]
    episodes_rows, count_rows = [], []
    for pid, plants in finished_points(plan, runs).items():
        scenario = results.read_scenario(Path(runs) / pid)
        control = ControlParams(**scenario.get("control", {}))
        for name, arm in plan["arms"].items():
            proto = arm["protocol"]
            episodes = failure_timing.multi_failure_episodes(plants, proto)
            if not episodes:
                continue
            path = Path(runs) / TIMING_DIR / pid / name / results.PLANT_TRACE
            rows = []
            if path.is_file():
                rows = failure_timing.episode_rows(tables.read_columns(path), proto, episodes, control, rules)
            episodes_rows += [{"point": pid, "arm": name, **r} for r in rows]
            count_rows.append({"point": pid, "arm": name} | failure_timing.counts(rows, len(episodes)))
    out.mkdir(parents=True, exist_ok=True)
    keys = {"timing": ["point", "arm", *failure_timing.EPISODE_COLUMNS], "timing_counts": None}
    written = {}
    for name, rows in {"timing": episodes_rows, "timing_counts": count_rows}.items():
        cols = keys[name] or list(dict.fromkeys(k for r in rows for k in r))
        files.atomic_write(out / f"{name}.csv", tables.csv_rows(rows, cols) if rows else "")
        written[name] = len(rows)
    return written


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m netsim.analysis.paper.verdict", description=__doc__.split("\n\n")[0])
    ap.add_argument("action", choices=("commands", "tables", "timing", "timing-table"))
    ap.add_argument("runs", type=Path, help="directory of the study's point runs")
    ap.add_argument("--out", type=Path, default=Path("docs/verdict"))
    ap.add_argument("--plan", type=Path, default=PLAN_PATH)
    ap.add_argument("--tuned", help="the tuned sections' file, with {profile} (e.g. docs/verdict/tuned-{profile}.yaml)")
    ap.add_argument("--resamples", type=int, default=stats.DEFAULT_RESAMPLES)
    args = ap.parse_args(argv)
    plan = load_plan(args.plan)
    if args.action == "commands":
        for point in points(plan):
            print(shlex.join(command(plan, point, args.runs, args.tuned)))
        return 0
    if args.action == "timing":
        for argv_ in timing_commands(plan, args.runs):
            print(shlex.join(argv_))
        return 0
    written = build_timing(plan, args.runs, args.out)
    if args.action == "tables":
        written = build(plan, args.runs, args.out, args.resamples) | written
    print(", ".join(f"{name}.csv: {n} rows" for name, n in written.items()))
    return 0


if __name__ == "__main__":
    sys.exit(main())
