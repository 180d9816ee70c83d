"""The message sequence chart and the deployment map of a traced run (``netsim trace RUN --chart
FILE``, ``netsim map RUN``): the trace read and checked against the user's choices, the chart drawn
by :mod:`netsim.analysis.figures.msc`, the map by :mod:`netsim.analysis.figures.deployment_map`.

The map's positions and gains are not in the trace: the episode's world is rebuilt from the run's
stored scenario and seed (each episode draws from its own streams, netsim/core/rng.py, so
``World(scenario, [episode])`` is the world that episode had in its batch); its sub-bands are the
trace's UL_DATA (else DL_CONTROL) tx rows of the frame.
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from netsim.core import results
from netsim.core.errors import UserError


# ---- argument types and checks ------------------------------------------------------------------
def frame_range(text: str) -> tuple[int, int]:
    """``--frames A:B`` (B excluded) as (A, B); UserError if it is not one."""
    try:
        a, b = (int(x) for x in text.split(":"))
    except ValueError:
        raise UserError(f"--frames {text}: expected A:B (frame numbers, B excluded)") from None
    if not 0 <= a < b:
        raise UserError(f"--frames {text}: expected 0 <= A < B")
    return a, b


def output_file(path: str | Path, flag: str, suffixes: tuple[str, ...]) -> Path:
    """``path`` if a file of one of ``suffixes`` can be written there (its directory exists and is
    writable); else a one-line UserError naming ``flag``."""
    p = Path(path)
    if p.suffix.lower() not in suffixes:
        raise UserError(f"{flag} {p}: expected a file name ending in {', '.join(suffixes)}")
    if p.is_dir():
        raise UserError(f"{flag} {p}: is a directory")
    parent = p.parent if str(p.parent) else Path(".")
    if not parent.is_dir():
        raise UserError(f"{flag} {p}: no such directory {parent}")
    if not os.access(parent, os.W_OK | os.X_OK) or (p.exists() and not os.access(p, os.W_OK)):
        raise UserError(f"{flag} {p}: not writable")
    return p


@contextlib.contextmanager
def writing(path: Path, flag: str) -> Iterator[None]:
    """An OSError while the body writes ``path`` becomes a one-line UserError naming ``flag``."""
    try:
        yield
    except OSError as exc:
        raise UserError(f"{flag} {path}: cannot write ({exc.strerror or exc})") from None


# ---- the trace ------------------------------------------------------------------------------------
def read_trace(directory: Path) -> pa.Table:
    """The run's trace table; UserError for a missing run, a run without a trace or a bad file."""
    from netsim.analysis.verbs.report import _no_trace_advice

    if not directory.is_dir():
        raise UserError(f"{directory}: no such run directory")
    path = directory / results.TRACE
    if not path.exists():
        raise UserError(f"{directory}: no {results.TRACE} ({_no_trace_advice(directory)})")
    try:
        return pq.read_table(path)
    except (OSError, pa.ArrowException) as exc:
        raise UserError(f"{path}: cannot read ({' '.join(str(exc).split())})") from None


def _n_subnets(directory: Path) -> int:
    try:
        return int(results.read_info(directory)["n_subnets"])
    except (UserError, ValueError, KeyError, TypeError):
        raise UserError(f"{directory}: no readable {results.RUN_JSON} (not a finished run directory)") from None


def _run_protocols(directory: Path, table: pa.Table) -> list[str]:
    """The traced protocols in the run's order."""
    traced = set(table["protocol"].to_pylist())
    try:
        order = list(results.read_info(directory).get("protocols") or [])
    except UserError:
        order = []
    return [p for p in order if p in traced] + sorted(traced - set(order))


def _centralised(name: str) -> bool:
    from netsim.analysis.protocol_info import protocol_class

    cls = protocol_class(name)
    return bool(cls is not None and cls.centralised)


def select(
    directory: Path,
    table: pa.Table,
    protocol: str | None = None,
    lane: int | None = None,
    subnets: list[int] | None = None,
    frames: tuple[int, int] | None = None,
) -> dict:
    """Check and resolve a chart's choices against the trace: ``{"rows", "protocol", "lane",
    "subnets", "frames"}`` with the rows of that protocol, lane and subnetworks (all frames).
    Defaults: the first traced protocol (a centralised one if any), the first traced lane,
    subnetworks 0 and 1, the trace's first frame. UserError names the flag of a bad choice."""
    import pyarrow.compute as pc

    protocols = _run_protocols(directory, table)
    if not protocols:
        raise UserError(f"{directory}: {results.TRACE} holds no rows (run with --trace)")
    if protocol is None:
        protocol = next((p for p in protocols if _centralised(p)), protocols[0])
    elif protocol not in protocols:
        raise UserError(f"--protocol {protocol}: not in the trace (traced protocols: {', '.join(protocols)})")
    table = table.filter(pc.equal(table["protocol"], protocol))
    lanes = sorted(set(table["lane"].to_pylist()))
    if lane is None:
        lane = lanes[0]
    elif lane not in lanes:
        raise UserError(f"--lane {lane}: not a traced lane (traced lanes: {', '.join(map(str, lanes))})")
    table = table.filter(pc.equal(table["lane"], lane))
    n = _n_subnets(directory)
    if subnets is None:
        subnets = list(range(min(n, 2)))
    bad = [s for s in subnets if s >= n]
    if bad:
        raise UserError(f"--subnet {bad[0]}: no such subnetwork (the run has N = {n}: 0..{n - 1})")
    first, last = int(pc.min(table["frame"]).as_py()), int(pc.max(table["frame"]).as_py())
    if frames is None:
        frames = (first, first + 1)
    if frames[0] < first or frames[1] - 1 > last:
        raise UserError(f"--frames {frames[0]}:{frames[1]}: outside the trace (frames {first}..{last})")
    table = table.filter(pc.is_in(table["subnet"], value_set=pa.array(subnets, pa.int32())))
    return {"rows": table.to_pylist(), "protocol": protocol, "lane": lane, "subnets": subnets, "frames": frames}


def chart_title(directory: Path, sel: dict) -> str:
    a, b = sel["frames"]
    subs = ",".join(map(str, sel["subnets"]))
    return f"{directory.name}: {sel['protocol']}, episode {sel['lane']}, frames {a}:{b}, subnetworks {subs}"


def chart_figure(directory: Path, sel: dict):
    """The message sequence chart of a :func:`select` result (a matplotlib Figure)."""
    from netsim.analysis.figures import msc

    return msc.draw_chart(
        sel["rows"], sel["subnets"], sel["frames"], chart_title(directory, sel), parent=_centralised(sel["protocol"])
    )


def write_trace_chart(
    directory: Path, out: str, frames: str | None = None, subnets=None, lane=None, protocol=None
) -> Path:
    """``netsim trace RUN --chart FILE``: the message sequence chart (.svg, .png or .pdf)."""
    from netsim.analysis.figures import msc

    path = output_file(out, "--chart", (".svg", ".png", ".pdf"))
    table = read_trace(directory)
    sel = select(directory, table, protocol, lane, subnets, frame_range(frames) if frames else None)
    title = chart_title(directory, sel)
    with writing(path, "--chart"):
        return msc.write_chart(
            sel["rows"], path, sel["subnets"], sel["frames"], title, parent=_centralised(sel["protocol"])
        )


# ---- the deployment map -------------------------------------------------------------------------
def scenario_of(directory: Path):
    from netsim.scenario import config

    return config.build(results.read_scenario(directory), str(directory / results.SCENARIO_YAML))


def map_frames(
    directory: Path, table: pa.Table, protocol: str, episode: int, frames: list[int], progress: bool = False
) -> list:
    """The :class:`netsim.analysis.figures.deployment_map.MapFrame` of ``episode`` at each of ``frames``: positions
    and UL gains (mean over sub-bands and blocks) of the rebuilt world, sub-bands of ``protocol``'s
    tx rows of that frame in the trace. ``progress``: a tqdm bar (stderr) over the frames rebuilt."""
    import pyarrow.compute as pc
    from tqdm import tqdm

    from netsim.analysis.figures.deployment_map import MapFrame
    from netsim.physics.world import World

    sc = scenario_of(directory)
    rows = table.filter(
        pc.and_(
            pc.and_(pc.equal(table["protocol"], protocol), pc.equal(table["lane"], episode)),
            pc.and_(
                pc.equal(table["event"], "tx"), pc.is_in(table["kind"], value_set=pa.array(["UL_DATA", "DL_CONTROL"]))
            ),
        )
    ).to_pylist()
    n, n_sub = sc.deployment.n_subnets, sc.radio.n_subbands
    world = World(sc, [episode])
    wanted, out = set(frames), []
    for f in tqdm(range(max(frames) + 1), desc="rebuilding the world", unit="frame", disable=not progress):
        world.advance()
        if f not in wanted:
            continue
        sub = np.zeros((n, n_sub), bool)
        for kind in ("DL_CONTROL", "UL_DATA"):  # UL_DATA last: it wins where both exist
            for r in rows:
                if r["frame"] == f and r["kind"] == kind and r["subbands"]:
                    sub[r["subnet"]] = [c == "1" for c in r["subbands"]]
        gain = world.gain_ul[0].mean(axis=(2, 3))
        sensors, actuators = world.devices()  # (1, N, M, 2): every pair
        out.append(MapFrame(world.ap[0].copy(), sensors[0], actuators[0], gain, sub, f))
    return out


def write_run_map(
    directory: Path,
    out: str | None = None,
    frame: int | None = None,
    frames: str | None = None,
    lane=None,
    protocol=None,
    threshold_db: float = -10.0,
    progress: bool = True,
) -> Path:
    """``netsim map RUN``: the map of one frame (.svg, .png, .pdf; default RUN/map.svg) or, with
    ``--frames A:B``, an animation over those frames (.gif or .html; default RUN/map.gif), with
    progress bars (stderr) over the frames rebuilt and drawn unless not ``progress``. The title names
    the protocol whose sub-bands are drawn."""
    from netsim.analysis.figures import deployment_map

    animate = frames is not None
    if animate and frame is not None:
        raise UserError("--frame and --frames: give one of them")
    default = "map.gif" if animate else "map.svg"
    suffixes = (".gif", ".html") if animate else (".svg", ".png", ".pdf")
    path = output_file(out or directory / default, "--out", suffixes)
    table = read_trace(directory)
    span = frame_range(frames) if frames else None
    if frame is not None:
        span = (frame, frame + 1)
    sel = select(directory, table, protocol, lane, None, span)
    wanted = list(range(*sel["frames"]))
    hall = scenario_of(directory).deployment.factory_size_m
    maps = map_frames(directory, table, sel["protocol"], sel["lane"], wanted, progress=progress and animate)
    with writing(path, "--out"):
        if animate:
            return deployment_map.write_animation(
                path, maps, threshold_db, hall, protocol=sel["protocol"], progress=progress
            )
        return deployment_map.write_map(path, maps[0], threshold_db, hall, protocol=sel["protocol"])
