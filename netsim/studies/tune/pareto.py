"""The Pareto set of the finished trials and netsim's rule that chooses one of them (the paper
reports its values as the ones "which minimizes both objectives" and names no rule otherwise)."""

from __future__ import annotations

import numpy as np


def pareto_mask(f: np.ndarray) -> np.ndarray:
    """(n,) bool: rows of ``f`` (n, 2) not dominated (<= in both, < in one) by another row."""
    f = np.asarray(f, float)
    n = len(f)
    mask = np.ones(n, bool)
    for i in range(n):
        le = np.all(f <= f[i], axis=1)
        lt = np.any(f < f[i], axis=1)
        if np.any(le & lt):
            mask[i] = False
    return mask


def normalised_scores(p: np.ndarray) -> np.ndarray:
    """(n,) the sum of each row's objectives of ``p`` (n, m) min-max normalised over the rows (an
    objective equal in every row counts 0; NaN scores +inf): the pick rule's score."""
    p = np.asarray(p, float)
    lo, hi = p.min(axis=0), p.max(axis=0)
    span = np.where(hi > lo, hi - lo, 1.0)
    with np.errstate(invalid="ignore"):
        return np.nan_to_num(((p - lo) / span).sum(axis=1), nan=np.inf)


def choose(f: np.ndarray, mask: np.ndarray) -> tuple[int, str]:
    """Index of the chosen row and the rule that applied (a trial that minimises both objectives;
    else netsim's smallest sum of objectives min-max normalised over the Pareto set). Ties: first row."""
    f = np.asarray(f, float)
    best = np.all(f == f.min(axis=0), axis=1)
    if best.any():
        return int(np.flatnonzero(best)[0]), "minimises both objectives"
    idx = np.flatnonzero(mask)
    score = normalised_scores(f[idx])
    k = int(np.argmin(score))
    return int(idx[k]), (
        f"no trial minimises both objectives; smallest sum of min-max-normalised "
        f"objectives over the Pareto set ({len(idx)} trials, score {score[k]:.4g})"
    )
