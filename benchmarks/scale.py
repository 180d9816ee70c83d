"""Scale benchmark (not part of the test run): `make bench` or `python benchmarks/scale.py`.

At the paper's density (15 subnetworks per 900 m², hall side sqrt(N 900 / 15) m, waypoints inset by
2 m, as scenarios/factory-n*.yaml) for N = 15, 50, 100, 200 it prints, in process CPU time (best of
``--repeats``), the world's cost per episode-frame (mobility, channel, draws: a simulation with no
protocol) and the full episode's cost per episode-frame (every protocol), the mean number of kept
links per receiver, the growth exponent of both fitted between N = 50 and 200 (least squares of
log t on log N; target <= 1.2) and the ratio of an N = 100 episode to an N = 15 episode (target <=
(100/15)^1.2 = 9.7). N <= 20 runs the exact interference (``off``, the default); larger N run
``radio.interference_floor_db = --floor``. ``--memory`` also measures the peak RSS of one batch of
``--memory-lanes`` lanes at N = 200 in a subprocess, with netsim/scenario/memory.py's estimate beside it.
"""

from __future__ import annotations

import argparse
import json
import math
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # run from a checkout

from netsim.engine.simulation import Simulation  # noqa: E402
from netsim.scenario import config, memory  # noqa: E402

DENSITY_PER_M2 = 15 / 900.0


def scenario(n: int, lanes: int, frames: int, floor: str | float):
    """The factory scenario of N subnetworks at the paper's density (as scenarios/factory-n*.yaml)."""
    side = math.sqrt(n / DENSITY_PER_M2)
    return config.build(
        {
            "frames": frames,
            "episodes": lanes,
            "batch": lanes,
            "deployment": {"n_subnets": n, "factory_size_m": side, "waypoint_range_m": [2.0, side - 2.0]},
            "radio": {"interference_floor_db": "off" if n <= 20 else floor},
        }
    )


def cpu_seconds(sc, lanes: int, protocols, repeats: int) -> tuple[float, Simulation]:
    """Best of ``repeats`` process-CPU seconds of one simulation of ``lanes`` lanes, and the last one."""
    best, sim = math.inf, None
    for _ in range(repeats):
        sim = Simulation(sc, list(range(lanes)), protocols=protocols)
        t = time.process_time()
        sim.run()
        best = min(best, time.process_time() - t)
    assert sim is not None
    return best, sim


def kept_per_receiver(sim: Simulation) -> float:
    """Mean kept links per receiver (UL) of the last refresh; N when the interference is exact."""
    ch = sim.world.channel
    kept = getattr(ch, "kept_ul", None)
    return float(sim.world.N if kept is None else kept.sum(axis=2).mean())


def exponent(ns, ts) -> float:
    """Least-squares slope of log t on log N."""
    return float(np.polyfit(np.log(ns), np.log(ts), 1)[0])


def peak_rss(n: int, lanes: int, frames: int, floor: str | float) -> dict:
    """Peak RSS (bytes) of a subprocess running one batch of all protocols, and memory.py's estimate."""
    root = str(Path(__file__).resolve().parents[1])
    code = (
        f"import sys; sys.path.insert(0, {root!r})\n"
        "from benchmarks.scale import scenario\n"
        "from netsim.engine.simulation import Simulation\n"
        f"sc = scenario({n}, {lanes}, {frames}, {floor!r})\n"
        f"Simulation(sc, list(range({lanes})), protocols=list(sc.protocols)).run()\n"
        # VmHWM, this process image's peak RSS (ru_maxrss would survive the exec: the parent's peak)
        "print([int(x.split()[1]) * 1024 for x in open('/proc/self/status') if x.startswith('VmHWM')][0])\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    sc = scenario(n, lanes, frames, floor)
    return {"peak": json.loads(out.stdout.strip().splitlines()[-1]), "estimate": memory.estimate(sc, workers=1).bytes}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--lanes", type=int, default=8, help="lanes per batch (R)")
    ap.add_argument("--frames", type=int, default=40, help="frames per measurement")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--subnets", default="15,50,100,200")
    ap.add_argument("--floor", default="-20", help="radio.interference_floor_db for N > 20 (off: exact)")
    ap.add_argument("--memory", action="store_true", help="also measure the peak RSS at N = 200")
    ap.add_argument("--memory-lanes", type=int, default=64)
    args = ap.parse_args()
    floor: str | float = args.floor if args.floor == "off" else float(args.floor)
    R, F = args.lanes, args.frames
    ns = [int(x) for x in args.subnets.split(",")]
    print(f"one core, process CPU time, best of {args.repeats}; R = {R} lanes, {F} frames; floor {floor} for N > 20")
    world, full = {}, {}
    for n in ns:
        sc = scenario(n, R, F, floor)
        w, sim = cpu_seconds(sc, R, [], args.repeats)
        f, _ = cpu_seconds(sc, R, list(sc.protocols), args.repeats)
        us = 1e6 / (R * F)
        world[n], full[n] = w * us, f * us
        print(
            f"N = {n:3d} (hall {sc.deployment.factory_size_m:6.1f} m): world {world[n]:9.1f} us, "
            f"full episode {full[n]:9.1f} us per episode-frame; kept links per receiver {kept_per_receiver(sim):.1f}"
        )
    big = [n for n in ns if 50 <= n <= 200]
    if len(big) >= 2:
        ew = exponent(big, [world[n] for n in big])
        ef = exponent(big, [full[n] for n in big])
        print(f"growth N = {big[0]}..{big[-1]}: world N^{ew:.2f}, full episode N^{ef:.2f} (target <= N^1.2)")
    if 15 in full and 100 in full:
        print(
            f"N = 100 episode / N = 15 episode: {full[100] / full[15]:.1f}x "
            f"(target <= {(100 / 15) ** 1.2:.1f}x; N^2 would be {(100 / 15) ** 2:.1f}x)"
        )
    if args.memory:
        m = peak_rss(200, args.memory_lanes, 12, floor)
        print(
            f"N = 200, {args.memory_lanes} lanes, all protocols: peak RSS {memory.human(m['peak'])}, "
            f"netsim/scenario/memory.py estimate {memory.human(m['estimate'])} (target < 4 GB)"
        )


if __name__ == "__main__":
    main()
