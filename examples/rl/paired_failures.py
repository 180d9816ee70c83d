"""Paired difference of failed fractions between two protocols on the same episodes (common random
numbers), with an episode-bootstrap 95 % interval (docs/RL.md, "A trained policy"); on the episodes
both runs have, and of an unfinished run on its finished batches (``RUN/parts/``).

    .venv/bin/python examples/rl/paired_failures.py runs/rl-eval-ippo ippo runs/rl-eval-baselines greedy
"""

from __future__ import annotations

import sys
from collections import Counter
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq


def failures(run: str, protocol: str) -> tuple[Counter, Counter]:
    """(failed plants per episode, plants per episode) of ``protocol`` in ``run``."""
    whole = Path(run, "plants.parquet")
    files = [whole] if whole.exists() else sorted(Path(run).glob("parts/*/plants.parquet"))
    failed: Counter = Counter()
    plants: Counter = Counter()
    for f in files:
        for r in pq.read_table(f, columns=["protocol", "episode", "failed"]).to_pylist():
            if r["protocol"] == protocol:
                failed[r["episode"]] += bool(r["failed"])
                plants[r["episode"]] += 1
    return failed, plants


def main() -> None:
    run_a, proto_a, run_b, proto_b = sys.argv[1:5]
    (fa, pa), (fb, pb) = failures(run_a, proto_a), failures(run_b, proto_b)
    episodes = sorted(set(pa) & set(pb))
    d = np.array([fa[e] - fb[e] for e in episodes], float)
    plants = sum(pa[e] for e in episodes)
    rng = np.random.default_rng(0)
    boots = np.array([d[rng.integers(0, len(d), len(d))].sum() / plants for _ in range(10_000)])
    lo, hi = np.percentile(boots, [2.5, 97.5])
    print(
        f"{proto_a} - {proto_b}: {d.sum() / plants:+.4f} of the plants failed, 95% CI [{lo:+.4f}, {hi:+.4f}]; "
        f"episodes with fewer / more failures: {(d < 0).sum()} / {(d > 0).sum()} of {len(episodes)}"
    )


if __name__ == "__main__":
    main()
