"""Agents as protocols: :class:`AgentProtocol` senses, observes and applies actions through the AP's
context (nothing else); :class:`PolicyProtocol` lets a ``policy(obs) -> actions`` callable decide, so
a trained or scripted policy runs under ``netsim run`` against every baseline with common random
numbers, on the spaces of the PettingZoo env (``netsim.rl.spaces``).

One frame of AP n (docs/MODEL.md §14): frame 0 keeps the engine's initial allocation (P_max on every
sub-band: nothing has been sensed yet); from frame 1 on, ``decide`` builds the observation (the RSSI
sensed after the previous UL slot, χ̂ now, the last ACK) and allocates the chosen sub-bands at the chosen power
level; ``after_ul`` senses the RSSI of the slot (L operations per frame, counted by the trace).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np

from netsim.core.schema import field_error
from netsim.protocols.base import Protocol, ProtocolParams
from netsim.rl import flat
from netsim.rl.spaces import EnvParams, SpaceParams, batched_observation, check_actions

if TYPE_CHECKING:
    from netsim.engine.context import APContext, Setting
    from netsim.scenario.config import Scenario


class PolicyParams(SpaceParams, ProtocolParams):
    """A policy protocol's section (``section = "my_policy"``, ``Params = PolicyParams``): its spaces'
    settings read from ``protocol.my_policy`` (``--set protocol.my_policy.power_levels_dbm=[-10,0]``)."""

    def check_scenario(self, scenario: Scenario, where: str) -> None:
        msg = self.level_error(scenario)
        if msg is not None:
            raise field_error(f"{where}.power_levels_dbm", msg)


class AgentProtocol(Protocol[Any]):
    """Base of the env's protocol and of policy protocols. ``space``: the spaces' settings (a
    subclass may override it, or declare ``section`` and ``Params = PolicyParams`` to read them from
    ``protocol.<section>`` of the scenario); ``self.params`` holds them resolved (:meth:`resolved_params`)."""

    space: ClassVar[SpaceParams] = SpaceParams()
    needs_ack = True  # the observation holds the last ACKs: the actuators send them (every pair's)
    max_devices = 64  # the AP's allocation, its devices follow it (docs/MODEL.md §2.1)

    @staticmethod
    def paper_cost(n: int, L: int) -> tuple[float, float]:
        """L sensing operations per subnetwork per frame, no signalling."""
        return (L, 0)

    @classmethod
    def resolved_params(cls, scenario: Scenario) -> Any:
        """The spaces' settings, ``protocol.<section>`` or the class's ``space``, resolved under
        ``scenario`` (``SpaceParams.resolved``: the levels checked, ``chi`` filled in)."""
        section = super().resolved_params(scenario)
        space = section if isinstance(section, SpaceParams) else cls.space
        where = f"protocol.{cls.section}" if cls.section else cls.name or "rl"
        return space.resolved(scenario, where)

    def __init__(
        self, setting: Setting, lane_params: Mapping[str, Any] | None = None, space: SpaceParams | None = None
    ):
        """``space``: settings resolved by ``SpaceParams.resolved`` in place of ``self.params``."""
        super().__init__(setting, lane_params)
        space = self.params if space is None else space
        if space.chi is None:
            raise ValueError(f"{self.name}: its space settings are not resolved (SpaceParams.resolved)")
        self.space_params = space
        self.chi_mode = space.chi
        self.needs_prediction = self.chi_mode in ("predicted", "predicted_ack")
        self.levels_w = space.levels_w()

    def after_ul(self, ctx: APContext) -> None:
        """The slot's RSSI (L sensing operations) and the ACK news it brought: True where the AP holds the
        ACK of the last DL of each of its M pairs (``last_acks``; with M = 1 ``last_ack``)."""
        ctx.state["rssi_w"] = ctx.sense_rssi()
        ctx.state["ack"] = ctx.last_acks().all(axis=1)

    def observe(self, ctx: APContext) -> dict[str, np.ndarray]:
        """The batched observation of AP ctx.n (``netsim.rl.spaces``); call it from frame 1 on."""
        chi = ctx.estimated_cost(self.chi_mode)
        return batched_observation(ctx.state["rssi_w"], chi, ctx.state["ack"], self.space_params)

    @staticmethod
    def allocation(ctx: APContext) -> tuple[np.ndarray, np.ndarray]:
        """The AP's last allocation: sub-bands (R, L) bool and power p / P_max (R,) (0 where silent)."""
        return ctx.subbands.copy(), ctx.power_w * ctx.active / ctx.p_max_w

    def apply(self, ctx: APContext, actions: Mapping[str, Any]) -> None:
        """Allocate batched actions (``subbands`` (R, L), ``power`` (R,) level indices)."""
        sub, level = check_actions(dict(actions), ctx.R, ctx.L, len(self.levels_w), f"{self.name} {ctx.name}")
        ctx.allocate(self.levels_w[level], sub)


class PolicyProtocol(AgentProtocol):
    """A protocol whose decisions come from :meth:`policy`. Subclass it in a plugin file, register it
    (``@PROTOCOLS.register("my_policy")``, ``name = "my_policy"``; ``in_paper`` stays False) and
    override ``policy(obs)`` (one policy for every AP) or ``act(obs, agent)`` (per agent).

    ``obs``: the batched observation of one AP (``interference_dbm`` (R, L), ``chi_hat`` (R, 1), ``ack``
    (R, 1));
    returns its batched actions (``subbands`` (R, L) {0, 1}, ``power`` (R,) level indices).
    """

    def policy(self, obs: dict[str, np.ndarray]) -> Mapping[str, Any]:
        raise NotImplementedError(f"{type(self).__name__}: override policy(obs) or act(obs, agent)")

    def act(self, obs: dict[str, np.ndarray], agent: str) -> Mapping[str, Any]:
        """The actions of ``agent`` ("ap<n>"); default: :meth:`policy`."""
        return self.policy(obs)

    def decide(self, ctx: APContext) -> None:
        if ctx.frame == 0:
            return  # the engine's initial allocation: P_max on every sub-band
        self.apply(ctx, self.act(self.observe(ctx), ctx.name))


class FlatPolicyProtocol(PolicyProtocol):
    """A policy over the flat spaces (``rl.spaces: flat``, ``netsim.rl.flat``) as a protocol: override
    ``flat_policy(obs, ctx)``, batched flat observations (R, 2L + 3) float32 of AP ctx.n (the env's, the
    AP's own last allocation included) -> flat actions (R, L + 1) int (the sub-band bits, then the
    power level); a stochastic policy draws its randomness in ``setup`` (``ctx.draws``). ``space``
    must be an :class:`EnvParams` (``flat_db_max``, ``chi_cap``: the env's defaults)."""

    space: ClassVar[SpaceParams] = EnvParams()

    def flat_policy(self, obs: np.ndarray, ctx: APContext) -> np.ndarray:
        raise NotImplementedError(f"{type(self).__name__}: override flat_policy(obs, ctx)")

    def flat_observation(self, ctx: APContext) -> np.ndarray:
        """(R, 2L + 3) float32: the flat observation of AP ctx.n, as the env's."""
        noise_subband_dbm = flat.noise_subband_dbm(self.setting.noise_per_block_w, self.setting.K)
        space = self.space_params
        assert isinstance(space, EnvParams), "FlatPolicyProtocol.space must be an EnvParams"
        sub, power = self.allocation(ctx)
        return flat.flat_observation(self.observe(ctx), sub, power, noise_subband_dbm, space)

    def decide(self, ctx: APContext) -> None:
        if ctx.frame == 0:
            return
        a = np.asarray(self.flat_policy(self.flat_observation(ctx), ctx))
        self.apply(ctx, flat.batched_action_dict(a, ctx.L))
