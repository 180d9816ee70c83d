"""Re-run chosen episodes of a finished run with the plant trace on, and check that they are the run's.

    python -m netsim.studies.rerun RUN --protocols P[,Q] --episodes 3,17,204 --out DIR [--plugin FILE ...]

Episodes are reproducible (every stream is keyed by its episode), so episode e of ``RUN`` can be
simulated alone, from the run's resolved ``scenario.yaml`` and the plugins its ``run.json`` names.
Writes ``DIR/plants.parquet`` and ``DIR/plant_trace.parquet`` (netsim.core.results: every frame of every
subnetwork of those episodes; no message rows) and refuses, naming the first differing episode, when
the re-run's plant rows differ from the run's. Used by the failure-timing analysis of docs/VERDICT.md
(``python -m netsim.analysis.paper.verdict timing``). ``--plugin`` loads these plugin files instead of
those ``run.json`` names (absolute paths of the machine and checkout that made the run, or files that
have moved since); the check of the re-run's plant rows is what makes that safe.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.parquet as pq

from netsim.core import files, results
from netsim.core.errors import UserError
from netsim.scenario import plugins
from netsim.studies import runner


def _ints(text: str) -> list[int]:
    try:
        out = sorted({int(v) for v in text.split(",") if v.strip()})
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a comma-separated list of episodes: {text!r}") from None
    if not out or out[0] < 0:
        raise argparse.ArgumentTypeError(f"not a list of episodes (0, 1, ...): {text!r}")
    return out


def rerun(
    run: Path, protocols: Sequence[str], episodes: Sequence[int], plugin_files: Sequence[str] | None = None
) -> dict[str, pa.Table]:
    """The plants and plant_trace tables of ``protocols`` on ``episodes`` of the finished run ``run``,
    simulated again with the trace on; UserError if the run lacks them or the re-run differs.
    ``plugin_files``: load these instead of the plugin files ``run.json`` names."""
    run, episodes = Path(run), sorted(set(episodes))
    if results.missing(run, [results.RUN_JSON, results.SCENARIO_YAML, results.PLANTS]):
        raise UserError(f"{run}: not a finished run directory (no {results.RUN_JSON} or {results.PLANTS})")
    info = results.read_info(run)
    plugins.load(info.get("plugins", {}).get("files", []) if plugin_files is None else plugin_files)
    data = results.read_scenario(run)
    missing = sorted(set(protocols) - set(data["protocols"]))
    if missing:
        raise UserError(f"--protocols: {missing[0]} is not among {run}'s protocols ({', '.join(data['protocols'])})")
    bad = [e for e in episodes if e >= data["episodes"]]
    if bad:
        raise UserError(f"--episodes: episode {bad[0]} is not among {run}'s (0 .. {data['episodes'] - 1})")
    data["trace"] = {"lanes": list(episodes), "kinds": []}  # every frame of the plants, no message rows
    got: dict[str, list[pa.Table]] = {"plants": [], "plant_trace": []}
    files_loaded = plugins.loaded_files()
    size = int(data["batch"])
    for batch in (list(episodes[i : i + size]) for i in range(0, len(episodes), size)):  # lanes need not be consecutive
        _, tables = runner.run_batch(data, batch, list(protocols), trace=True, plugin_files=files_loaded)
        for name in got:
            got[name].append(pa.ipc.open_stream(tables[name]).read_all())
    out = {name: pa.concat_tables(t) for name, t in got.items()}
    _check(run, out["plants"], protocols, episodes)
    return out


def _check(run: Path, plants: pa.Table, protocols: Sequence[str], episodes: Sequence[int]) -> None:
    keys = [(k, "ascending") for k in results.SORT_KEYS["plants"]]
    ref = pq.read_table(run / results.PLANTS)
    mask = pc.and_(
        pc.is_in(ref["protocol"], pa.array(list(protocols))),
        pc.is_in(ref["episode"], pa.array(list(episodes), pa.int64())),
    )
    want = ref.filter(mask).sort_by(keys).to_pylist()
    have = plants.select(ref.column_names).sort_by(keys).to_pylist()
    for a, b in zip(want, have, strict=False):
        if a != b:
            raise UserError(f"{run}: episode {a['episode']} of {a['protocol']} re-runs to other numbers than the run's")
    if len(want) != len(have):
        raise UserError(f"{run}: the re-run has {len(have)} plant rows, the run {len(want)}")


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m netsim.studies.rerun", description=__doc__.split("\n\n")[0])
    ap.add_argument("run", type=Path, help="a finished run directory")
    ap.add_argument("--protocols", required=True, type=lambda s: [p for p in s.split(",") if p])
    ap.add_argument("--episodes", required=True, type=_ints, help="comma-separated episode indices")
    ap.add_argument("--out", required=True, type=Path)
    ap.add_argument(
        "--plugin", action="append", help="a plugin file to load instead of those run.json names (repeatable)"
    )
    args = ap.parse_args(argv)
    try:
        tables = rerun(args.run, args.protocols, args.episodes, args.plugin)
    except UserError as e:
        print(f"python -m netsim.studies.rerun: {e}", file=sys.stderr)
        return 2
    args.out.mkdir(parents=True, exist_ok=True)
    for name, table in tables.items():
        with files.atomic_path(args.out / results.table_file(name)) as tmp:
            pq.write_table(table, tmp)
    print(f"{args.out}: {len(args.episodes)} episodes of {', '.join(args.protocols)} re-run, identical to {args.run}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
