"""Transport overhead benchmark (`make bench`): CPU seconds of one 8-protocol N = 15 batch (R lanes,
T frames, best of reps) with the ideal transport, the backhaul (its slowest path: every kind on a
tree, a capacity and a loss on every hop that never bind; and a lossy, late star) and the air
transport (every signalling kind over the parent cell).

    python benchmarks/transport_overhead.py [R] [T] [reps]
"""

from __future__ import annotations

import sys
import time

from netsim.engine.simulation import Simulation
from netsim.scenario import config

CASES = {
    "ideal": {},
    "backhaul, star, zero latency": {"signalling": {"transport": "backhaul"}},
    "backhaul, tree, draws and budgets on every hop": {
        "signalling": {
            "transport": "backhaul",
            "backhaul": {"topology": "tree", "latency_us": 300, "loss": 1e-12, "capacity_bits_per_frame": 10**12},
        }
    },
    "backhaul, star, 1 ms latency, 5% loss": {
        "signalling": {"transport": "backhaul", "backhaul": {"latency_us": 1000, "loss": 0.05}}
    },
    "air, every signalling kind": {"signalling": {"transport": "air"}},
}


def cpu_seconds(extra: dict, R: int, T: int, reps: int) -> float:
    sc = config.build({"frames": T, "episodes": R, "batch": R, **extra})
    best = float("inf")
    for _ in range(reps):
        sim = Simulation(sc, list(range(R)))
        t = time.process_time()
        sim.run()
        best = min(best, time.process_time() - t)
    return best


def main() -> None:
    R, T, reps = (int(a) for a in (sys.argv[1:] + ["64", "200", "3"][len(sys.argv) - 1 :])[:3])
    base = None
    for name, extra in CASES.items():
        s = cpu_seconds(extra, R, T, reps)
        base = base or s
        print(f"{name:48s} {s:7.3f} s  {100 * (s / base - 1):+6.1f}%")


if __name__ == "__main__":
    main()
