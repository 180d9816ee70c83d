"""The scales of the env's rewards under uniform random actions: per-frame quantiles of χ (``chi``),
ln(1 + χ) (``log_chi``) and the ``mix`` reward, the per-episode return with ``cost_increment`` (the
plants' cost) and the fraction of plants failed (docs/RL.md, "Rewards and their scales").

    python examples/rl/reward_scales.py [SCENARIO] [SEED] [EPISODES] [FRAMES]
"""

from __future__ import annotations

import sys

import numpy as np

from netsim.rl import parallel_env

QUANTILES = (0.0, 0.01, 0.5, 0.99, 1.0)


def main(scenario: str = "quickstart", seed: int = 1, episodes: int = 2, frames: int = 1000) -> dict[str, np.ndarray]:
    """Print and return the quantiles (min, 1 %, median, 99 %, max) of -reward per agent and frame."""
    env = parallel_env(scenario, **{"frames": frames, "rl.reward": "mix", "rl.spaces": "flat"})
    env.reset(seed=seed)
    for i, agent in enumerate(env.possible_agents):
        env.action_space(agent).seed(seed + i)
    chi, mix, cost, failed = [], [], [], []
    for e in range(episodes):
        if e:
            env.reset()
        while env.agents:
            _, rewards, _, _, infos = env.step({a: env.action_space(a).sample() for a in env.agents})
            chi.extend(i["chi"] for i in infos.values())
            mix.extend(-r for r in rewards.values())
        cost.extend(env.result.cost[0])
        failed.extend(env.result.failed[0])
    out = {
        "chi": np.quantile(chi, QUANTILES),
        "log_chi": np.quantile(np.log1p(chi), QUANTILES),
        "mix": np.quantile(mix, QUANTILES),
        "cost_increment return": np.quantile(cost, QUANTILES),
    }
    n = len(env.possible_agents)
    print(f"{episodes} episodes x {frames} frames, N = {n}, random actions; -reward quantiles min 1% 50% 99% max:")
    for name, q in out.items():
        print(f"  {name:22s} " + " ".join(f"{v:10.4g}" for v in q))
    print(f"  failed plants          {np.mean(failed):.1%}")
    return out


if __name__ == "__main__":
    args = sys.argv[1:]
    main(
        args[0] if args else "quickstart",
        *(int(a) for a in args[1:4]),
    )
