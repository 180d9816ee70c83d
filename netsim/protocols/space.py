"""Search spaces that a protocol's ``Params`` declare for ``netsim tune`` (docs/TUNING.md, "Tuning any
protocol").

The convention: ``Params.search_space(scenario)`` returns a tuple of :class:`Dim`, the tuned fields of
the protocol's section in the order they are sampled (define-by-run: a dimension's lower end may be an
earlier dimension's value). A field that the protocol takes per lane (``Protocol.lane_param_shapes``)
varies per lane in one network; any other field is fixed per network (the tuner groups trials).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal


@dataclass(frozen=True)
class Dim:
    """One tuned dimension. ``name``: the trial's parameter name (trials.csv column, Optuna name);
    ``field``: the section field it sets (``index``: its position in a tuple field, e.g. thresholds);
    ``kind``: float, int or choice; ``low``: a number, or the ``name`` of an earlier dimension whose
    value is the lower end; ``open_low``: the lower end is excluded; ``high``; ``log``: sampled on a
    log scale; ``choices``: the values of a choice."""

    name: str
    field: str
    kind: Literal["float", "int", "choice"] = "float"
    low: float | int | str | None = None
    high: float | int | None = None
    open_low: bool = False
    log: bool = False
    choices: tuple = ()
    index: int | None = None


def cadic_dims(n_thresholds: int) -> tuple[Dim, ...]:
    """CADIC's space (paper: "Bayesian optimization configurations"): k0 in [0, 1], k1 in (0, 100],
    z1 in (k1, 200], z_i in (z_{i-1}, 100 (i + 1)]."""
    dims = [Dim("k0", "k0", low=0.0, high=1.0), Dim("k1", "k1", low=0.0, high=100.0, open_low=True)]
    prev = "k1"
    for i in range(1, n_thresholds + 1):
        dims.append(Dim(f"z{i}", "thresholds", low=prev, high=100.0 * (i + 1), open_low=True, index=i - 1))
        prev = f"z{i}"
    return tuple(dims)


def period_dim(high: int = 40) -> Dim:
    """An allocation period in frames, 1 .. ``high`` on a log scale (short periods are the ones that
    differ most)."""
    return Dim("period_frames", "period_frames", kind="int", low=1, high=high, log=True)
