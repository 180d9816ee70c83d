"""Throughput benchmark (not part of the test run): `make bench` or `python benchmarks/throughput.py`.

For N = 10, 15, 20 it prints, on one core: the world's cost per episode-frame (mobility, channel,
fading, draws, shared by all protocols), each protocol's extra cost per episode-frame, the full
8-protocol episode time, the floor (drawing the fading normals of one episode) and their ratio. Then
it runs the N = 15 paper scenario on all cores through the runner and projects the paper's
9000-episode evaluation. Last, the end-to-end figure (benchmarks/end_to_end.py): `netsim run` of one
full batch of the paper scenario on one worker, against the same floor. Times are process CPU time.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time

from end_to_end import fading_floor_s
from end_to_end import report as end_to_end_report

from netsim.engine.simulation import Simulation
from netsim.scenario import config
from netsim.studies import runner


def timed(sc, lanes: int, protocols) -> float:
    """CPU seconds of one batch's simulation (set-up excluded)."""
    sim = Simulation(sc, list(range(lanes)), protocols=protocols)
    t = time.process_time()
    sim.run()
    return time.process_time() - t


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--lanes", type=int, default=256, help="lanes per batch (R)")
    ap.add_argument("--frames", type=int, default=200, help="frames simulated per measurement")
    ap.add_argument("--densities", default="10,15,20")
    ap.add_argument("--run-episodes", type=int, default=512, help="episodes of the all-core runner measurement")
    ap.add_argument(
        "--e2e-episodes",
        type=int,
        default=None,
        help="episodes of the end-to-end batch (default: the scenario's batch; 0: skip)",
    )
    ap.add_argument("--e2e-frames", type=int, default=1000, help="frames per episode of the end-to-end batch")
    args = ap.parse_args()
    R, T = args.lanes, args.frames
    print(f"one core, R = {R} lanes, {T} frames per measurement; figures per episode-frame (us)\n")
    for n in (int(x) for x in args.densities.split(",")):
        sc = config.build({"frames": T, "deployment": {"n_subnets": n}, "episodes": R, "batch": R})
        protocols = list(sc.protocols)  # every registered protocol by default
        world = timed(sc, R, [])
        per = {}
        for name in protocols:
            per[name] = timed(sc, R, [name]) - world
        full = timed(sc, R, protocols)
        us = 1e6 / (R * T)
        floor_s = fading_floor_s(n)  # one episode's fading normals (1000 frames)
        episode_s = full / R * 1000 / T
        print(f"N = {n}: world {world * us:.1f}" + "".join(f", {k} {v * us:.1f}" for k, v in per.items()))
        print(
            f"  full 8-protocol episode: {episode_s:.3f} s  ({full * us:.1f} us per episode-frame); "
            f"fading floor {floor_s:.3f} s per episode; ratio {episode_s / floor_s:.2f}x"
        )
        print(f"  one core: {1 / episode_s:.2f} episodes/s of the 8-protocol scenario\n")
    workers = os.cpu_count() or 1
    sc = config.load("scenarios/paper-n15.yaml", {"episodes": args.run_episodes})
    with tempfile.TemporaryDirectory() as d:
        t = time.perf_counter()
        runner.run(sc, d, workers=workers, progress=False)
        dt = time.perf_counter() - t
    rate = args.run_episodes / dt
    print(
        f"runner, paper-n15 (8 protocols, 1000 frames), {workers} workers: {rate:.2f} episodes/s; "
        f"projected 9000 episodes: {9000 / rate / 60:.1f} min"
    )
    if args.e2e_episodes != 0:
        end_to_end_report(args.e2e_episodes, args.e2e_frames)


if __name__ == "__main__":
    main()
