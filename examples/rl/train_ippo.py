"""Train a shared-parameter policy (IPPO: one PPO policy for every AP) on the batched env with
Stable-Baselines3 (the ``rl-train`` extra: ``pip install -e '.[rl-train]'``), on one process.

    .venv/bin/python examples/rl/train_ippo.py quickstart --seed 100 --cpu-minutes 30

The R lanes x N APs of ``netsim.rl.vector_env`` (flat spaces, ``rl.reward: log_chi``, each agent's
reward mixed with its lane's mean by ``--team``) are the R N environments of one SB3 ``VecEnv``
(``netsim.rl.shared.AgentBatch``). The policy takes one sub-band and a power level per frame
(``MultiDiscrete([L, levels])``, ``netsim.rl.shared.one_band``): with the env's free choice of
sub-bands, independent learners drift to every sub-band at P_max (FP) within the budget. With
``--bc-seed`` the policy first clones greedy (``netsim.rl.shared.greedy_targets``) on one batch of
that seed's episodes, and its value net is fitted to that batch's returns, before PPO. Training stops when the
process's CPU time reaches ``--cpu-minutes`` (or its wall time ``--wall-minutes``). Writes the policy's weights
for numpy inference (``--weights``, read by ``ippo_policy.py``), a checkpoint every ``--ckpt-every`` rollouts
(``WEIGHTS.ckpt/``) and the learning curve (``--curve``: a CSV and a PNG beside it). With ``--val-seed`` every
checkpoint's sampled policy runs ``--val-batches`` batches of that seed's episodes and the one with the
fewest failed plants becomes ``--weights`` (``CURVE_validation.csv``). Training uses the episodes of
``--seed`` and ``--bc-seed`` only: evaluate on another seed.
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
from netsim.rl.shared import AgentBatch, NumpyPolicy, failed_plants, greedy_targets, one_band, rollout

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

    def __init__(
        self, venv: AgentVecEnv, cpu_s: float, wall_s: float, weights: Path, ckpt_dir: Path, ckpt_every: int, t0: float
    ):
        super().__init__()
        self.venv, self.cpu_s, self.wall_s, self.weights = venv, cpu_s, wall_s, weights
        self.ckpt_dir, self.ckpt_every, self.rollouts = ckpt_dir, ckpt_every, 0
        self.rows: list[dict] = []
        self.t0, self.w0, self.seen = t0, time.monotonic(), 0

    def _on_step(self) -> bool:
        return time.process_time() - self.t0 < self.cpu_s and time.monotonic() - self.w0 < self.wall_s

    def _on_rollout_end(self) -> None:
        export(self.model, self.weights)  # the latest weights, also if the run is stopped
        self.rollouts += 1
        if self.rollouts % self.ckpt_every == 0:
            export(self.model, self.ckpt_dir / f"ckpt_{self.num_timesteps:010d}.npz")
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


def pretrain(model: PPO, batch: AgentBatch, seed: int, switch: float, epochs: int, gamma: float) -> dict:
    """Behaviour cloning of greedy (``greedy_targets``: its sub-band distribution, P_max) on one
    batch of its own episodes of ``seed``, and the value net fitted to that batch's discounted returns
    (the last 10 % of frames left out: their returns are cut by the episode's end)."""
    rng = np.random.default_rng(seed)
    L, levels = batch.L, int(batch.nvec[-1])

    def teacher(obs):
        bands, _ = greedy_targets(obs, L, levels, switch)
        pick = (np.cumsum(bands, axis=1) <= rng.random((len(obs), 1))).sum(axis=1).clip(0, L - 1)
        return one_band(np.stack([pick, np.full(len(obs), levels - 1)], axis=1), L)

    ro = rollout(batch, teacher, batch.reset(seed=seed), batch.env.scenario.frames - 1)
    ret = np.zeros_like(ro.rewards)
    running = np.zeros(ro.rewards.shape[1])
    for t in range(len(ret) - 1, -1, -1):
        running = ro.rewards[t] + gamma * running
        ret[t] = running
    keep = int(0.9 * len(ret))
    x = torch.as_tensor(ro.obs[:keep].reshape(-1, ro.obs.shape[-1]), dtype=torch.float32)
    y = torch.as_tensor(ret[:keep].reshape(-1), dtype=torch.float32)
    bands, power = greedy_targets(ro.obs[:keep].reshape(-1, ro.obs.shape[-1]), L, levels, switch)
    smooth = 0.02
    target = torch.as_tensor(
        np.concatenate([(1 - smooth) * bands + smooth / L, (1 - smooth) * power + smooth / levels], 1),
        dtype=torch.float32,
    )
    policy = model.policy
    opt = torch.optim.Adam(policy.parameters(), lr=1e-3)
    gen = torch.Generator().manual_seed(seed)
    for _ in range(epochs):
        for idx in torch.randperm(len(x), generator=gen).split(4096):
            feats = policy.extract_features(x[idx])
            pi_f, vf_f = feats if isinstance(feats, tuple) else (feats, feats)
            logits = policy.action_net(policy.mlp_extractor.forward_actor(pi_f))
            value = policy.value_net(policy.mlp_extractor.forward_critic(vf_f)).squeeze(-1)
            ce = sum(
                -(t * torch.log_softmax(z, dim=1)).sum(dim=1).mean()
                for z, t in zip(
                    torch.split(logits, [L, levels], 1), torch.split(target[idx], [L, levels], 1), strict=True
                )
            )
            loss = ce + 0.5 * ((value - y[idx]) ** 2).mean() / y.var()
            opt.zero_grad()
            loss.backward()
            opt.step()
    return {"failed": float(np.mean(ro.results[0].failed)), "samples": len(x), "cross_entropy": float(ce)}


def validate(ckpts: list[Path], batch: AgentBatch, seed: int, batches: int) -> list[dict]:
    """Each checkpoint's sampled policy on ``batches`` batches of episodes of ``seed`` (the same
    uniforms for every checkpoint): its failed plants."""
    rows = []
    for path in ckpts:
        net, rng = NumpyPolicy.load(path), np.random.default_rng(seed)

        def act(obs, net=net, rng=rng):
            return one_band(net.sample(obs, rng.random((len(obs), 2))), batch.L)

        failed = failed_plants(batch, act, seed, batches)
        rows.append({"checkpoint": path.name, "failed": int(failed.sum()), "plants": failed.size})
        print(f"validation {path.name}: {rows[-1]['failed']} of {failed.size} plants failed", flush=True)
    return rows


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
    ap.add_argument("--lr", type=float, default=1e-3, help="PPO learning rate")
    ap.add_argument("--ent-coef", type=float, default=0.005, help="PPO entropy coefficient")
    ap.add_argument("--clip", type=float, default=0.2, help="PPO clip range")
    ap.add_argument("--bc-seed", type=int, default=None, help="first clone greedy on a batch of this seed")
    ap.add_argument("--bc-epochs", type=int, default=20, help="epochs of behaviour cloning")
    ap.add_argument("--ckpt-every", type=int, default=64, help="rollouts between checkpoints")
    ap.add_argument("--val-seed", type=int, default=None, help="select the checkpoint on episodes of this seed")
    ap.add_argument("--val-batches", type=int, default=2, help="batches of --lanes episodes for validation")
    args = ap.parse_args()

    t_start = time.process_time()
    torch.set_num_threads(1)
    ckpt_dir = args.weights.with_suffix(".ckpt")
    ckpt_dir.mkdir(exist_ok=True)
    overrides = dict(kv.split("=", 1) for kv in args.set)
    env = vector_env(args.scenario, num_envs=args.lanes, **{**overrides, "rl.spaces": "flat", "rl.reward": "log_chi"})
    venv = AgentVecEnv(AgentBatch(env, team=args.team), args.seed)
    model = PPO(
        "MlpPolicy",
        venv,
        n_steps=args.n_steps,
        batch_size=4096,
        n_epochs=4,
        learning_rate=args.lr,
        gamma=0.98,
        gae_lambda=0.95,
        ent_coef=args.ent_coef,
        clip_range=args.clip,
        policy_kwargs={"net_arch": [64, 64]},
        seed=args.seed,
        device="cpu",
        verbose=0,
    )
    if args.bc_seed is not None:
        info = pretrain(model, AgentBatch(env, team=args.team), args.bc_seed, 0.5, args.bc_epochs, model.gamma)
        print(f"cloned greedy: {info} in {(time.process_time() - t_start) / 60:.1f} CPU minutes", flush=True)
    export(model, ckpt_dir / f"ckpt_{0:010d}.npz")
    budget = Budget(
        venv, args.cpu_minutes * 60, args.wall_minutes * 60, args.weights, ckpt_dir, args.ckpt_every, t_start
    )
    model.learn(total_timesteps=10**10, callback=budget)
    cpu = time.process_time() - t_start
    export(model, ckpt_dir / f"ckpt_{model.num_timesteps:010d}.npz")
    export(model, args.weights)
    if args.val_seed is not None:
        t_val = time.process_time()
        val_env = vector_env(args.scenario, num_envs=args.lanes, **{**overrides, "rl.spaces": "flat"})
        rows = validate(sorted(ckpt_dir.glob("ckpt_*.npz")), AgentBatch(val_env), args.val_seed, args.val_batches)
        best = min(reversed(rows), key=lambda r: r["failed"])  # the latest of the fewest
        args.weights.write_bytes((ckpt_dir / best["checkpoint"]).read_bytes())
        with open(args.curve.with_name(args.curve.stem + "_validation.csv"), "w", newline="") as f:
            writer = csv.DictWriter(f, ["checkpoint", "failed", "plants"])
            writer.writeheader()
            writer.writerows(rows)
        print(f"selected {best['checkpoint']} ({(time.process_time() - t_val) / 60:.1f} CPU minutes of validation)")
    with open(args.curve, "w", newline="") as f:
        writer = csv.DictWriter(f, ["cpu_s", "agent_steps", "failed_fraction", "mean_return"])
        writer.writeheader()
        writer.writerows(budget.rows)
    if budget.rows:
        plot(budget.rows, args.curve.with_suffix(".png"))
    print(f"trained {model.num_timesteps} agent-steps in {cpu / 60:.1f} CPU minutes; weights {args.weights}")


if __name__ == "__main__":
    main()
