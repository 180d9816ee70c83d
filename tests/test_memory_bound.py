"""The memory of a long run is bounded: the peak RSS of ``runner.run`` of the paper-n15 scenario does
not grow with the number of episodes (batches are freed before the next one allocates; the merge of
the committed parts holds one part's rows of one protocol at a time), and the streamed merge gives
exactly the table an in-memory concatenate-and-sort gives."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq

from netsim.scenario import config
from netsim.studies import runner

PAPER = Path(__file__).parents[1] / "scenarios" / "paper-n15.yaml"

PEAK = """\
import json, sys
from netsim.scenario import config
from netsim.studies import runner

episodes, batch, frames, out = int(sys.argv[1]), int(sys.argv[2]), int(sys.argv[3]), sys.argv[4]
sc = config.load(sys.argv[5], {"episodes": episodes, "batch": batch, "frames": frames})
runner.run(sc, out, workers=1, progress=False)
status = dict(line.split(":", 1) for line in open("/proc/self/status"))
print(json.dumps({"peak_mb": int(status["VmHWM"].split()[0]) / 1024}))
"""


def _peak_mb(tmp_path: Path, episodes: int, batch: int = 4, frames: int = 5) -> float:
    """Peak RSS (VmHWM, MiB) of a fresh process running paper-n15 at N = 15 with all eight protocols
    for ``episodes`` episodes in batches of ``batch`` lanes, ``frames`` frames, on one process."""
    script = tmp_path / "peak.py"
    script.write_text(PEAK)
    out = tmp_path / f"run-{episodes}"
    cmd = [sys.executable, str(script), str(episodes), str(batch), str(frames), str(out), str(PAPER)]
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=300, check=True)
    return json.loads(done.stdout.strip().splitlines()[-1])["peak_mb"]


def test_peak_rss_does_not_grow_with_the_episodes(tmp_path):
    """4 and 16 batches of 4 lanes: the same peak within 5 MiB (+1 to +2 MiB measured). Leaving each
    batch's simulation to the cyclic garbage collector, or merging all parts in memory, grows it by
    more: +17 and +9 MiB, both +21 MiB (2026-12-16, this project's machine)."""
    small, large = _peak_mb(tmp_path, 16), _peak_mb(tmp_path, 64)
    print(f"peak RSS {small:.1f} MiB at 16 episodes, {large:.1f} MiB at 64")
    assert large <= small + 5, f"peak RSS {small:.0f} MiB at 16 episodes, {large:.0f} MiB at 64"


def _rows(table: pa.Table) -> list[tuple]:
    return [tuple("nan" if v != v else v for v in r.values()) for r in table.to_pylist()]


def test_the_streamed_merge_is_the_in_memory_sort(tmp_path):
    """plants, costs and usage merged part by part equal, row for row in order and schema, the
    concatenation of the parts sorted in memory (five parts, three protocols)."""
    overrides = {
        "episodes": 9,
        "batch": 2,
        "frames": 4,
        "deployment.n_subnets": 3,
        "protocols": ["sisa", "cadic", "fp"],
    }
    sc = config.load(PAPER, overrides)
    out = tmp_path / "run"
    runner.run(sc, out, workers=1, progress=False)
    parts = sorted((out / runner.PARTS).glob("episodes-*"))
    assert len(parts) == 5
    for name in ("plants", "costs", "usage"):
        whole = pa.concat_tables([pq.read_table(p / f"{name}.parquet") for p in parts])
        want = whole.sort_by([(k, "ascending") for k in runner.SORT_KEYS[name]])
        got = pq.read_table(out / f"{name}.parquet")
        assert got.schema.equals(want.schema) and _rows(got) == _rows(want), name
        assert [r[0] for r in _rows(got)][:: len(_rows(got)) // 3] == ["cadic", "fp", "sisa"]


def test_the_worker_pool_keeps_no_finished_batch():
    """The local executor frees each batch's result once the runner has taken it (its future is
    dropped): over a long run the runner holds one batch, not all of them."""
    import gc
    import weakref

    import numpy as np

    refs = []
    for result in runner._executor("local", 2)(np.ones, [((2**16,),)] * 5):
        refs.append(weakref.ref(result))
        del result
        gc.collect()
        assert [r() is None for r in refs[:-2]] == [True] * len(refs[:-2]), "a finished batch is still held"
