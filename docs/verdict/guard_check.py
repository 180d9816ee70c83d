"""The exploratory check of docs/VERDICT.md, "What the tuned guard does" (pre-registered there before
its runs): three runs of the paper profile at N = 15, no minimum separation, ideal signalling, seed
6400 (used by nothing else), 2 000 episodes each, and their paired contrasts with 95 % intervals.

    python docs/verdict/guard_check.py [RUNS]      # runs what is missing (resumable), then prints the table

Run from the repository root. RUNS defaults to runs/verdict/guard-check. Env: NETSIM (.venv/bin/netsim),
WORKERS (1).
"""

import os
import subprocess
import sys
from pathlib import Path

import numpy as np

from netsim.analysis import stats, tables
from netsim.core import results

RUNS = Path(sys.argv[1] if len(sys.argv) > 1 else "runs/verdict/guard-check")
NETSIM = os.environ.get("NETSIM", ".venv/bin/netsim")
COMMON = ["scenarios/paper-n15.yaml", "--plugin", "netsim/protocols/variants/cadic_variants.py"]
COMMON += ["--plugin", "netsim/protocols/variants/verdict_arms.py", "--seed", "6400", "--episodes", "2000"]
COMMON += ["--set-file", "docs/verdict/tuned-paper.yaml", "--set", "deployment.min_ap_distance_m=0"]
COMMON += ["--set", "signalling.transport=ideal", "--workers", os.environ.get("WORKERS", "1")]
COMMON += ["--quiet", "--no-figures"]
RUN_ARGS = {  # run -> its own arguments
    "tuned": ["--protocols", "sisa,pair_guard"],  # A: pair_guard as tuned, and tuned SISA
    "no-stay": ["--protocols", "pair_guard", "--set", "protocol.pair_guard.leave_probability=1"],  # B
    "no-guard": ["--protocols", "pair_guard", "--set", "protocol.pair_guard.guard_dbm=1000"],  # C
    "full-power": ["--protocols", "pair_guard", "--set", "protocol.pair_guard.k1=-1000000"],  # D: g_p = P_max
}
CONTRASTS = [  # (label, (run, protocol) minus (run, protocol))
    ("A − SISA: the headline contrast on fresh episodes", ("tuned", "pair_guard"), ("tuned", "sisa")),
    ("B − A: what the stay (leave_probability 0.716) does", ("no-stay", "pair_guard"), ("tuned", "pair_guard")),
    ("C − B: what the cap at one sub-band does", ("no-guard", "pair_guard"), ("no-stay", "pair_guard")),
    ("D − A: what the power policy does", ("full-power", "pair_guard"), ("tuned", "pair_guard")),
]


def failed_matrix(run: str, protocol: str) -> tuple[np.ndarray, np.ndarray]:
    plants = tables.read_columns(RUNS / run / results.PLANTS)
    episodes, (mat,) = tables.paired_matrix(plants, [protocol], column="failed")
    return episodes, mat


for name, args in RUN_ARGS.items():
    if not results.is_finished(RUNS / name):
        subprocess.run([NETSIM, "run", *COMMON, *args, "--out", str(RUNS / name)], check=True)

print("| contrast | failed % (first) | failed % (second) | Δ failed (pts) | 95 % |")
print("|---|---|---|---|---|")
for label, first, second in CONTRASTS:
    (ea, a), (eb, b) = failed_matrix(*first), failed_matrix(*second)
    if not np.array_equal(ea, eb):
        raise SystemExit(f"{label}: the runs hold different episodes")
    d, lo, hi = stats.paired_difference_ci(a, b, np.mean, confidence=0.95)
    interval = f"[{100 * lo:+.3f}, {100 * hi:+.3f}]"
    print(f"| {label} | {100 * a.mean():.3f} | {100 * b.mean():.3f} | {100 * d:+.3f} | {interval} |")
