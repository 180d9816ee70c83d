"""The tuner's search space: the dimensions a protocol's ``Params.search_space(scenario)`` declares
(``netsim.protocols.space.Dim``, docs/TUNING.md), sampled define-by-run (a lower end may be an earlier
dimension's value), and the conversions of a trial to parameters (section field -> value) and to
scenario keys. CADIC's (paper: "Bayesian optimization configurations"): k0 in [0, 1], k1 in (0, 100],
z1 in (k1, 200], z_i in (z_{i-1}, 100 (i + 1)]; ``suggest_params``, ``params_of`` and
``overrides_of`` are that space's."""

from __future__ import annotations

import math

import numpy as np

from netsim.protocols.space import Dim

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


# ---- any protocol's space -----------------------------------------------------------------------
def protocol_space(name: str, scenario) -> tuple[Dim, ...]:
    """The dimensions protocol ``name``'s ``Params`` declare under ``scenario`` (empty: not tunable)."""
    from netsim.protocols import PROTOCOLS

    params = PROTOCOLS.get(name).Params
    return tuple(params.search_space(scenario)) if params is not None else ()


def per_lane_fields(name: str, dims: tuple[Dim, ...]) -> tuple[str, ...]:
    """The tuned fields protocol ``name`` takes per lane (its ``lane_param_shapes``), in field order."""
    from netsim.protocols import PROTOCOLS

    shapes = PROTOCOLS.get(name).lane_param_shapes
    return tuple(f for f in _fields(dims) if f in shapes)


def _fields(dims: tuple[Dim, ...]) -> list[str]:
    return list(dict.fromkeys(d.field for d in dims))


def suggest(trial, dims: tuple[Dim, ...]) -> dict:
    """Define-by-run: each dimension in order (a ``low`` that names an earlier one takes its value);
    returns the parameters, section field -> value (a tuple field as a list)."""
    values: dict = {}
    for d in dims:
        if d.kind == "choice":
            values[d.name] = trial.suggest_categorical(d.name, list(d.choices))
            continue
        low = values[d.low] if isinstance(d.low, str) else d.low
        assert low is not None and d.high is not None, f"dimension {d.name}: low and high are needed"
        if d.kind == "int":
            values[d.name] = trial.suggest_int(d.name, int(low) + int(d.open_low), int(d.high), log=d.log)
        else:
            lo = open_low(low) if d.open_low else float(low)
            values[d.name] = trial.suggest_float(d.name, lo, float(d.high), log=d.log)
    return params_from(values, dims)


def params_from(values: dict, dims: tuple[Dim, ...]) -> dict:
    """Section field -> value from trial values by dimension name (a trials.csv row, ``trial.params``)."""
    out: dict = {}
    for d in dims:
        v = values[d.name]
        v = float(v) if d.kind == "float" else int(v) if d.kind == "int" else v
        if d.index is None:
            out[d.field] = v
        else:
            out.setdefault(d.field, []).append(v)
    return out


def trial_values(params: dict, dims: tuple[Dim, ...]) -> dict:
    """Dimension name -> value of a parameter dict (the inverse of :func:`params_from`)."""
    return {d.name: params[d.field] if d.index is None else params[d.field][d.index] for d in dims}


def overrides(section: str, params: dict) -> dict:
    """Dotted scenario keys ``protocol.<section>.<field>`` of a parameter dict (what best.yaml holds)."""
    return {f"protocol.{section}.{k}": (list(v) if isinstance(v, (list, tuple)) else v) for k, v in params.items()}


def describe(params: dict) -> str:
    """``k0 = 0.49, k1 = 16, thresholds = [100, 186]``: floats to 4 significant digits."""

    def one(v) -> str:
        if isinstance(v, (list, tuple)):
            return "[" + ", ".join(one(z) for z in v) + "]"
        return f"{v:.4g}" if isinstance(v, float) else str(v)

    return ", ".join(f"{k} = {one(v)}" for k, v in params.items())


def describe_space(dims: tuple[Dim, ...]) -> str:
    """One line per dimension: ``k1: float in (0, 100]``, ``ratio: one of victim, transmitter``."""
    lines = []
    for d in dims:
        if d.kind == "choice":
            lines.append(f"{d.name}: one of {', '.join(map(str, d.choices))}")
        else:
            left = "(" if d.open_low else "["
            lines.append(f"{d.name}: {d.kind} in {left}{d.low}, {d.high}]" + (" (log scale)" if d.log else ""))
    return "\n".join(lines)
