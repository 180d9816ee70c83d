"""The scripted policy of ``scripted_policy.py`` as the agents of the PettingZoo env: one episode,
its return per agent and the plants' finite-horizon costs (the same as ``netsim run`` with
``--protocols scripted_rl`` and that seed, episode 0).

    python examples/rl/scripted_agent.py [SCENARIO] [SEED]
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from scripted_policy import scripted  # noqa: E402

from netsim.rl import parallel_env  # noqa: E402


def main(scenario: str = "quickstart", seed: int = 1, frames: int = 200) -> None:
    env = parallel_env(scenario, **{"deployment.n_subnets": 5, "frames": frames, "rl.reward": "cost_increment"})
    obs, _ = env.reset(seed=seed)
    levels = len(env.params.power_levels_dbm)
    returns = dict.fromkeys(env.possible_agents, 0.0)
    while env.agents:
        actions = {}
        for agent in env.agents:
            batched = {key: value[None] for key, value in obs[agent].items()}  # a leading lane axis of 1
            actions[agent] = {key: value[0] for key, value in scripted(batched, levels).items()}
        obs, rewards, _, _, _ = env.step(actions)
        for agent, r in rewards.items():
            returns[agent] += r
    print("return per agent (-finite-horizon cost):", {a: round(r, 3) for a, r in returns.items()})
    if env.result is not None:
        print("plants' cost (as in plants.parquet):", np.round(env.result.cost[0], 3))


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "quickstart", int(sys.argv[2]) if len(sys.argv) > 2 else 1)
