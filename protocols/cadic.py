"""CADIC, control-aware decentralised interference coordination, and CADIC (Modified).

Paper: "Dynamic Interference Coordination" (eqs. logistic, gL, rank, subband_dec) and "CADIC
execution"; docs/MODEL.md §7.5. Every frame, AP n of every lane independently:

1. estimates its plant's instantaneous cost χ̂ (``scenario.protocol.cadic.chi``: true, predicted,
   predicted_ack or received; +inf until the first state is delivered);
2. takes the total power p = g_p(χ̂) = P_max / (1 + exp(-k0 (χ̂ - k1)));
3. takes the number of sub-bands L̄ = g_L̄(χ̂) = 1 + #{thresholds z_i <= χ̂};
4. takes the L̄ sub-bands with the lowest running mean (since the episode started) of the interference
   plus noise it sensed in the UL slots (ties to the lower index). At frame 0 there is no measurement
   yet: it takes its random initial sub-band r0 (pre-drawn per lane) and, when L̄ > 1, the next ones
   cyclically, r0 + 1, r0 + 2, ... (mod L).

After each UL slot the AP senses the RSSI of all L sub-bands (L sensing operations, whether or not its
own sensor transmitted) and updates the running mean.

The tuned parameters (k0, k1, thresholds) reach the APs by one PARAMS message each, posted by the
parent (the tuning server) when its process starts and delivered at the start of frame 0 with the
ideal transport's default one-frame delay; another transport may bring it later, in some lanes
only, or lose it (it is sent once). In a lane where an AP does not hold its parameters yet it runs on
the default: P_max on all sub-bands, the policy's χ̂ = +inf limit for any parameters (its own
plant's safety first; the scenario's parameters are not a default, since they are what PARAMS
carries: an AP that knew them would need no PARAMS, and the tuner sends other values per lane).
After that CADIC sends no signalling at all.

CADIC (Modified): as CADIC, but a lane whose power p is below ``min_power_dbm`` allocates power 0 and
so does not transmit in that frame.
"""

from __future__ import annotations

from typing import Literal

import numpy as np
from pydantic import Field, field_validator

from netsim.engine.message import Kind
from netsim.schema import field_error, increasing
from protocols.base import PROTOCOLS, Protocol, ProtocolParams, received


class CadicParams(ProtocolParams):
    """Section ``protocol.cadic``, read by CADIC and CADIC (Modified) (docs/MODEL.md §7.5). The
    defaults are the paper's tuned values for N = 15."""

    k0: float = Field(0.49, ge=0, description="slope of the logistic power policy g_p")
    k1: float = Field(16.0, description="midpoint (in cost) of the logistic power policy g_p")
    thresholds: tuple[float, ...] = Field(
        (100.0, 186.0), description="increasing cost thresholds z_1 .. z_{L-1} of the sub-band count g_L"
    )
    chi: Literal["true", "predicted", "predicted_ack", "received"] = Field(
        "predicted",
        description="cost estimate the AP uses: true (idealised), predicted, predicted_ack (with the force the "
        "actuator's ACKs report; turns ACKs on) or received",
    )
    min_power_dbm: float = Field(
        -25.0,
        ge=-150,
        le=60,
        description="CADIC (Modified): no transmission below this power",
        json_schema_extra={"unit": "dBm"},
    )

    @field_validator("chi", mode="before")
    @classmethod
    def _yaml_true(cls, v):
        return "true" if v is True else v  # `chi: true` (unquoted) reads as a YAML boolean

    @field_validator("thresholds")
    @classmethod
    def _increasing(cls, v: tuple[float, ...]) -> tuple[float, ...]:
        return increasing(v, "thresholds")

    def check_scenario(self, scenario, where: str) -> None:
        n_thr, L = len(self.thresholds), scenario.radio.n_subbands
        if n_thr != L - 1:
            raise field_error(f"{where}.thresholds", f"{n_thr} given, n_subbands - 1 = {L - 1} needed")


# ---- the policy functions (pure, vectorised) -----------------------------------------------------
def power_policy(chi: np.ndarray, p_max_w: float, k0, k1) -> np.ndarray:
    """g_p: (R,) W = P_max / (1 + exp(-k0 (χ - k1))), safe at χ = ±inf and for k0 = 0 (P_max / 2).

    k0, k1: scalars, or (R,) arrays of per-lane parameters. A NaN χ (a diverged plant) is +inf.
    """
    chi = np.asarray(chi, float)
    chi = np.where(np.isnan(chi), np.inf, chi)
    k0 = np.asarray(k0, float)
    with np.errstate(over="ignore", invalid="ignore"):
        p = p_max_w / (1.0 + np.exp(-k0 * (chi - k1)))
    return np.where(k0 == 0, 0.5 * p_max_w, p)


def n_subbands_policy(chi: np.ndarray, thresholds) -> np.ndarray:
    """g_L̄: (R,) int = 1 + number of thresholds z_i <= χ (NaN counts as +inf).

    thresholds: (L-1,) increasing, or (R, L-1) per lane."""
    chi = np.asarray(chi, float)
    chi = np.where(np.isnan(chi), np.inf, chi)
    thr = np.asarray(thresholds, float)
    if thr.ndim == 1:
        return 1 + np.searchsorted(thr, chi, side="right")
    return 1 + (thr <= chi[:, None]).sum(axis=1)


def rank_positions(mean_ipn: np.ndarray) -> np.ndarray:
    """(R, L) int: each sub-band's position when sorted by increasing mean interference (stable)."""
    order = np.argsort(mean_ipn, axis=1, kind="stable")
    return np.argsort(order, axis=1, kind="stable")


def initial_positions(first: np.ndarray, L: int) -> np.ndarray:
    """(R, L) int: frame-0 order, the random sub-band ``first`` (R,) then the next ones cyclically."""
    return (np.arange(L)[None, :] - np.asarray(first)[:, None]) % L


def subband_policy(positions: np.ndarray, n_bands: np.ndarray) -> np.ndarray:
    """(R, L) bool: the n_bands (R,) sub-bands with the lowest rank positions."""
    return positions < np.asarray(n_bands)[:, None]


# ---- the protocols ------------------------------------------------------------------------------
@PROTOCOLS.register("cadic")
class Cadic(Protocol):
    """CADIC. ``lane_params`` (optional): per-lane k0 (R,), k1 (R,) and thresholds (R, L-1), sent in
    the PARAMS messages instead of the scenario's values (the tuner evaluates many trials as lanes)."""

    in_paper = True

    name = "cadic"
    display_name = "CADIC (Proposed)"
    colour = "tab:green"
    short_name = "CADIC-P"
    section = "cadic"
    Params = CadicParams
    lane_param_shapes = {"k0": ("R",), "k1": ("R",), "thresholds": ("R", "L-1")}

    @staticmethod
    def paper_cost(n: int, L: int) -> tuple[float, float]:
        """L sensing operations per subnetwork per frame, no signalling."""
        return (L, 0)

    def __init__(self, scenario, lane_params=None):
        super().__init__(scenario, lane_params)
        cfg = self.resolved_params(scenario)
        self.chi_mode = cfg.chi
        self.needs_prediction = cfg.chi in ("predicted", "predicted_ack")
        self.needs_ack = cfg.chi == "predicted_ack"
        self.params = {"k0": float(cfg.k0), "k1": float(cfg.k1), "thresholds": tuple(float(z) for z in cfg.thresholds)}
        self.params.update(self.lane_values)
        self.min_power_w = 10 ** (cfg.min_power_dbm / 10) / 1000

    # parent side: the tuning server signals the parameters once
    def parent(self, pctx):
        for n in range(pctx.N):
            pctx.send(Kind.PARAMS, n, dict(self.params))
        return
        yield  # a generator body that ends at once

    def setup(self, rngs, R, N, L, frames):
        self._check_lanes(R)
        return {"initial_subband": np.stack([g.integers(0, L, size=N) for g in rngs])}  # (R, N)

    def _gate(self, power_w: np.ndarray) -> np.ndarray:
        return power_w

    def decide(self, ctx):
        st = ctx.state
        if ctx.inbox:
            for msg in ctx.take(Kind.PARAMS):
                self._receive_params(st, msg, ctx.R)
        prm = st.get("params")
        if prm is None:  # no parameters in any lane yet: the χ̂ = +inf allocation
            ctx.allocate(np.full(ctx.R, ctx.p_max_w), np.ones((ctx.R, ctx.L), bool))
            return
        chi = ctx.estimated_cost(self.chi_mode)
        power = power_policy(chi, ctx.p_max_w, prm["k0"], prm["k1"])
        n_bands = n_subbands_policy(chi, prm["thresholds"])
        ipn_sum = st.get("ipn_sum")
        if ipn_sum is None:  # frame 0: nothing sensed yet
            pos = initial_positions(ctx.draws("initial_subband")[:, ctx.n], ctx.L)
        else:  # the running mean orders as the running sum: every lane senses every frame
            pos = rank_positions(ipn_sum)
        power, bands = self._gate(power), subband_policy(pos, n_bands)
        have = st.get("have")  # None: parameters in every lane
        if have is not None:  # lanes still without parameters: the χ̂ = +inf allocation
            power = np.where(have, power, ctx.p_max_w)
            bands = bands | ~have[:, None]
        ctx.allocate(power, bands)

    @staticmethod
    def _receive_params(st: dict, msg, R: int) -> None:
        """Take a PARAMS message in the lanes where it was delivered. ``st["params"]``: the payload
        itself while one message reached every lane, else per-lane arrays k0 (R,), k1 (R,),
        thresholds (R, L-1); ``st["have"]`` (R,) bool: lanes holding parameters (None: all)."""
        got = received(msg)
        if not got.any():
            return
        if got.all():
            st["params"], st["have"] = msg.payload, None
            return
        new = {key: np.asarray(v, float) for key, v in msg.payload.items()}
        old = st.get("params")
        have = st.get("have")
        if old is None:
            have = np.zeros(R, bool)
            old = {key: np.zeros((R, *v.shape[-1:]) if key == "thresholds" else R) for key, v in new.items()}
        elif have is None:
            have = np.ones(R, bool)
        merged = {}
        for key, v in new.items():
            cur = np.broadcast_to(np.asarray(old[key], float), (R, *v.shape[-1:]) if key == "thresholds" else (R,))
            v = np.broadcast_to(v, cur.shape)
            merged[key] = np.where(got[:, None], v, cur) if cur.ndim == 2 else np.where(got, v, cur)
        st["params"], st["have"] = merged, have | got

    def after_ul(self, ctx):
        ipn = ctx.sense_rssi()  # (R, L) W
        st = ctx.state
        s = st.get("ipn_sum")
        st["ipn_sum"] = ipn.copy() if s is None else s + ipn
        st["n_sensed"] = st.get("n_sensed", 0) + 1

    @staticmethod
    def running_mean(ctx) -> np.ndarray | None:
        """(R, L) W the AP's running mean of the sensed interference plus noise (None before any)."""
        s = ctx.state.get("ipn_sum")
        return None if s is None else s / ctx.state["n_sensed"]


@PROTOCOLS.register("cadic_m")
class CadicModified(Cadic):
    """CADIC, but no transmission in a lane whose power would be below min_power_dbm."""

    name = "cadic_m"
    display_name = "CADIC (Modified)"
    colour = "tab:purple"
    short_name = "CADIC-M"

    def _gate(self, power_w: np.ndarray) -> np.ndarray:
        return np.where(power_w < self.min_power_w, 0.0, power_w)
