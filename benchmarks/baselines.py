"""Baselines benchmark (`make bench`): the four protocols outside the paper (cgc, greedy, nnca, wmmse)
beside SISA and CADIC at N = 15, one batch of R episodes of T frames (the same worlds for every
protocol): each subnetwork's finite-horizon cost of an episode (the mean instantaneous LQR cost over
its frames), its mean, median and 99th percentile over subnetworks and episodes, the share of failed
plants, the counted sensing and signalling per episode, and CPU seconds per episode (world included).

    python benchmarks/baselines.py [R] [T]
"""

from __future__ import annotations

import sys
import time

import numpy as np

from netsim.engine.message import Kind
from netsim.engine.simulation import Simulation
from netsim.scenario import config

PROTOCOLS = ["sisa", "cadic", "cgc", "greedy", "nnca", "wmmse"]
SENSING = (Kind.RSSI_SENSE, Kind.CHANNEL_SENSE)
SIGNALLING = (Kind.REF_SIGNAL, Kind.CHANNEL_REPORT, Kind.ALLOCATION, Kind.PARAMS)


def main() -> None:
    R, T = (int(a) for a in (sys.argv[1:] + ["8", "200"][len(sys.argv) - 1 :])[:2])
    print(f"N = 15, {R} episodes of {T} frames")
    head = ("mean cost", "median", "p99", "failed", "sensing/ep", "signal/ep", "CPU s/ep")
    print(f"{'protocol':10s} " + " ".join(f"{h:>10s}" for h in head))
    for name in PROTOCOLS:
        sc = config.build({"frames": T, "episodes": R, "batch": R, "protocols": [name]})
        sim = Simulation(sc, list(range(R)))
        t = time.process_time()
        (res,) = sim.run()
        cpu = (time.process_time() - t) / R
        sense = sum(res.count[k].sum() for k in SENSING) / R
        signal = sum(res.count[k].sum() for k in SIGNALLING) / R
        cost = np.nan_to_num(res.cost, nan=np.inf)
        row = (f"{cost.mean():10.3g}", f"{np.median(cost):10.3g}", f"{np.percentile(cost, 99):10.3g}")
        row += (f"{100 * res.failed.mean():9.1f}%", f"{sense:10.0f}", f"{signal:10.0f}", f"{cpu:10.3f}")
        print(f"{name:10s} " + " ".join(row))


if __name__ == "__main__":
    main()
