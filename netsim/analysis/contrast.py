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

    netsim compare RUN_A RUN_B [--out contrast.csv] [--confidence 0.95]   (netsim/commands/compare.py)
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from netsim.analysis import stats, tables
from netsim.core import files, results
from netsim.core.errors import UserError

__all__ = ["rows", "markdown", "report"]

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


def report(
    run_a: Path,
    run_b: Path,
    confidence: float = 0.95,
    n_resamples: int = stats.DEFAULT_RESAMPLES,
    out: Path | None = None,
) -> str:
    """The Markdown table of run A minus run B (finished run directories); also the rows as CSV at ``out``.
    Bad input raises a one-line :class:`UserError`."""
    if not 0 < confidence < 1:
        raise UserError(f"--confidence: {confidence} is not between 0 and 1")
    if n_resamples < 1:
        raise UserError(f"--resamples: {n_resamples} is not a positive number")
    plants = []
    for run in (run_a, run_b):
        results.require(run)
        plants.append(results.RunDir(run).columns("plants"))
    table = rows(plants[0], plants[1], confidence=confidence, n_resamples=n_resamples)
    if not table:
        raise UserError(f"{run_a} and {run_b} share no protocol with two or more common episodes")
    if out is not None:
        files.atomic_write(out, tables.csv_rows(table, list(table[0])))
    return markdown(table, str(run_a), str(run_b), confidence)
