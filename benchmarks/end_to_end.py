"""End-to-end speed of the paper-size episode: `netsim run` of one full batch of
scenarios/paper-n15.yaml on one worker (scenario loading, world set-up, the 8 protocols, plants,
result writing, the merged tables and the printed report all included), against the fading floor.

Usage: python benchmarks/end_to_end.py [--episodes 256] [--frames 1000]

One full batch is the scenario's own ``batch`` (256 lanes) by default; ``--episodes 128`` gives the
figure of issue #16 (128 episodes in one batch).

Times are this process's CPU time (``time.process_time``: with one worker everything runs in this
process), so that other jobs on a shared machine disturb them less than wall time would; the floor
is measured the same way, just before.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))  # run from a checkout

SCENARIO = ROOT / "scenarios" / "paper-n15.yaml"


def fading_floor_s(n: int, L: int = 3, K: int = 3, frames: int = 1000, reps: int = 5) -> float:
    """CPU seconds to draw one episode's fading normals: 2 directions x N^2 L K complex per frame
    (float64 standard normals, best of ``reps``)."""
    g = np.random.default_rng(0)
    buf = np.empty(2 * 2 * n * n * L * K)
    best = np.inf
    for _ in range(reps):
        t = time.process_time()
        for _ in range(frames):
            g.standard_normal(out=buf)
        best = min(best, time.process_time() - t)
    return best


def scenario_batch() -> int:
    """The paper scenario's own batch size (lanes per batch)."""
    from netsim.scenario import config

    return int(config.load_mapping(str(SCENARIO)).get("batch", 256))


def end_to_end_s(episodes: int = 256, frames: int = 1000) -> float:
    """CPU seconds of ``netsim run scenarios/paper-n15.yaml`` with ``episodes`` episodes of ``frames``
    frames in one batch on one worker, its output written to a temporary directory (stdout muted)."""
    from netsim import cli

    argv = ["run", str(SCENARIO), "--episodes", str(episodes), "--batch", str(episodes), "--workers", "1"]
    argv += ["--set", f"frames={frames}", "--quiet"]
    with tempfile.TemporaryDirectory() as d, contextlib.redirect_stdout(io.StringIO()):
        t = time.process_time()
        code = cli.main([*argv, "--out", str(Path(d) / "run")])
        seconds = time.process_time() - t
    if code:
        raise RuntimeError(f"netsim run exited with {code}")
    return seconds


def report(episodes: int | None = None, frames: int = 1000) -> tuple[float, float]:
    """Print the end-to-end figure and its ratio to the floor; returns (seconds per episode, floor).
    ``episodes``: in one batch (default: the scenario's batch)."""
    episodes = episodes or scenario_batch()
    floor = fading_floor_s(15)
    total = end_to_end_s(episodes, frames)
    per_episode = total / episodes * 1000 / frames  # scaled to the paper's 1000-frame episode
    print(
        f"end to end, `netsim run` paper-n15, {episodes} episodes x {frames} frames in one batch, one worker: "
        f"{total:.1f} s CPU, {per_episode:.3f} s per episode; fading floor {floor:.3f} s per episode; "
        f"ratio {per_episode / floor:.2f}x"
    )
    return per_episode, floor


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--episodes", type=int, default=None, help="episodes, all in one batch (default: its batch)")
    ap.add_argument("--frames", type=int, default=1000, help="frames per episode")
    args = ap.parse_args()
    report(args.episodes, args.frames)


if __name__ == "__main__":
    main()
