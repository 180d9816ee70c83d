"""The tables of docs/SIGNALLING.md, from the sweep directories of the signalling study
(``netsim sweep`` over scenarios/signalling-*.yaml): per sweep point, each protocol's failure
fraction and 99% / 99.9% cost with their intervals (the point's sweep.csv), CADIC against each
centralised scheme paired on the common episodes (failure fraction and 99% cost, paired episode
bootstrap), and on the air transport the share of the parent cell's pool that signalling occupies.

    python -m netsim.analysis.paper.signalling_study RUNS_DIR OUT_DIR

Runs nothing: it reads ``RUNS_DIR/<sweep>/`` as ``netsim sweep`` wrote them.
"""

from __future__ import annotations

import csv
import sys
from pathlib import Path

import numpy as np
import yaml

from netsim.analysis import stats, tables
from netsim.analysis.signalling import resource_share
from netsim.core import files, results

CENTRALISED = ("sisa", "sisa_pc", "seq_greedy")
SWEEPS = ("backhaul-latency", "backhaul-loss", "air")


def _points(sweep_dir: Path) -> list[tuple[dict, Path]]:
    meta = yaml.safe_load((sweep_dir / "sweep.yaml").read_text())
    return [(p["values"], sweep_dir / p["dir"]) for p in meta["points"]]


def paired_rows(point: Path, values: dict, n_resamples: int = 2000) -> list[dict]:
    """CADIC − each centralised scheme at one sweep point: failure fraction and 99% cost, with the
    paired 95% bootstrap interval over whole episodes (the common random numbers cancel)."""
    plants = tables.read_columns(point / results.PLANTS)
    rows = []
    for other in CENTRALISED:
        if other not in set(plants["protocol"].tolist()):
            continue
        _, (fa, fb) = tables.paired_matrix(plants, ["cadic", other], column="failed")
        _, (ca, cb) = tables.paired_matrix(plants, ["cadic", other])
        row = dict(values, a="cadic", b=other, episodes=int(fa.shape[0]))
        for key, (xa, xb, stat) in {"failed": (fa, fb, np.mean), "p99": (ca, cb, 99.0)}.items():
            d, lo, hi = stats.paired_difference_ci(xa.astype(float), xb.astype(float), stat, n_resamples=n_resamples)
            row[f"diff_{key}"], row[f"diff_{key}_lo"], row[f"diff_{key}_hi"] = d, lo, hi
            row[f"verdict_{key}"] = "cadic lower" if hi < 0 else "cadic higher" if lo > 0 else "no difference"
        rows.append(row)
    return rows


def share_rows(point: Path, values: dict) -> list[dict]:
    """The parent cell's pool occupied per protocol and kind at one air point."""
    run = tables.load_run(point)
    scenario = results.read_scenario(point)
    return [dict(values, **r) for r in resource_share(run["costs"], scenario, run["run"]["frames"])]


def _write_csv(path: Path, rows: list[dict]) -> None:
    if not rows:
        return
    files.atomic_write(path, tables.csv_rows(rows, list(dict.fromkeys(k for r in rows for k in r))))


def main(runs: Path, out: Path) -> None:
    out.mkdir(parents=True, exist_ok=True)
    for sweep_dir in sorted(p for p in runs.iterdir() if (p / "sweep.yaml").is_file()):
        paired, shares = [], []
        for values, point in _points(sweep_dir):
            paired += paired_rows(point, values)
            if sweep_dir.name.startswith("air"):
                shares += share_rows(point, values)
        _write_csv(out / f"{sweep_dir.name}-paired.csv", paired)
        _write_csv(out / f"{sweep_dir.name}-share.csv", shares)
        files.atomic_write(out / f"{sweep_dir.name}.csv", (sweep_dir / "sweep.csv").read_text())
        files.atomic_write(out / f"{sweep_dir.name}-summary.md", summary_markdown(sweep_dir / "sweep.csv"))
        if (sweep_dir / "sweep.png").is_file():
            files.atomic_write(out / f"{sweep_dir.name}.png", (sweep_dir / "sweep.png").read_bytes())


def _pct(v: str) -> str:
    return f"{100 * float(v):.2f}"


def summary_markdown(sweep_csv: Path, protocols=("sisa", "sisa_pc", "seq_greedy", "cadic")) -> str:
    """A condensed Markdown table of a sweep.csv: per grid point, each protocol's failure fraction (%)
    and 99% cost, each with its 95% interval."""
    rows = list(csv.DictReader(open(sweep_csv)))
    key = [k for k in rows[0] if k not in ("point", "protocol") and not k.startswith(("episodes", "plants"))][0]
    head = f"| {key} | " + " | ".join(f"{p} failed % | {p} 99%" for p in protocols) + " |"
    lines = [head, "|---:|" + "---:|---:|" * len(protocols)]
    for value in dict.fromkeys(r[key] for r in rows):
        cells = []
        for p in protocols:
            r = next((r for r in rows if r[key] == value and r["protocol"] == p), None)
            if r is None:
                cells += ["", ""]
                continue
            f = f"{_pct(r['failed_frac'])} [{_pct(r['failed_frac_lo'])}, {_pct(r['failed_frac_hi'])}]"
            c = f"{float(r['p99']):.4g} [{float(r['p99_lo']):.3g}, {float(r['p99_hi']):.3g}]"
            cells += [f, c]
        lines.append(f"| {value} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    main(Path(sys.argv[1]), Path(sys.argv[2]))
