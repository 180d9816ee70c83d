"""A random agent in the PettingZoo env: every AP samples its action space each frame.

python examples/rl/random_agent.py [SCENARIO] [SEED]
"""

from __future__ import annotations

import sys

from netsim.rl import parallel_env


def main(scenario: str = "quickstart", seed: int = 1, frames: int = 200) -> None:
    env = parallel_env(scenario, **{"deployment.n_subnets": 5, "frames": frames})
    obs, _ = env.reset(seed=seed)
    for i, agent in enumerate(env.possible_agents):
        env.action_space(agent).seed(seed + i)
    steps, total, failed = 0, 0.0, set()
    while env.agents:
        actions = {agent: env.action_space(agent).sample() for agent in env.agents}
        obs, rewards, terminations, truncations, infos = env.step(actions)
        steps += 1
        total += sum(rewards.values())
        for agent, info in infos.items():  # a failed plant's agent stays (rl.death: continue), flagged
            if info["failed"] and agent not in failed:
                failed.add(agent)
                print(f"{agent}: its plant failed at frame {info['frame']}")
    print(f"{steps} steps, mean reward per agent and step {total / steps / len(env.possible_agents):.3f}")


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "quickstart", int(sys.argv[2]) if len(sys.argv) > 2 else 1)
