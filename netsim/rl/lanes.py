"""The core shared by the PettingZoo env (one lane) and the batched env (R lanes): R episodes of
``netsim run`` in lockstep in one :class:`netsim.engine.simulation.Simulation`, the agents' actions
handed to the APs at each decision, and what the agents get back as (R, N, ...) arrays
(docs/MODEL.md §14, docs/RL.md).

The network runs :class:`EnvProtocol`, whose ``decide`` posts each AP's batched observation and
waits (a SimPy event) for the actions, which it allocates through the AP's context. ``Lanes``
runs frame 0 (the engine's initial allocation) up to frame 1's decision; each :meth:`Lanes.step`
applies the actions to the next frame and runs it to the following decision; the step that decides
the last frame runs the episodes to their end.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from netsim.rl import flat
from netsim.rl.policy import AgentProtocol
from netsim.rl.spaces import EnvParams, batched_observation
from netsim.scenario import config


class _Posted:
    """What the N APs posted for one decision, each into its column n of (R, N, ...) arrays: the RSSI
    they sensed ``rssi_w`` (R, N, L) W, χ̂ ``chi`` (R, N), the last ACK ``ack`` (R, N) bool, and their
    last allocation (``AgentProtocol.allocation``) ``subbands`` (R, N, L) bool and ``power`` (R, N)
    p / P_max; ``count`` APs so far."""

    def __init__(self, R: int, N: int, L: int):
        self.rssi_w, self.chi, self.ack = np.empty((R, N, L)), np.empty((R, N)), np.empty((R, N), bool)
        self.subbands, self.power = np.empty((R, N, L), bool), np.empty((R, N))
        self.count = 0

    def put(self, ctx, chi: np.ndarray) -> None:
        """AP ctx.n's observation (its ``state`` after ``AgentProtocol.after_ul``, χ̂ ``chi`` (R,)) and allocation."""
        n = ctx.n
        self.rssi_w[:, n], self.chi[:, n], self.ack[:, n] = ctx.state["rssi_w"], chi, ctx.state["ack"]
        self.subbands[:, n], self.power[:, n] = AgentProtocol.allocation(ctx)
        self.count += 1


class _Bridge:
    """The hand-off of one frame: each AP posts its observation; ``ready`` fires when all N have;
    the APs wait on ``acted``, which is fired once ``actions`` are set."""

    def __init__(self, R: int, N: int, L: int):
        self.N = N
        self.posted = _Posted(R, N, L)  # refilled at every decision
        self.actions: Mapping[str, Mapping[str, Any]] = {}
        self.free = False  # no agent is left: the APs keep their allocations to the episode's end

    def arm(self, env) -> None:
        self.posted.count = 0
        self.ready, self.acted = env.event(), env.event()

    def post(self, ctx, chi: np.ndarray) -> None:
        self.posted.put(ctx, chi)
        if self.posted.count == self.N:
            self.ready.succeed()


class EnvProtocol(AgentProtocol):
    """The env's protocol: the agents decide (frame 0: the engine's initial allocation). An AP
    without an action (its agent terminated with ``death="leave"``, or left out) keeps its last allocation."""

    name = "rl_env"
    display_name = "RL env"
    short_name = "RL"

    @classmethod
    def resolved_params(cls, scenario: config.Scenario) -> None:
        """None: the env's settings come resolved with the bridge (``SpaceParams.resolved``)."""
        return None

    def __init__(self, setting: Any, space: EnvParams, bridge: _Bridge):
        super().__init__(setting, space=space)
        self.bridge = bridge

    def decide(self, ctx):
        if ctx.frame == 0 or self.bridge.free:
            return None
        return self._agent(ctx)

    def _agent(self, ctx):
        bridge = self.bridge
        bridge.post(ctx, ctx.estimated_cost(self.chi_mode))  # observed by Lanes, every AP at once
        yield bridge.acted
        action = bridge.actions.get(ctx.name)  # batched over the lanes, checked by the env
        if action is not None:
            ctx.allocate(self.levels_w[action["power"]], action["subbands"])


def episode_scenario(scenario: config.Scenario, seed: int, episodes: Sequence[int], trace: bool) -> config.Scenario:
    """``scenario`` with ``seed`` and room for ``episodes`` (traced when ``trace``)."""
    data = scenario.model_dump(mode="json")
    data["seed"] = seed
    data["episodes"] = max(scenario.episodes, max(episodes) + 1)
    if trace:
        data["trace"] = {**data["trace"], "lanes": list(episodes)}
    return config.build(data, scenario.name)


class Lanes:
    """Episodes ``episodes`` (R of them) of ``netsim run --seed seed`` over ``scenario``, run to frame 1's
    decision. ``sim``, ``net`` (its one network), ``frame`` (the frame the next step decides). With M > 1
    pairs per subnetwork the agents stay the N APs; an AP's reward and ``chi`` add up its M plants', it
    has failed when all of them have (docs/RL.md)."""

    def __init__(self, scenario: config.Scenario, params: EnvParams, seed: int, episodes: Sequence[int]):
        from netsim.engine.simulation import Simulation

        self.scenario, self.params, self.episodes = scenario, params, list(episodes)
        N, rp = scenario.deployment.n_subnets, scenario.radio
        self.R, self.N, self.L, self.T = len(self.episodes), N, rp.n_subbands, scenario.frames
        self.M = scenario.deployment.devices_per_subnet
        self.noise_subband_dbm = flat.noise_subband_dbm(rp.noise_per_block_w, rp.blocks_per_subband)
        sc = episode_scenario(scenario, seed, self.episodes, params.trace)
        self.bridge = _Bridge(self.R, N, self.L)
        self.protocol = EnvProtocol(sc, params.resolved(sc), self.bridge)
        variants = [("rl_env", self.protocol, sc)]
        self.sim = Simulation(sc, self.episodes, protocols=[], trace=params.trace, variants=variants)
        self.net = self.sim.networks[0]
        self.result: Any = None
        self.bridge.arm(self.sim.env)
        self.sim.env.run(until=self.bridge.ready)  # frame 0, then frame 1's decision
        self.frame = 1
        self._cost_seen = np.zeros((self.R, N))
        self._failed_before = np.zeros((self.R, N * self.M), bool)  # per plant; frame 0 counts in the first step

    def step(self, actions: Mapping[str, Mapping[str, Any]]) -> bool:
        """Apply ``actions`` (per AP name: ``subbands`` (R, L) bool, ``power`` (R,) level indices; an AP
        left out keeps its allocation) to frame ``frame`` and run to the next decision; True if that
        was the last frame (the episodes have then run to their end, ``result`` is set)."""
        self.bridge.actions = actions
        acted = self.bridge.acted
        self.bridge.arm(self.sim.env)
        acted.succeed()
        last = self.frame == self.T - 1
        if last:
            self.result = self.sim.run()[0]
        else:
            self.sim.env.run(until=self.bridge.ready)
        self.frame += 1
        return last

    def finish(self) -> Any:
        """Run the episodes to their end, the APs keeping their allocations; the NetworkResult."""
        if self.result is None:
            self.bridge.free, self.bridge.actions = True, {}
            self.bridge.acted.succeed()  # the APs waiting at the next decision keep their allocations
            self.result = self.sim.run()[0]
        return self.result

    # ---- what the agents get, (R, N, ...) -------------------------------------------------------
    def _posted(self) -> _Posted:
        if self.bridge.ready.triggered:  # what the APs posted for the next decision
            return self.bridge.posted
        # the episodes are over: what the APs would observe next, read through their contexts
        posted = _Posted(self.R, self.N, self.L)
        for ap in self.net.aps:
            posted.put(ap.ctx, ap.ctx.estimated_cost(self.protocol.chi_mode))
        return posted

    def observations(self) -> tuple[dict[str, np.ndarray], np.ndarray]:
        """(the Dict observations as arrays ``interference_dbm`` (R, N, L), ``chi_hat`` (R, N, 1), ``ack``
        (R, N, 1); the flat ones (R, N, 2L + 3) float32) at the next decision: ``AgentProtocol.observe``
        and ``FlatPolicyProtocol.flat_observation`` of every AP at once."""
        p = self._posted()
        dict_obs = batched_observation(p.rssi_w, p.chi, p.ack, self.params)
        flat_obs = flat.flat_observation(dict_obs, p.subbands, p.power, self.noise_subband_dbm, self.params)
        return dict_obs, flat_obs

    def per_ap(self, x: np.ndarray) -> np.ndarray:
        """(R, N M) per plant, device d = n M + m -> (R, N) the sum over each AP's M plants (x itself with M = 1)."""
        return x if self.M == 1 else x.reshape(self.R, self.N, self.M).sum(axis=2)

    def chi(self) -> np.ndarray:
        """(R, N) each AP's χ now: the sum of its plants' true χ."""
        return self.per_ap(self.net.true_cost)

    def failed(self) -> np.ndarray:
        """(R, N) bool: every plant of the AP has failed (its one plant with M = 1)."""
        failed = self.net.failed
        return failed if self.M == 1 else failed.reshape(self.R, self.N, self.M).all(axis=2)

    def rewards(self) -> np.ndarray:
        """(R, N) the rewards of the frame just run (``params.reward``), each AP's summed over its M plants."""
        net, p = self.net, self.params
        chi = net.true_cost
        if p.reward == "chi":
            r = -self.per_ap(chi)
        elif p.reward == "log_chi":
            r = -self.per_ap(np.log1p(chi))
        elif p.reward == "cost_increment":
            total = self.per_ap(net.cost_sum / self.T)
            r, self._cost_seen = -(total - self._cost_seen), total.copy()
        else:
            aps = net.aps
            power = np.stack([ap.ctx.power_w * ap.ctx.active for ap in aps], axis=1) / net.p_max_w  # 0: silent
            bands = np.stack([ap.ctx.subbands.sum(axis=1) for ap in aps], axis=1) / self.L
            now_failed = self.per_ap(net.failed & ~self._failed_before)  # plants failed in this frame
            r = -(
                p.mix_chi * self.per_ap(chi) + p.mix_power * power + p.mix_subbands * bands + p.mix_failure * now_failed
            )
        self._failed_before = net.failed.copy()
        return r

    def state(self, flat_obs: np.ndarray) -> np.ndarray:
        """(R, N (2L + 3) + 2N M) float32: the global state of ``netsim.rl.flat`` from the flat observations."""
        chi = flat.log_chi(self.net.true_cost, self.params)
        parts = [flat_obs.reshape(self.R, -1), chi, self.net.failed.astype(float)]
        return np.concatenate(parts, axis=1).astype(np.float32)
