"""netsim from Python: run a scenario, read its tables, open the run again.

    python examples/python_api.py [OUT]

A tiny quickstart (2 episodes of 50 frames, 4 subnetworks, three protocols): with OUT the run
directory is kept there (`netsim report OUT` reads it); without, it lives in a temporary directory
removed when the Run goes.
"""

from __future__ import annotations

import sys

import pyarrow.compute as pc

import netsim


def main(out: str | None = None) -> netsim.Run:
    sc = netsim.load_scenario(
        "quickstart", episodes=2, frames=50, protocols=["ideal", "random", "cadic"], **{"deployment.n_subnets": 4}
    )
    run = netsim.run(sc, out=out, workers=1)
    print(f"{run.scenario.name}: {run.plants.num_rows} plants, {run.costs.num_rows} cost rows -> {run.path}")
    for row in run.summary()["control"]:
        print(f"{row['protocol']:>8}  mean cost {row['mean']:.4g}  failed {row['failed_frac']:.3f}")
    cadic = run.plants.filter(pc.equal(run.plants["protocol"], "cadic"))
    print(
        "cadic cost quantiles (50, 99 %):", [round(q, 4) for q in pc.quantile(cadic["cost"], q=[0.5, 0.99]).to_pylist()]
    )
    if out is not None:
        again = netsim.open_run(out)
        assert again.finished and again.plants.equals(run.plants)
        print(f"reopened {again.path}: format_version {again.format_version}, protocols {again.protocols}")
    return run


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else None)
