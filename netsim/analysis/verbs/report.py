"""What ``netsim run``, ``netsim report`` and ``netsim trace`` print, read from a run directory."""

from __future__ import annotations

import json
import math
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.parquet as pq

from netsim.analysis import tables
from netsim.analysis.overhead import OVERHEAD_COLUMNS, overhead_rows
from netsim.core import results
from netsim.core.errors import UserError


def _load(directory: Path) -> dict:
    from netsim.scenario import plugins

    if results.missing(directory, [results.PLANTS]):
        raise UserError(f"{directory}: not a finished run directory (no {results.PLANTS})")
    run = tables.load_run(directory)
    plugins.load_recorded(directory, run["run"])  # its plugins from run.json, or one warning line
    return run


def report_rows(directory: Path) -> dict[str, list[dict]]:
    """The control-cost and overhead tables of a run as rows (full precision), by table name."""
    run = _load(directory)
    scenario = results.read_scenario(directory)
    protocols = run["run"].get("protocols")
    return {"control": tables.control_table(run, protocols=protocols), "overhead": overhead_rows(run, scenario)}


COLUMNS = {"control": tables.CONTROL_DATA_COLUMNS, "overhead": OVERHEAD_COLUMNS}  # CSV and JSON: the numbers
HUMAN_COLUMNS = {"control": tables.CONTROL_COLUMNS, "overhead": OVERHEAD_COLUMNS}  # tables people read


def report_tables(directory: Path, fmt: str) -> tuple[str, str]:
    """The control-cost table and the overhead table of a run, rendered in ``fmt`` ("table" or
    "markdown", numbers to 4 significant digits; "csv", full precision)."""
    rows = report_rows(directory)
    if fmt == "csv":
        return csv_text(rows["control"], COLUMNS["control"]), csv_text(rows["overhead"], COLUMNS["overhead"])
    control = tables.render(tables.headline_cells(rows["control"]), HUMAN_COLUMNS["control"], fmt)
    return (
        control + ("\n" if fmt == "markdown" else "") + tables.THIN_NOTE + "\n",
        tables.render(rows["overhead"], HUMAN_COLUMNS["overhead"], fmt),
    )


def _keys(columns) -> list[str]:
    return [c if isinstance(c, str) else c[0] for c in columns]


def column_keys(table: str) -> list[str]:
    """The columns of ``table`` ("control" or "overhead") in CSV and JSON, in order."""
    return _keys(COLUMNS[table])


def csv_text(rows: list[dict], columns, table: str | None = None) -> str:
    """Rows as CSV with the column keys as header and floats at full precision (repr), optionally
    with a first column ``table`` naming the table of each row."""
    keys = _keys(columns)
    if table:
        return tables.csv_rows([{"table": table, **r} for r in rows], ["table", *keys])
    return tables.csv_rows(rows, keys)


def _json_value(v):
    v = tables.plain_value(v)
    if isinstance(v, float) and not math.isfinite(v):
        return None  # strict JSON has no NaN or infinity
    return v


def json_text(tables_rows: dict[str, list[dict]]) -> str:
    """``{"control": [row, ...], "overhead": [row, ...]}`` with full-precision numbers (NaN and
    infinities as null)."""
    out = {
        name: [{k: _json_value(r.get(k)) for k in _keys(COLUMNS[name])} for r in rows]
        for name, rows in tables_rows.items()
    }
    return json.dumps(out, indent=1, allow_nan=False) + "\n"


def write_summaries(directory: Path) -> None:
    """summary.md (both tables), control.csv and overhead.csv (full precision) in the run directory."""
    control, overhead = report_tables(directory, "markdown")
    info = results.read_info(directory)
    text = (
        f"# {info['scenario']}\n\n{info['episodes']} episodes x {info['frames']} frames, "
        f"N = {info['n_subnets']}, seed {info['seed']}\n\n## Failed plants and control cost\n\n{control}\n\n"
        f"## Execution overhead (counted from the message trace)\n\n{overhead}\n"
    )
    (directory / results.SUMMARY_MD).write_text(text)
    rows = report_rows(directory)
    for name in results.REPORT_TABLES:
        (directory / results.csv_file(name)).write_text(csv_text(rows[name], COLUMNS[name]))


def print_report(directory: Path, fmt: str = "table", table: str | None = None) -> None:
    """Print both tables (or only ``table``). csv: one table, or both in one CSV whose first column
    ``table`` names the table of each row (never two CSV tables back to back)."""
    names = [table] if table else ["control", "overhead"]
    if fmt in ("csv", "json"):
        rows = report_rows(directory)
        if fmt == "json":
            sys.stdout.write(json_text({n: rows[n] for n in names}))
        elif table:
            sys.stdout.write(csv_text(rows[table], COLUMNS[table]))
        else:
            union = _keys(COLUMNS["control"]) + [
                k for k in _keys(COLUMNS["overhead"]) if k not in _keys(COLUMNS["control"])
            ]
            text = csv_text(rows["control"], union, table="control")
            over = csv_text(rows["overhead"], union, table="overhead")
            sys.stdout.write(text + over.split("\n", 1)[1])
        return
    control, overhead = report_tables(directory, fmt)
    titles = {
        "control": "Failed plants, finite-horizon control cost and packet error rates",
        "overhead": "Execution overhead, counted from the message trace",
    }
    texts = {"control": control, "overhead": overhead}
    for i, name in enumerate(names):
        if fmt == "table":
            print(f"\n{titles[name]}")
        elif i:
            print()
        print(texts[name])


TRACE_COLUMNS = tuple(c for c in results.TRACE_SCHEMA.names if c not in results.TRACE_DETAIL_COLUMNS)  # printed


def _frames(text: str) -> tuple[int, int]:
    try:
        a, b = text.split(":")
        return int(a or 0), int(b) if b else 2**31
    except ValueError:
        raise UserError(f"--frames {text}: expected A:B (frame numbers)") from None


def _trace_filters(table: pa.Table, lane, subnet, kind, frames, protocol) -> list[tuple[str, Callable]]:
    """(flag, mask function of a table) of each filter given, in the order applied; bad values
    raise UserError."""
    from netsim.engine.message import Kind

    out = []
    if protocol is not None:
        known = sorted(set(table["protocol"].to_pylist()))
        if protocol not in known:
            raise UserError(f"--protocol {protocol}: not in the trace (traced protocols: {', '.join(known)})")
        out.append((f"--protocol {protocol}", lambda t: pc.equal(t["protocol"], protocol)))
    if lane is not None:
        lanes = sorted(set(table["lane"].to_pylist()))
        if lane not in lanes:
            shown = ", ".join(map(str, lanes)) or "none"
            raise UserError(
                f"--lane {lane}: not a traced lane (traced lanes: {shown}; set trace.lanes and run again with --trace)"
            )
        out.append((f"--lane {lane}", lambda t: pc.equal(t["lane"], lane)))
    if subnet is not None:
        subs = pa.array([subnet] if isinstance(subnet, int) else list(subnet), pa.int32())
        shown = ",".join(map(str, subs.to_pylist()))
        out.append((f"--subnet {shown}", lambda t: pc.is_in(t["subnet"], value_set=subs)))
    if kind is not None:
        known = [k.value for k in Kind]
        kinds = [k.strip().upper() for k in kind.split(",") if k.strip()]
        unknown = [k for k in kinds if k not in known]
        if unknown or not kinds:
            raise UserError(f"--kind {kind}: unknown message kind (known: {', '.join(known)})")
        out.append((f"--kind {kind}", lambda t: pc.is_in(t["kind"], value_set=pa.array(kinds))))
    if frames is not None:
        a, b = _frames(frames)
        out.append((f"--frames {frames}", lambda t: pc.and_(pc.greater_equal(t["frame"], a), pc.less(t["frame"], b))))
    return out


def _no_trace_advice(directory: Path) -> str:
    """Why a run may have no trace: not run with --trace, or trace.lanes outside its episodes."""
    try:
        sc: Any = results.read_scenario(directory)
        lanes = list((sc.get("trace") or {}).get("lanes", [0]))
        episodes = int(sc.get("episodes"))
    except (UserError, TypeError, ValueError, AttributeError):
        return "run with --trace"
    outside = [lane for lane in lanes if not 0 <= int(lane) < episodes]
    if outside and len(outside) == len(lanes):
        return (
            f"its trace.lanes {lanes} are outside its episodes 0..{episodes - 1}; set trace.lanes and run with --trace"
        )
    return f"run with --trace; trace.lanes {lanes} would be traced"


def print_trace(
    directory: Path, lane=None, subnet=None, kind=None, frames=None, protocol=None, fmt="table", limit=None
) -> None:
    """Print the trace rows of a run that match every filter given. A filter that leaves no row
    is named on stderr; an unknown kind, protocol or untraced lane is refused (UserError)."""
    path = directory / results.TRACE
    if not directory.is_dir():
        raise UserError(f"{directory}: no such run directory")
    if not path.exists():
        raise UserError(f"{directory}: no {results.TRACE} ({_no_trace_advice(directory)})")
    try:
        table = pq.read_table(path)
    except (OSError, pa.ArrowException) as exc:
        raise UserError(f"{path}: cannot read ({' '.join(str(exc).split())})") from None
    applied: list[str] = []
    for flag, mask in _trace_filters(table, lane, subnet, kind, frames, protocol):
        before = table.num_rows
        table = table.filter(mask(table)) if before else table
        applied.append(flag)
        if before and not table.num_rows:
            others = f" (after {' '.join(applied[:-1])})" if len(applied) > 1 else ""
            print(f"netsim: no trace rows: {flag} matched nothing{others}", file=sys.stderr)
    if limit is not None:
        table = table.slice(0, limit)
    rows = table.to_pylist()
    if fmt == "json":
        for row in rows:
            sys.stdout.write(json.dumps(row) + "\n")
        return
    print(tables.render(rows, list(TRACE_COLUMNS), "csv" if fmt == "csv" else "table"))
