"""RL env benchmark (`make bench`): the PettingZoo env's steps per second (one step: one frame of N = 15
APs, random actions, sampling included) over T frames, best of reps, and its agent-steps per second
(steps x N); the batched env's agent-steps per second with R = 256 lanes and a vectorised random
policy (flat spaces, one batch of T frames, the automatic reset excluded); and, for comparison, the
frames per second of one lane of the same scenario's policy protocol under the plain engine (no hand-off).

    python benchmarks/rl_env.py [N] [T] [reps] [R]
"""

from __future__ import annotations

import sys
import time

from netsim import config
from netsim.engine.simulation import Simulation
from netsim.rl import parallel_env, vector_env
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


def vector_agent_steps_per_second(N: int, T: int, reps: int, R: int) -> tuple[float, float]:
    """(agent-steps per wall-clock second, per second of this process's CPU time: one core's rate on a
    shared machine)."""
    import numpy as np

    sc = config.build({"frames": T, "episodes": 1, "batch": 1, "deployment": {"n_subnets": N}})
    env = vector_env(sc, num_envs=R, **{"rl.spaces": "flat"})
    L, levels = sc.radio.n_subbands, len(env.params.power_levels_dbm)
    rng = np.random.default_rng(0)
    best, best_cpu = float("inf"), float("inf")
    for rep in range(reps):
        env.reset(seed=rep)
        t, c = time.perf_counter(), time.process_time()
        for _ in range(T - 2):  # the last step would reset: left out
            acts = np.concatenate([rng.integers(0, 2, (R, N, L)), rng.integers(0, levels, (R, N, 1))], axis=2)
            env.step(acts)
        best = min(best, (time.perf_counter() - t) / (T - 2))
        best_cpu = min(best_cpu, (time.process_time() - c) / (T - 2))
    return R * N / best, R * N / best_cpu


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
    N, T, reps, R = (int(a) for a in (sys.argv[1:] + ["15", "300", "3", "256"][len(sys.argv) - 1 :])[:4])
    steps = env_steps_per_second(N, T, reps)
    print(f"rl env, N = {N}: {steps:8.0f} steps/s, {steps * N:8.0f} agent-steps/s (random actions, T = {T})")
    rate, cpu = vector_agent_steps_per_second(N, min(T, 50), 1, R)
    print(
        f"batched rl env, N = {N}, R = {R}: {rate:8.0f} agent-steps/s, {cpu:8.0f} per CPU second "
        f"(vectorised random actions, T = {min(T, 50)})"
    )
    print(f"policy protocol, N = {N}, one lane: {protocol_frames_per_second(N, T, reps):8.0f} frames/s")


if __name__ == "__main__":
    main()
