"""A PettingZoo ``ParallelEnv`` over netsim's engine and world: one agent per AP ("ap0".."ap{N-1}"),
one lane (R = 1) of :class:`netsim.rl.lanes.Lanes`, one frame per ``step`` (docs/MODEL.md §14).

``reset`` runs frame 0 (the engine's initial allocation) up to frame 1's decision; each ``step``
applies the actions to the next frame and runs it to the following decision; the step that decides
the last frame runs the episode to its end.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
from pettingzoo import ParallelEnv

from netsim import api
from netsim.core.errors import UserError
from netsim.rl import flat
from netsim.rl.lanes import EnvProtocol, Lanes
from netsim.rl.spaces import ACTION_KEYS, EnvParams, action_space, check_actions, env_params, observation_space
from netsim.scenario import config

__all__ = ["EnvProtocol", "NetsimParallelEnv", "load_scenario"]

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
    M = sc.deployment.devices_per_subnet
    if M > 1 and (why := sc.radio.ack_minislots_error(M)) is not None:  # its observation holds every pair's ACK
        raise UserError(f"deployment.devices_per_subnet: {why}: the env's observation needs ACKs")
    return sc, params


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
        self.state_space = flat.state_space(N, L, scenario.deployment.devices_per_subnet)
        self.seed, self.episode = scenario.seed, -1
        self.lanes: Lanes | None = None
        self._flat_all = np.zeros((N, flat.flat_size(L)), np.float32)
        self.render_mode = render_mode

    @property
    def sim(self) -> Any:
        """The episode's Simulation (``sim.world``: its world); None before ``reset``."""
        return None if self.lanes is None else self.lanes.sim

    @property
    def net(self) -> Any:
        """The episode's one network (its plants, costs, trace)."""
        return None if self.lanes is None else self.lanes.net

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
        options = options or {}
        if seed is not None:
            self.seed, self.episode = int(seed), -1
        self.episode = int(options.get("episode", self.episode + 1))
        if self.seed < 0 or self.episode < 0:
            raise ValueError(f"reset: seed {self.seed} and episode {self.episode} must be >= 0")
        self.lanes = None
        self.lanes = Lanes(self.scenario, self.params, self.seed, [self.episode])
        self.agents = list(self.possible_agents)
        return self._observations(), {a: {} for a in self.agents}

    def state(self) -> np.ndarray:
        """The global state (``state_space``, ``netsim.rl.flat``): every AP's flat observation at the
        current decision, each plant's true log χ and its failed flag; (N (2L + 3) + 2N M,) float32."""
        if self.lanes is None:
            raise RuntimeError("state: call reset() first")
        return self.lanes.state(self._flat_all[None])[0]

    def render(self):
        """``render_mode="rgb_array"``: the deployment map (``netsim.analysis.figures.deployment_map``) of the current
        frame, APs with their devices (all M pairs), the sub-bands each AP allocated last and the interference graph;
        (H, W, 3) uint8. None (with gymnasium's warning) without a render mode."""
        if self.render_mode is None:
            import gymnasium

            gymnasium.logger.warn("render: the env was made without render_mode (render_mode='rgb_array')")
            return None
        if self.lanes is None:
            raise RuntimeError("render: call reset() first")
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure

        from netsim.analysis.figures.deployment_map import MapFrame, draw_map

        w = self.sim.world
        sub = np.stack([ap.ctx.subbands[0] & ap.ctx.active[0] for ap in self.net.aps])
        sensors, actuators = w.devices()  # (R, N, M, 2): every pair
        frame = MapFrame(w.ap[0], sensors[0], actuators[0], w.gain_ul[0].mean(axis=(2, 3)), sub, self.lanes.frame)
        fig = Figure(figsize=(6.4, 5.0), dpi=80, layout="constrained")
        canvas = FigureCanvasAgg(fig)
        draw_map(fig.add_subplot(), frame, hall_m=self.scenario.deployment.factory_size_m)
        canvas.draw()
        return np.asarray(canvas.buffer_rgba())[:, :, :3].copy()

    def step(self, actions: dict[str, Any]):
        if self.lanes is None or not self.agents:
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
        frame = self.lanes.frame
        last = self.lanes.step(chosen)
        obs = self._observations(live)
        rewards = self._rewards(live)
        failed = self.lanes.failed()[0]  # with M > 1: all the AP's plants
        leave = self.params.death == "leave"
        terminations = {a: leave and bool(failed[int(a[2:])]) for a in live}
        truncations = {a: last for a in live}
        chi = self.lanes.chi()[0]
        infos = {a: {"frame": frame, "chi": float(chi[int(a[2:])]), "failed": bool(failed[int(a[2:])])} for a in live}
        self.agents = [a for a in live if not (terminations[a] or truncations[a])]
        return obs, rewards, terminations, truncations, infos

    @property
    def result(self):
        """The episode's NetworkResult once no agent is left (None before)."""
        if self.lanes is None or self.agents:
            return None
        return self.lanes.finish()

    # ---- what the agents get ------------------------------------------------------------------
    def _observations(self, agents: list[str] | None = None) -> dict[str, Any]:
        agents = self.agents if agents is None else agents
        assert self.lanes is not None
        dict_obs, flat_obs = self.lanes.observations()
        self._flat_all = flat_obs[0]
        if self.flat:
            return {a: self._flat_all[int(a[2:])].copy() for a in agents}
        return {a: {k: v[0, int(a[2:])].copy() for k, v in dict_obs.items()} for a in agents}

    def _rewards(self, agents: list[str]) -> dict[str, float]:
        assert self.lanes is not None
        r = self.lanes.rewards()[0]
        return {a: float(r[int(a[2:])]) for a in agents}

    def close(self) -> None:
        self.lanes = None
