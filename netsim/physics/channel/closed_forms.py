"""InF-SL closed forms: path loss, LOS probability, the Jakes AR(1) coefficient and link distances
(docs/MODEL.md §4). Pure numpy/scipy; distances in m, losses in dB."""

from __future__ import annotations

import math

import numpy as np
from scipy.special import j0

LN10_OVER_10 = math.log(10.0) / 10.0  # 10^(x / 10) = exp(x * LN10_OVER_10)


def pathloss_los_lg_db(lg, fc_ghz: float):
    """InF-SL LOS path loss (dB) from lg = log10 of the clamped distance (m):
    ``(31.84 + 19.00 log10 f_GHz) + 21.50 lg`` (the frequency term first, once per call)."""
    return (31.84 + 19.00 * math.log10(fc_ghz)) + 21.50 * lg


def pathloss_nlos_lg_db(lg, fc_ghz: float):
    """InF-SL NLOS formula (dB) from lg = log10 of the clamped distance (m), before the max with
    PL_LOS: ``(33.00 + 20.00 log10 f_GHz) + 25.50 lg``."""
    return (33.00 + 20.00 * math.log10(fc_ghz)) + 25.50 * lg


def pathloss_los_db(d, fc_ghz: float, min_distance_m: float):
    """InF-SL LOS path loss (dB): 31.84 + 21.50 log10 d + 19.00 log10 f_GHz, d (m) >= min."""
    return pathloss_los_lg_db(np.log10(np.maximum(d, min_distance_m)), fc_ghz)


def pathloss_nlos_db(d, fc_ghz: float, min_distance_m: float):
    """InF-SL NLOS path loss (dB): max(PL_LOS, 33.00 + 25.50 log10 d + 20.00 log10 f_GHz)."""
    lg = np.log10(np.maximum(d, min_distance_m))
    return np.maximum(pathloss_nlos_lg_db(lg, fc_ghz), pathloss_los_lg_db(lg, fc_ghz))


def clutter_k(clutter_density: float, clutter_size_m: float) -> float:
    """k = -d_clutter / ln(1 - r) (m)."""
    return -clutter_size_m / math.log1p(-clutter_density)


def los_probability(d, r: float, d_clutter: float):
    """InF-SL LOS probability exp(-d / k), k = -d_clutter / ln(1 - r); d in m."""
    return np.exp(-np.asarray(d) / clutter_k(r, d_clutter))


def ar1_coefficient(doppler_hz: float, frame_s: float) -> float:
    """Jakes lag-T autocorrelation J0(2 pi f_D T) used as the AR(1) coefficient."""
    return float(j0(2.0 * np.pi * doppler_hz * frame_s))


def link_distance(rx: np.ndarray, tx: np.ndarray) -> np.ndarray:
    """2-D distances (R, Nrx, Ntx) m between rx (R, Nrx, 2) and tx (R, Ntx, 2) positions (m)."""
    dx = rx[:, :, None, 0] - tx[:, None, :, 0]
    dy = rx[:, :, None, 1] - tx[:, None, :, 1]
    dx *= dx
    dy *= dy
    dx += dy
    return np.sqrt(dx, out=dx)
