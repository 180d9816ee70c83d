"""RL env benchmark (`make bench`): the PettingZoo env's steps per second (one step: one frame of N = 15
APs, random actions, sampling included) over T frames, best of reps, and its agent-steps per second
(steps x N); the batched env's agent-steps per second with R = 256 lanes and a vectorised random
policy (flat spaces, one batch of 50 frames, the automatic reset excluded, best of reps), per wall-clock
second and per second of the process's CPU time (the target: 10^5 per CPU second), also with the
opt-in ``radio.arithmetic: float32`` (docs/MODEL.md §4.5.1); beside it, what
bounds it: the same random policy run as a protocol under the plain engine (no hand-off) and the
world alone (positions, channel, fading, draws), each per CPU second of R lanes; and, for
comparison, the frames per second of one lane of the policy protocol under the plain engine.

    python benchmarks/rl_env.py [N] [T] [reps] [R]
"""

from __future__ import annotations

import sys
import time

from netsim.engine.simulation import Simulation
from netsim.rl import parallel_env, vector_env
from netsim.rl.policy import PolicyProtocol
from netsim.scenario import config


class _FullPower(PolicyProtocol):
    name = "bench_rl"

    def policy(self, obs):
        import numpy as np

        R, L = obs["interference_dbm"].shape
        return {"subbands": np.ones((R, L), np.int8), "power": np.full(R, 3)}


class _Random(PolicyProtocol):
    """The bench's vectorised random policy as a protocol: the env's action distribution."""

    name = "bench_rl_random"

    def __init__(self, *args, **kwargs):
        import numpy as np

        super().__init__(*args, **kwargs)
        self.rng = np.random.default_rng(0)

    def policy(self, obs):
        R, L = obs["interference_dbm"].shape
        return {"subbands": self.rng.integers(0, 2, (R, L)), "power": self.rng.integers(0, len(self.levels_w), R)}


def env_steps_per_second(N: int, T: int, reps: int) -> tuple[float, float]:
    """(steps per wall-clock second, per second of this process's CPU time), best of ``reps``."""
    env = parallel_env(config.build({"frames": T, "episodes": 1, "batch": 1, "deployment": {"n_subnets": N}}))
    best, best_cpu = float("inf"), float("inf")
    for rep in range(reps):
        env.reset(seed=rep)
        t, c, steps = time.perf_counter(), time.process_time(), 0
        while env.agents:
            env.step({a: env.action_space(a).sample() for a in env.agents})
            steps += 1
        best = min(best, (time.perf_counter() - t) / steps)
        best_cpu = min(best_cpu, (time.process_time() - c) / steps)
    return 1 / best, 1 / best_cpu


def vector_agent_steps_per_second(
    N: int, T: int, reps: int, R: int, arithmetic: str = "float64"
) -> tuple[float, float]:
    """(agent-steps per wall-clock second, per second of this process's CPU time: one core's rate on a
    shared machine), with ``radio.arithmetic`` = ``arithmetic``."""
    import numpy as np

    sc = config.build(
        {"frames": T, "episodes": 1, "batch": 1, "deployment": {"n_subnets": N}, "radio": {"arithmetic": arithmetic}}
    )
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


def engine_agent_steps_per_second(N: int, T: int, reps: int, R: int) -> float:
    """Agent-steps per CPU second of :class:`_Random` under the plain engine, R lanes (set-up excluded)."""
    sc = config.build({"frames": T, "episodes": 1, "batch": 1, "deployment": {"n_subnets": N}})
    best = float("inf")
    for rep in range(reps):
        sim = Simulation(sc, list(range(rep * R, (rep + 1) * R)), protocols=[], variants=[("random", _Random(sc), sc)])
        c = time.process_time()
        sim.run()
        best = min(best, (time.process_time() - c) / T)
    return R * N / best


def world_agent_steps_per_second(N: int, T: int, reps: int, R: int) -> float:
    """Agent-steps per CPU second if a frame cost only the world's computation (R lanes): the ceiling."""
    from netsim.physics.world import World

    sc = config.build({"frames": T, "episodes": 1, "batch": 1, "deployment": {"n_subnets": N}})
    best = float("inf")
    for rep in range(reps):
        world = World(sc, list(range(rep * R, (rep + 1) * R)), channel=True)
        c = time.process_time()
        for _ in range(T):
            world.advance()
        best = min(best, (time.process_time() - c) / T)
    return R * N / best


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
    steps, steps_cpu = env_steps_per_second(N, T, reps)
    print(
        f"rl env, N = {N}: {steps:8.0f} steps/s, {steps * N:8.0f} agent-steps/s, {steps_cpu * N:8.0f} per CPU second "
        f"(random actions, T = {T}, best of {reps})"
    )
    Tb = min(T, 50)
    rate, cpu = vector_agent_steps_per_second(N, Tb, reps, R)
    print(
        f"batched rl env, N = {N}, R = {R}: {rate:8.0f} agent-steps/s, {cpu:8.0f} per CPU second "
        f"({cpu / (steps_cpu * N):.0f} x the single env's; vectorised random actions, T = {Tb}, best of {reps}; "
        "target 100000 per CPU second)"
    )
    _, cpu32 = vector_agent_steps_per_second(N, Tb, reps, R, "float32")
    print(
        f"  with radio.arithmetic: float32: {cpu32:8.0f} per CPU second ({cpu32 / cpu:.3f} x the float64 rate, "
        "measured just after it)"
    )
    engine, world = engine_agent_steps_per_second(N, Tb, reps, R), world_agent_steps_per_second(N, Tb, reps, R)
    print(
        f"  bounded by: the same policy as a protocol under the plain engine {engine:8.0f} per CPU second, "
        f"the world alone {world:8.0f} per CPU second (R = {R})"
    )
    print(f"policy protocol, N = {N}, one lane: {protocol_frames_per_second(N, T, reps):8.0f} frames/s")


if __name__ == "__main__":
    main()
