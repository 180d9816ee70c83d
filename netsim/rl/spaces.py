"""The agents' observation and action spaces, their settings, and the conversions between one
agent's values (the PettingZoo env) and lane-batched arrays (a policy run as a protocol).

Observation of AP n (a gymnasium ``Dict``; docs/MODEL.md §14):

- ``interference_dbm``: ``Box(-inf, inf, (L,), float32)`` dBm, the interference plus noise on each
  sub-band that the AP sensed in the last UL slot (``APContext.sense_rssi``, L counted operations).
- ``chi_hat``: ``Box(0, chi_cap, (1,), float32)``, the AP's estimate χ̂ of its plant's instantaneous
  cost (``APContext.estimated_cost``, estimator ``chi``), capped at ``chi_cap`` (χ̂ is +inf until
  the first state is delivered).
- ``ack``: ``MultiBinary(1)``, 1 if, after the last UL slot, the AP had received the actuator's ACK of
  the last DL it had sent (``APContext.last_ack`` read in ``after_ul``: the ACK of a DL comes in the
  next UL slot; the actuators send ACKs for these protocols, docs/MODEL.md §8.2).

Action of AP n (a gymnasium ``Dict``): ``subbands``: ``MultiBinary(L)`` (1: transmit on the
sub-band; none: the AP is silent this frame) and ``power``: ``Discrete(len(power_levels_dbm))``,
the index of the total transmit power in ``power_levels_dbm``.

Batched (lanes R, a policy protocol): observations ``interference_dbm`` (R, L) float32, ``chi_hat``
(R, 1) float32, ``ack`` (R, 1) int8; actions ``subbands`` (R, L) {0, 1}, ``power`` (R,) int.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, Literal, Self, get_args

import numpy as np
from pydantic import Field, ValidationError, field_validator

from netsim.core.errors import UserError
from netsim.core.schema import Section, first_error

if TYPE_CHECKING:
    from netsim.scenario.config import Scenario

OBS_KEYS = ("interference_dbm", "chi_hat", "ack")
ACTION_KEYS = ("subbands", "power")


def chi_modes() -> tuple[str, ...]:
    """The estimators of χ̂ the APs know (those of ``protocol.cadic.chi``, stated once there)."""
    from netsim.protocols.cadic import CadicParams

    return tuple(get_args(CadicParams.model_fields["chi"].annotation))


class SpaceParams(Section):
    """What the observation and action spaces depend on (shared by the env and policy protocols)."""

    power_levels_dbm: tuple[float, ...] = Field(
        (-20.0, -10.0, -5.0, 0.0),
        min_length=1,
        description="the discrete total transmit powers an agent chooses from (action ``power``)",
        json_schema_extra={"unit": "dBm"},
    )
    chi: str | None = Field(None, description="estimator of the observed chi_hat (None: protocol.cadic.chi)")
    chi_cap: float = Field(1e6, gt=0, description="chi_hat is observed as min(chi_hat, chi_cap) (+inf before a state)")

    @field_validator("chi")
    @classmethod
    def _known_chi(cls, v: str | None) -> str | None:
        if v is not None and v not in chi_modes():
            raise ValueError(f"unknown estimator {v!r} (known: {', '.join(chi_modes())})")
        return v

    def level_error(self, scenario: Scenario) -> str | None:
        """Why ``power_levels_dbm`` does not fit ``scenario`` (a level above ``radio.p_max_dbm``), or None."""
        p_max = scenario.radio.p_max_dbm
        high = [p for p in self.power_levels_dbm if p > p_max]
        return f"{high[0]} dBm exceeds radio.p_max_dbm {p_max}" if high else None

    def check_levels(self, scenario: Scenario, where: str = "rl") -> None:
        """UserError naming ``where.power_levels_dbm`` if a level does not fit ``scenario``."""
        msg = self.level_error(scenario)
        if msg is not None:
            raise UserError(f"{where}.power_levels_dbm: {msg}")

    def chi_mode(self, scenario: Scenario) -> str:
        """The estimator in force: ``chi``, or the scenario's ``protocol.cadic.chi``."""
        return self.chi if self.chi is not None else str(scenario.protocol.section("cadic").chi)  # type: ignore[attr-defined]

    def resolved(self, scenario: Scenario, where: str = "rl") -> Self:
        """These settings with ``chi`` resolved under ``scenario`` (:meth:`chi_mode`) and the levels
        checked against it (:meth:`check_levels`): what an agent protocol is built with."""
        self.check_levels(scenario, where)
        return self.model_copy(update={"chi": self.chi_mode(scenario)})

    def levels_w(self) -> np.ndarray:
        """(len(levels),) W: the power levels."""
        return 10 ** (np.asarray(self.power_levels_dbm, float) / 10) / 1000


class EnvParams(SpaceParams):
    """The env's settings (``rl.<key>`` overrides of :func:`netsim.rl.parallel_env`). Reward of agent n
    after a step's frame t, by ``reward``:

    - ``chi`` (default): -χ_n(t), the plant's instantaneous cost after the frame's update.
    - ``log_chi``: -ln(1 + χ_n(t)), the same order as χ's but bounded by ln(1 + χ) (docs/RL.md: the scales).
    - ``cost_increment``: -(C_n(t) - C_n(t_prev)) / T, the increment of the finite-horizon cost
      χ̃ = (1/T) Σ_t χ(t) (C: the running sum); the first step's increment includes frame 0 (run by
      ``reset``), so an episode's return is exactly -χ̃, the plant's ``cost`` in plants.parquet.
    - ``mix``: -(mix_chi χ_n(t) + mix_power p_n/P_max + mix_subbands |S_n|/L + mix_failure F_n(t)),
      with p_n, S_n the frame's power (0 if the AP is silent) and sub-bands and F_n(t) = 1 at the step the plant fails.

    A failed plant goes on (its cost accumulates, as in plants.parquet). ``death="continue"`` (default): its
    agent stays in ``agents``, acts and is rewarded to the episode's end (``infos[a]["failed"]`` True), so
    the episode is ``netsim run``'s and the ``cost_increment`` return is the plant's cost; ``"leave"``:
    PettingZoo's termination at the failure, the AP keeping its last allocation from then on.
    """

    reward: Literal["chi", "log_chi", "cost_increment", "mix"] = Field("chi", description="the agents' reward")
    mix_chi: float = Field(1.0, ge=0, description="weight of chi in the mix reward")
    mix_power: float = Field(1.0, ge=0, description="weight of the power used, p / P_max, in the mix reward")
    mix_subbands: float = Field(1.0, ge=0, description="weight of the sub-bands used, |S| / L, in the mix reward")
    mix_failure: float = Field(100.0, ge=0, description="penalty of the mix reward at the step a plant fails")
    death: Literal["continue", "leave"] = Field(
        "continue",
        description="a failed plant's agent: continue (stays to the episode's end, acting, as under netsim run) "
        "or leave (terminated at the failure, its AP keeps its last allocation)",
    )
    spaces: Literal["dict", "flat"] = Field(
        "dict", description="the agents' spaces: dict (Dict observation and action) or flat (Box, MultiDiscrete)"
    )
    flat_db_max: float = Field(
        60.0, gt=0, description="flat observation: interference in dB above noise is divided by this and clipped to 1"
    )
    trace: bool = Field(False, description="record the episode's trace rows (in the env's result)")


def env_params(values: dict[str, Any]) -> EnvParams:
    """EnvParams from ``{key: value}`` (the ``rl.`` overrides without their prefix); UserError naming
    ``rl.<field>`` otherwise."""
    try:
        return EnvParams.model_validate(values)
    except ValidationError as err:
        loc, msg = first_error(err)
        raise UserError(f"rl.{loc}: {msg}") from None


# ---- gymnasium spaces (gymnasium: the rl extra) ----------------------------------------------------
def observation_space(L: int, params: SpaceParams):
    """The gymnasium Dict space of one agent's observation."""
    from gymnasium import spaces

    return spaces.Dict(
        {
            "interference_dbm": spaces.Box(-np.inf, np.inf, (L,), np.float32),
            "chi_hat": spaces.Box(0.0, np.float32(params.chi_cap), (1,), np.float32),
            "ack": spaces.MultiBinary(1),
        }
    )


def action_space(L: int, params: SpaceParams):
    """The gymnasium Dict space of one agent's action."""
    from gymnasium import spaces

    return spaces.Dict({"subbands": spaces.MultiBinary(L), "power": spaces.Discrete(len(params.power_levels_dbm))})


# ---- batched <-> one agent ------------------------------------------------------------------------
def batched_observation(
    rssi_w: np.ndarray, chi: np.ndarray, ack: np.ndarray, params: SpaceParams
) -> dict[str, np.ndarray]:
    """rssi_w (R, L) W, χ̂ (R,) and the last ACK (R,) bool -> the batched observation
    (``interference_dbm`` (R, L) dBm and ``chi_hat`` (R, 1) float32, ``ack`` (R, 1) int8); any leading
    shape in place of (R,), e.g. (R, N) for every AP at once."""
    dbm = 10 * np.log10(np.asarray(rssi_w, float) * 1000)
    cap = np.minimum(np.asarray(chi, float), params.chi_cap)
    return {
        "interference_dbm": dbm.astype(np.float32),
        "chi_hat": cap[..., None].astype(np.float32),
        "ack": np.asarray(ack, bool)[..., None].astype(np.int8),
    }


def lane(obs: dict[str, np.ndarray], r: int) -> dict[str, np.ndarray]:
    """One lane's observation of a batched one (``interference_dbm`` (L,), ``chi_hat`` (1,), ``ack`` (1,))."""
    return {key: obs[key][r].copy() for key in OBS_KEYS}


def check_actions(actions: dict[str, Any], R: int, L: int, levels: int, who: str) -> tuple[np.ndarray, np.ndarray]:
    """Batched actions -> (sub-bands (R, L) bool, power level indices (R,) int); ValueError naming
    ``who`` if a key is missing, a shape is wrong or a value is out of its space."""
    missing = [k for k in ACTION_KEYS if k not in actions]
    if missing:
        raise ValueError(f"{who}: action without {missing[0]!r} (keys: {', '.join(ACTION_KEYS)})")
    sub = np.asarray(actions["subbands"])
    power = np.asarray(actions["power"])
    if sub.shape != (R, L) or power.shape != (R,):
        raise ValueError(f"{who}: actions subbands {sub.shape}, power {power.shape}; expected ({R}, {L}), ({R},)")
    if not ((sub == 0) | (sub == 1)).all():
        raise ValueError(f"{who}: subbands must be 0 or 1")
    if not np.issubdtype(power.dtype, np.integer) or (power < 0).any() or (power >= levels).any():
        raise ValueError(f"{who}: power must be an integer level index in 0 .. {levels - 1}")
    return sub.astype(bool), power.astype(np.int64)
