"""Paired contrast of two runs of the same episodes: run A minus run B, protocol by protocol.

Two runs of one scenario and seed that differ in one setting (``channel.dtype``, a model component,
a transport) hold the same episodes; episode e shares its deployment and every stream the setting
does not touch (docs/MODEL.md §9). Per protocol present in both, on the episodes both runs hold:

* ``d_failed_pts``: the difference in the fraction of failed plants, in percentage points;
* ``d_ul_per`` and ``d_dl_per``: the difference in the pooled UL and DL packet error rate;
* ``d_median`` and ``d_p99``: the difference in the median and the 99% finite-horizon cost;

each with its bootstrap interval over whole episodes of both runs together
(:func:`netsim.analysis.stats.paired_difference_ci`, :func:`netsim.analysis.stats.paired_ratio_difference_ci`).
The failure fraction comes first: where plants fail, the 99% cost is that of diverged plants.

    python -m netsim.analysis.contrast RUN_A RUN_B [--out contrast.csv] [--confidence 0.95]
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from netsim.analysis import stats, tables
from netsim.core import files, results
from netsim.core.errors import UserError

__all__ = ["rows", "markdown", "main"]

_COLUMNS = ("cost", "failed", "ul_failures", "ul_attempts", "dl_failures", "dl_attempts")


def _tagged(plants: Mapping[str, np.ndarray], tag: str) -> dict[str, np.ndarray]:
    out = dict(plants)
    out["protocol"] = np.char.add(f"{tag}:", np.asarray(plants["protocol"]).astype(str))
    return out


def rows(
    plants_a: Mapping[str, np.ndarray],
    plants_b: Mapping[str, np.ndarray],
    confidence: float = 0.95,
    n_resamples: int = stats.DEFAULT_RESAMPLES,
) -> list[dict]:
    """One row per protocol of both plants tables (columns of plants.parquet), in A's order: ``protocol,
    episodes, failed_a, failed_b`` (fractions), then ``d_*`` with ``d_*_lo`` / ``d_*_hi`` for failed
    (percentage points), UL and DL PER (fractions) and the median and 99% cost (dimensionless)."""
    a, b = _tagged(plants_a, "A"), _tagged(plants_b, "B")
    both = {k: np.concatenate([a[k], b[k]]) for k in ("protocol", "episode", "subnet", *_COLUMNS)}
    if "device" in a and "device" in b:
        both["device"] = np.concatenate([a["device"], b["device"]])
    protos_b = set(np.asarray(plants_b["protocol"]).astype(str).tolist())
    order = dict.fromkeys(np.asarray(plants_a["protocol"]).astype(str).tolist())
    out = []
    for proto in (p for p in order if p in protos_b):
        pair = [f"A:{proto}", f"B:{proto}"]
        mats = {c: tables.paired_matrix(both, pair, column=c) for c in _COLUMNS}
        episodes = mats["failed"][0]
        if episodes.size < 2:
            continue
        fa, fb = mats["failed"][1]
        ci: dict[str, Any] = {"confidence": confidence, "n_resamples": n_resamples}
        row: dict = {"protocol": proto, "episodes": int(episodes.size)}
        row |= {"failed_a": float(fa.mean()), "failed_b": float(fb.mean())}
        d, lo, hi = stats.paired_difference_ci(fa, fb, np.mean, **ci)
        row |= {"d_failed_pts": 100 * d, "d_failed_pts_lo": 100 * lo, "d_failed_pts_hi": 100 * hi}
        for link in ("ul", "dl"):
            (na, nb), (da, db) = mats[f"{link}_failures"][1], mats[f"{link}_attempts"][1]
            d, lo, hi = stats.paired_ratio_difference_ci(na, da, nb, db, **ci)
            row |= {f"{link}_per_a": float(na.sum() / da.sum()), f"{link}_per_b": float(nb.sum() / db.sum())}
            row |= {f"d_{link}_per": d, f"d_{link}_per_lo": lo, f"d_{link}_per_hi": hi}
        ca, cb = mats["cost"][1]
        for name, q in (("median", 50.0), ("p99", 99.0)):
            d, lo, hi = stats.paired_difference_ci(ca, cb, q, **ci)
            row |= {f"d_{name}": d, f"d_{name}_lo": lo, f"d_{name}_hi": hi}
        out.append(row)
    return out


def _interval(row: Mapping, key: str, fmt: str) -> str:
    return f"{row[key]:{fmt}} [{row[key + '_lo']:{fmt}}, {row[key + '_hi']:{fmt}}]"


def markdown(out: Sequence[Mapping], label_a: str, label_b: str, confidence: float) -> str:
    """The rows as a Markdown table (intervals at ``confidence``)."""
    pct = f"{100 * confidence:g}%"
    head = (
        f"| protocol | episodes | failed A | failed B | A − B failed, pts [{pct}] | A − B UL PER | A − B DL PER "
        f"| A − B median cost | A − B 99% cost |\n|---|---|---|---|---|---|---|---|---|\n"
    )
    lines = [
        f"| {r['protocol']} | {r['episodes']} | {100 * r['failed_a']:.3f}% | {100 * r['failed_b']:.3f}% "
        f"| {_interval(r, 'd_failed_pts', '+.3f')} | {_interval(r, 'd_ul_per', '+.2e')} "
        f"| {_interval(r, 'd_dl_per', '+.2e')} | {_interval(r, 'd_median', '+.4f')} | {_interval(r, 'd_p99', '+.3f')} |"
        for r in out
    ]
    return f"A = {label_a}, B = {label_b}\n\n" + head + "\n".join(lines) + "\n"


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m netsim.analysis.contrast", description=__doc__.split("\n\n")[0])
    ap.add_argument("run_a", type=Path, help="finished run directory A")
    ap.add_argument("run_b", type=Path, help="finished run directory B (the same scenario's episodes)")
    ap.add_argument("--out", type=Path, help="also write the rows as CSV here")
    ap.add_argument("--confidence", type=float, default=0.95, help="interval level (default 0.95)")
    ap.add_argument("--resamples", type=int, default=stats.DEFAULT_RESAMPLES, help="bootstrap resamples")
    args = ap.parse_args(argv)
    try:
        if not 0 < args.confidence < 1:
            raise UserError(f"--confidence: {args.confidence} is not between 0 and 1")
        plants = []
        for run in (args.run_a, args.run_b):
            results.require(run)
            plants.append(results.RunDir(run).columns("plants"))
        out = rows(plants[0], plants[1], confidence=args.confidence, n_resamples=args.resamples)
        if not out:
            raise UserError(f"{args.run_a} and {args.run_b} share no protocol with two or more common episodes")
    except UserError as exc:
        print(f"contrast: {exc}", file=sys.stderr)
        return 2
    sys.stdout.write(markdown(out, str(args.run_a), str(args.run_b), args.confidence))
    if args.out:
        files.atomic_write(args.out, tables.csv_rows(out, list(out[0])))
    return 0


if __name__ == "__main__":
    sys.exit(main())
