"""The DEVICES study's analysis (netsim.analysis.devices, docs/DEVICES.md): its cells are run.sh's, its
Bonferroni level is the plan's, and its numbers are those of the plants table and the trace."""

from __future__ import annotations

import csv
import json
import re
import shlex
import shutil
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from netsim.analysis import devices
from netsim.cli import main
from netsim.core import results

ROOT = Path(__file__).resolve().parents[1]


def _run_sh_cells() -> list[tuple[int, str, str]]:
    text = (ROOT / "docs" / "devices" / "run.sh").read_text()
    block = re.search(r"CELLS=\((.*?)\n\)", text, re.S)
    assert block, "docs/devices/run.sh lost its CELLS list"
    return [(int(m), s, t) for m, s, t in (c.split() for c in shlex.split(block.group(1)))]


def test_cells_and_family_are_the_plans():
    assert [(c.devices, c.scheduling, c.trigger) for c in devices.CELLS] == _run_sh_cells()
    assert [c.name for c in devices.CELLS][:3] == ["m1-periodic", "m1-event", "m2-minislot-periodic"]
    assert devices.ADJUSTED == pytest.approx(1 - 0.05 / 30)


def _synthetic_cell(directory: Path, frames: int = 10) -> None:
    """Six episodes of 2 subnets x 2 devices: cadic fails devices (0, 0) and (1, 1) in every episode,
    sisa none; UL attempts are 7 per plant."""
    rows: dict[str, list] = {
        k: [] for k in ("protocol", "episode", "subnet", "device", "failed", "cost", "ul_attempts")
    }
    rng = np.random.default_rng(1)
    for proto in ("sisa", "cadic"):
        for e in range(6):
            for s in range(2):
                for d in range(2):
                    failed = proto == "cadic" and s == d
                    rows["protocol"].append(proto)
                    rows["episode"].append(e)
                    rows["subnet"].append(s)
                    rows["device"].append(d)
                    rows["failed"].append(failed)
                    rows["cost"].append(1e6 if failed else 5 + rng.random())
                    rows["ul_attempts"].append(7)
    directory.mkdir(parents=True)
    pq.write_table(pa.table(rows), directory / results.PLANTS)
    (directory / results.RUN_JSON).write_text(json.dumps({"format_version": 1, "frames": frames}))
    with open(directory / "overhead.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["protocol", "sensing_per_subnet_frame", "signalling_per_subnet_frame"])
        w.writerow(["sisa", 0, 0.5])
        w.writerow(["cadic", 3, 0])


def test_a_known_difference_is_measured_and_named(tmp_path):
    cell = devices.Cell(2, "minislot", "periodic")
    _synthetic_cell(tmp_path / cell.name)
    plants = results.read_columns(tmp_path / cell.name / results.PLANTS)
    arms = {r["arm"]: r for r in devices.arm_rows(cell, tmp_path / cell.name, plants, n_resamples=200)}
    assert arms["cadic"]["failed"] == 0.5 and arms["sisa"]["failed"] == 0.0
    assert arms["cadic"]["failing_episodes"] == 6 and not arms["cadic"]["p99_comparable"]
    assert arms["cadic"]["sensing_per_subnet_s"] == 3000.0 and arms["sisa"]["signalling_per_subnet_s"] == 500.0
    assert arms["sisa"]["ul_tx_per_device_s"] == pytest.approx(7 / (10 * 1e-3))
    (row,) = devices.contrast_rows(cell, plants, n_resamples=200)
    assert row["d_failed_pts"] == pytest.approx(50.0)
    assert row["d_failed_lo"] == pytest.approx(50.0) and row["d_failed_adj_hi"] == pytest.approx(50.0)
    assert row["verdict"] == "sisa lower" == row["verdict_adjusted"]
    assert "d_p99" not in row  # cadic fails half its plants: its 99% cost is not compared


def _tiny_cell(cell: devices.Cell, out: Path, protocols) -> None:
    """One cell run as run.sh runs it, at 2 episodes of 30 frames and N = 4."""
    argv = [
        "run", str(ROOT / "scenarios" / "paper-n15.yaml"),
        "--plugin", str(ROOT / "netsim/protocols/variants/cadic_variants.py"),
        "--plugin", str(ROOT / "netsim/protocols/variants/verdict_arms.py"),
        "--set-file", str(ROOT / "docs/verdict/tuned-paper.yaml"),
        "--protocols", ",".join(protocols), "--episodes", "2", "--seed", "7500",
        "--set", "frames=30", "--set", "deployment.n_subnets=4",
        "--set", f"deployment.devices_per_subnet={cell.devices}", "--set", f"radio.device_scheduling={cell.scheduling}",
        "--set", f"control.trigger={cell.trigger}", "--out", str(out), "--quiet", "--no-figures",
    ]  # fmt: skip
    assert main(argv) == 0


def test_tables_from_a_tiny_cell_agree_with_its_plants_table(tmp_path, isolated):
    """One cell run as run.sh runs it (2 episodes of 30 frames, N = 4): the tables' rows per arm and their
    failed fraction and UL rate recomputed from plants.parquet."""
    cell = devices.Cell(2, "subband", "event")
    out = tmp_path / "runs" / cell.name
    _tiny_cell(cell, out, devices.ARMS)
    written = devices.build(tmp_path / "runs", tmp_path / "out", n_resamples=100)
    assert written["arms"] == 5 and written["contrasts"] == 3 and len(written["missing"]) == 9
    plants = results.read_columns(out / results.PLANTS)
    with open(tmp_path / "out" / "arms.csv", newline="") as f:
        rows = {r["arm"]: r for r in csv.DictReader(f)}
    assert set(rows) == set(devices.ARMS)
    for arm, row in rows.items():
        sel = plants["protocol"] == arm
        assert int(row["plants"]) == 2 * 4 * 2 == sel.sum()
        assert float(row["failed"]) == plants["failed"][sel].mean()
        assert float(row["ul_tx_per_device_s"]) == pytest.approx(plants["ul_attempts"][sel].sum() / (16 * 30 * 1e-3))
    assert float(rows["ideal"]["sensing_per_subnet_s"]) == 0.0 < float(rows["cadic"]["sensing_per_subnet_s"])
    assert (tmp_path / "out" / "failed_vs_m.png").stat().st_size > 0
    assert "| m2-subband-event | cadic |" in (tmp_path / "out" / "tables.md").read_text()
    # the re-run's check (`same`): a copy agrees; a changed cadic row is found, the other arms still agree
    copy = tmp_path / "copy"
    shutil.copytree(tmp_path / "runs", copy)
    assert devices.main(["same", str(tmp_path / "runs"), str(copy)]) == 0
    table = pq.read_table(copy / cell.name / results.PLANTS)
    cost = table.column("cost").to_numpy().copy()
    cost[np.flatnonzero(table.column("protocol").to_numpy(zero_copy_only=False) == "cadic")[0]] += 1.0
    pq.write_table(
        table.set_column(table.schema.get_field_index("cost"), "cost", pa.array(cost)),
        copy / cell.name / results.PLANTS,
    )
    assert devices.main(["same", str(tmp_path / "runs"), str(copy)]) == 1
    assert devices.main(["same", str(tmp_path / "runs"), str(copy), "--arms", "ideal,sisa"]) == 0


def test_the_addendum_contrasts_its_arms_with_sisa_of_the_other_runs(tmp_path, isolated):
    """The addendum's arms in their own runs, SISA's rows from the study's runs of the same cell (paired by
    episode): the contrasts equal those of one run holding all of them, at the addendum's own level."""
    cell = devices.Cell(2, "minislot", "periodic")
    addendum = devices.DESIGNS["addendum"]
    _tiny_cell(cell, tmp_path / "add" / cell.name, addendum.arms)
    _tiny_cell(cell, tmp_path / "study" / cell.name, ["sisa"])
    _tiny_cell(cell, tmp_path / "both" / cell.name, [*addendum.arms, "sisa"])
    assert devices.main(["same", str(tmp_path / "add"), str(tmp_path / "both"), "--arms", "ideal"]) == 0
    written = devices.build(tmp_path / "add", tmp_path / "out", 100, "addendum", tmp_path / "study")
    assert written["arms"] == 3 and written["contrasts"] == 2
    one = devices.build(tmp_path / "both", tmp_path / "one", 100, "addendum")
    assert one["contrasts"] == 2
    for name in ("contrasts.csv", "arms.csv"):
        got = (tmp_path / "out" / name).read_text()
        assert got == (tmp_path / "one" / name).read_text() and got
    assert "Bonferroni (99.750 %)" in (tmp_path / "out" / "tables.md").read_text()
    assert addendum.adjusted == pytest.approx(1 - 0.05 / 20) and devices.ADJUSTED == pytest.approx(1 - 0.05 / 30)
