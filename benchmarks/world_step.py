"""Time one frame of the world (mobility step + Channel.step, UL and DL) per lane.

Usage: python benchmarks/world_step.py [--lanes 128] [--subnets 15] [--frames 300]

Prints microseconds per lane per frame for the paper profile and the authors' profile, a
breakdown (mobility, large scale, fading), and the floors: drawing the 2 N^2 L K Gaussian numbers
per lane with Generator.standard_normal (float64, the fading floor of the benchmark) and drawing the uniforms
the fading models actually use.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # run from a checkout

from netsim.core.rng import lane_streams
from netsim.physics.channel import Channel, ChannelParams, ChannelSetting
from netsim.physics.deployment import MOBILITY, DeploymentParams, drop

PROFILES = {
    "paper (rrwp, stochastic, correlated, rayleigh_ar1)": (
        "rrwp",
        dict(los="stochastic", shadowing="correlated", fading="rayleigh_ar1"),
        {},
    ),
    "authors (centre_drift, median, shared, db_ar1)": (
        "centre_drift",
        dict(los="median", shadowing="shared", fading="db_ar1"),
        dict(clutter_density=0.2, pl_floor_los_1m=True),
    ),
}


def per_lane_us(fn, frames: int, lanes: int, repeats: int = 7) -> float:
    """Best of ``repeats`` runs of ``frames`` calls of fn, in microseconds of this process's CPU
    time per lane per call (CPU time, so that other jobs on the machine disturb it less)."""
    fn()
    best = np.inf
    for _ in range(repeats):
        t0 = time.process_time()
        for _ in range(frames):
            fn()
        best = min(best, time.process_time() - t0)
    return best / frames / lanes * 1e6


def build(lanes: int, n: int, mobility: str, models: dict, overrides: dict, seed: int = 7):
    episodes = list(range(lanes))
    dp = DeploymentParams(n_subnets=n)
    cp = ChannelSetting(ChannelParams(**overrides), dp)
    dep = drop(dp, lane_streams(seed, episodes, "deployment"))
    mob = MOBILITY.get(mobility)(dp, dep, lane_streams(seed, episodes, "mobility"))
    keys = ("shadowing", "los", "fading_ul", "fading_dl")
    rngs = {k: lane_streams(seed, episodes, k) for k in keys}
    ch = Channel(cp, n, rngs, **models)
    return dep, mob, ch


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--lanes", type=int, default=128)
    ap.add_argument("--subnets", type=int, default=15)
    ap.add_argument("--frames", type=int, default=100)
    args = ap.parse_args()
    R, N, F = args.lanes, args.subnets, args.frames
    cp = ChannelSetting()
    m = N * N * cp.n_subbands * cp.blocks_per_subband
    print(f"R = {R} lanes, N = {N}, {4 * m} Gaussian numbers per lane per frame (UL + DL)")

    gens = lane_streams(0, list(range(R)), "fading_ul")
    buf64 = np.empty((R, 4 * m))
    views64 = [buf64[r] for r in range(R)]

    def normals() -> None:
        for g, v in zip(gens, views64):
            g.standard_normal(out=v)

    buf32 = np.empty((R, 4 * m), np.float32)
    views32 = [buf32[r] for r in range(R)]

    def uniforms32() -> None:
        for g, v in zip(gens, views32):
            g.random(out=v, dtype=np.float32)

    print(f"floor  standard_normal float64 x {4 * m}: {per_lane_us(normals, F, R):7.1f} us/lane")
    print(f"floor  random float32 x {4 * m} (used):   {per_lane_us(uniforms32, F, R):7.1f} us/lane")

    for name, (mobility, models, overrides) in PROFILES.items():
        dep, mob, ch = build(R, N, mobility, models, overrides)

        def world(mob=mob, ch=ch, dep=dep) -> None:
            a = mob.step()
            ch.step(a, dep.sensor(a), dep.actuator(a))

        a0 = mob.ap
        s0, x0 = dep.sensor(a0), dep.actuator(a0)

        def channel_only(ch=ch, a0=a0, s0=s0, x0=x0) -> None:
            ch.step(a0, s0, x0)

        def fading_only(ch=ch) -> None:
            ch.fading_ul.step()
            ch.fading_dl.step()

        print(f"\n{name}")
        print(f"  world step (mobility + channel): {per_lane_us(world, F, R):7.1f} us/lane")
        print(f"    mobility step:                 {per_lane_us(mob.step, F, R):7.1f} us/lane")
        print(f"    Channel.step:                  {per_lane_us(channel_only, F, R):7.1f} us/lane")
        print(f"    fading UL + DL only:           {per_lane_us(fading_only, F, R):7.1f} us/lane")


if __name__ == "__main__":
    main()
