"""The run directory: what ``netsim run`` writes and everything else reads, defined once.

A run directory holds (docs/MODEL.md §8)::

    run.json             written last: the run is finished once it exists (format_version, scenario,
                         seed, episodes, frames, n_subnets, protocols, batch, timings, versions)
    scenario.yaml        the resolved scenario, written first (a resumed run must match it)
    plants.parquet       one row per (protocol, episode, subnet): PLANTS_SCHEMA
    costs.parquet        one row per (protocol, episode, message kind): COSTS_SCHEMA
    usage.parquet        one row per (protocol, episode, sub-band): USAGE_SCHEMA
    trace.parquet        with --trace: one row per event of the traced lanes: TRACE_SCHEMA
    plant_trace.parquet  with --trace: one row per (protocol, lane, frame, subnet): PLANT_TRACE_SCHEMA
    parts/               the committed batches (parts/episodes-A-B/<table>.parquet), merged above
    summary.md, control.csv, overhead.csv   the tables of ``netsim report``
    figures/             the run's figures; report.html (``netsim view``), map.svg (``netsim map``)

``format_version`` in run.json is :data:`FORMAT_VERSION`; a run written before it was recorded has
none and reads as version 1 (the same files). A run of a newer version is refused (UserError).

This module is a foundation (no engine, no scenario schema): the engine's trace, the runner, the
commands and ``netsim/analysis/`` all import it. Column tables are ``dict[str, numpy.ndarray]``.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from netsim.core.errors import UserError

FORMAT_VERSION = 1  # what run.json's format_version says; absent in runs written before it: 1

# ---- file names ---------------------------------------------------------------------------------
RUN_JSON = "run.json"
SCENARIO_YAML = "scenario.yaml"
SUMMARY_MD = "summary.md"
PARTS = "parts"
FIGURES_DIR = "figures"
PAGE = "report.html"  # netsim view
REPORT_TABLES = ("control", "overhead")  # netsim report's tables, also written as <name>.csv
TABLES = ("plants", "costs", "usage", "trace", "plant_trace")  # <name>.parquet
TRACE_TABLES = ("trace", "plant_trace")  # only with --trace (and never empty)


def table_file(name: str) -> str:
    """The file name of the table ``name`` (one of :data:`TABLES`): ``plants`` -> ``plants.parquet``."""
    if name not in TABLES:
        raise ValueError(f"unknown result table {name!r}; known: {', '.join(TABLES)}")
    return f"{name}.parquet"


def csv_file(table: str) -> str:
    """The full-precision CSV of a report table (``control`` -> ``control.csv``)."""
    if table not in REPORT_TABLES:
        raise ValueError(f"unknown report table {table!r}; known: {', '.join(REPORT_TABLES)}")
    return f"{table}.csv"


PLANTS = table_file("plants")
COSTS = table_file("costs")
USAGE = table_file("usage")
TRACE = table_file("trace")
PLANT_TRACE = table_file("plant_trace")

# ---- the tables' schemas ------------------------------------------------------------------------
PLANTS_SCHEMA = pa.schema(
    [
        ("protocol", pa.string()),
        ("episode", pa.int64()),
        ("subnet", pa.int32()),
        ("plant_type", pa.int8()),
        ("cost", pa.float64()),
        ("ul_attempts", pa.int64()),
        ("ul_failures", pa.int64()),
        ("dl_attempts", pa.int64()),
        ("dl_failures", pa.int64()),
        ("failed", pa.bool_()),
        ("tx_frames", pa.int64()),
        ("held_samples", pa.int64()),
        ("device", pa.int32()),  # the pair m of the subnetwork (deployment.devices_per_subnet; 0 with one)
    ]
)
COSTS_SCHEMA = pa.schema(
    [
        ("protocol", pa.string()),
        ("episode", pa.int64()),
        ("kind", pa.string()),
        ("count", pa.int64()),
        ("bits", pa.int64()),
        ("delivered", pa.int64()),
        ("lost", pa.int64()),
        ("delay_us_mean", pa.float64()),
        ("delay_us_max", pa.float64()),
        ("airtime_us", pa.float64()),
        ("values", pa.int64()),
        ("gain_age_frames_mean", pa.float64()),
        ("gain_age_frames_max", pa.float64()),
    ]
)
# costs' transport columns (docs/MODEL.md §8): absent in runs made before the transports
DELIVERY_COLUMNS = ("delivered", "lost", "delay_us_mean", "delay_us_max", "airtime_us")
USAGE_SCHEMA = pa.schema(
    [
        ("protocol", pa.string()),
        ("episode", pa.int64()),
        ("subband", pa.int32()),
        ("ul_tx", pa.int64()),
    ]
)
# ``lane`` is the episode of the lane; ``event`` tx, rx, drop, sense, hop or queue; ``reason`` (drop and
# queue rows) loss, sinr or capacity; ``link`` the transport link ("parent-ap3") of a transport's rows
TRACE_SCHEMA = pa.schema(
    [
        ("protocol", pa.string()),
        ("tick", pa.int64()),
        ("frame", pa.int32()),
        ("lane", pa.int32()),
        ("event", pa.string()),
        ("kind", pa.string()),
        ("msg_id", pa.int64()),
        ("src", pa.string()),
        ("dst", pa.string()),
        ("subnet", pa.int32()),
        ("subbands", pa.string()),
        ("bits", pa.int32()),
        ("power_dbm", pa.float64()),
        ("sinr_db", pa.float64()),
        ("ok", pa.bool_()),
        ("reason", pa.string()),
        ("link", pa.string()),
    ]
)
TRACE_DETAIL_COLUMNS = ("reason", "link")  # not printed by ``netsim trace``'s table
PLANT_TRACE_SCHEMA = pa.schema(
    [
        ("protocol", pa.string()),
        ("lane", pa.int32()),
        ("frame", pa.int32()),
        ("subnet", pa.int32()),
        ("cost", pa.float64()),
        ("force", pa.float64()),
        ("x", pa.float64()),
        ("theta", pa.float64()),
        ("interference_w", pa.float64()),  # the AP's UL interference per block on its sub-bands (Network._link_state)
        ("power_w", pa.float64()),  # the transmit power of the AP's allocation
        ("ap_x", pa.float64()),  # the AP's position, m
        ("ap_y", pa.float64()),
        ("device", pa.int32()),  # the pair m of the subnetwork (deployment.devices_per_subnet; 0 with one)
    ]
)
SCHEMAS = dict(zip(TABLES, (PLANTS_SCHEMA, COSTS_SCHEMA, USAGE_SCHEMA, TRACE_SCHEMA, PLANT_TRACE_SCHEMA)))
SORT_KEYS = {  # the row order of each merged table
    "plants": ["protocol", "episode", "subnet", "device"],
    "costs": ["protocol", "episode", "kind"],
    "usage": ["protocol", "episode", "subband"],
    "trace": ["protocol", "lane", "tick", "msg_id"],
    "plant_trace": ["protocol", "lane", "frame", "subnet", "device"],
}

# ---- the kind groups of costs' ``kind`` column --------------------------------------------------
SENSING_KINDS = ("RSSI_SENSE", "CHANNEL_SENSE")
# Inter-subnetwork signalling. UL_DATA / DL_CONTROL are the control loop's own traffic and GRANT the
# intra-subnetwork AP->sensor grant: none of them is coordination overhead.
SIGNALLING_KINDS = ("REF_SIGNAL", "CHANNEL_REPORT", "ALLOCATION", "PARAMS", "PARAMS_ACK")

# what a finished run has (run.json is written last, after the tables)
REQUIRED = (RUN_JSON, SCENARIO_YAML, PLANTS, COSTS)


# ---- reading ------------------------------------------------------------------------------------
def read_columns(path: str | Path, columns: Sequence[str] | None = None) -> dict[str, np.ndarray]:
    """A Parquet file as ``{column: numpy array}`` (strings as numpy ``str`` arrays)."""
    table = pq.read_table(path, columns=list(columns) if columns is not None else None)
    out: dict[str, np.ndarray] = {}
    for name in table.column_names:
        arr = table.column(name).to_numpy()  # joins row-group chunks; copies if needed
        if arr.dtype == object:
            arr = np.asarray(arr, dtype=str)
        out[name] = arr
    return out


def missing(directory: str | Path, names: Sequence[str] = REQUIRED) -> list[str]:
    """The files of ``names`` that ``directory`` lacks (all of them for a directory that is not one)."""
    d = Path(directory)
    return [name for name in names if not (d / name).is_file()]


def is_finished(directory: str | Path, episodes: int | None = None) -> bool:
    """Whether ``directory`` holds a finished run (run.json and plants.parquet), of ``episodes``
    episodes when given (a run extended to more episodes is not finished until it is rerun)."""
    d = Path(directory)
    if missing(d, (RUN_JSON, PLANTS)):
        return False
    if episodes is None:
        return True
    try:
        return int(json.loads((d / RUN_JSON).read_text(encoding="utf-8")).get("episodes", -1)) == episodes
    except (OSError, ValueError, TypeError, AttributeError):
        return False


def require(directory: str | Path, names: Sequence[str] = REQUIRED) -> Path:
    """``directory`` as a Path if it is a run directory with every file of ``names``; else a
    one-line UserError naming what is missing."""
    d = Path(directory)
    if not d.is_dir():
        raise UserError(f"{d}: no such run directory")
    lacking = missing(d, names)
    if lacking:
        raise UserError(f"{d}: not a finished run directory (no {', '.join(lacking)})")
    return d


def format_version(info: dict, where: str | Path = RUN_JSON) -> int:
    """run.json's ``format_version`` (1 when absent); UserError for one this netsim cannot read."""
    v = info.get("format_version", 1)
    if not isinstance(v, int) or isinstance(v, bool) or v < 1:
        raise UserError(f"{where}: format_version {v!r} is not a version number")
    if v > FORMAT_VERSION:
        raise UserError(
            f"{where}: format_version {v} was written by a newer netsim (this one reads up to {FORMAT_VERSION})"
        )
    return v


def read_info(directory: str | Path) -> dict:
    """The run's run.json as a mapping ({} when it has none yet); UserError for an unreadable one
    or one of a newer format."""
    path = Path(directory) / RUN_JSON
    if not path.exists():
        return {}
    try:
        info = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise UserError(f"{path}: unreadable ({' '.join(str(exc).split())})") from None
    if not isinstance(info, dict):
        raise UserError(f"{path}: not a mapping")
    format_version(info, path)
    return info


def read_scenario(directory: str | Path) -> dict:
    """The run's scenario.yaml as a mapping (the resolved scenario); UserError if missing or unreadable."""
    import yaml

    from netsim.core import files

    path = Path(directory) / SCENARIO_YAML
    try:
        data = files.load_yaml(path.read_text(encoding="utf-8")) or {}
    except (OSError, yaml.YAMLError, UnicodeDecodeError):
        raise UserError(f"{path}: missing or unreadable") from None
    if not isinstance(data, dict):
        raise UserError(f"{path}: not a mapping")
    return data


def info_record(sc: Any, seconds: float, resumed: int, versions: dict, plugins: dict | None = None) -> dict:
    """run.json of a finished run of the scenario ``sc`` (what :func:`read_info` reads back)."""
    info = {
        "format_version": FORMAT_VERSION,
        "scenario": sc.name,
        "seed": sc.seed,
        "episodes": sc.episodes,
        "frames": sc.frames,
        "n_subnets": sc.deployment.n_subnets,
        "protocols": list(sc.protocols),
        "batch": sc.batch,
        "seconds_last_invocation": round(seconds, 3),
        "episodes_resumed": resumed,
        "versions": versions,
        "spawn_key": "SeedSequence(seed, spawn_key=(episode, purpose))",
    }
    if plugins:  # where the protocols from outside came from
        info["plugins"] = plugins
    return info


class RunDir:
    """One run directory, read lazily: ``path``, ``info`` (run.json), ``finished``, ``has(name)``,
    ``table(name)`` (pyarrow) and ``columns(name)`` (numpy column table) of :data:`TABLES`."""

    def __init__(self, path: str | Path):
        self.path = Path(path)
        if not self.path.is_dir():
            raise UserError(f"{self.path}: no such run directory")
        self._info: dict | None = None

    def __repr__(self) -> str:
        return f"{type(self).__name__}({str(self.path)!r})"

    @property
    def info(self) -> dict:
        """run.json ({} for a run that has not finished)."""
        if self._info is None:
            self._info = read_info(self.path)
        return self._info

    @property
    def format_version(self) -> int:
        return format_version(self.info, self.path / RUN_JSON)

    @property
    def finished(self) -> bool:
        return is_finished(self.path)

    @property
    def protocols(self) -> list[str]:
        """The run's protocols in run order (run.json's list)."""
        return list(self.info.get("protocols") or [])

    def file(self, name: str) -> Path:
        """The path of the table ``name`` (whether or not it exists)."""
        return self.path / table_file(name)

    def has(self, name: str) -> bool:
        return self.file(name).is_file()

    def _existing(self, name: str) -> Path:
        path = self.file(name)
        if not path.is_file():
            why = "run with --trace" if name in TRACE_TABLES else "the run has not finished"
            raise UserError(f"{self.path}: no {path.name} ({why})")
        return path

    def table(self, name: str, columns: Sequence[str] | None = None) -> pa.Table:
        """The table ``name`` as a pyarrow Table; UserError if the run has none or it cannot be read."""
        path = self._existing(name)
        try:
            return pq.read_table(path, columns=list(columns) if columns is not None else None)
        except (OSError, pa.ArrowException) as exc:
            raise UserError(f"{path}: cannot read ({' '.join(str(exc).split())})") from None

    def columns(self, name: str, columns: Sequence[str] | None = None) -> dict[str, np.ndarray]:
        """The table ``name`` as a column table (numpy arrays); UserError as :meth:`table`."""
        path = self._existing(name)
        try:
            return read_columns(path, columns)
        except (OSError, pa.ArrowException) as exc:
            raise UserError(f"{path}: cannot read ({' '.join(str(exc).split())})") from None

    def scenario_data(self) -> dict:
        """scenario.yaml as a mapping."""
        return read_scenario(self.path)
