"""The batched env: R episodes in lockstep on the engine's lanes, one Simulation (one shared world
computation, common random numbers), arrays (R, N, ...) in and out (docs/RL.md, "The batched env").

Lane r of a batch starting at episode e is episode e + r of ``netsim run --seed s`` (the same
numbers as the PettingZoo env's ``reset(seed=s, options={"episode": e + r})``). Every lane's episode
has the scenario's T - 1 steps, so all lanes end together; the step that ends them resets
automatically to the next R episodes (e + R ...), returns the new episodes' first observations and
puts the finished ones' in ``infos["final_observation"]`` (and their NetworkResult in
``infos["final_result"]``). Failed plants stay (``rl.death: continue``).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from netsim.core.errors import UserError
from netsim.rl import flat
from netsim.rl.lanes import Lanes
from netsim.rl.spaces import EnvParams, action_space, check_actions, observation_space
from netsim.scenario import config


class NetsimVectorEnv:
    """See the module docstring and :func:`netsim.rl.vector_env`.

    Flat spaces (``rl.spaces: flat``): observations (R, N, 2L + 3) float32, actions (R, N, L + 1) int
    (the sub-band bits, then the power level). Dict spaces: observations ``{"interference_dbm": (R, N, L),
    "chi_hat": (R, N, 1), "ack": (R, N, 1)}``, actions ``{"subbands": (R, N, L), "power": (R, N)}``.
    ``step`` returns (observations, rewards (R, N), terminations (R, N) all False, truncations (R, N),
    infos: ``frame``, ``episode`` (R,), ``chi`` (R, N), ``failed`` (R, N) bool; with M > 1 pairs per
    subnetwork an AP's ``chi`` is the sum of its plants', ``failed`` that all of them have failed)."""

    def __init__(self, scenario: config.Scenario, params: EnvParams, num_envs: int):
        if params.death != "continue":
            raise UserError("rl.death: the batched env keeps failed plants (continue)")
        if int(num_envs) < 1:
            raise UserError(f"num_envs: must be at least 1, got {num_envs}")
        self.scenario, self.params, self.num_envs = scenario, params, int(num_envs)
        N, L = scenario.deployment.n_subnets, scenario.radio.n_subbands
        self.N, self.L, self.levels = N, L, len(params.power_levels_dbm)
        self.flat = params.spaces == "flat"
        self.possible_agents = [f"ap{n}" for n in range(N)]
        if self.flat:
            self.single_observation_space = flat.observation_space(L)
            self.single_action_space = flat.action_space(L, self.levels)
        else:
            self.single_observation_space = observation_space(L, params)
            self.single_action_space = action_space(L, params)
        self.state_space = flat.state_space(N, L, scenario.deployment.devices_per_subnet)
        self.seed, self.start = scenario.seed, -self.num_envs
        self.lanes: Lanes | None = None

    @property
    def episodes(self) -> np.ndarray:
        """(R,) the episode each lane runs."""
        return np.arange(self.start, self.start + self.num_envs)

    def reset(self, seed: int | None = None, options: dict | None = None):
        """Episodes e .. e + R - 1 of ``netsim run --seed seed``: ``seed`` (default: the last, at first the
        scenario's), e = ``options["episode"]`` (default: 0 after a seed, else the next batch's)."""
        options = options or {}
        if seed is not None:
            self.seed, self.start = int(seed), -self.num_envs
        self.start = int(options.get("episode", self.start + self.num_envs))
        if self.seed < 0 or self.start < 0:
            raise ValueError(f"reset: seed {self.seed} and episode {self.start} must be >= 0")
        self.lanes = None
        self.lanes = Lanes(self.scenario, self.params, self.seed, list(self.episodes))
        return self._observations(), {"episode": self.episodes}

    def _observations(self) -> Any:
        assert self.lanes is not None
        dict_obs, flat_obs = self.lanes.observations()
        self._flat = flat_obs
        return flat_obs if self.flat else dict_obs

    def step(self, actions: Any):
        if self.lanes is None:
            raise RuntimeError("step: call reset() first")
        R, N, L = self.num_envs, self.N, self.L
        if self.flat:
            a = np.asarray(actions)
            if a.shape != (R, N, L + 1):
                raise ValueError(f"step: actions of shape {a.shape}; expected ({R}, {N}, {L + 1})")
            sub, power = a[..., :L], a[..., L]
        else:
            sub, power = np.asarray(actions.get("subbands")), np.asarray(actions.get("power"))
            if sub.shape != (R, N, L) or power.shape != (R, N):
                raise ValueError(
                    f"step: actions subbands {sub.shape}, power {power.shape}; expected ({R}, {N}, {L}), ({R}, {N})"
                )
        batched = {"subbands": sub.reshape(R * N, L), "power": power.reshape(R * N)}
        sub_b, power_b = check_actions(batched, R * N, L, self.levels, "step")
        sub_b, power_b = sub_b.reshape(R, N, L), power_b.reshape(R, N)
        chosen = {f"ap{n}": {"subbands": sub_b[:, n], "power": power_b[:, n]} for n in range(N)}
        lanes = self.lanes
        frame = lanes.frame
        last = lanes.step(chosen)
        obs = self._observations()
        rewards = lanes.rewards()
        infos: dict[str, Any] = {
            "frame": frame,
            "episode": self.episodes,
            "chi": lanes.chi().copy(),
            "failed": lanes.failed().copy(),
        }
        terminations = np.zeros((R, N), bool)
        truncations = np.full((R, N), last)
        if last:  # automatic reset: the next R episodes of the same seed
            infos["final_observation"], infos["final_result"] = obs, lanes.result
            obs, _ = self.reset()
        return obs, rewards, terminations, truncations, infos

    def state(self) -> np.ndarray:
        """(R, N (2L + 3) + 2N M) float32: each lane's global state (``netsim.rl.flat``)."""
        if self.lanes is None:
            raise RuntimeError("state: call reset() first")
        return self.lanes.state(self._flat)

    def close(self) -> None:
        self.lanes = None
