"""A PettingZoo ``ParallelEnv`` over netsim's engine and world: one agent per AP ("ap0".."ap{N-1}"),
one lane (R = 1), one frame per ``step`` (docs/MODEL.md §14).

The env runs the same :class:`netsim.engine.simulation.Simulation` as ``netsim run``, with one
network whose protocol (:class:`EnvProtocol`) hands each AP's observation to the env at the start of
a frame and waits (a SimPy event) for the agents' actions, which it allocates through the AP's
context. ``reset`` runs frame 0 (the engine's initial allocation) up to frame 1's decision; each
``step`` applies the actions to the next frame and runs it to the following decision; the step that
decides the last frame runs the episode to its end.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
from pettingzoo import ParallelEnv

from netsim import api, config
from netsim.errors import UserError
from netsim.rl.policy import AgentProtocol
from netsim.rl.spaces import ACTION_KEYS, EnvParams, action_space, check_actions, env_params, lane, observation_space

SCENARIOS = api.SCENARIOS  # the built-in scenarios, found by name as netsim.api finds them


def load_scenario(scenario: Any, overrides: Mapping[str, Any]) -> tuple[config.Scenario, EnvParams]:
    """The validated scenario (a path, a name in scenarios/ or a Scenario) with its dotted ``overrides``
    and the env's settings (the ``rl.<key>`` overrides); UserError naming what is wrong."""
    rl = {k[3:]: v for k, v in overrides.items() if k.startswith("rl.")}
    rest = {k: v for k, v in overrides.items() if not k.startswith("rl.")}
    sc = api.load_scenario(scenario, **rest)  # a path, a built-in scenario's name or a Scenario
    params = env_params(rl)
    params.check_levels(sc, "rl")
    if sc.frames < 2:
        raise UserError(f"frames: the env needs at least 2 frames per episode, got {sc.frames}")
    return sc, params


class _Bridge:
    """The hand-off of one frame: each AP posts its observation; ``ready`` fires when all N have;
    the APs wait on ``acted``, which the env fires once ``actions`` are set."""

    def __init__(self, N: int):
        self.N = N
        self.obs: dict[int, dict[str, np.ndarray]] = {}
        self.actions: dict[str, Mapping[str, Any]] = {}
        self.free = False  # no agent is left: the APs keep their allocations to the episode's end

    def arm(self, env) -> None:
        self.obs = {}
        self.ready, self.acted = env.event(), env.event()

    def post(self, n: int, obs: dict[str, np.ndarray]) -> None:
        self.obs[n] = obs
        if len(self.obs) == self.N:
            self.ready.succeed()


class EnvProtocol(AgentProtocol):
    """The env's protocol: the agents decide (frame 0: the engine's initial allocation). An agent
    without an action (terminated, or left out of the dict) keeps its last allocation."""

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
        bridge.post(ctx.n, self.observe(ctx))
        yield bridge.acted
        action = bridge.actions.get(ctx.name)  # batched over the env's one lane, checked by the env
        if action is not None:
            ctx.allocate(self.levels_w[action["power"]], action["subbands"])


class NetsimParallelEnv(ParallelEnv):
    """See the module docstring and :func:`netsim.rl.parallel_env`. After an episode, ``result`` is its
    :class:`netsim.engine.simulation.NetworkResult` (costs, counters, trace rows; an episode whose
    agents all terminated early is first run to its end, the APs keeping their allocations) and
    ``sim`` the simulation (``sim.world``: its world)."""

    metadata = {"name": "netsim_v0", "render_modes": []}

    def __init__(self, scenario: config.Scenario, params: EnvParams):
        self.scenario, self.params = scenario, params
        N, L = scenario.deployment.n_subnets, scenario.radio.n_subbands
        self.possible_agents = [f"ap{n}" for n in range(N)]
        self.agents: list[str] = []
        self._obs_spaces = {a: observation_space(L, params) for a in self.possible_agents}
        self._act_spaces = {a: action_space(L, params) for a in self.possible_agents}
        self.seed, self.episode = scenario.seed, -1
        self.sim: Any = None
        self._result: Any = None
        self.render_mode = None

    def observation_space(self, agent):
        """The agent's observation space (the same object at every call, as PettingZoo asks)."""
        return self._obs_spaces[agent]

    def action_space(self, agent):
        """The agent's action space (the same object at every call)."""
        return self._act_spaces[agent]

    # ---- episodes -----------------------------------------------------------------------------
    def reset(self, seed: int | None = None, options: dict | None = None):
        """Episode (seed, e) of ``netsim run``: ``seed`` (default: the last one, at first the
        scenario's) and e = ``options["episode"]`` (default: 0 after a seed, else the next episode)."""
        from netsim.engine.simulation import Simulation

        options = options or {}
        if seed is not None:
            self.seed, self.episode = int(seed), -1
        self.episode = int(options.get("episode", self.episode + 1))
        if self.seed < 0 or self.episode < 0:
            raise ValueError(f"reset: seed {self.seed} and episode {self.episode} must be >= 0")
        sc = self._episode_scenario()
        self.sim, self._result = None, None
        self._bridge = _Bridge(len(self.possible_agents))
        protocol = EnvProtocol(sc, self.params.resolved(sc), self._bridge)
        sim = Simulation(sc, [self.episode], protocols=[], trace=self.params.trace, variants=[("rl_env", protocol, sc)])
        self.sim, self.net, self.protocol = sim, sim.networks[0], protocol
        self._bridge.arm(sim.env)
        sim.env.run(until=self._bridge.ready)  # frame 0, then frame 1's decision
        self._frame = 1
        self._cost_seen = np.zeros(len(self.possible_agents))
        self._failed_before = np.zeros(len(self.possible_agents), bool)  # frame 0 counts in the first step
        self.agents = list(self.possible_agents)
        return self._observations(), {a: {} for a in self.agents}

    def _episode_scenario(self) -> config.Scenario:
        data = self.scenario.model_dump(mode="json")
        data["seed"] = self.seed
        data["episodes"] = max(self.scenario.episodes, self.episode + 1)
        if self.params.trace:
            data["trace"] = {**data["trace"], "lanes": [self.episode]}
        return config.build(data, self.scenario.name)

    def step(self, actions: dict[str, Any]):
        if self.sim is None or not self.agents:
            raise RuntimeError("step: call reset() first (the episode is over or has not started)")
        live = list(self.agents)
        L, levels = self.scenario.radio.n_subbands, len(self.params.power_levels_dbm)
        chosen: dict[str, Mapping[str, Any]] = {}
        for a in live:  # checked here, before the frame runs: a bad action leaves the episode as it was
            if a in actions:
                batched = {k: np.asarray(actions[a][k])[None] for k in ACTION_KEYS if k in actions[a]}
                sub, power = check_actions(batched, 1, L, levels, f"step: agent {a}")
                chosen[a] = {"subbands": sub, "power": power}
        self._bridge.actions = chosen
        acted = self._bridge.acted
        self._bridge.arm(self.sim.env)
        acted.succeed()
        last = self._frame == self.scenario.frames - 1
        if last:
            self._result = self.sim.run()[0]  # the last frame, to the episode's end
        else:
            self.sim.env.run(until=self._bridge.ready)
        frame, self._frame = self._frame, self._frame + 1
        obs = self._observations(live)
        rewards = self._rewards(live)
        failed = self.net.failed[0]
        terminations = {a: bool(failed[int(a[2:])]) for a in live}
        truncations = {a: last for a in live}
        chi = self.net.true_cost[0]
        infos = {a: {"frame": frame, "chi": float(chi[int(a[2:])])} for a in live}
        self.agents = [a for a in live if not (terminations[a] or truncations[a])]
        return obs, rewards, terminations, truncations, infos

    @property
    def result(self):
        """The episode's NetworkResult once no agent is left (None before)."""
        if self._result is None and self.sim is not None and not self.agents:
            self._bridge.free, self._bridge.actions = True, {}
            self._bridge.acted.succeed()  # the APs waiting at the next decision keep their allocations
            self._result = self.sim.run()[0]
        return self._result

    # ---- what the agents get ------------------------------------------------------------------
    def _observations(self, agents: list[str] | None = None) -> dict[str, dict[str, np.ndarray]]:
        agents = self.agents if agents is None else agents
        if self._bridge.ready.triggered:  # what the APs posted for the next decision
            posted = self._bridge.obs
        else:  # the episode is over: what they would observe next, read through their contexts
            posted = {n: self.protocol.observe(ap.ctx) for n, ap in enumerate(self.net.aps)}
        return {a: lane(posted[int(a[2:])], 0) for a in agents}

    def _rewards(self, agents: list[str]) -> dict[str, float]:
        net, p = self.net, self.params
        chi = net.true_cost[0]
        if p.reward == "chi":
            r = -chi
        elif p.reward == "cost_increment":
            total = net.cost_sum[0] / self.scenario.frames
            r, self._cost_seen = -(total - self._cost_seen), total.copy()
        else:
            aps = net.aps
            power = np.array([ap.ctx.power_w[0] * ap.ctx.active[0] for ap in aps]) / net.p_max_w  # 0: silent
            bands = np.array([ap.ctx.subbands[0].sum() for ap in aps]) / self.scenario.radio.n_subbands
            now_failed = net.failed[0] & ~self._failed_before
            r = -(p.mix_chi * chi + p.mix_power * power + p.mix_subbands * bands + p.mix_failure * now_failed)
        self._failed_before = net.failed[0].copy()
        return {a: float(r[int(a[2:])]) for a in agents}

    def close(self) -> None:
        self.sim = None
