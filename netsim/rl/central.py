"""A Gymnasium single-agent view of the env for centralised control: one agent sets every AP's
allocation at once (docs/RL.md).

Observation: every AP's flat observation (``netsim.rl.flat``), concatenated in the order of n,
``Box(0, 1, (N (2L + 3),), float32)``. Action: every AP's flat action concatenated,
``MultiDiscrete(([2] * L + [levels]) * N)``. Reward: the sum of the APs' rewards (``rl.reward``).
Failed plants stay (``rl.death: continue``): ``terminated`` is always False, ``truncated`` at the
episode's last step; ``info``: ``frame``, ``chi`` (N,) and ``failed`` (N,) bool.
"""

from __future__ import annotations

from typing import Any

import gymnasium
import numpy as np

from netsim.rl import flat
from netsim.rl.env import NetsimParallelEnv


class CentralEnv(gymnasium.Env):
    """See the module docstring; ``parallel`` is the flat, ``death="continue"`` PettingZoo env it drives."""

    metadata = NetsimParallelEnv.metadata

    def __init__(self, parallel: NetsimParallelEnv):
        if not parallel.flat or parallel.params.death != "continue":
            raise ValueError("CentralEnv: needs the flat env with death='continue'")
        self.parallel = parallel
        self.render_mode = parallel.render_mode
        N, L = len(parallel.possible_agents), parallel.scenario.radio.n_subbands
        self._L1 = L + 1
        levels = len(parallel.params.power_levels_dbm)
        self.observation_space = gymnasium.spaces.Box(0.0, 1.0, (N * flat.flat_size(L),), np.float32)
        self.action_space = gymnasium.spaces.MultiDiscrete(([2] * L + [levels]) * N)

    def _obs(self, obs: dict[str, np.ndarray]) -> np.ndarray:
        return np.concatenate([obs[a] for a in self.parallel.possible_agents])

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """Episode (seed, e) of ``netsim run`` as :meth:`NetsimParallelEnv.reset`."""
        super().reset(seed=seed)
        obs, _ = self.parallel.reset(seed=seed, options=options)
        return self._obs(obs), {}

    def step(self, action: Any):
        a = np.asarray(action)
        if a.shape != self.action_space.shape:
            raise ValueError(f"step: action of shape {a.shape}; expected {self.action_space.shape}")
        agents = self.parallel.possible_agents
        per_ap = {name: a[i * self._L1 : (i + 1) * self._L1] for i, name in enumerate(agents)}
        obs, rewards, _, truncs, infos = self.parallel.step(per_ap)
        info = {
            "frame": infos[agents[0]]["frame"],
            "chi": np.array([infos[x]["chi"] for x in agents]),
            "failed": np.array([infos[x]["failed"] for x in agents]),
        }
        reward = float(sum(rewards[x] for x in agents))
        return self._obs(obs), reward, False, bool(truncs[agents[0]]), info

    def render(self):
        return self.parallel.render()

    def close(self) -> None:
        self.parallel.close()
