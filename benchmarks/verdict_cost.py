"""The verdict study's two costs (docs/VERDICT.md, "Compute budget"), in CPU seconds of this process:

1. ``netsim tune --protocol sisa`` at N = 15 (``scenarios/paper-n15.yaml``): one worker task of the
   tuner (``netsim.studies.tune.lanes.evaluate_chunk``), B fixed SISA trials over E episodes sharing the
   chunk's world: CPU s per trial-episode (the study runs 400 trials x 20 episodes per profile).
2. ``netsim run`` of the verdict's 9 arms (docs/verdict/plan.yaml, plugin netsim/protocols/variants/cadic_variants.py)
   at N = 15 and 20 on the ideal transport, one batch of R episodes: CPU s per episode (all 9 arms and
   the world) and per arm-episode.

    python benchmarks/verdict_cost.py [E] [R] [T]     (defaults 10 episodes, 16 lanes, 1000 frames)

Compare CPU times, not wall clock (the process time is what another study on the same core does not
change much).
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import yaml

from netsim.engine.simulation import Simulation
from netsim.scenario import config, plugins
from netsim.studies.tune.lanes import evaluate_chunk

ROOT = Path(__file__).resolve().parents[1]
ARMS = ["ideal", "sisa", "sisa_pc", "seq_greedy", "cadic_rt", "cadic_pred_rt", "cadic_ack_rt", "cadic_dchi"]
ARMS += ["pair_guard"]
# SISA trials as the tuner samples them (period 1..40 log, sweeps 1..20, ratio), fixed here
SISA_TRIALS = [
    {"period_frames": 1, "sweeps": 14, "ratio": "victim"},
    {"period_frames": 3, "sweeps": 7, "ratio": "transmitter"},
    {"period_frames": 6, "sweeps": 20, "ratio": "victim"},
    {"period_frames": 12, "sweeps": 3, "ratio": "transmitter"},
    {"period_frames": 25, "sweeps": 10, "ratio": "victim"},
    {"period_frames": 40, "sweeps": 1, "ratio": "victim"},
]


def _scenario_data(name: str) -> dict:
    return yaml.safe_load((ROOT / "scenarios" / f"{name}.yaml").read_text())


def sisa_tune(episodes: int, frames: int) -> float:
    """CPU s per trial-episode of one tuner task."""
    data = _scenario_data("paper-n15") | {"seed": 6101, "frames": frames}
    t = time.process_time()
    evaluate_chunk(data, "sisa", list(range(episodes)), SISA_TRIALS)
    return (time.process_time() - t) / (episodes * len(SISA_TRIALS))


def nine_arms(n: int, lanes: int, frames: int) -> float:
    """CPU s per episode of one batch of the 9 arms at N = n (scenario built and world included)."""
    t = time.process_time()
    data = _scenario_data(f"paper-n{n}") | {"seed": 6200, "frames": frames, "episodes": lanes, "batch": lanes}
    data["protocols"] = ARMS
    data.setdefault("signalling", {})["transport"] = "ideal"
    sc = config.build(data)
    Simulation(sc, list(range(lanes))).run()
    return (time.process_time() - t) / lanes


def main() -> None:
    E, R, T = (int(a) for a in (sys.argv[1:] + ["10", "16", "1000"][len(sys.argv) - 1 :])[:3])
    plugins.load([ROOT / "netsim" / "protocols" / "variants" / "cadic_variants.py"])
    per = sisa_tune(E, T)
    print(f"sisa tune, N = 15, {len(SISA_TRIALS)} trials x {E} episodes of {T} frames: {per:.3f} CPU s/trial-episode")
    for n in (15, 20):
        per = nine_arms(n, R, T)
        print(f"9 arms, N = {n}, {R} episodes of {T} frames: {per:.3f} CPU s/episode, {per / 9:.3f} per arm-episode")


if __name__ == "__main__":
    main()
