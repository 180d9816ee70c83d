"""LOS-state models, registered in ``LOS``: "stochastic" (paper) and "median" (authors' code)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from netsim.physics.channel.closed_forms import clutter_k, los_probability
from netsim.physics.channel.params import ChannelParams, ChannelSetting, setting
from netsim.physics.channel.registries import LOS


class _LosModel:
    """Interface: ``Model(params, shape (R, N, N), rngs)`` ("los" streams);
    ``model(d_ul, d_dl) -> (los_ul, los_dl)``: bool (R, N, N), True for LOS, for distances (m)."""

    def __init__(self, params: ChannelParams | ChannelSetting, shape, rngs: Sequence[np.random.Generator]):
        self.params = params = setting(params)
        self.shape = tuple(shape)
        self.k = clutter_k(params.clutter_density, params.clutter_size_m)


@LOS.register("stochastic")
class StochasticLos(_LosModel):
    """Paper: one u ~ U(0, 1) per link per episode, separately for UL and DL links (per lane a
    (2, N, N) block: UL then DL); a link is LOS while u < P_LOS(d(t)).

    Implemented through the equivalent per-link threshold distance: LOS iff d < -k ln u (m).
    """

    def __init__(self, params, shape, rngs):
        super().__init__(params, shape, rngs)
        u = np.empty((len(rngs), 2, *self.shape[1:]))
        for r, g in enumerate(rngs):
            g.random(out=u[r])
        self.u = u
        with np.errstate(divide="ignore"):
            self.threshold_m = -self.k * np.log(u)  # (R, 2, N, N), inf where u == 0

    def __call__(self, d_ul: np.ndarray, d_dl: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return d_ul < self.threshold_m[:, 0], d_dl < self.threshold_m[:, 1]


@LOS.register("median")
class MedianLos(_LosModel):
    """Authors' code: deterministic, NLOS exactly when P_LOS(d) <= 0.5 (beyond k ln 2, i.e.
    31.06 m for r = 0.2, d_clutter = 10 m). No draws."""

    def __call__(self, d_ul: np.ndarray, d_dl: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        r, dc = self.params.clutter_density, self.params.clutter_size_m
        return los_probability(d_ul, r, dc) > 0.5, los_probability(d_dl, r, dc) > 0.5
