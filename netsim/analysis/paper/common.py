"""What the item builders share: the paper's protocol names, :class:`Item` (the files a builder
wrote and its report section), writing a table as CSV and Markdown, merging runs, percentiles and
paired comparisons with bootstrap intervals, reading tuned parameters, and small figure and text
helpers. Conventions: see :mod:`netsim.analysis.paper`."""

from __future__ import annotations

import csv
import hashlib
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from netsim.analysis import protocol_info, stats, tables
from netsim.core import files

RETUNED = " (re-tuned)"
PERCENTILES = ((99.0, "p99", "99%"), (99.9, "p99.9", "99.9%"))


def display(name: str) -> str:
    """The paper's name of a protocol key; ``"cadic (re-tuned)"`` -> ``"CADIC (Proposed, re-tuned)"``."""
    if name.endswith(RETUNED):
        base = protocol_info.display_name(name[: -len(RETUNED)])
        return base[:-1] + ", re-tuned)" if base.endswith(")") else base + RETUNED
    return protocol_info.display_name(name)


@dataclass
class Item:
    """What a builder produced: files (relative to its ``out``), the report section."""

    out: Path
    files: list[str] = field(default_factory=list)
    markdown: str = ""

    @classmethod
    def start(cls, out) -> Item:
        """An empty item writing into ``out`` (created)."""
        out = Path(out)
        out.mkdir(parents=True, exist_ok=True)
        return cls(out)

    def add(self, path: Path) -> Path:
        self.files.append(Path(path).relative_to(self.out).as_posix())
        return Path(path)

    def finish(self) -> Item:
        files.atomic_write(self.out / "section.md", self.markdown)
        return self


def write_table(item: Item, stem: str, rows: Sequence[Mapping], columns=None, digits: int = 4) -> str:
    """``stem.csv`` (10 significant digits) and ``stem.md``; returns the Markdown text."""
    csv_text = tables.render(rows, columns, "csv", 10)
    md = tables.render(rows, columns, "markdown", digits)
    files.atomic_write(item.add(item.out / f"{stem}.csv"), csv_text)
    files.atomic_write(item.add(item.out / f"{stem}.md"), md)
    return md


def merge_plants(parts: Sequence[tuple[Mapping[str, np.ndarray], Mapping[str, str] | None]]) -> dict[str, np.ndarray]:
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
        est, lo, hi = stats.percentile_ci(
            v, list(qs), n_resamples=n_resamples, seed=seed, groups=g if clustered else None
        )
    else:
        est = np.atleast_1d(stats.percentile(v, list(qs)))
        lo = hi = np.full(len(qs), math.nan)
    for q, e, a, b in zip(qs, np.atleast_1d(est), np.atleast_1d(lo), np.atleast_1d(hi)):
        key = f"p{q:g}"
        out[key], out[f"{key}_lo"], out[f"{key}_hi"] = float(e), float(a), float(b)
    return out


def paired_rows(
    plants: Mapping[str, np.ndarray], pairs: Sequence[tuple[str, str]], n_resamples: int = 2000, seed: int = 0, **extra
) -> list[dict]:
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
                d, lo, hi = _paired_ci(ma, mb, q, n_resamples, seed)
            else:
                d = float(np.percentile(ma, q) - np.percentile(mb, q)) if eps.size else math.nan
                lo = hi = math.nan
            row[f"a_{key}"] = float(np.percentile(ma, q)) if eps.size else math.nan
            row[f"b_{key}"] = float(np.percentile(mb, q)) if eps.size else math.nan
            row[f"diff_{key}"], row[f"diff_{key}_lo"], row[f"diff_{key}_hi"] = d, lo, hi
            row[f"verdict_{key}"] = _verdict(a, b, lo, hi)
        rows.append(row)
    return rows


#: paired intervals by what they are computed from (a digest of both matrices and the arguments): items
#: 2 and 4 compare the same pairs on the same N = 15 runs, and an interval over 9 000 episodes costs
#: seconds. The same inputs give the same interval, so a hit returns what the computation would.
_PAIRED: dict[tuple, tuple] = {}
_PAIRED_MAX = 512


def _paired_ci(ma: np.ndarray, mb: np.ndarray, q: float, n_resamples: int, seed) -> tuple:
    """:func:`netsim.analysis.stats.paired_difference_ci` of the (episodes, plants) matrices ``ma``, ``mb``,
    memoised in :data:`_PAIRED` when ``seed`` is a plain integer."""
    if not isinstance(seed, int) or isinstance(seed, bool):
        return stats.paired_difference_ci(ma, mb, q, n_resamples=n_resamples, seed=seed)
    h = hashlib.sha1()
    for m in (ma, mb):
        m = np.ascontiguousarray(m)
        h.update(f"{m.dtype}{m.shape}".encode())
        h.update(m.tobytes())
    key = (h.hexdigest(), float(q), n_resamples, seed)
    if key not in _PAIRED:
        if len(_PAIRED) >= _PAIRED_MAX:
            _PAIRED.pop(next(iter(_PAIRED)))
        _PAIRED[key] = tuple(stats.paired_difference_ci(ma, mb, q, n_resamples=n_resamples, seed=seed))
    return _PAIRED[key]


def _verdict(a: str, b: str, lo: float, hi: float) -> str:
    if not (np.isfinite(lo) and np.isfinite(hi)):
        return "n/a"
    if hi < 0:
        return f"{a} lower"
    if lo > 0:
        return f"{b} lower"
    return "n.s."


def read_params(path) -> dict:
    """k0, k1, thresholds from a flat dotted-key YAML (best.yaml of ``netsim tune``)."""
    import yaml

    data = yaml.safe_load(Path(path).read_text()) or {}
    return {
        "k0": float(data["protocol.cadic.k0"]),
        "k1": float(data["protocol.cadic.k1"]),
        "thresholds": [float(z) for z in data["protocol.cadic.thresholds"]],
    }


def params_min_mean(trials_csv) -> tuple[int, dict]:
    """The finished trial of a ``netsim tune`` trials.csv with the lowest mean cost (the paper's
    choice for its sensitivity table): ``(trial number, params)``."""
    with open(trials_csv, newline="") as fh:
        rows = list(csv.DictReader(fh))
    if not rows:
        raise ValueError(f"{trials_csv}: no finished trial")
    best = min(rows, key=lambda r: (float(r["mean_cost"]), int(r["number"])))
    zs = sorted((k for k in best if k.startswith("z") and k[1:].isdigit()), key=lambda k: int(k[1:]))
    return int(best["number"]), {
        "k0": float(best["k0"]),
        "k1": float(best["k1"]),
        "thresholds": [float(best[z]) for z in zs],
    }


def _groups(values: Mapping) -> list[list]:
    """Keys grouped by equal value."""
    out: dict = {}
    for k, v in values.items():
        out.setdefault(v, []).append(k)
    return list(out.values())


def _fmt_params(p: Mapping) -> str:
    return ", ".join(f"{v:.3g}" for v in [p["k0"], p["k1"], *p["thresholds"]])


# The failure fraction first (netsim/analysis/tails.py), then the percentiles over all plants (with the number
# of plants above each: fewer than 10 is too few to measure it) and over the plants that did not fail.
CONTROL_COLS = [
    ("profile", "Profile"),
    ("protocol", "Protocol"),
    ("episodes", "Episodes"),
    ("failed_frac", "Failed"),
    ("failed_lo", "Failed lo"),
    ("failed_hi", "Failed hi"),
    ("failing_episodes", "Failing episodes"),
    ("failed_per_failing_episode", "Failed/failing ep."),
    ("median", "Median"),
    ("p99", "99%"),
    ("p99_lo", "99% lo"),
    ("p99_hi", "99% hi"),
    ("p99_above", "Plants above 99%"),
    ("p99.9", "99.9%"),
    ("p99.9_lo", "99.9% lo"),
    ("p99.9_hi", "99.9% hi"),
    ("p99.9_above", "Plants above 99.9%"),
    ("p99_ok", "99% not failed"),
    ("p99.9_ok", "99.9% not failed"),
    ("mean", "Mean"),
    ("ul_per", "UL PER"),
    ("dl_per", "DL PER"),
    ("tx_frac", "Tx frac"),
]


PAIRED_COLS = [
    ("a", "A"),
    ("b", "B"),
    ("episodes", "Episodes"),
    ("a_p99", "A 99%"),
    ("b_p99", "B 99%"),
    ("diff_p99", "Δ 99%"),
    ("diff_p99_lo", "Δ 99% lo"),
    ("diff_p99_hi", "Δ 99% hi"),
    ("verdict_p99", "At 99%"),
    ("a_p99.9", "A 99.9%"),
    ("b_p99.9", "B 99.9%"),
    ("diff_p99.9", "Δ 99.9%"),
    ("diff_p99.9_lo", "Δ 99.9% lo"),
    ("diff_p99.9_hi", "Δ 99.9% hi"),
    ("verdict_p99.9", "At 99.9%"),
]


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
