"""netsim/protocols/variants/verdict_arms.py: SISA+PC under its own section (``sisa_pc_rt``) equals, bit for bit, runs
of
``sisa_pc`` with that section as ``protocol.sisa``, beside a SISA with other parameters in the same run;
``netsim tune --protocol sisa_pc_rt`` tunes what ``--protocol sisa_pc`` tunes and writes its picks under
``protocol.sisa_pc_rt``, and ``netsim run`` with its best.yaml reproduces the validated numbers."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest
import yaml

from netsim.cli import main

ROOT = Path(__file__).parents[1]
SCENARIO = ROOT / "scenarios" / "paper-n15.yaml"
ARMS = ROOT / "netsim" / "protocols" / "variants" / "verdict_arms.py"
TINY = ["--episodes", "4", "--batch", "2", "--set", "frames=60", "--set", "deployment.n_subnets=5", "--quiet"]
TINY += ["--no-figures"]
SECTION = ["period_frames=3", "sweeps=2", "ratio=transmitter"]


def costs(run: Path, protocol: str) -> dict[str, list]:
    """Every column of ``protocol``'s plant rows but the protocol's name, in the file's order."""
    table = pq.read_table(run / "plants.parquet").to_pydict()
    keep = [i for i, p in enumerate(table["protocol"]) if p == protocol]
    assert keep, protocol
    return {k: [v[i] for i in keep] for k, v in table.items() if k != "protocol"}


@pytest.mark.parametrize("transport", ["ideal", "air"])
def test_variant_equals_sisa_pc_with_its_section(tmp_path, isolated, transport):
    where = ["--set", f"signalling.transport={transport}"]
    one = tmp_path / "variant"
    args = ["run", str(SCENARIO), "--plugin", str(ARMS), "--protocols", "sisa,sisa_pc,sisa_pc_rt", *where]
    args += [f"--set=protocol.sisa_pc_rt.{kv}" for kv in SECTION]
    assert main([*args, *TINY, "--out", str(one)]) == 0
    alone = tmp_path / "alone"
    single = ["run", str(SCENARIO), "--protocols", "sisa_pc", *where, *[f"--set=protocol.sisa.{kv}" for kv in SECTION]]
    assert main([*single, *TINY, "--out", str(alone)]) == 0
    assert costs(one, "sisa_pc_rt") == costs(alone, "sisa_pc")
    assert costs(one, "sisa_pc_rt") != costs(one, "sisa_pc")  # the section does change the result
    # SISA and SISA+PC of the run still read protocol.sisa (defaults): a run without the variant agrees
    plain = tmp_path / "plain"
    assert main(["run", str(SCENARIO), "--protocols", "sisa,sisa_pc", *where, *TINY, "--out", str(plain)]) == 0
    for p in ("sisa", "sisa_pc"):
        assert costs(one, p) == costs(plain, p), p


TUNE_TINY = """\
name: tiny
seed: 5
episodes: 64
frames: 60
deployment: {n_subnets: 5}
"""


def _rows(path: Path) -> list[dict]:
    with open(path) as fh:
        return list(csv.DictReader(fh))


def test_tuning_the_variant_is_tuning_sisa_pc_under_its_section(tmp_path, isolated):
    scenario = tmp_path / "tiny.yaml"
    scenario.write_text(TUNE_TINY)
    outs = {}
    for protocol in ("sisa_pc", "sisa_pc_rt"):
        out = outs[protocol] = tmp_path / protocol
        argv = ["tune", str(scenario), "--protocol", protocol, "--plugin", str(ARMS), "--trials", "5", "--startup", "3"]
        argv += ["--trial-batch", "3", "--episodes", "2", "--workers", "1", "--quiet", "--out", str(out)]
        argv += ["--objectives", "failed,mean", "--validate", "2", "--validate-seed", "9"]
        assert main(argv) == 0
    a, b = (_rows(outs[p] / "trials.csv") for p in ("sisa_pc", "sisa_pc_rt"))
    assert a == b and len(a) == 5  # the same trials, parameters and objectives
    best = {p: yaml.safe_load((outs[p] / "best.yaml").read_text()) for p in outs}
    assert set(best["sisa_pc"]) == {f"protocol.sisa.{k}" for k in ("period_frames", "sweeps", "ratio")}
    assert best["sisa_pc_rt"] == {k.replace("protocol.sisa.", "protocol.sisa_pc_rt."): v
                                  for k, v in best["sisa_pc"].items()}  # fmt: skip
    # the tuned arm is reproducible from its best.yaml with netsim run (issue #22, "Checks")
    (pick,) = [r for r in _rows(outs["sisa_pc_rt"] / "validation.csv") if r["validated_chosen"] == "True"]
    run = tmp_path / "run"
    argv = ["run", str(scenario), "--plugin", str(ARMS), "--set-file", str(outs["sisa_pc_rt"] / "best.yaml")]
    argv += ["--episodes", "2", "--seed", "9", "--protocols", "sisa,sisa_pc_rt", "--workers", "1", "--quiet"]
    assert main([*argv, "--no-figures", "--out", str(run)]) == 0
    got = costs(run, "sisa_pc_rt")
    assert np.mean(got["cost"]) == pytest.approx(float(pick["validated_objective_mean"]), rel=1e-12)
    assert np.mean(got["failed"]) == float(pick["validated_objective_failed"])
