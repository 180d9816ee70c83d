"""scenarios/factory-n200.yaml (N = 200, the 8 protocols) on a Dask cluster of two local worker
processes writes byte for byte the plants and costs tables of the local run (issue #25 item 5), at a
small size: 2 episodes in batches of 1 (a batch per worker), 11 frames (the neighbour refresh of
frame 10 and SISA's first period included)."""

from __future__ import annotations

from pathlib import Path

import pyarrow.parquet as pq

from netsim.cli import main

SCENARIO = Path(__file__).resolve().parents[1] / "scenarios" / "factory-n200.yaml"
EPISODES, N, PROTOCOLS = 2, 200, 8
SMALL = ["--episodes", str(EPISODES), "--batch", "1", "--set", "frames=11", "--quiet", "--no-figures"]


def _run(out: Path, *flags: str) -> None:
    assert main(["run", str(SCENARIO), "--out", str(out), *SMALL, *flags]) == 0


def test_factory_n200_on_two_dask_workers_writes_the_local_tables(dask_cluster, tmp_path):
    from distributed import Client, get_task_stream

    local, dask = tmp_path / "local", tmp_path / "dask"
    _run(local, "--workers", "1")
    with Client(dask_cluster) as client, get_task_stream(client) as stream:
        _run(dask, "--executor", dask_cluster.scheduler_address.replace("tcp://", "dask://"))
    assert len({task["worker"] for task in stream.data}) == 2, "both workers ran a batch"
    assert pq.read_table(local / "plants.parquet").num_rows == EPISODES * N * PROTOCOLS
    for name in ("plants", "costs"):
        assert (dask / f"{name}.parquet").read_bytes() == (local / f"{name}.parquet").read_bytes(), name
