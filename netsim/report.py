"""What ``netsim run``, ``netsim report`` and ``netsim trace`` print, read from a run directory."""
from __future__ import annotations

import json
import sys
from pathlib import Path

import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.parquet as pq

from analysis import tables
from netsim.errors import UserError


def _load(directory: Path) -> dict:
    if not (directory / "plants.parquet").exists():
        raise UserError(f"{directory}: not a finished run directory (no plants.parquet)")
    return tables.load_run(directory)


def period_frames(scenario: dict) -> dict[str, int]:
    """Allocation period of each protocol, in frames (1 for per-frame protocols)."""
    p = scenario.get("protocol", {})
    sisa = p.get("sisa", {}).get("period_frames", 10)
    seq = p.get("seq_greedy", {}).get("period_frames", 10)
    return {"sisa": sisa, "sisa_pc": sisa, "seq_greedy": seq}


def paper_formula(protocol: str, n: int, n_subbands: int) -> tuple[float, float]:
    """The paper's execution-complexity figures per allocation period (Execution Complexity
    Analysis): (sensing operations per subnetwork, signalling messages in all)."""
    L = n_subbands
    return {
        "cadic": (L, 0), "cadic_m": (L, 0),
        "sisa": (L * (n - 1), L * n * n + n), "sisa_pc": (L * (n - 1), L * n * n + n),
        "seq_greedy": (L, n),
    }.get(protocol, (0, 0))


OVERHEAD_COLUMNS = [
    ("protocol", "Protocol"), ("period", "Period"),
    ("sensing_per_subnet_period", "Sensing/subnet/period"), ("paper_sensing", "Paper: L, L(N-1)"),
    ("signalling_per_period", "Signalling/period"), ("paper_signalling", "Paper: 0, LN²+N, N"),
    ("sensing_per_subnet_frame", "Sensing/subnet/frame"), ("signalling_per_subnet_frame", "Signalling/subnet/frame"),
    ("signalling_bits_per_episode", "Signalling bits/episode"),
]


def overhead_rows(run: dict, scenario: dict) -> list[dict]:
    """Overhead counted from the trace, per protocol, beside the paper's formulas.

    Per-period figures exclude one-off messages (CADIC's PARAMS): they are reported per frame and
    per episode."""
    protocols = run["run"].get("protocols")
    n = run["run"]["n_subnets"]
    L = scenario.get("radio", {}).get("n_subbands", 3)
    periods = {name: period_frames(scenario).get(name, 1) for name in protocols or []}
    rows = tables.overhead_table(run, period_frames=periods, protocols=protocols, by_kind=True)
    frames = run["run"]["frames"]
    for r in rows:
        name = r["protocol"]
        r["period"] = periods.get(name, 1)
        params = r.get("PARAMS_per_episode", 0) or 0
        per_period = r["signalling_per_episode"] - params
        r["signalling_per_period"] = per_period * r["period"] / frames
        r["paper_sensing"], r["paper_signalling"] = paper_formula(name, n, L)
    return rows


def report_tables(directory: Path, fmt: str) -> tuple[str, str]:
    """The control-cost table and the overhead table of a run, rendered in ``fmt``."""
    import yaml

    run = _load(directory)
    scenario = yaml.safe_load((directory / "scenario.yaml").read_text()) or {}
    protocols = run["run"].get("protocols")
    control = tables.control_table(run, protocols=protocols)
    return (tables.render(control, tables.CONTROL_COLUMNS, fmt),
            tables.render(overhead_rows(run, scenario), OVERHEAD_COLUMNS, fmt))


def write_summaries(directory: Path) -> None:
    """summary.md (both tables) and overhead.csv in the run directory."""
    control, overhead = report_tables(directory, "markdown")
    info = json.loads((directory / "run.json").read_text())
    text = (f"# {info['scenario']}\n\n{info['episodes']} episodes x {info['frames']} frames, "
            f"N = {info['n_subnets']}, seed {info['seed']}\n\n## Control cost\n\n{control}\n\n"
            f"## Execution overhead (counted from the message trace)\n\n{overhead}\n")
    (directory / "summary.md").write_text(text)
    (directory / "overhead.csv").write_text(report_tables(directory, "csv")[1])


def print_report(directory: Path, fmt: str = "table") -> None:
    control, overhead = report_tables(directory, fmt)
    if fmt == "table":
        print("\nFinite-horizon control cost and packet error rates")
        print(control)
        print("\nExecution overhead, counted from the message trace")
        print(overhead)
    else:
        print(control)
        print()
        print(overhead)


TRACE_COLUMNS = ("protocol", "tick", "frame", "lane", "event", "kind", "msg_id", "src", "dst", "subnet",
                 "subbands", "bits", "power_dbm", "sinr_db", "ok")


def _frames(text: str) -> tuple[int, int]:
    try:
        a, b = text.split(":")
        return int(a or 0), int(b) if b else 2**31
    except ValueError:
        raise UserError(f"--frames {text}: expected A:B (frame numbers)") from None


def print_trace(directory: Path, lane=None, subnet=None, kind=None, frames=None, protocol=None,
                fmt="table", limit=None) -> None:
    path = directory / "trace.parquet"
    if not directory.is_dir():
        raise UserError(f"{directory}: no such run directory")
    if not path.exists():
        raise UserError(f"{directory}: no trace.parquet (run with --trace)")
    table = pq.read_table(path)
    mask = pc.equal(table["tick"], table["tick"])
    if lane is not None:
        mask = pc.and_(mask, pc.equal(table["lane"], lane))
    if subnet is not None:
        mask = pc.and_(mask, pc.equal(table["subnet"], subnet))
    if protocol is not None:
        mask = pc.and_(mask, pc.equal(table["protocol"], protocol))
    if kind is not None:
        kinds = [k.strip().upper() for k in kind.split(",")]
        mask = pc.and_(mask, pc.is_in(table["kind"], value_set=pa.array(kinds)))
    if frames is not None:
        a, b = _frames(frames)
        mask = pc.and_(mask, pc.and_(pc.greater_equal(table["frame"], a), pc.less(table["frame"], b)))
    table = table.filter(mask)
    if limit is not None:
        table = table.slice(0, limit)
    rows = table.to_pylist()
    if fmt == "json":
        for row in rows:
            sys.stdout.write(json.dumps(row) + "\n")
        return
    print(tables.render(rows, list(TRACE_COLUMNS), "csv" if fmt == "csv" else "table"))
