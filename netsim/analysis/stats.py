"""Statistics for netsim results: empirical CCDFs, percentiles with bootstrap intervals,
paired (common-random-numbers) comparisons between protocols, packet error rates.

Conventions
-----------
* Non-finite handling: NaN values are dropped by :func:`ccdf`, :func:`percentile` and
  :func:`percentile_ci` (a per-plant BLER is NaN when the plant made no attempt); +/-inf are kept.
* Percentiles use numpy's default ``method="linear"`` (type 7 of Hyndman & Fan).
* Bootstrap intervals use :func:`scipy.stats.bootstrap` with the **percentile** method by
  default.  BCa needs a jackknife, i.e. n resamples of size n-1: for 10^5 finite-horizon costs
  that is 10^10 values, far too slow, and for extreme quantiles the jackknife acceleration is
  itself unreliable.  ``method="basic"`` or ``"BCa"`` can be passed for small samples.
* Every bootstrap is seeded (``seed``, default 0): the same call gives the same interval.
* ``groups`` (e.g. the episode index of every plant) switches to a *cluster* bootstrap: whole
  groups are resampled, so the correlation between the subnetworks of one episode (same
  factory, same shadowing field) is respected.  Groups must all have the same size (every
  episode has N plants); the statistic is applied to the pooled values of the drawn groups.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Literal, cast

import numpy as np
from scipy import stats as _sps

__all__ = [
    "ccdf",
    "percentile",
    "percentile_ci",
    "bootstrap_ci",
    "paired_difference_ci",
    "paired_ratio_difference_ci",
    "interval_verdict",
    "packet_error_rate",
    "as_statistic",
]

Statistic = Callable[..., np.ndarray]

DEFAULT_RESAMPLES = 2000
# Elements (resamples x sample size) materialised per bootstrap batch (16 MB of float64):
# small enough to stay cache-friendly, large enough to amortise Python overhead.
_BATCH_ELEMENTS = 2_000_000


# ---------------------------------------------------------------------------------------------
# CCDF and percentiles
# ---------------------------------------------------------------------------------------------


def _clean(values) -> np.ndarray:
    x = np.asarray(values, dtype=float).ravel()
    return x[~np.isnan(x)]


def ccdf(values, inclusive: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """Empirical complementary CDF.

    Returns ``(x_sorted, p)``: ``x_sorted`` is the sorted sample (ties kept, NaN dropped) and
    ``p[i] = P(X > x_sorted[i])`` under the empirical distribution, i.e. the fraction of the
    sample strictly greater than ``x_sorted[i]``.  The empirical CCDF ``x -> P(X > x)`` is a
    right-continuous step function whose value on ``[x_(i), x_(i+1))`` is ``p[i]``; tied values
    all get the same ``p`` and the last point has ``p = 0``.

    With ``inclusive=True``, ``p[i] = P(X >= x_sorted[i])`` instead (left-continuous, ends at
    1/n): the form used for log-scale plots, whose tail must stop at 1/n rather than 0.

    Example: ``ccdf([3, 1, 2, 2, 5])`` -> x = [1, 2, 2, 3, 5], p = [.8, .4, .4, .2, 0].
    """
    x = np.sort(_clean(values))
    n = x.size
    if n == 0:
        return x, np.zeros(0)
    side: Literal["left", "right"] = "left" if inclusive else "right"
    p = (n - np.searchsorted(x, x, side=side)) / n
    return x, p


def percentile(values, q, axis=None):
    """Percentile(s) ``q`` in [0, 100] with numpy's default linear interpolation.

    NaNs are dropped when ``axis`` is None (the whole sample is one population); with an axis
    the array is passed to :func:`numpy.percentile` unchanged.
    """
    if axis is None:
        x = _clean(values)
        if x.size == 0:
            return np.full(np.shape(q), np.nan) if np.ndim(q) else np.nan
        return np.percentile(x, q)
    return np.percentile(np.asarray(values, dtype=float), q, axis=axis)


# ---------------------------------------------------------------------------------------------
# Bootstrap machinery
# ---------------------------------------------------------------------------------------------


def as_statistic(stat) -> Statistic:
    """Normalise a statistic to ``f(x, axis=-1)``.

    Accepts a callable taking ``(x, axis=...)`` (``np.mean``, ``np.median``, ...), a number
    ``q`` (the q-th percentile), or one of the strings ``"mean"``, ``"median"``, ``"max"``,
    ``"p<q>"`` (e.g. ``"p99"``, ``"p99.9"``).
    """
    if callable(stat):
        return stat
    if isinstance(stat, str):
        s = stat.strip().lower()
        named = {"mean": np.mean, "median": np.median, "max": np.max, "min": np.min}
        if s in named:
            return cast(Statistic, named[s])
        if s.startswith("p"):
            stat = float(s[1:])
        else:
            raise ValueError(f"unknown statistic {stat!r}")
    if isinstance(stat, (int, float, np.integer, np.floating)):
        q = float(stat)
        if not 0.0 <= q <= 100.0:
            raise ValueError(f"percentile {q} outside [0, 100]")

        def _pct(x, axis=-1, _q=q):
            return np.percentile(x, _q, axis=axis)

        return _pct
    raise TypeError(f"cannot use {stat!r} as a statistic")


def _group_matrix(values: np.ndarray, groups) -> np.ndarray:
    """Rearrange a 1-D sample into a (G, m) matrix, one row per group (equal sizes)."""
    groups = np.asarray(groups).ravel()
    if groups.shape != values.shape:
        raise ValueError("groups must have one entry per value")
    order = np.argsort(groups, kind="stable")
    _, counts = np.unique(groups[order], return_counts=True)
    if counts.size and np.any(counts != counts[0]):
        raise ValueError(f"cluster bootstrap needs groups of equal size (got sizes {counts.min()}..{counts.max()})")
    return values[order].reshape(counts.size, -1)


def _linear_percentile_inplace(v: np.ndarray, qs: np.ndarray) -> np.ndarray:
    """numpy's linear percentile along the last axis, partitioning ``v`` in place.

    Only for temporaries (bootstrap resamples).  Output shape: ``qs.shape + v.shape[:-1]``,
    as :func:`numpy.percentile` with ``axis=-1``.
    """
    n = v.shape[-1]
    q1 = np.atleast_1d(qs)
    h = (n - 1) * q1 / 100.0
    j = np.floor(h).astype(np.intp)
    g = h - j
    j1 = np.minimum(j + 1, n - 1)
    v.partition(np.unique(np.concatenate([j, j1])), axis=-1)
    lo = v[..., j]
    hi = v[..., j1]
    out = np.moveaxis(lo + g * (hi - lo), -1, 0)
    return out.reshape(np.shape(qs) + v.shape[:-1])


def _bootstrap_rows(
    rows: Sequence[np.ndarray],
    statistic: Callable,
    *,
    confidence: float,
    n_resamples: int,
    seed,
    method: str,
    batch: int | None,
):
    """Bootstrap over the leading axis of every array in ``rows`` jointly.

    ``statistic(*resampled)`` receives fresh arrays (it may modify them) of shape
    (b, n_rows * m) (each resampled row block flattened) and must reduce the last axis.
    Implemented through scipy.stats.bootstrap on an index array, which keeps scipy's interval
    methods while allowing joint (paired) and cluster resampling.
    """
    n_rows = rows[0].shape[0]
    if n_rows < 2:
        raise ValueError("need at least two resampling units for a bootstrap")
    width = int(np.prod(rows[0].shape[1:], dtype=np.int64)) if rows[0].ndim > 1 else 1
    if batch is None:
        batch = max(1, min(n_resamples, _BATCH_ELEMENTS // max(1, n_rows * width)))
    flat = [r.reshape(n_rows, width) for r in rows]

    def _stat(idx, axis=-1):
        idx = np.asarray(idx)
        lead = idx.shape[:-1]
        taken = [f[idx].reshape(*lead, n_rows * width) for f in flat]
        return statistic(*taken)

    res = _sps.bootstrap(
        (np.arange(n_rows),),
        _stat,
        n_resamples=n_resamples,
        batch=batch,
        vectorized=True,
        axis=-1,
        confidence_level=confidence,
        method=method,
        rng=np.random.default_rng(seed),
    )
    return res.confidence_interval.low, res.confidence_interval.high


def percentile_ci(
    values,
    q,
    confidence: float = 0.95,
    n_resamples: int = DEFAULT_RESAMPLES,
    seed=0,
    *,
    groups=None,
    method: str = "percentile",
    batch: int | None = None,
):
    """Percentile ``q`` and its bootstrap confidence interval: ``(estimate, low, high)``.

    ``q`` may be a scalar or a sequence (then each output is an array, one entry per q, all
    from the same resamples).  The estimate is :func:`percentile` on the full sample.
    Resampling is i.i.d. over values, or over whole groups when ``groups`` is given (see the
    module docstring).  Vectorised in batches of about 2e6 resampled values: q = 99.9 on 1e5
    values with 2000 resamples takes a few seconds.
    """
    x = np.asarray(values, dtype=float).ravel()
    keep = ~np.isnan(x)
    qs = np.asarray(q, dtype=float)
    estimate = percentile(x[keep], qs)

    if groups is None:
        sample = x[keep]
        if sample.size < 2:
            raise ValueError("need at least two values for a bootstrap")

        def _stat_iid(v, axis=-1):
            # scipy hands over fresh, writeable 2-D resamples; the full sample (1-D) and BCa's
            # jackknife views (read-only) must not be reordered, so copy those.
            if v.ndim == 1 or not v.flags.writeable:
                v = v.copy()
            return _linear_percentile_inplace(v, qs)

        if batch is None:
            batch = max(1, min(n_resamples, _BATCH_ELEMENTS // sample.size))
        res = _sps.bootstrap(
            (sample,),
            _stat_iid,
            n_resamples=n_resamples,
            batch=batch,
            vectorized=True,
            axis=-1,
            confidence_level=confidence,
            method=method,
            rng=np.random.default_rng(seed),
        )
        low, high = res.confidence_interval.low, res.confidence_interval.high
    else:
        if not keep.all():
            raise ValueError("NaN values with groups: drop them consistently before calling")
        rows = _group_matrix(x, groups)
        low, high = _bootstrap_rows(
            [rows],
            lambda v: _linear_percentile_inplace(v, qs),
            confidence=confidence,
            n_resamples=n_resamples,
            seed=seed,
            method=method,
            batch=batch,
        )
    if qs.ndim == 0:
        return float(estimate), float(low), float(high)
    return np.asarray(estimate), np.asarray(low), np.asarray(high)


def bootstrap_ci(
    values,
    stat=np.mean,
    confidence: float = 0.95,
    n_resamples: int = DEFAULT_RESAMPLES,
    seed=0,
    *,
    groups=None,
    method: str = "percentile",
    batch: int | None = None,
):
    """Bootstrap CI of any statistic of one sample: ``(estimate, low, high)``.

    ``stat`` is anything :func:`as_statistic` accepts.  NaNs are dropped (not allowed with
    ``groups``).  Resampling i.i.d. or by whole groups, as :func:`percentile_ci`.
    """
    x = np.asarray(values, dtype=float).ravel()
    keep = ~np.isnan(x)
    f = as_statistic(stat)
    if groups is None:
        rows = x[keep][:, None]
    else:
        if not keep.all():
            raise ValueError("NaN values with groups: drop them consistently before calling")
        rows = _group_matrix(x, groups)
    estimate = float(f(x[keep], axis=-1))
    low, high = _bootstrap_rows(
        [rows],
        lambda v: f(v, axis=-1),
        confidence=confidence,
        n_resamples=n_resamples,
        seed=seed,
        method=method,
        batch=batch,
    )
    return estimate, float(low), float(high)


def interval_verdict(lo: float, hi: float, a: str, b: str) -> str:
    """The reading of the interval [lo, hi] of a paired difference ``a - b``: ``"a lower"`` when it lies
    below 0, ``"b lower"`` above 0, else ``"not resolved"`` (never "equal")."""
    return f"{a} lower" if hi < 0 else f"{b} lower" if lo > 0 else "not resolved"


def paired_difference_ci(
    a,
    b,
    stat=np.mean,
    confidence: float = 0.95,
    n_resamples: int = DEFAULT_RESAMPLES,
    seed=0,
    *,
    groups=None,
    method: str = "percentile",
    batch: int | None = None,
):
    """Bootstrap CI of ``stat(a) - stat(b)`` for paired samples: ``(estimate, low, high)``.

    ``a`` and ``b`` are the same quantity for two protocols over the same units (common random
    numbers): element ``i`` of ``a`` and of ``b`` come from the same episode (and subnetwork).
    Resampling draws unit indices once and applies them to both arrays, so the world
    realisation an episode shares across protocols cancels in the difference.

    Resampling units: for 2-D ``a, b`` of shape (E, N) (episodes x subnetworks), whole episode
    rows; for 1-D arrays, single elements, or whole groups when ``groups`` (episode of each
    element) is given.  ``stat`` is anything :func:`as_statistic` accepts (callable with an
    ``axis`` argument, a percentile number, ``"mean"``, ``"p99.9"``...); it is applied to the
    pooled values of the resample.
    """
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    if a.shape != b.shape:
        raise ValueError(f"paired samples differ in shape: {a.shape} vs {b.shape}")
    f = as_statistic(stat)
    if a.ndim == 1 and groups is not None:
        ra, rb = _group_matrix(a, groups), _group_matrix(b, groups)
    elif a.ndim == 1:
        ra, rb = a[:, None], b[:, None]
    else:
        if groups is not None:
            raise ValueError("groups is only for 1-D samples; 2-D rows are already groups")
        ra, rb = a, b
    estimate = float(f(a.ravel(), axis=-1) - f(b.ravel(), axis=-1))

    def _diff(x, y):
        return f(x, axis=-1) - f(y, axis=-1)

    low, high = _bootstrap_rows(
        [ra, rb], _diff, confidence=confidence, n_resamples=n_resamples, seed=seed, method=method, batch=batch
    )
    return estimate, float(low), float(high)


def paired_ratio_difference_ci(
    num_a,
    den_a,
    num_b,
    den_b,
    confidence: float = 0.95,
    n_resamples: int = DEFAULT_RESAMPLES,
    seed=0,
):
    """Bootstrap CI of ``sum(num_a) / sum(den_a) - sum(num_b) / sum(den_b)``: ``(estimate, low, high)``.

    All four arrays have shape (E, ...) with row ``e`` of every array from episode ``e``; whole rows are
    resampled jointly (paired, clustered by episode). For pooled rates such as the packet error rate:
    failures over attempts of two runs of the same episodes."""
    mats = [np.asarray(m, dtype=float) for m in (num_a, den_a, num_b, den_b)]
    if len({m.shape for m in mats}) != 1:
        raise ValueError(f"paired ratio samples differ in shape: {[m.shape for m in mats]}")
    estimate = float(mats[0].sum() / mats[1].sum() - mats[2].sum() / mats[3].sum())

    def _diff(na, da, nb, db):
        return na.sum(-1) / da.sum(-1) - nb.sum(-1) / db.sum(-1)

    low, high = _bootstrap_rows(
        mats, _diff, confidence=confidence, n_resamples=n_resamples, seed=seed, method="percentile", batch=None
    )
    return estimate, float(low), float(high)


# ---------------------------------------------------------------------------------------------
# Radio metrics
# ---------------------------------------------------------------------------------------------


def packet_error_rate(failures, attempts, axis=None, pooled: bool = True):
    """Packet error rate per transmission attempt.

    ``pooled=True`` (default): ``sum(failures) / sum(attempts)`` over ``axis`` (all by
    default), the paper's "BLER statistics collected at every transmission instance"; NaN
    where there were no attempts.  ``pooled=False``: the element-wise ratio (e.g. one BLER per
    plant for a CCDF), NaN where ``attempts == 0``.
    """
    f = np.asarray(failures, dtype=float)
    n = np.asarray(attempts, dtype=float)
    if f.shape != n.shape:
        raise ValueError("failures and attempts differ in shape")
    if np.any(f < 0) or np.any(f > n):
        raise ValueError("need 0 <= failures <= attempts")
    if pooled:
        f = f.sum(axis=axis)
        n = n.sum(axis=axis)
    with np.errstate(invalid="ignore", divide="ignore"):
        out = np.where(n > 0, f / np.where(n > 0, n, 1.0), np.nan)
    return float(out) if np.ndim(out) == 0 else out
