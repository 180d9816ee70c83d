"""Paired difference of failed fractions between two protocols on the same episodes (common random
numbers), with an episode-bootstrap 95 % interval (docs/RL.md, "A trained policy"); on the episodes
both runs have when one has more.

    .venv/bin/python examples/rl/paired_failures.py runs/rl-eval-ippo ippo runs/rl-eval-baselines greedy
"""

from __future__ import annotations

import sys

import numpy as np
import pyarrow.parquet as pq


def failures(run: str, protocol: str) -> tuple[np.ndarray, int]:
    """(failed plants per episode, indexed by episode; plants in all)."""
    rows = [r for r in pq.read_table(f"{run}/plants.parquet").to_pylist() if r["protocol"] == protocol]
    episodes = max(r["episode"] for r in rows) + 1
    failed = np.zeros(episodes)
    for r in rows:
        failed[r["episode"]] += bool(r["failed"])
    return failed, len(rows)


def main() -> None:
    run_a, proto_a, run_b, proto_b = sys.argv[1:5]
    (a, plants_a), (b, _) = failures(run_a, proto_a), failures(run_b, proto_b)
    episodes = min(len(a), len(b))  # the episodes both runs have (episode numbers 0 ... episodes - 1)
    d = a[:episodes] - b[:episodes]
    plants = plants_a * episodes // len(a)
    rng = np.random.default_rng(0)
    boots = np.array([d[rng.integers(0, len(d), len(d))].sum() / plants for _ in range(10_000)])
    lo, hi = np.percentile(boots, [2.5, 97.5])
    print(
        f"{proto_a} - {proto_b}: {d.sum() / plants:+.4f} of the plants failed, 95% CI [{lo:+.4f}, {hi:+.4f}]; "
        f"episodes with fewer / more failures: {(d < 0).sum()} / {(d > 0).sum()} of {episodes}"
    )


if __name__ == "__main__":
    main()
