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
from netsim.rl import flat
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
        self.alloc: dict[int, tuple[np.ndarray, np.ndarray]] = {}  # each AP's last allocation at the decision
        self.actions: dict[str, Mapping[str, Any]] = {}
        self.free = False  # no agent is left: the APs keep their allocations to the episode's end

    def arm(self, env) -> None:
        self.obs = {}
        self.ready, self.acted = env.event(), env.event()

    def post(self, n: int, obs: dict[str, np.ndarray], alloc: tuple[np.ndarray, np.ndarray]) -> None:
        self.obs[n], self.alloc[n] = obs, alloc
        if len(self.obs) == self.N:
            self.ready.succeed()


class EnvProtocol(AgentProtocol):
    """The env's protocol: the agents decide (frame 0: the engine's initial allocation). An agent
    without an action (terminated with ``death="leave"``, or left out of the dict) keeps its last allocation."""

    name = "rl_env"
    display_name = "RL env"
    short_name = "RL"

    def __init__(self, scenario, space: EnvParams, bridge: _Bridge):
        super().__init__(scenario, space=space)
        self.bridge = bridge

    def decide(self, ctx):
        if ctx.frame == 0 or self.bridge.free:
            return None
        return self._agent(ctx)

    def _agent(self, ctx):
        bridge = self.bridge
        bridge.post(ctx.n, self.observe(ctx), self.allocation(ctx))
        yield bridge.acted
        action = bridge.actions.get(ctx.name)  # batched over the env's one lane, checked by the env
        if action is not None:
            ctx.allocate(self.levels_w[action["power"]], action["subbands"])


class NetsimParallelEnv(ParallelEnv):
    """See the module docstring and :func:`netsim.rl.parallel_env`. After an episode, ``result`` is its
    :class:`netsim.engine.simulation.NetworkResult` (costs, counters, trace rows; an episode whose
    agents all terminated early is first run to its end, the APs keeping their allocations) and
    ``sim`` the simulation (``sim.world``: its world)."""

    RENDER_MODES = ["rgb_array"]
    metadata = {"name": "netsim_v0", "render_modes": RENDER_MODES, "render_fps": 10}

    def __init__(self, scenario: config.Scenario, params: EnvParams, render_mode: str | None = None):
        if render_mode is not None and render_mode not in self.RENDER_MODES:
            raise UserError(f"render_mode: {render_mode!r} is not one of {self.RENDER_MODES}")
        self.scenario, self.params = scenario, params
        N, L = scenario.deployment.n_subnets, scenario.radio.n_subbands
        levels = len(params.power_levels_dbm)
        self.flat = params.spaces == "flat"
        self.possible_agents = [f"ap{n}" for n in range(N)]
        self.agents: list[str] = []
        obs_space = (lambda: flat.observation_space(L)) if self.flat else (lambda: observation_space(L, params))
        act_space = (lambda: flat.action_space(L, levels)) if self.flat else (lambda: action_space(L, params))
        self._obs_spaces = {a: obs_space() for a in self.possible_agents}
        self._act_spaces = {a: act_space() for a in self.possible_agents}
        self.state_space = flat.state_space(N, L)
        rp = scenario.radio
        self._noise_subband_dbm = rp.noise_per_block_dbm + 10 * np.log10(rp.blocks_per_subband)
        self.seed, self.episode = scenario.seed, -1
        self.sim: Any = None
        self._result: Any = None
        self._flat_all = np.zeros((N, flat.flat_size(L)), np.float32)
        self.render_mode = render_mode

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
        protocol = EnvProtocol(sc, self.params, self._bridge)
        sim = Simulation(sc, [self.episode], protocols=[], trace=self.params.trace, variants=[("rl_env", protocol, sc)])
        self.sim, self.net, self.protocol = sim, sim.networks[0], protocol
        self._bridge.arm(sim.env)
        sim.env.run(until=self._bridge.ready)  # frame 0, then frame 1's decision
        self._frame = 1
        self._cost_seen = np.zeros(len(self.possible_agents))
        self._failed_before = np.zeros(len(self.possible_agents), bool)  # frame 0 counts in the first step
        self.agents = list(self.possible_agents)
        return self._observations(), {a: {} for a in self.agents}

    def state(self) -> np.ndarray:
        """The global state (``state_space``, ``netsim.rl.flat``): every AP's flat observation at the
        current decision, each plant's true log χ and its failed flag; (N (2L + 3) + 2N,) float32."""
        if self.sim is None:
            raise RuntimeError("state: call reset() first")
        chi = flat.log_chi(self.net.true_cost[0], self.params)
        parts = [self._flat_all.ravel(), chi, self.net.failed[0].astype(float)]
        return np.concatenate(parts).astype(np.float32)

    def render(self):
        """``render_mode="rgb_array"``: the deployment map (``analysis.deployment_map``) of the current
        frame, APs with their devices, the sub-bands each AP allocated last and the interference graph;
        (H, W, 3) uint8. None (with gymnasium's warning) without a render mode."""
        if self.render_mode is None:
            import gymnasium

            gymnasium.logger.warn("render: the env was made without render_mode (render_mode='rgb_array')")
            return None
        if self.sim is None:
            raise RuntimeError("render: call reset() first")
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure

        from analysis.deployment_map import MapFrame, draw_map

        w = self.sim.world
        sub = np.stack([ap.ctx.subbands[0] & ap.ctx.active[0] for ap in self.net.aps])
        frame = MapFrame(w.ap[0], w.sensor[0], w.actuator[0], w.gain_ul[0].mean(axis=(2, 3)), sub, self._frame)
        fig = Figure(figsize=(6.4, 5.0), dpi=80, layout="constrained")
        canvas = FigureCanvasAgg(fig)
        draw_map(fig.add_subplot(), frame, hall_m=self.scenario.deployment.factory_size_m)
        canvas.draw()
        return np.asarray(canvas.buffer_rgba())[:, :, :3].copy()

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
        unknown = [a for a in actions if a not in self._act_spaces]
        if unknown:
            raise ValueError(f"step: unknown agent {unknown[0]!r} (agents: ap0 .. ap{len(self.possible_agents) - 1})")
        L, levels = self.scenario.radio.n_subbands, len(self.params.power_levels_dbm)
        chosen: dict[str, Mapping[str, Any]] = {}
        for a in live:  # checked here, before the frame runs: a bad action leaves the episode as it was
            if a in actions:
                act = actions[a]
                if self.flat:
                    try:
                        act = flat.action_dict(act, L)
                    except ValueError as err:
                        raise ValueError(f"step: agent {a}: {err}") from None
                batched = {k: np.asarray(act[k])[None] for k in ACTION_KEYS if k in act}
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
        leave = self.params.death == "leave"
        terminations = {a: leave and bool(failed[int(a[2:])]) for a in live}
        truncations = {a: last for a in live}
        chi = self.net.true_cost[0]
        infos = {a: {"frame": frame, "chi": float(chi[int(a[2:])]), "failed": bool(failed[int(a[2:])])} for a in live}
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
            posted, alloc = self._bridge.obs, self._bridge.alloc
        else:  # the episode is over: what they would observe next, read through their contexts
            aps = enumerate(self.net.aps)
            posted = {n: self.protocol.observe(ap.ctx) for n, ap in aps}
            alloc = {n: self.protocol.allocation(ap.ctx) for n, ap in enumerate(self.net.aps)}
        noise = self._noise_subband_dbm
        for n in range(len(self.possible_agents)):
            self._flat_all[n] = flat.flat_observation(posted[n], *alloc[n], noise, self.params)[0]
        if self.flat:
            return {a: self._flat_all[int(a[2:])].copy() for a in agents}
        return {a: lane(posted[int(a[2:])], 0) for a in agents}

    def _rewards(self, agents: list[str]) -> dict[str, float]:
        net, p = self.net, self.params
        chi = net.true_cost[0]
        if p.reward == "chi":
            r = -chi
        elif p.reward == "log_chi":
            r = -np.log1p(chi)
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
