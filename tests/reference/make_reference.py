"""Regenerates the stored reference outputs (run it only on purpose: the test compares against them).

The first four cases were made on f3283a8, before the round-2 refactor; the two with several devices
per subnetwork (`devices2-minislot-event`, `devices3-subband`) on c9b51c5 and made again on
2026-12-21 when every pair's prediction moved before its AP's decision (docs/MODEL.md §2.1; only
`pair_guard`'s rows changed, the arm of those cases that reads χ̂; docs/DEVICES.md). Each case is a small
run of one physics profile; its plants.parquet and costs.parquet are stored here and
tests/test_reference.py checks that the current code gives the same numbers (integers and `failed`
identical, costs within 1e-9 relative). One case also stores the tuner's lane-engine costs for a fixed
set of CADIC trials.

    python tests/reference/make_reference.py [CASE ...]   # every case and the tuner's lanes, or only the named cases
"""

from __future__ import annotations

import json
import shutil
import sys
import tempfile
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]
sys.path.insert(0, str(ROOT))

CASES = {
    # name: (base scenario, overrides)
    "paper": ("scenarios/paper-n15.yaml", {"deployment.n_subnets": 6, "episodes": 6, "frames": 300, "batch": 4}),
    "authors": ("scenarios/authors-n15.yaml", {"deployment.n_subnets": 6, "episodes": 5, "frames": 300, "batch": 3}),
    "paper-chi-true-n10": (
        "scenarios/paper-n10.yaml",
        {"episodes": 3, "frames": 200, "batch": 3, "protocol.cadic.chi": "true"},
    ),
    "quickstart-received": (
        "scenarios/quickstart.yaml",
        {
            "deployment.n_subnets": 5,
            "episodes": 4,
            "frames": 150,
            "batch": 2,
            "protocol.cadic.chi": "received",
            "protocol.signalling_delay_frames": 2,
        },
    ),
    "devices2-minislot-event": (
        "scenarios/paper-n15.yaml",
        {
            "deployment.n_subnets": 5,
            "deployment.devices_per_subnet": 2,
            "radio.device_scheduling": "minislot",
            "control.trigger": "event",
            "episodes": 4,
            "frames": 200,
            "batch": 2,
            "protocols": ["ideal", "fp", "random", "seq_greedy", "sisa", "sisa_pc", "cadic", "cadic_m", "pair_guard"],
        },
    ),
    "devices3-subband": (
        "scenarios/authors-n15.yaml",
        {
            "deployment.n_subnets": 5,
            "deployment.devices_per_subnet": 3,
            "radio.device_scheduling": "subband",
            "episodes": 3,
            "frames": 200,
            "batch": 3,
            "protocols": ["ideal", "fp", "random", "seq_greedy", "sisa", "sisa_pc", "cadic", "cadic_m", "pair_guard"],
        },
    ),
}
TUNE_TRIALS = [
    {"k0": 0.49, "k1": 16.0, "thresholds": [100.0, 186.0]},
    {"k0": 0.1, "k1": 40.0, "thresholds": [60.0, 120.0]},
    {"k0": 0.9, "k1": 5.0, "thresholds": [20.0, 250.0]},
]


def run_case(name: str, base: str, overrides: dict, out: Path) -> None:
    from netsim.scenario import config
    from netsim.studies import runner

    sc = config.load(ROOT / base, {**overrides, "name": name})
    runner.run(sc, out, workers=1, progress=False)


def main(names: list[str]) -> None:
    from netsim.scenario import config
    from netsim.studies import tune

    for name, (base, overrides) in CASES.items():
        if names and name not in names:
            continue
        with tempfile.TemporaryDirectory() as tmp:
            out = Path(tmp) / name
            run_case(name, base, overrides, out)
            dest = HERE / name
            dest.mkdir(exist_ok=True)
            for table in ("plants", "costs", "usage"):
                shutil.copy(out / f"{table}.parquet", dest / f"{table}.parquet")
            (dest / "case.yaml").write_text(config.load(ROOT / base, {**overrides, "name": name}).to_yaml())
    if names:
        return
    sc = config.load(ROOT / "scenarios/paper-n15.yaml", {"deployment.n_subnets": 5, "frames": 150})
    _, cost, failed = tune.evaluate_chunk(sc.model_dump(mode="json"), "cadic", [0, 1, 2], TUNE_TRIALS)
    np.savez(HERE / "tune_lanes.npz", cost=cost, failed=failed)
    (HERE / "tune_trials.json").write_text(json.dumps(TUNE_TRIALS, indent=1))


if __name__ == "__main__":
    main(sys.argv[1:])
