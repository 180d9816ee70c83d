"""PettingZoo env benchmark (`make bench`): env steps per second (one step: one frame of N = 15 APs,
random actions, sampling included) over T frames, best of reps; and, for comparison, the frames per
second of one lane of the same scenario's policy protocol under the plain engine (no hand-off).

    python benchmarks/rl_env.py [N] [T] [reps]
"""

from __future__ import annotations

import sys
import time

from netsim import config
from netsim.engine.simulation import Simulation
from netsim.rl import parallel_env
from netsim.rl.policy import PolicyProtocol


class _FullPower(PolicyProtocol):
    name = "bench_rl"

    def policy(self, obs):
        import numpy as np

        R, L = obs["interference_dbm"].shape
        return {"subbands": np.ones((R, L), np.int8), "power": np.full(R, 3)}


def env_steps_per_second(N: int, T: int, reps: int) -> float:
    env = parallel_env(config.build({"frames": T, "episodes": 1, "batch": 1, "deployment": {"n_subnets": N}}))
    best = float("inf")
    for rep in range(reps):
        env.reset(seed=rep)
        t, steps = time.perf_counter(), 0
        while env.agents:
            env.step({a: env.action_space(a).sample() for a in env.agents})
            steps += 1
        best = min(best, (time.perf_counter() - t) / steps)
    return 1 / best


def protocol_frames_per_second(N: int, T: int, reps: int) -> float:
    sc = config.build({"frames": T, "episodes": 1, "batch": 1, "deployment": {"n_subnets": N}})
    best = float("inf")
    for rep in range(reps):
        sim = Simulation(sc, [rep], protocols=[], variants=[("bench_rl", _FullPower(sc), sc)])
        t = time.perf_counter()
        sim.run()
        best = min(best, (time.perf_counter() - t) / T)
    return 1 / best


def main() -> None:
    N, T, reps = (int(a) for a in (sys.argv[1:] + ["15", "300", "3"][len(sys.argv) - 1 :])[:3])
    print(f"rl env, N = {N}: {env_steps_per_second(N, T, reps):8.0f} steps/s (random actions, T = {T})")
    print(f"policy protocol, N = {N}, one lane: {protocol_frames_per_second(N, T, reps):8.0f} frames/s")


if __name__ == "__main__":
    main()
