"""The numpy core of a shared-parameter policy (IPPO) on the batched env (docs/RL.md, "A trained
policy"): the R lanes x N APs of :func:`netsim.rl.vector_env` seen as B = R N agents of one policy,
rollouts, returns and advantages (GAE), and a numpy MLP for inference (the weights a trainer saved
as ``.npz``). No learning library is needed here; ``examples/rl/train_ippo.py`` trains with one.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np


class AgentBatch:
    """A flat batched env (``rl.spaces: flat``, R lanes, N APs) as B = R N agents of one policy.

    ``team`` mixes each agent's reward with its lane's mean: r' = (1 - team) r_n + team mean_n r.
    ``reset`` -> observations (B, D) float32; ``step(actions (B, L + 1))`` -> observations (B, D),
    rewards (B,), dones (B,) bool (True at the step that ends the lanes' episodes: a truncation, the
    observations are then the next batch's first), infos (``final_observation`` (B, D) and
    ``final_result`` when done, ``failed`` (B,))."""

    def __init__(self, env: Any, team: float = 0.0):
        if not getattr(env, "flat", False):
            raise ValueError("AgentBatch: the batched env must use rl.spaces: flat")
        if not 0.0 <= team <= 1.0:
            raise ValueError(f"AgentBatch: team must be in [0, 1], got {team}")
        self.env, self.team = env, float(team)
        self.R, self.N, self.L = env.num_envs, env.N, env.L
        self.num_agents = self.R * self.N
        self.obs_size = int(env.single_observation_space.shape[0])
        self.nvec = np.asarray(env.single_action_space.nvec)

    def reset(self, seed: int | None = None, episode: int | None = None) -> np.ndarray:
        options = None if episode is None else {"episode": int(episode)}
        obs, _ = self.env.reset(seed=seed, options=options)
        return obs.reshape(self.num_agents, -1)

    def step(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        a = np.asarray(actions).reshape(self.R, self.N, -1)
        obs, rewards, terms, truncs, infos = self.env.step(a)
        if self.team:
            rewards = (1 - self.team) * rewards + self.team * rewards.mean(axis=1, keepdims=True)
        out: dict[str, Any] = {"failed": infos["failed"].reshape(-1)}
        if "final_observation" in infos:
            out["final_observation"] = infos["final_observation"].reshape(self.num_agents, -1)
            out["final_result"] = infos["final_result"]
        dones = (terms | truncs).reshape(-1)
        return obs.reshape(self.num_agents, -1), rewards.reshape(-1), dones, out


def one_band(choice: np.ndarray, L: int) -> np.ndarray:
    """One-sub-band actions (B, 2) int (the sub-band, the power level) -> flat actions (B, L + 1)
    (that sub-band's bit set, then the power level): a policy that takes one sub-band per frame, as
    greedy, random, SISA and NNCA do, over the env's ``MultiDiscrete([2] * L + [levels])``."""
    c = np.asarray(choice)
    if c.ndim != 2 or c.shape[1] != 2 or (c[:, 0] < 0).any() or (c[:, 0] >= L).any():
        raise ValueError(f"one-band actions of shape {c.shape} with sub-bands in 0 .. {L - 1} expected (B, 2)")
    out = np.zeros((len(c), L + 1), np.int64)
    out[np.arange(len(c)), c[:, 0]] = 1
    out[:, L] = c[:, 1]
    return out


@dataclass
class Rollout:
    """``steps`` steps of B agents: ``obs`` (T, B, D), ``actions`` (T, B, A), ``rewards`` (T, B),
    ``dones`` (T, B), ``next_obs`` (T, B, D) (the observation after each step: at a done the
    finished episode's last one, for bootstrapping), ``last_obs`` (B, D); ``results`` the
    NetworkResults of the batches that ended."""

    obs: np.ndarray
    actions: np.ndarray
    rewards: np.ndarray
    dones: np.ndarray
    next_obs: np.ndarray
    last_obs: np.ndarray
    results: list = field(default_factory=list)


def rollout(batch: AgentBatch, act: Callable[[np.ndarray], np.ndarray], obs: np.ndarray, steps: int) -> Rollout:
    """Run ``act`` ((B, D) -> (B, A) int) for ``steps`` steps from observations ``obs`` (B, D)."""
    buf: dict[str, list] = {k: [] for k in ("obs", "actions", "rewards", "dones", "next_obs")}
    results = []
    for _ in range(int(steps)):
        actions = np.asarray(act(obs))
        new_obs, rewards, dones, infos = batch.step(actions)
        nxt = infos.get("final_observation", new_obs)
        for key, value in zip(buf, (obs, actions, rewards, dones, nxt), strict=True):
            buf[key].append(value)
        if "final_result" in infos:
            results.append(infos["final_result"])
        obs = new_obs
    arrays = {k: np.stack(v) for k, v in buf.items()}
    return Rollout(**arrays, last_obs=obs, results=results)


def gae(
    rewards: np.ndarray,
    values: np.ndarray,
    next_values: np.ndarray,
    dones: np.ndarray,
    gamma: float,
    lam: float,
) -> tuple[np.ndarray, np.ndarray]:
    """Generalised advantage estimation over (T, B) arrays: ``values`` V(s_t), ``next_values``
    V(s_{t+1}) (at a done, the value of the finished episode's last observation: every episode here
    ends by truncation, so it is bootstrapped); the advantages do not run across a done.
    Returns (advantages (T, B), returns = advantages + values (T, B))."""
    rewards, values, next_values = (np.asarray(x, float) for x in (rewards, values, next_values))
    cont = 1.0 - np.asarray(dones, float)
    delta = rewards + gamma * next_values - values
    adv = np.zeros_like(delta)
    running = np.zeros(delta.shape[1:])
    for t in range(delta.shape[0] - 1, -1, -1):
        running = delta[t] + gamma * lam * cont[t] * running
        adv[t] = running
    return adv, adv + values


class NumpyPolicy:
    """A multi-layer perceptron policy read from an ``.npz`` file: arrays ``w0, b0, w1, b1, ...``
    (hidden layers, tanh; w of shape (in, out)), ``w_out, b_out`` (the logits of the action's
    components, concatenated) and ``nvec`` (each component's number of values).
    ``__call__(obs (B, D))`` -> the most likely action (B, len(nvec)) int64; :meth:`sample` draws it."""

    def __init__(self, weights: dict[str, np.ndarray]):
        hidden = sorted(int(k[1:]) for k in weights if k[0] == "w" and k[1:].isdigit())
        if hidden != list(range(len(hidden))) or "w_out" not in weights or "nvec" not in weights:
            raise ValueError("policy weights: expected w0, b0, ..., w_out, b_out and nvec")
        self.layers = [(np.asarray(weights[f"w{i}"]), np.asarray(weights[f"b{i}"])) for i in hidden]
        self.out = (np.asarray(weights["w_out"]), np.asarray(weights["b_out"]))
        self.nvec = np.asarray(weights["nvec"], int)
        if self.out[0].shape[1] != self.nvec.sum():
            raise ValueError(
                f"policy weights: w_out has {self.out[0].shape[1]} columns, nvec sums to {self.nvec.sum()}"
            )

    @classmethod
    def load(cls, path: str | Path) -> NumpyPolicy:
        with np.load(path) as data:
            return cls({k: data[k] for k in data.files})

    @property
    def obs_size(self) -> int:
        return int((self.layers[0][0] if self.layers else self.out[0]).shape[0])

    def logits(self, obs: np.ndarray) -> np.ndarray:
        """(B, D) -> (B, sum(nvec)) float64."""
        h = np.asarray(obs, float)
        for w, b in self.layers:
            h = np.tanh(h @ w + b)
        return h @ self.out[0] + self.out[1]

    def _parts(self, obs: np.ndarray) -> list[np.ndarray]:
        return np.split(self.logits(obs), np.cumsum(self.nvec)[:-1], axis=1)

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        return np.stack([p.argmax(axis=1) for p in self._parts(obs)], axis=1).astype(np.int64)

    def sample(self, obs: np.ndarray, u: np.ndarray) -> np.ndarray:
        """The action drawn from the policy's distribution (each component's softmax) by inverting
        its CDF at the uniforms ``u`` (B, len(nvec)) in [0, 1): (B, len(nvec)) int64."""
        u = np.asarray(u, float)
        out = []
        for k, z in enumerate(self._parts(obs)):
            p = np.exp(z - z.max(axis=1, keepdims=True))
            cdf = np.cumsum(p, axis=1)
            pick = (cdf <= u[:, k : k + 1] * cdf[:, -1:]).sum(axis=1)
            out.append(np.minimum(pick, z.shape[1] - 1))
        return np.stack(out, axis=1).astype(np.int64)


def greedy_targets(obs: np.ndarray, L: int, levels: int, switch: float = 0.5) -> tuple[np.ndarray, np.ndarray]:
    """The greedy protocol's action distribution (``netsim.protocols.greedy``, period 1) on flat observations
    (B, 2L + 3), as the targets of behaviour cloning: the least-interfered sub-band (ties to the lowest
    index) with probability ``switch`` if it is below the current one, else the current sub-band; P_max.
    Without one current sub-band (frame 0's every sub-band), ``1 - switch`` is spread uniformly.
    Returns (sub-band probabilities (B, L), power-level probabilities (B, levels))."""
    obs = np.asarray(obs, float)
    rows = np.arange(len(obs))
    interference, own = obs[:, :L], obs[:, L + 2 : 2 * L + 2] > 0.5
    best = np.argmin(interference, axis=1)
    single = own.sum(axis=1) == 1
    cur = np.argmax(own, axis=1)
    stay = np.where(single[:, None], np.eye(L)[cur], 1.0 / L)
    better = ~single | (interference[rows, best] < interference[rows, cur])
    p_move = np.where(better, switch, 0.0)[:, None]
    bands = (1 - p_move) * stay + p_move * np.eye(L)[best]
    power = np.zeros((len(obs), levels))
    power[:, -1] = 1.0
    return bands, power


def failed_plants(batch: AgentBatch, act: Callable[[np.ndarray], np.ndarray], seed: int, batches: int) -> np.ndarray:
    """Run ``act`` ((B, D) -> (B, L + 1) flat actions) on ``batches`` successive batches of R episodes
    of ``seed`` (episodes 0 ... batches R - 1): the failed flags (batches R, N M) bool per plant, episode-major."""
    out = []
    obs = batch.reset(seed=seed, episode=0)
    for _ in range(int(batches)):
        while True:
            obs, _, dones, infos = batch.step(act(obs))
            if dones.any():
                out.append(np.asarray(infos["final_result"].failed, bool).reshape(batch.R, -1))
                break
    return np.concatenate(out)
