"""Train a shared-parameter policy (IPPO: one PPO policy for every AP) on the batched env with
Stable-Baselines3 (the ``rl-train`` extra: ``pip install -e '.[rl-train]'``), on one process.

    .venv/bin/python examples/rl/train_ippo.py quickstart --seed 100 --cpu-minutes 30

The R lanes x N APs of ``netsim.rl.vector_env`` (flat spaces, ``rl.reward: log_chi``, each agent's
reward mixed with its lane's mean by ``--team``) are the R N environments of one SB3 ``VecEnv``
(``netsim.rl.shared.AgentBatch``). The policy takes one sub-band and a power level per frame
(``MultiDiscrete([L, levels])``, ``netsim.rl.shared.one_band``): with the env's free choice of
sub-bands, independent learners drift to every sub-band at P_max (FP) within the budget. Training stops when the
process's CPU time reaches ``--cpu-minutes``. Writes the policy's weights for numpy inference
(``--weights``, read by ``ippo_policy.py``) and the learning curve (``--curve``: a CSV and a PNG
beside it). Training uses the episodes of ``--seed`` only: evaluate on another seed.
"""

from __future__ import annotations

import argparse
import csv
import time
from pathlib import Path

import numpy as np
import torch
from gymnasium import spaces
from stable_baselines3 import PPO
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.vec_env.base_vec_env import VecEnv

from netsim.rl import vector_env
from netsim.rl.shared import AgentBatch, one_band

HERE = Path(__file__).parent


class AgentVecEnv(VecEnv):
    """``AgentBatch`` as an SB3 VecEnv: one env per (lane, AP); the lanes' episodes end by truncation
    (``TimeLimit.truncated``, SB3 bootstraps from ``terminal_observation``)."""

    def __init__(self, batch: AgentBatch, seed: int):
        env = batch.env
        actions = spaces.MultiDiscrete([batch.L, int(batch.nvec[-1])])  # one sub-band, one power level
        super().__init__(batch.num_agents, env.single_observation_space, actions)
        self.batch, self.seed_, self.actions = batch, seed, None
        self.returns = np.zeros(batch.num_agents)
        self.steps = 0
        self.finished: list[dict] = []  # per finished batch: its failure fraction and mean return

    def reset(self):
        self.returns[:] = 0
        self.steps = 0
        return self.batch.reset(seed=self.seed_)

    def step_async(self, actions):
        self.actions = actions

    def step_wait(self):
        obs, rewards, dones, extra = self.batch.step(one_band(self.actions, self.batch.L))
        self.returns += rewards
        self.steps += 1
        infos: list[dict] = [{} for _ in range(self.num_envs)]
        if dones.any():
            final = extra["final_observation"]
            for i in range(self.num_envs):
                infos[i] = {
                    "terminal_observation": final[i],
                    "TimeLimit.truncated": True,
                    "episode": {"r": float(self.returns[i]), "l": self.steps, "t": 0.0},
                }
            res = extra["final_result"]
            self.finished.append({"failed": float(np.mean(res.failed)), "return": float(self.returns.mean())})
            self.returns[:] = 0
            self.steps = 0
        return obs, rewards.astype(np.float32), dones, infos

    def close(self):
        self.batch.env.close()

    def get_attr(self, attr_name, indices=None):
        return [getattr(self, attr_name)] * len(self._get_indices(indices))

    def set_attr(self, attr_name, value, indices=None):
        setattr(self, attr_name, value)

    def env_method(self, method_name, *args, indices=None, **kwargs):
        raise NotImplementedError

    def env_is_wrapped(self, wrapper_class, indices=None):
        return [False] * len(self._get_indices(indices))

    def _get_indices(self, indices):
        if indices is None:
            return range(self.num_envs)
        return [indices] if isinstance(indices, int) else indices


class Budget(BaseCallback):
    """Stops training at ``cpu_s`` seconds of the process's CPU time; logs one curve row per rollout."""

    def __init__(self, venv: AgentVecEnv, cpu_s: float, wall_s: float, weights: Path):
        super().__init__()
        self.venv, self.cpu_s, self.wall_s, self.weights = venv, cpu_s, wall_s, weights
        self.rows: list[dict] = []
        self.t0, self.w0, self.seen = time.process_time(), time.monotonic(), 0

    def _on_step(self) -> bool:
        return time.process_time() - self.t0 < self.cpu_s and time.monotonic() - self.w0 < self.wall_s

    def _on_rollout_end(self) -> None:
        export(self.model, self.weights)  # the latest weights, also if the run is stopped
        new = self.venv.finished[self.seen :]
        self.seen = len(self.venv.finished)
        for row in new:
            self.rows.append(
                {
                    "cpu_s": round(time.process_time() - self.t0, 1),
                    "agent_steps": self.num_timesteps,
                    "failed_fraction": row["failed"],
                    "mean_return": row["return"],
                }
            )
            print(
                f"cpu {self.rows[-1]['cpu_s']:7.1f} s  steps {self.num_timesteps:>10}  "
                f"failed {row['failed']:.3f}  return {row['return']:.1f}",
                flush=True,
            )


def export(model: PPO, path: Path) -> None:
    """The policy net's layers (tanh) and action head as ``netsim.rl.shared.NumpyPolicy`` weights."""
    net = model.policy.mlp_extractor.policy_net
    linears = [m for m in net if isinstance(m, torch.nn.Linear)]
    arrays = {}
    for i, lin in enumerate(linears):
        arrays[f"w{i}"] = lin.weight.detach().numpy().T.astype(np.float32)
        arrays[f"b{i}"] = lin.bias.detach().numpy().astype(np.float32)
    head = model.policy.action_net
    arrays["w_out"] = head.weight.detach().numpy().T.astype(np.float32)
    arrays["b_out"] = head.bias.detach().numpy().astype(np.float32)
    arrays["nvec"] = np.asarray(model.action_space.nvec, np.int64)
    np.savez_compressed(path, **arrays)


def plot(rows: list[dict], png: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 3.2))
    x = [r["cpu_s"] / 60 for r in rows]
    ax.plot(x, [r["failed_fraction"] for r in rows], marker="o")
    ax.set_xlabel("training CPU time (min, one process)")
    ax.set_ylabel("failed plants (training batch)")
    ax.set_ylim(0, None)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(png, dpi=120)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("scenario", help="a scenario path or name in scenarios/")
    ap.add_argument("--seed", type=int, default=100, help="the training episodes' base seed")
    ap.add_argument("--lanes", type=int, default=32, help="R: episodes in lockstep")
    ap.add_argument("--cpu-minutes", type=float, default=30.0, help="training budget, CPU time of this process")
    ap.add_argument("--wall-minutes", type=float, default=float("inf"), help="also stop after this wall time")
    ap.add_argument("--team", type=float, default=0.5, help="weight of the lane's mean reward in each agent's")
    ap.add_argument("--n-steps", type=int, default=128, help="PPO rollout length per env")
    ap.add_argument("--weights", type=Path, default=HERE / "ippo_weights.npz")
    ap.add_argument("--curve", type=Path, default=HERE / "ippo_curve.csv")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="scenario override")
    args = ap.parse_args()

    torch.set_num_threads(1)
    overrides = dict(kv.split("=", 1) for kv in args.set)
    env = vector_env(args.scenario, num_envs=args.lanes, **{**overrides, "rl.spaces": "flat", "rl.reward": "log_chi"})
    venv = AgentVecEnv(AgentBatch(env, team=args.team), args.seed)
    model = PPO(
        "MlpPolicy",
        venv,
        n_steps=args.n_steps,
        batch_size=4096,
        n_epochs=4,
        learning_rate=1e-3,
        gamma=0.98,
        gae_lambda=0.95,
        ent_coef=0.005,
        policy_kwargs={"net_arch": [64, 64]},
        seed=args.seed,
        device="cpu",
        verbose=0,
    )
    budget = Budget(venv, args.cpu_minutes * 60, args.wall_minutes * 60, args.weights)
    t0 = time.process_time()
    model.learn(total_timesteps=10**10, callback=budget)
    cpu = time.process_time() - t0
    export(model, args.weights)
    with open(args.curve, "w", newline="") as f:
        writer = csv.DictWriter(f, ["cpu_s", "agent_steps", "failed_fraction", "mean_return"])
        writer.writeheader()
        writer.writerows(budget.rows)
    if budget.rows:
        plot(budget.rows, args.curve.with_suffix(".png"))
    print(f"trained {model.num_timesteps} agent-steps in {cpu / 60:.1f} CPU minutes; weights {args.weights}")


if __name__ == "__main__":
    main()
