"""The tuner's search space (paper: "Bayesian optimization configurations"): k0 in [0, 1], k1 in
(0, 100], z1 in (k1, 200], z_i in (z_{i-1}, 100 (i + 1)], defined by run (each bound may be the
trial's previous value), and the conversions of a trial to parameters and scenario keys."""

from __future__ import annotations

import math

import numpy as np

K0_RANGE = (0.0, 1.0)
K1_HIGH = 100.0


def threshold_high(i: int) -> float:
    """Upper end of z_i (1-based): Z1 = (k1, 200], Z2 = (z1, 300], ..., Z_i = (z_{i-1}, 100 (i + 1)]."""
    return 100.0 * (i + 1)


def open_low(low: float) -> float:
    """The smallest float above ``low``: [open_low(a), b] is the half-open interval (a, b] in floats."""
    return float(np.nextafter(float(low), math.inf))


def suggest_params(trial, n_thresholds: int) -> dict:
    """Define-by-run: k0 in [0, 1], k1 in (0, 100], z1 in (k1, 200], z_i in (z_{i-1}, 100 (i + 1)]."""
    k0 = trial.suggest_float("k0", *K0_RANGE)
    k1 = trial.suggest_float("k1", open_low(0.0), K1_HIGH)
    thresholds, low = [], k1
    for i in range(1, n_thresholds + 1):
        z = trial.suggest_float(f"z{i}", open_low(low), threshold_high(i))
        thresholds.append(z)
        low = z
    return {"k0": k0, "k1": k1, "thresholds": thresholds}


def params_of(trial, n_thresholds: int) -> dict:
    """The parameter dict of a finished (frozen) trial."""
    p = trial.params
    return {
        "k0": float(p["k0"]),
        "k1": float(p["k1"]),
        "thresholds": [float(p[f"z{i}"]) for i in range(1, n_thresholds + 1)],
    }


def overrides_of(params: dict) -> dict:
    """Dotted scenario keys of a parameter set (what best.yaml holds)."""
    return {
        "protocol.cadic.k0": float(params["k0"]),
        "protocol.cadic.k1": float(params["k1"]),
        "protocol.cadic.thresholds": [float(z) for z in params["thresholds"]],
    }
