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

The tuned parameters (k0, k1, thresholds) reach the APs by a PARAMS message each, posted by the
parent (the tuning server) when its process starts and delivered at the start of frame 0 with the
ideal transport's default one-frame delay; another transport may bring it later, in some lanes
only, or lose it. ``params_delivery``: ``once`` (never resent) or ``acked`` (the AP answers every
PARAMS delivered with a PARAMS_ACK on the same transport; the parent resends, per lane, to every AP
whose ACK has not come ``params_retry_frames`` frames after the last send). ``without_params``: in a
lane where an AP does not hold its parameters it runs ``full_power`` (P_max on all sub-bands, the
policy's χ̂ = +inf limit for any parameters) or ``paper`` (the policy with the paper's parameters,
:func:`paper_defaults`; not the scenario's, which are what PARAMS carries). Both keys default to
``auto``: acked and paper where PARAMS or PARAMS_ACK is off the ideal transport, once and full_power
on it (docs/MODEL.md §7.5). After that CADIC sends no signalling at all.

CADIC (Modified): as CADIC, but a lane whose power p is below ``min_power_dbm`` allocates power 0 and
so does not transmit in that frame.
"""

from __future__ import annotations

import math
from collections.abc import Generator, Mapping
from typing import TYPE_CHECKING, Any, Literal

import numpy as np
from pydantic import Field, field_validator

from netsim.core.schema import field_error, increasing
from netsim.engine.message import Kind
from netsim.protocols.base import PROTOCOLS, Protocol, ProtocolParams, received
from netsim.protocols.space import cadic_dims

if TYPE_CHECKING:
    from netsim.engine.context import APContext, ParentContext, Setting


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
    params_delivery: Literal["auto", "once", "acked"] = Field(
        "auto",
        description="PARAMS sent once (paper model), or resent until the AP's PARAMS_ACK arrives (auto: acked "
        "where PARAMS or PARAMS_ACK is not on the ideal transport)",
    )
    params_retry_frames: int = Field(
        2, ge=1, description="acked: resend PARAMS this long after the last send without an ACK",
        json_schema_extra={"unit": "frames"},
    )  # fmt: skip
    without_params: Literal["auto", "full_power", "paper"] = Field(
        "auto",
        description="an AP without PARAMS runs P_max on all sub-bands, or the CADIC policy with the paper's "
        "parameters (auto: paper where PARAMS or PARAMS_ACK is not on the ideal transport)",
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
        M = scenario.deployment.devices_per_subnet
        if self.chi == "predicted_ack" and M > 1 and (why := scenario.radio.ack_minislots_error(M)) is not None:
            raise field_error("deployment.devices_per_subnet", f"{why}: chi predicted_ack needs ACKs")

    @classmethod
    def search_space(cls, scenario) -> tuple:
        """k0, k1 and the L - 1 thresholds (netsim.protocols.space.cadic_dims), all per lane."""
        return cadic_dims(scenario.radio.n_subbands - 1)


# ---- the policy functions (pure, vectorised) -----------------------------------------------------
def power_policy(chi: np.ndarray, p_max_w: float, k0, k1) -> np.ndarray:
    """g_p: (R,) W = P_max / (1 + exp(-k0 (χ - k1))), safe at χ = ±inf and for k0 = 0 (P_max / 2).

    k0, k1: scalars, or (R,) arrays of per-lane parameters. A NaN χ (a diverged plant) is +inf.
    """
    chi = np.asarray(chi, float)
    if np.ndim(k0) == 0 and np.ndim(k1) == 0 and 0.0 < float(k0) < math.inf and math.isfinite(float(k1)):
        # one finite k0 > 0 and k1 (every run but the tuner's lanes): p is NaN only where χ is, and +inf gives P_max
        with np.errstate(over="ignore", invalid="ignore"):
            p = p_max_w / (1.0 + np.exp(-float(k0) * (chi - float(k1))))
        nan = np.isnan(p)
        if nan.any():
            p[nan] = p_max_w
        return p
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


def paper_defaults(L: int) -> dict:
    """The parameters an AP runs before (or without) its PARAMS under ``without_params: paper``: the
    paper's tuned k0 = 0.49, k1 = 16 and, for L - 1 thresholds, z evenly from 100 to 186 (the paper's
    (100, 186) at L = 3; (100,) at L = 2)."""
    z = tuple(float(v) for v in np.linspace(100.0, 186.0, max(L - 1, 0)))
    return {"k0": 0.49, "k1": 16.0, "thresholds": z}


def deployed(setting: Setting) -> bool:
    """True where PARAMS or PARAMS_ACK travels on a transport other than ``ideal``."""
    return setting.deployed(Kind.PARAMS, Kind.PARAMS_ACK)


# ---- the protocols ------------------------------------------------------------------------------
@PROTOCOLS.register("cadic")
class Cadic(Protocol[CadicParams]):
    """CADIC. ``lane_params`` (optional): per-lane k0 (R,), k1 (R,) and thresholds (R, L-1), sent in
    the PARAMS messages instead of the scenario's values (the tuner evaluates many trials as lanes).
    ``payload``: what the PARAMS messages carry (the section's k0, k1, thresholds, per lane where given)."""

    in_paper = True

    display_name = "CADIC (Proposed)"
    colour = "tab:green"
    short_name = "CADIC-P"
    section = "cadic"
    Params = CadicParams
    lane_param_shapes = {"k0": ("R",), "k1": ("R",), "thresholds": ("R", "L-1")}
    max_devices = 64  # χ̂ of the AP: the largest of its pairs' (docs/MODEL.md §2.1)

    @staticmethod
    def paper_cost(n: int, L: int) -> tuple[float, float]:
        """L sensing operations per subnetwork per frame, no signalling."""
        return (L, 0)

    def __init__(self, setting: Setting, lane_params: Mapping[str, Any] | None = None):
        super().__init__(setting, lane_params)
        cfg = self.params
        self.chi_mode = cfg.chi
        self.needs_prediction = cfg.chi in ("predicted", "predicted_ack")
        self.needs_ack = cfg.chi == "predicted_ack"
        self.payload: dict[str, Any] = {
            "k0": float(cfg.k0),
            "k1": float(cfg.k1),
            "thresholds": tuple(float(z) for z in cfg.thresholds),
        }
        self.payload.update(self.lane_values)
        self.min_power_w = 10 ** (cfg.min_power_dbm / 10) / 1000
        dep = deployed(self.setting)
        self.acked = cfg.params_delivery == "acked" or (cfg.params_delivery == "auto" and dep)
        self.retry = cfg.params_retry_frames
        paper = cfg.without_params == "paper" or (cfg.without_params == "auto" and dep)
        self.fallback = paper_defaults(self.setting.L) if paper else None  # None: P_max, all sub-bands

    # parent side: the tuning server signals the parameters (once, or until acknowledged)
    def parent(self, pctx: ParentContext) -> Generator:
        payload = dict(self.payload)
        for n in range(pctx.N):
            pctx.send(Kind.PARAMS, n, payload)
        if not self.acked:
            return
        acked = np.zeros((pctx.R, pctx.N), bool)  # (R, N) the AP's PARAMS_ACK has come
        sent = np.full((pctx.R, pctx.N), pctx.frame)  # (R, N) the frame PARAMS was last sent in
        while not acked.all():
            yield pctx.wait_frame()
            for msg in pctx.take(Kind.PARAMS_ACK):
                acked[:, msg.subnet] |= received(msg)
            due = ~acked & (pctx.frame - sent >= self.retry)
            for m in np.flatnonzero(due.any(axis=0)):
                lanes = due[:, m].copy()
                pctx.send(Kind.PARAMS, int(m), payload, lanes)
                sent[lanes, m] = pctx.frame

    def setup(self, rngs: list[np.random.Generator], R: int, N: int, L: int, frames: int) -> dict[str, np.ndarray]:
        self._check_lanes(R)
        return {"initial_subband": np.stack([g.integers(0, L, size=N) for g in rngs])}  # (R, N)

    def _gate(self, power_w: np.ndarray) -> np.ndarray:
        return power_w

    def _chi(self, ctx: APContext) -> np.ndarray:
        """(R,) the χ̂ the AP's policy reads this frame (a variant may read another)."""
        return ctx.estimated_cost(self.chi_mode)

    def _bands(self, ctx: APContext, positions: np.ndarray, n_bands: np.ndarray) -> np.ndarray:
        """(R, L) bool the sub-bands taken from the rank ``positions`` (R, L) and counts ``n_bands`` (R,)."""
        return subband_policy(positions, n_bands)

    def decide(self, ctx: APContext) -> None:
        st = ctx.state
        if ctx.inbox:
            for msg in ctx.take(Kind.PARAMS):
                self._receive_params(st, msg, ctx.R)
                if self.acked:  # every delivered copy is acknowledged (an earlier ACK may be lost)
                    ctx.report(Kind.PARAMS_ACK, None, received(msg))
        prm = st.get("params")
        have = st.get("have")  # None: parameters in every lane (where prm is not None)
        if prm is None:
            if self.fallback is None:  # no parameters in any lane yet: the χ̂ = +inf allocation
                ctx.allocate(np.full(ctx.R, ctx.p_max_w), np.ones((ctx.R, ctx.L), bool))
                return
            prm = self.fallback  # the paper's parameters in every lane
        elif have is not None and self.fallback is not None:  # the paper's parameters where none came
            prm = {
                key: np.where(have[:, None] if key == "thresholds" else have, v, np.asarray(self.fallback[key]))
                for key, v in prm.items()
            }
            have = None
        chi = self._chi(ctx)
        power = power_policy(chi, ctx.p_max_w, prm["k0"], prm["k1"])
        n_bands = n_subbands_policy(chi, prm["thresholds"])
        ipn_sum = st.get("ipn_sum")
        if ipn_sum is None:  # frame 0: nothing sensed yet
            pos = initial_positions(ctx.draws("initial_subband")[:, ctx.n], ctx.L)
        else:  # the running mean orders as the running sum: every lane senses every frame
            pos = rank_positions(ipn_sum)
        power, bands = self._gate(power), self._bands(ctx, pos, n_bands)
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

    def after_ul(self, ctx: APContext) -> None:
        ipn = ctx.sense_rssi()  # (R, L) W
        st = ctx.state
        s = st.get("ipn_sum")
        st["ipn_sum"] = ipn.copy() if s is None else s + ipn
        st["n_sensed"] = st.get("n_sensed", 0) + 1

    @staticmethod
    def running_mean(ctx: APContext) -> np.ndarray | None:
        """(R, L) W the AP's running mean of the sensed interference plus noise (None before any)."""
        s = ctx.state.get("ipn_sum")
        return None if s is None else s / ctx.state["n_sensed"]


@PROTOCOLS.register("cadic_m")
class CadicModified(Cadic):
    """CADIC, but no transmission in a lane whose power would be below min_power_dbm."""

    display_name = "CADIC (Modified)"
    colour = "tab:purple"
    short_name = "CADIC-M"

    def _gate(self, power_w: np.ndarray) -> np.ndarray:
        return np.where(power_w < self.min_power_w, 0.0, power_w)
