"""``netsim sweep SCENARIO --grid KEY=V1,V2,... [--grid ...]``: a grid of overrides, one run per point.

Every point of the grid (the Cartesian product of the ``--grid`` keys' values, the first key outermost)
is the scenario with those dotted keys set, run by the ordinary runner (:func:`netsim.studies.runner.run`) into
``OUT/<point label>/``, an ordinary run directory. Every point keeps the scenario's seed, so episode e
of every point draws from the same streams: the episodes are paired across points (common random
numbers wherever the world does not depend on the swept key).

Resumable: ``OUT/sweep.yaml`` records the scenario and the grid; re-running the same command skips the
finished points and resumes the unfinished one where its runner stopped, and a different grid or
scenario in the same ``OUT`` is refused. Every point is validated (schema, memory) before anything
runs; a bad point is one line naming the point and the field, and leaves no directory behind.

The combined table (built by :mod:`netsim.analysis.verbs.sweep`) is written as ``OUT/sweep.csv`` (full precision),
``OUT/sweep.md`` and plotted as ``OUT/sweep.png``.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import re
import sys
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from netsim import studies
from netsim.core import results
from netsim.core.errors import UserError
from netsim.scenario import config
from netsim.studies.identity import identity, recorded
from netsim.studies.manifest import Refusal

__all__ = ["RESERVED", "Point", "SweepResult", "parse_grid", "points", "label", "run"]

# Keys a grid may not sweep (by their study role, netsim/studies/identity.py): the sweep sets them itself
# (name, episodes via --episodes, protocols via --protocols), or sweeping them would break the pairing of
# episodes (seed).
RESERVED = studies.keys(("label", "sample", "size", "selection"))
MANIFEST = "sweep.yaml"
MAX_LABEL = 120  # longer point labels are cut and made unique by a hash of the whole label
_UNSAFE = re.compile(r"[^A-Za-z0-9._=+,-]")


# ---------------------------------------------------------------------------------------------
# The grid
# ---------------------------------------------------------------------------------------------


def _split_values(text: str) -> list[str]:
    """``"5,10,[1, 2]"`` -> ``["5", "10", "[1, 2]"]``: commas inside brackets, braces or quotes do not
    split."""
    out: list[str] = []
    cur: list[str] = []
    depth, quote = 0, ""
    for ch in text:
        if quote:
            quote = "" if ch == quote else quote
        elif ch in "'\"":
            quote = ch
        elif ch in "[{":
            depth += 1
        elif ch in "]}":
            depth -= 1
        elif ch == "," and depth == 0:
            out.append("".join(cur))
            cur = []
            continue
        cur.append(ch)
    out.append("".join(cur))
    return out


def parse_grid(items: Sequence[str]) -> dict[str, list[Any]]:
    """``["a.b=1,2", "c=x,y"]`` -> ``{"a.b": [1, 2], "c": ["x", "y"]}``, values read as YAML (as
    ``--set``). One-line :class:`UserError` for an item without ``=``, an empty key or value, a key
    given twice, a value repeated within a key, or a reserved key (:data:`RESERVED`)."""
    if not items:
        raise UserError("--grid: give at least one KEY=V1,V2,... (e.g. --grid deployment.n_subnets=10,15)")
    grid: dict[str, list[Any]] = {}
    for item in items:
        if "=" not in item:
            raise UserError(f"--grid {item}: expected dotted.key=V1,V2,...")
        key, text = (s.strip() for s in item.split("=", 1))
        if not key:
            raise UserError(f"--grid {item}: no key before '='")
        if key in grid:
            raise UserError(f"--grid {key}: the key is given twice (put all its values in one --grid)")
        if key.split(".", 1)[0] in RESERVED:
            raise UserError(
                f"--grid {key}: {', '.join(RESERVED)} cannot be swept (use --episodes, --protocols, --seed; "
                "every point keeps the scenario's seed so the episodes are paired)"
            )
        raw = [s.strip() for s in _split_values(text)] if text else []
        if not raw or any(not s for s in raw):
            raise UserError(
                f"--grid {key}: no value (expected {key}=V1,V2,...)" if not raw else f"--grid {item}: an empty value"
            )
        try:
            values = [config.parse_value(s) for s in raw]
        except yaml.YAMLError:
            raise UserError(f"--grid {key}: a value is not valid YAML ({text})") from None
        dumped = [json.dumps(v, sort_keys=True, default=str) for v in values]
        if len(set(dumped)) != len(dumped):
            raise UserError(f"--grid {key}: a value is listed twice ({text})")
        grid[key] = values
    return grid


def _fmt(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (list, tuple)):
        return "[" + ",".join(_fmt(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ",".join(f"{k}:{_fmt(x)}" for k, x in v.items()) + "}"
    return str(v)


def describe(values: dict[str, Any]) -> str:
    """``key=value key=value``: a point as the progress lines show it."""
    return " ".join(f"{k}={_fmt(v)}" for k, v in values.items())


def label(values: dict[str, Any]) -> str:
    """The directory name of a point: ``key=value,key=value`` with unsafe characters replaced by ``_``;
    a label longer than :data:`MAX_LABEL` is cut and ends in a hash of the whole."""
    text = _UNSAFE.sub("_", ",".join(f"{k}={_fmt(v)}" for k, v in values.items()))
    if len(text) > MAX_LABEL:
        text = text[: MAX_LABEL - 13] + "-" + hashlib.sha1(text.encode()).hexdigest()[:12]
    return text


@dataclass
class Point:
    """One grid point: ``index`` (1-based), ``values`` (grid key -> value), ``label`` (its directory
    under OUT) and the validated ``scenario``."""

    index: int
    values: dict[str, Any]
    label: str
    scenario: Any = field(default=None, repr=False)

    @property
    def description(self) -> str:
        return describe(self.values)


def _set(data: dict, key: str, value: Any) -> dict:
    try:
        return config.apply_overrides(data, {key: value})
    except UserError as exc:  # "--set KEY: PART is not a section"
        raise UserError(str(exc).replace("--set ", "--grid ", 1)) from None


def points(base: dict, grid: dict[str, list[Any]], name: str) -> list[Point]:
    """Every point of ``grid`` applied to ``base`` (a nested scenario mapping, overrides applied),
    validated: a :class:`UserError` names the first invalid point and field. Point scenarios are named
    ``NAME-<label>``."""
    keys = list(grid)
    combos = list(itertools.product(*(grid[k] for k in keys)))
    out: list[Point] = []
    seen: dict[str, int] = {}
    for i, combo in enumerate(combos, 1):
        values = dict(zip(keys, combo, strict=True))
        lab = label(values)
        if lab in seen:  # two values that differ only in unsafe characters
            lab = f"{lab}-{i}"
        seen[lab] = i
        data = base
        for k, v in values.items():
            data = _set(data, k, v)
        data = dict(data, name=f"{name}-{lab}")
        sc = config.build(data, f"point {i}/{len(combos)} {describe(values)}")
        out.append(Point(i, values, lab, sc))
    return out


# ---------------------------------------------------------------------------------------------
# Running
# ---------------------------------------------------------------------------------------------


@dataclass
class SweepResult:
    out: Path
    name: str
    grid: dict[str, list[Any]]
    points: list[Point]
    protocols: list[str]
    rows: list[dict]


def _manifest(name: str, grid: dict[str, list[Any]], base, pts: Sequence[Point]) -> dict:
    return {
        "scenario": name,
        "seed": base.seed,
        "episodes": base.episodes,
        "protocols": list(base.protocols),
        "grid": {k: list(v) for k, v in grid.items()},
        "points": [{"index": p.index, "values": dict(p.values), "dir": p.label} for p in pts],
        "base": identity(base),
    }


def _refusal(out: Path) -> Refusal:
    def refusal(old: dict, key: str) -> str:
        what = "over another grid" if key == "grid" else "of another scenario"
        return f"--out {out}: holds a sweep {what} (its {MANIFEST} differs); choose another --out"

    return refusal


def run(
    base,
    grid: dict[str, list[Any]],
    out: str | Path,
    base_data: dict | None = None,
    workers: int | None = None,
    executor: str = "local",
    progress: bool = True,
    force: bool = False,
    confidence: float = 0.95,
    n_resamples: int = 2000,
    log=None,
) -> SweepResult:
    """Run (or resume) every point of ``grid`` over the validated scenario ``base`` into ``out`` and
    write sweep.yaml, sweep.csv, sweep.md and sweep.png.

    ``base_data``: the nested mapping ``base`` was validated from (default ``base.model_dump``); the grid
    keys are set in it, so a point is validated as if the file said so. ``log``: where the per-point
    lines go (default stderr; nothing when ``progress`` is False)."""
    from netsim.analysis.verbs import sweep as tables
    from netsim.scenario import memory

    data = base.model_dump(mode="json") if base_data is None else base_data
    pts = points(data, grid, base.name)
    for p in pts:
        try:
            memory.check(p.scenario, workers=workers, force=force)
        except UserError as exc:
            raise UserError(f"point {p.index}/{len(pts)} {p.description}: {exc}") from None
    out = Path(out)
    doc = _manifest(base.name, grid, base, pts)
    say = (log or sys.stderr).write if progress else (lambda s: None)
    manifest = studies.Manifest(out / MANIFEST, read_as={"base": recorded})
    # stopped before a point ran: nothing made here is left
    with studies.open_study(out, "sweep", manifest, doc, _refusal(out), ("scenario", "base", "grid")) as made:
        for p in pts:
            studies.check_point(out, p.label, p.scenario)
        for p in pts:
            head = f"point {p.index}/{len(pts)} {p.description}"
            if results.is_finished(out / p.label, p.scenario.episodes):
                say(f"{head}: finished, skipped\n")
                made.keep()
                continue
            say(f"{head}: running\n")
            info = studies.run_point(
                out, p.label, p.scenario, reuse=False, workers=workers, executor=executor, progress=progress
            )
            made.keep()
            say(f"{head}: {info.episodes_run} episodes run, {info.episodes_resumed} resumed, {info.seconds:.1f} s\n")
        protos = list(base.protocols)
        rows = tables.rows(out, pts, protos, confidence=confidence, n_resamples=n_resamples)
        result = SweepResult(out, base.name, grid, pts, protos, rows)
        tables.write(result, confidence)
    return result
