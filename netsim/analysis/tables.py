"""Tables from netsim run directories: control performance, execution overhead, rendering.

A *column table* here is a ``dict[str, numpy.ndarray]`` of equal-length columns (what
:func:`load_run` gives for a run's plants and costs, netsim/core/results.py); string columns are numpy
``str`` arrays.  A *row list* is a ``list[dict]``, one dict per table row, which
:func:`render` prints as aligned text, CSV or Markdown.  No pandas: pyarrow + numpy only.
"""

from __future__ import annotations

import csv
import hashlib
import io
import math
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path

import numpy as np

from netsim.analysis import stats, tails
from netsim.core import results
from netsim.core.results import DELIVERY_COLUMNS, SENSING_KINDS, SIGNALLING_KINDS, read_columns

__all__ = [
    "SENSING_KINDS",
    "SIGNALLING_KINDS",
    "DEFAULT_FRAMES",
    "load_run",
    "read_columns",
    "protocols_in",
    "select",
    "series",
    "bler_series",
    "paired_matrix",
    "control_table",
    "overhead_table",
    "sensitivity_table",
    "format_value",
    "render",
    "CONTROL_COLUMNS",
    "CONTROL_DATA_COLUMNS",
    "CONTROL_CI_COLUMNS",
    "Cell",
    "headline_cells",
    "marked_cell",
    "OVERHEAD_COLUMNS",
]

DEFAULT_FRAMES = 1000  # T of the design (1000 frames of 1 ms), used when no run.json is at hand


# ---------------------------------------------------------------------------------------------
# Loading and selecting
# ---------------------------------------------------------------------------------------------


def load_run(directory) -> dict:
    """Load a run directory.

    Returns ``{"dir": Path, "run": dict from run.json (or {}), "plants": columns or None,
    "costs": columns or None}`` (netsim/core/results.py).  The trace is not loaded (it can be large); its path
    is given as ``"trace_path"`` when present.
    """
    d = Path(directory)
    if not d.is_dir():
        raise FileNotFoundError(f"no run directory {d}")
    out: dict = {"dir": d, "run": results.read_info(d)}
    for name in ("plants", "costs"):
        f = d / results.table_file(name)
        out[name] = read_columns(f) if f.exists() else None
    trace = d / results.TRACE
    out["trace_path"] = trace if trace.exists() else None
    return out


def _nrows(table: Mapping[str, np.ndarray]) -> int:
    return len(next(iter(table.values()))) if table else 0


def protocols_in(table: Mapping[str, np.ndarray], order: Sequence[str] | None = None) -> list[str]:
    """Protocols present in ``table`` in order of first appearance, or, with ``order``
    (e.g. run.json's list), those of ``order`` that are present followed by any others."""
    present = list(dict.fromkeys(np.asarray(table["protocol"]).tolist()))
    if order is None:
        return present
    have = set(present)
    first = [p for p in order if p in have]
    return first + [p for p in present if p not in set(first)]


def select(table: Mapping[str, np.ndarray], **equal) -> dict[str, np.ndarray]:
    """Rows where every ``column == value`` (a value may also be a list: membership)."""
    mask = np.ones(_nrows(table), dtype=bool)
    for col, val in equal.items():
        c = np.asarray(table[col])
        if isinstance(val, (list, tuple, set, np.ndarray)):
            # a set as a list: np.isin would take a set as one 0-d object element and match nothing
            mask &= np.isin(c, list(val) if isinstance(val, set) else val)
        else:
            mask &= c == val
    return {k: np.asarray(v)[mask] for k, v in table.items()}


def series(
    table: Mapping[str, np.ndarray], column: str = "cost", protocols: Sequence[str] | None = None, **equal
) -> dict[str, np.ndarray]:
    """``{protocol: values of column}``, e.g. the finite-horizon costs for a CCDF plot.
    Extra keyword filters (``plant_type=1``) are applied first."""
    t = select(table, **equal) if equal else table
    return {p: np.asarray(t[column])[np.asarray(t["protocol"]) == p] for p in protocols_in(t, protocols)}


def bler_series(
    plants: Mapping[str, np.ndarray], link: str = "ul", protocols: Sequence[str] | None = None
) -> dict[str, np.ndarray]:
    """``{protocol: per-plant packet error rate}`` for ``link`` in {"ul", "dl"}; plants that
    made no attempt are dropped (the pooled rates are in :func:`control_table`)."""
    if link not in ("ul", "dl"):
        raise ValueError("link must be 'ul' or 'dl'")
    out = {}
    for p in protocols_in(plants, protocols):
        m = np.asarray(plants["protocol"]) == p
        r = stats.packet_error_rate(plants[f"{link}_failures"][m], plants[f"{link}_attempts"][m], pooled=False)
        out[p] = r[~np.isnan(r)]
    return out


def paired_matrix(
    plants: Mapping[str, np.ndarray], protocols: Sequence[str], column: str = "cost"
) -> tuple[np.ndarray, list[np.ndarray]]:
    """Align ``column`` of several protocols on common (episode, subnet) pairs ((episode, subnet,
    device) with several pairs per subnetwork).

    Returns ``(episodes, [matrix per protocol])`` with each matrix of shape (E, N): episodes
    present for every protocol with all of their subnets, rows sorted by episode, columns by
    subnet; ready for :func:`netsim.analysis.stats.paired_difference_ci`.
    """
    proto = np.asarray(plants["protocol"])
    ep_all = np.asarray(plants["episode"])
    sub_all = np.asarray(plants["subnet"])
    if "device" in plants:  # several pairs per subnetwork: align on (subnet, device)
        device = np.asarray(plants["device"], np.int64)
        sub_all = sub_all * (int(device.max(initial=0)) + 1) + device
    subnets = np.unique(sub_all)
    common: np.ndarray | None = None
    for p in protocols:
        m = proto == p
        if not m.any():
            raise ValueError(f"protocol {p!r} not in plants")
        eps, counts = np.unique(ep_all[m], return_counts=True)
        eps = eps[counts == subnets.size]
        common = eps if common is None else np.intersect1d(common, eps)
    assert common is not None, "paired_matrix needs at least one protocol"
    mats = []
    for p in protocols:
        m = proto == p
        e, s, v = ep_all[m], sub_all[m], np.asarray(plants[column], dtype=float)[m]
        keep = np.isin(e, common)
        mat = np.full((common.size, subnets.size), np.nan)
        mat[np.searchsorted(common, e[keep]), np.searchsorted(subnets, s[keep])] = v[keep]
        mats.append(mat)
    return common, mats


# ---------------------------------------------------------------------------------------------
# Control table
# ---------------------------------------------------------------------------------------------

# What people read (cells from :func:`headline_cells`): the failure fraction first, with its interval
# and how failures cluster, then the cost percentiles over all plants and over those that did not fail.
CONTROL_COLUMNS = [
    ("protocol", "Protocol"),
    ("episodes", "Episodes"),
    ("failed_cell", "Failed [95% CI]"),
    ("failing_cell", "Failing episodes"),
    ("per_failing_cell", "Failed/failing ep."),
    ("median", "Median"),
    ("p99_cell", "99%"),
    ("p99.9_cell", "99.9%"),
    ("p99_ok_cell", "99% not failed"),
    ("p99.9_ok_cell", "99.9% not failed"),
    ("mean", "Mean cost"),
    ("ul_per", "UL PER"),
    ("dl_per", "DL PER"),
    ("tx_frac", "Tx frac"),
]
# What programs read (CSV, JSON): the numbers behind those cells, full precision.
CONTROL_DATA_COLUMNS = [
    "protocol",
    "episodes",
    "plants",
    "failed_frac",
    "failed_lo",
    "failed_hi",
    "failing_episodes",
    "failed_per_failing_episode",
    "median",
    "p99",
    "p99_above",
    "p99.9",
    "p99.9_above",
    "p99_ok",
    "p99_ok_above",
    "p99.9_ok",
    "p99.9_ok_above",
    "mean",
    "ul_per",
    "dl_per",
    "tx_frac",
]
THIN_NOTE = (
    f"Failed: share of plants that left the failure box, with its episode-cluster 95% interval. "
    f"* marks a percentile with fewer than {tails.THIN} plants above it: too few to measure it."
)
CONTROL_CI_COLUMNS = [
    ("mean_lo", "Mean lo"),
    ("mean_hi", "Mean hi"),
    ("p99_lo", "99% lo"),
    ("p99_hi", "99% hi"),
    ("p99.9_lo", "99.9% lo"),
    ("p99.9_hi", "99.9% hi"),
]


def _run_parts(obj):
    """Accept either a column table or a :func:`load_run` dict."""
    if isinstance(obj, Mapping) and "run" in obj and ("plants" in obj or "costs" in obj):
        return obj, obj.get("run", {})
    return None, {}


def control_table(
    plants,
    frames: int | None = None,
    *,
    protocols: Sequence[str] | None = None,
    ci: bool = False,
    confidence: float = 0.95,
    n_resamples: int = stats.DEFAULT_RESAMPLES,
    seed=0,
    reference: str | None = None,
    **equal,
) -> list[dict]:
    """One row per protocol from ``plants`` (columns, or a :func:`load_run` dict).

    Row keys: ``protocol, episodes, plants, mean, median`` (finite-horizon cost over all plants of
    the protocol), the tail of :func:`netsim.analysis.tails.tail_stats` (``failed_frac`` with
    ``failed_lo/hi``, ``failing_episodes``, ``failed_per_failing_episode``, ``p99``, ``p99.9`` over all
    plants and ``p99_ok``, ``p99.9_ok`` over those that did not fail, each with ``<key>_above``),
    ``ul_per, dl_per`` (pooled packet error rate per attempt: total failures / total attempts),
    ``tx_frac`` (mean over plants of tx_frames / frames).
    ``frames`` defaults to run.json's ``frames`` when a load_run dict is passed, else to 1000.
    ``ci=True`` adds ``mean_lo/hi, p99_lo/hi, p99.9_lo/hi``: percentile-bootstrap intervals
    resampling whole episodes (the subnetworks of one episode share a world realisation);
    when a filter leaves episodes with unequal plant counts (e.g. ``plant_type=1``) plants
    are resampled i.i.d. instead.  ``ci_unit`` says which ("episode" or "plant").
    ``reference`` (a protocol name) adds ``tx_rel`` = tx_frac / tx_frac of the reference (the
    paper: CADIC (Modified) transmits 60% of the time compared to SISA).
    Extra keyword filters (e.g. ``plant_type=2``) select plants first.
    """
    run, meta = _run_parts(plants)
    if run is not None:
        plants = run["plants"]
        protocols = protocols if protocols is not None else meta.get("protocols")
    if frames is None:
        frames = int(meta.get("frames", DEFAULT_FRAMES))
    if equal:
        plants = select(plants, **equal)
    proto = np.asarray(plants["protocol"])
    rows = []
    for p in protocols_in(plants, protocols):
        m = proto == p
        columns = (
            np.asarray(plants["cost"], dtype=float)[m],
            np.asarray(plants["failed"][m], dtype=bool),
            np.asarray(plants["episode"])[m],
            *(np.asarray(plants[k])[m] for k in ("ul_failures", "ul_attempts", "dl_failures", "dl_attempts")),
            np.asarray(plants["tx_frames"][m], dtype=float),
        )
        rows.append(_protocol_row(p, columns, frames, ci, confidence, n_resamples, seed))
    if reference is not None:
        ref = [r for r in rows if r["protocol"] == reference]
        if not ref:
            raise ValueError(f"reference protocol {reference!r} not in plants")
        for r in rows:
            r["tx_rel"] = r["tx_frac"] / ref[0]["tx_frac"] if ref[0]["tx_frac"] > 0 else math.nan
    return rows


#: control_table's rows by what they are computed from (a digest of the protocol's plant columns and
#: the arguments): the reproduction's items read the same runs (item 2 and item 4 the N = 15 runs), and
#: a row's bootstrap intervals are its costliest part. The same inputs give the same row, so a hit
#: returns what the computation would.
_ROWS: dict[tuple, dict] = {}
_ROWS_MAX = 512


def _protocol_row(p: str, columns: tuple, frames: int, ci: bool, confidence: float, n_resamples: int, seed) -> dict:
    """One protocol's row of :func:`control_table` from its plants' columns (cost, failed, episode,
    UL failures, UL attempts, DL failures, DL attempts, tx frames: each (plants,)), memoised in
    :data:`_ROWS` when ``seed`` is a plain integer (a Generator's draws depend on its state)."""
    key = None
    if isinstance(seed, int) and not isinstance(seed, bool):
        h = hashlib.sha1()
        for a in columns:
            a = np.ascontiguousarray(a)
            h.update(f"{a.dtype}{a.shape}".encode())
            h.update(a.tobytes())
        key = (p, h.hexdigest(), frames, ci, confidence, n_resamples, seed)
        if key in _ROWS:
            return dict(_ROWS[key])
    cost, failed, ep, ulf, ula, dlf, dla, tx = columns
    row = {
        "protocol": p,
        "episodes": int(np.unique(ep).size),
        "plants": int(cost.size),
        "mean": float(np.mean(cost)),
        "median": float(np.median(cost)),
        **tails.tail_stats(cost, failed, ep, confidence, n_resamples, seed),
        "ul_per": stats.packet_error_rate(ulf, ula),
        "dl_per": stats.packet_error_rate(dlf, dla),
        "tx_frac": float(np.mean(tx / frames)),
    }
    if ci:
        _, counts = np.unique(ep, return_counts=True)
        clustered = counts.size >= 2 and np.all(counts == counts[0])
        groups = ep if clustered else None
        kw = dict(confidence=confidence, n_resamples=n_resamples, seed=seed, groups=groups)
        if cost.size >= 2:
            _, lo, hi = stats.percentile_ci(cost, [99.0, 99.9], **kw)
            _, mlo, mhi = stats.bootstrap_ci(cost, np.mean, **kw)
        else:
            lo = hi = [math.nan, math.nan]
            mlo = mhi = math.nan
        row.update(
            {
                "mean_lo": float(mlo),
                "mean_hi": float(mhi),
                "p99_lo": float(lo[0]),
                "p99_hi": float(hi[0]),
                "p99.9_lo": float(lo[1]),
                "p99.9_hi": float(hi[1]),
                "ci_unit": "episode" if clustered else "plant",
            }
        )
    if key is not None:
        if len(_ROWS) >= _ROWS_MAX:
            _ROWS.pop(next(iter(_ROWS)))
        _ROWS[key] = dict(row)
    return row


# ---------------------------------------------------------------------------------------------
# Overhead table
# ---------------------------------------------------------------------------------------------

OVERHEAD_COLUMNS = [
    ("protocol", "Protocol"),
    ("episodes", "Episodes"),
    ("sensing_per_subnet_frame", "Sensing/subnet/frame"),
    ("signalling_per_subnet_frame", "Signalling/subnet/frame"),
    ("sensing_per_episode", "Sensing/episode"),
    ("signalling_per_episode", "Signalling/episode"),
    ("signalling_bits_per_episode", "Signalling bits/episode"),
]


def overhead_table(
    costs,
    n_subnets: int | None = None,
    frames: int | None = None,
    period_frames: int | Mapping[str, int] | None = None,
    *,
    protocols: Sequence[str] | None = None,
    episodes: int | None = None,
    by_kind: bool = False,
) -> list[dict]:
    """Execution overhead per protocol from ``costs`` (columns, or a :func:`load_run` dict,
    whose run.json then supplies ``n_subnets``, ``frames``, ``protocols``).

    Row keys: ``episodes``; ``sensing_per_subnet_frame`` (RSSI_SENSE + CHANNEL_SENSE counts
    per subnetwork per frame), ``signalling_per_subnet_frame`` (REF_SIGNAL + CHANNEL_REPORT +
    ALLOCATION + PARAMS), ``sensing_per_episode`` / ``signalling_per_episode`` (all subnets,
    mean over episodes), ``sensing_bits_per_episode`` / ``signalling_bits_per_episode``,
    ``signalling_bits_per_subnet_frame``, ``signalling_values_per_episode`` (costs.parquet's
    ``values``: the paper's count of messages, a packed CHANNEL_REPORT counting its L N gains).
    ``period_frames`` (one int, or ``{protocol: frames}``) adds ``sensing_per_subnet_period``,
    ``signalling_per_period`` (all subnets) and ``sensing_per_period`` (all subnets): the
    units of the paper's complexity section (e.g. SISA: L(N-1) sensings per subnetwork and
    L N^2 + N messages per 10-frame period; CADIC: L sensings per subnetwork per frame).
    ``by_kind=True`` adds ``<KIND>_per_episode`` for every sensing and signalling kind.
    From the transports' columns of costs.parquet (docs/MODEL.md §8; NaN for runs made before them),
    over the signalling kinds: ``signalling_delivered_per_episode`` and ``signalling_lost_per_episode``
    (lane-messages), ``signalling_delay_us_mean`` (µs, over the deliveries; NaN if none),
    ``signalling_delay_us_max`` and ``signalling_airtime_us_per_episode``.

    Episodes per protocol are the distinct episodes it has in ``costs`` (every transmitting
    protocol has UL_DATA rows), unless ``episodes`` is given.  A protocol listed in
    ``protocols`` (or run.json) but absent from ``costs`` gets zero overhead over ``episodes``
    (or run.json's ``episodes``) episodes, NaN if neither is known.  Rows follow
    ``protocols``, then any other protocol found in ``costs``.
    """
    run, meta = _run_parts(costs)
    if run is not None:
        costs = run["costs"]
        protocols = protocols if protocols is not None else meta.get("protocols")
    n_subnets = n_subnets if n_subnets is not None else meta.get("n_subnets")
    frames = frames if frames is not None else meta.get("frames", DEFAULT_FRAMES)
    if n_subnets is None:
        raise ValueError("n_subnets is required (or pass a load_run dict with run.json)")
    proto = np.asarray(costs["protocol"])
    kind = np.asarray(costs["kind"])
    count = np.asarray(costs["count"], dtype=np.int64)
    bits = np.asarray(costs["bits"], dtype=np.int64)
    names = protocols_in(costs)
    if protocols is not None:
        names = list(dict.fromkeys(list(protocols) + names))
    delivery = _delivery_columns(costs, count.size)
    names_cols = costs.column_names if hasattr(costs, "column_names") else list(costs)
    # the paper's count of signalling messages (a packed report: its L N gains); runs before it: the count
    values = np.asarray(costs["values"], dtype=np.int64) if "values" in names_cols else count
    rows = []
    for p in names:
        m = proto == p
        e = episodes if episodes is not None else int(np.unique(costs["episode"][m]).size)
        if e == 0 and meta.get("episodes"):
            e = int(meta["episodes"])
        sens = m & np.isin(kind, SENSING_KINDS)
        sig = m & np.isin(kind, SIGNALLING_KINDS)
        tot = {
            "sens": int(count[sens].sum()),
            "sig": int(count[sig].sum()),
            "sens_bits": int(bits[sens].sum()),
            "sig_bits": int(bits[sig].sum()),
            "sig_values": int(values[sig].sum()),
        }
        per_ep = {k: (v / e if e else math.nan) for k, v in tot.items()}
        per_sf = {k: v / (n_subnets * frames) for k, v in per_ep.items()}
        row = {
            "protocol": p,
            "episodes": int(e),
            "sensing_per_subnet_frame": per_sf["sens"],
            "signalling_per_subnet_frame": per_sf["sig"],
            "sensing_per_episode": per_ep["sens"],
            "signalling_per_episode": per_ep["sig"],
            "sensing_bits_per_episode": per_ep["sens_bits"],
            "signalling_bits_per_episode": per_ep["sig_bits"],
            "signalling_bits_per_subnet_frame": per_sf["sig_bits"],
            "signalling_values_per_episode": per_ep["sig_values"],
        }
        if period_frames is not None:
            pf: float | None = period_frames.get(p) if isinstance(period_frames, Mapping) else period_frames
            if pf is None:
                pf = math.nan
            row["period_frames"] = pf
            row["sensing_per_subnet_period"] = per_sf["sens"] * pf
            row["sensing_per_period"] = per_sf["sens"] * pf * n_subnets
            row["signalling_per_period"] = per_sf["sig"] * pf * n_subnets
        row.update(_delivery_row(delivery, sig, e))
        if by_kind:
            for k in SENSING_KINDS + SIGNALLING_KINDS:
                row[f"{k}_per_episode"] = int(count[m & (kind == k)].sum()) / e if e else math.nan
                row[f"{k}_values_per_episode"] = int(values[m & (kind == k)].sum()) / e if e else math.nan
        rows.append(row)
    return rows


def _delivery_columns(costs, n: int) -> dict[str, np.ndarray]:
    """The transports' columns of ``costs`` as float arrays (NaN where the run has none)."""
    names = costs.column_names if hasattr(costs, "column_names") else list(costs)
    return {c: np.asarray(costs[c], float) if c in names else np.full(n, math.nan) for c in DELIVERY_COLUMNS}


def _delivery_row(d: Mapping[str, np.ndarray], sel: np.ndarray, episodes: int) -> dict[str, float]:
    """Signalling deliveries, losses, delay and airtime of the rows ``sel`` of costs, per episode."""
    dlv = d["delivered"][sel]
    with np.errstate(invalid="ignore"):
        wsum = np.nansum(d["delay_us_mean"][sel] * dlv)
    total = float(dlv.sum())
    mx = d["delay_us_max"][sel]
    return {
        "signalling_delivered_per_episode": total / episodes if episodes else math.nan,
        "signalling_lost_per_episode": float(d["lost"][sel].sum()) / episodes if episodes else math.nan,
        "signalling_delay_us_mean": float(wsum) / total if total > 0 else math.nan,
        "signalling_delay_us_max": float(np.nanmax(mx)) if np.isfinite(mx).any() else math.nan,
        "signalling_airtime_us_per_episode": float(d["airtime_us"][sel].sum()) / episodes if episodes else math.nan,
    }


def sensitivity_table(
    values: Mapping[tuple[int, int], float], params: Mapping[int, Sequence[float]] | None = None
) -> list[dict]:
    """The paper's train-N x test-N table: ``values[(train_n, test_n)]`` (e.g. the 99.9%
    cost) -> rows ``{"train N": n, "<test_n>": value, ...}``; ``params[train_n]`` (k0, k1,
    z1, ...) adds a ``params`` column."""
    trains = sorted({k[0] for k in values})
    tests = sorted({k[1] for k in values})
    rows = []
    for tr in trains:
        row: dict = {"train N": tr}
        if params is not None:
            row["params"] = ", ".join(f"{v:g}" for v in params.get(tr, ()))
        for te in tests:
            row[f"test N={te}"] = values.get((tr, te), math.nan)
        rows.append(row)
    return rows


# ---------------------------------------------------------------------------------------------
# Rendering
# ---------------------------------------------------------------------------------------------


def plain_value(v):
    """A cell as a plain Python value: numpy scalars to Python numbers, lists and tuples element-wise."""
    if isinstance(v, np.generic):
        return v.item()
    if isinstance(v, (list, tuple)):
        return [plain_value(x) for x in v]
    return v


def full_precision_cell(v) -> str:
    """A CSV cell at full precision: floats as their shortest exact repr, None empty."""
    v = plain_value(v)
    if v is None:
        return ""
    return repr(v) if isinstance(v, float) else str(v)


def csv_rows(rows: Sequence[Mapping], keys: Sequence[str], cell=full_precision_cell) -> str:
    """Rows as CSV text with ``keys`` as the header, each cell written by ``cell`` (full precision)."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(list(keys))
    for r in rows:
        w.writerow([cell(r.get(k)) for k in keys])
    return buf.getvalue()


def format_value(v, digits: int = 4) -> str:
    """Human formatting: ints as ints; floats rounded to ``digits`` significant digits, in
    fixed notation between 1e-3 and 1e6 (``17.64``, ``0.03512``, ``135000``) and scientific
    outside (``1.234e-05``); NaN as ``nan``, booleans as yes/no, None as empty."""
    if v is None:
        return ""
    if isinstance(v, (bool, np.bool_)):
        return "yes" if v else "no"
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    if isinstance(v, (float, np.floating)):
        x = float(v)
        if math.isnan(x):
            return "nan"
        if math.isinf(x):
            return "inf" if x > 0 else "-inf"
        if x == 0:
            return "0"
        r = float(f"{x:.{digits}g}")
        a = abs(r)
        if 1e-3 <= a < 1e6:
            decimals = max(0, digits - 1 - int(math.floor(math.log10(a))))
            return f"{r:.{decimals}f}"
        return f"{x:.{digits - 1}e}"
    return str(v)


class Cell(str):
    """A number already formatted for people (e.g. ``"0.27% [0.10%, 0.45%]"``): right-aligned by
    :func:`render` like a number."""


def marked_cell(row: Mapping, key: str) -> Cell:
    """``row[key]`` formatted, with a "*" when fewer than :data:`netsim.analysis.tails.THIN` plants lie above
    that percentile (``row[key + "_above"]``)."""
    return Cell(format_value(row[key]) + tails.thin_mark(row, key))


def _percent(x: float) -> str:
    return "nan" if x is None or math.isnan(x) else f"{format_value(100.0 * x, 3)}%"


def headline_cells(rows: Sequence[Mapping]) -> list[dict]:
    """Control-table rows with the human cells of :data:`CONTROL_COLUMNS` added: the failure fraction
    and its interval in percent, the failing episodes ("k of E"), the failed plants per failing
    episode, and the percentiles with a "*" when fewer than :data:`netsim.analysis.tails.THIN` plants lie
    above them."""
    out = []
    for r in rows:
        c = dict(r)
        c["failed_cell"] = Cell(
            f"{_percent(r['failed_frac'])} [{_percent(r['failed_lo'])}, {_percent(r['failed_hi'])}]"
        )
        c["failing_cell"] = Cell(f"{r['failing_episodes']} of {r['episodes']}")
        c["per_failing_cell"] = Cell(format_value(r["failed_per_failing_episode"]) if r["failing_episodes"] else "-")
        for key in ("p99", "p99.9", "p99_ok", "p99.9_ok"):
            c[f"{key}_cell"] = marked_cell(r, key)
        out.append(c)
    return out


def _norm_columns(rows: Sequence[Mapping], columns) -> list[tuple[str, str]]:
    if columns is None:
        keys: list[str] = []
        for r in rows:
            keys.extend(k for k in r if k not in keys)
        return [(k, k) for k in keys]
    out = []
    for c in columns:
        out.append((c, c) if isinstance(c, str) else (c[0], c[1]))
    return out


def _is_numeric(v) -> bool:
    return isinstance(v, (int, float, np.integer, np.floating, Cell)) and not isinstance(v, bool)


def render(rows: Sequence[Mapping], columns: Iterable | None = None, fmt: str = "table", digits: int = 4) -> str:
    """Render a row list.

    ``columns``: keys, or ``(key, header)`` pairs, in order (default: every key, first-seen
    order); ``CONTROL_COLUMNS`` and ``OVERHEAD_COLUMNS`` are ready-made.  ``fmt``: "table"
    (aligned plain text, numbers right-aligned), "csv" or "markdown" (GitHub pipe table).
    Missing cells are empty.  Numbers use :func:`format_value` with ``digits`` significant
    digits in all three formats.
    """
    cols = _norm_columns(rows, columns)
    headers = [h for _, h in cols]
    cells = [[format_value(r.get(k), digits) for k, _ in cols] for r in rows]
    numeric = [
        all(_is_numeric(r.get(k)) for r in rows if r.get(k) is not None) and any(r.get(k) is not None for r in rows)
        for k, _ in cols
    ]
    if fmt == "csv":
        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        w.writerow(headers)
        w.writerows(cells)
        return buf.getvalue()
    if fmt == "markdown":

        def esc(s: str) -> str:
            return s.replace("|", "\\|")

        lines = [
            "| " + " | ".join(esc(h) for h in headers) + " |",
            "|" + "|".join("---:" if num else ":---" for num in numeric) + "|",
        ]
        lines += ["| " + " | ".join(esc(c) for c in row) + " |" for row in cells]
        return "\n".join(lines) + "\n"
    if fmt == "table":
        widths = [max([len(h)] + [len(row[i]) for row in cells]) for i, h in enumerate(headers)]

        def line(vals):
            return "  ".join(v.rjust(wd) if num else v.ljust(wd) for v, wd, num in zip(vals, widths, numeric)).rstrip()

        out = [line(headers), "  ".join("-" * wd for wd in widths)]
        out += [line(row) for row in cells]
        return "\n".join(out) + "\n"
    raise ValueError(f"unknown format {fmt!r}; use 'table', 'csv' or 'markdown'")
