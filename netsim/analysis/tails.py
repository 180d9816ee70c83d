"""The tail of a protocol's plants, reported honestly: the failure fraction first, with its
episode-cluster interval and how failures cluster, then the 99% and 99.9% cost over all plants and
over the plants that did not fail, each marked when too few plants lie above it to measure it.

Once more than 0.1% of plants fail, the 99.9% cost over all plants is the cost of a diverged plant,
whose size is set by the guard rails of the plant model (docs/MODEL.md §6), not by the protocol:
the failure fraction is the tail metric, and percentiles over the plants that did not fail say how
well the rest were controlled.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import NamedTuple

import numpy as np
from scipy import stats as _sps

from netsim.analysis import stats

__all__ = ["CLUSTER_AND_OK_KEYS", "THIN", "FailureFraction", "failure_fraction", "tail_stats", "thin_mark"]

THIN = 10  # a percentile with fewer plants above it than this is marked as thin
# the keys of :func:`tail_stats` beside the failure fraction, its interval and the two percentiles
# over all plants: how failures cluster, and the percentiles over the plants that did not fail
CLUSTER_AND_OK_KEYS = (
    "failing_episodes",
    "failed_per_failing_episode",
    "p99_above",
    "p99.9_above",
    "p99_ok",
    "p99_ok_above",
    "p99.9_ok",
    "p99.9_ok_above",
)


class FailureFraction(NamedTuple):
    """The share of failed plants and its interval, and how the failures cluster."""

    frac: float
    lo: float
    hi: float
    episodes: int
    failing_episodes: int
    per_failing_episode: float  # failed plants per failing episode (NaN when none failed)


def failure_fraction(
    failed, episode, confidence: float = 0.95, n_resamples: int = stats.DEFAULT_RESAMPLES, seed=0
) -> FailureFraction:
    """Failure fraction of plants ``failed`` (P,) bool, with ``episode`` (P,) their episode index.

    Interval: a percentile bootstrap resampling whole episodes (failures cluster: the plants of one
    episode share a world), of the ratio failed / plants, so episodes may hold unequal numbers of
    plants. A bootstrap cannot see beyond the failing episodes it was given (with none it gives
    [0, 0]), so the interval is widened to cover the Clopper-Pearson interval of the share of
    failing episodes, k of E, times the share of plants a failing episode loses (observed; 1 when
    no episode failed): the bound that still holds when failures come in cascades. On synthetic
    clustered failures its coverage is near nominal (tests/test_tails.py).
    """
    failed = np.asarray(failed, dtype=bool).ravel()
    episode = np.asarray(episode).ravel()
    if failed.shape != episode.shape:
        raise ValueError("failed and episode must have one entry per plant")
    if failed.size == 0:
        return FailureFraction(math.nan, math.nan, math.nan, 0, 0, math.nan)
    _, inverse = np.unique(episode, return_inverse=True)
    lost = np.bincount(inverse, weights=failed).astype(float)  # (E,) failed plants per episode
    plants = np.bincount(inverse).astype(float)  # (E,)
    E, k = lost.size, int((lost > 0).sum())
    frac = float(lost.sum() / plants.sum())
    lo = hi = frac
    if 0 < k and E >= 2:
        rows = np.stack([lost, plants], axis=1)  # (E, 2): resampled together, episode by episode

        def ratio(v: np.ndarray) -> np.ndarray:
            pairs = v.reshape(*v.shape[:-1], E, 2)
            return pairs[..., 0].sum(-1) / pairs[..., 1].sum(-1)

        lo, hi = stats._bootstrap_rows(
            [rows], ratio, confidence=confidence, n_resamples=n_resamples, seed=seed, method="percentile", batch=None
        )
    alpha = 1.0 - confidence
    share = float(np.mean(lost[lost > 0] / plants[lost > 0])) if k else float(1.0 / plants.mean())
    cp_lo = float(_sps.beta.ppf(alpha / 2, k, E - k + 1)) if k > 0 else 0.0
    cp_hi = float(_sps.beta.ppf(1 - alpha / 2, k + 1, E - k)) if k < E else 1.0
    per = float(lost[lost > 0].mean()) if k else math.nan
    return FailureFraction(frac, min(float(lo), cp_lo * share), max(float(hi), cp_hi * share), E, k, per)


def _percentile(cost: np.ndarray, q: float) -> tuple[float, int]:
    """(percentile q of ``cost``, number of values strictly above it); (NaN, 0) for no values."""
    if cost.size == 0:
        return math.nan, 0
    v = float(np.percentile(cost, q))
    return v, int(np.count_nonzero(cost > v))


def tail_stats(
    cost, failed, episode, confidence: float = 0.95, n_resamples: int = stats.DEFAULT_RESAMPLES, seed=0
) -> dict[str, float]:
    """The tail row of one protocol's plants: ``cost`` (P,) finite-horizon cost, ``failed`` (P,) bool,
    ``episode`` (P,). Keys: ``failed_frac``, ``failed_lo``, ``failed_hi`` (:func:`failure_fraction`),
    ``failing_episodes``, ``failed_per_failing_episode``; ``p99``, ``p99.9`` over all plants and
    ``p99_ok``, ``p99.9_ok`` over the plants that did not fail, each with ``<key>_above``, the number of
    plants above it (fewer than :data:`THIN`: too few to measure it)."""
    cost = np.asarray(cost, dtype=float).ravel()
    failed = np.asarray(failed, dtype=bool).ravel()
    ff = failure_fraction(failed, episode, confidence, n_resamples, seed)
    row: dict[str, float] = {
        "failed_frac": ff.frac,
        "failed_lo": ff.lo,
        "failed_hi": ff.hi,
        "failing_episodes": ff.failing_episodes,
        "failed_per_failing_episode": ff.per_failing_episode,
    }
    for suffix, sample in (("", cost), ("_ok", cost[~failed])):
        for q in (99.0, 99.9):
            key = f"p{q:g}{suffix}"
            row[key], row[f"{key}_above"] = _percentile(sample, q)
    return row


def thin_mark(row: Mapping, key: str) -> str:
    """ "*" when fewer than :data:`THIN` plants lie above percentile ``key`` of ``row``, else ""."""
    above = row.get(f"{key}_above")
    return "*" if above is not None and above < THIN else ""
